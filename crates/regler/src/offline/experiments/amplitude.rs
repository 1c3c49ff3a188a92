//! Reachable amplitude (SPEC §6, experiment 4): per direction and objective, the largest
//! amplitude of a sinusoid about the paper's centre that the controller follows within a
//! tolerance (after the first period) without any joint touching its range.

use crate::controller::ControllerConfig;
use crate::model::Model;
use crate::objective::Objective;
use crate::sim::{simulate, SimResult, SimSpec};
use crate::trajectory::Trajectory;
use rayon::prelude::*;

/// Options of the amplitude search.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct AmplitudeOptions {
    /// Sinusoid frequency (Hz).
    pub frequency: f64,
    /// Position tolerance (m).
    pub tol_position: f64,
    /// Orientation tolerance (rad).
    pub tol_angle: f64,
    /// Periods simulated; the first is not judged.
    pub periods: f64,
    /// Largest amplitude tried for x, y, z (m).
    pub max_position: f64,
    /// Largest amplitude tried for r, p, h (rad).
    pub max_angle: f64,
    /// Bisection stops when the bracket is narrower than this fraction of its upper end …
    pub relative_resolution: f64,
    /// … or narrower than this (m for x, y, z; the angle resolution is this value in rad per m,
    /// i.e. 10⁻⁴ gives 0.1 mm and 10⁻⁴ rad ≈ 0.006°).
    pub absolute_resolution: f64,
}

impl Default for AmplitudeOptions {
    fn default() -> Self {
        AmplitudeOptions {
            frequency: 0.1,
            tol_position: 0.005,
            tol_angle: 0.5f64.to_radians(),
            periods: 2.0,
            max_position: 1.5,
            max_angle: 60f64.to_radians(),
            relative_resolution: 0.005,
            absolute_resolution: 1e-4,
        }
    }
}

/// Verdict of one run.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Verdict {
    /// Followed within tolerance and no contact.
    pub pass: bool,
    /// Largest position error after the first period (m).
    pub max_pos_error: f64,
    /// Largest orientation error after the first period (rad).
    pub max_ang_error: f64,
    /// Limit-contact cycles.
    pub contacts: usize,
}

/// Judge one run of a sinusoid on `axis` with `amplitude`.
pub fn judge<const N: usize>(model: &Model<N>, cfg: &ControllerConfig, axis: usize, amplitude: f64, o: &AmplitudeOptions) -> Verdict {
    let spec = SimSpec { duration: o.periods / o.frequency, ..SimSpec::new(*cfg, Trajectory::sinusoid(axis, amplitude, o.frequency)) };
    match simulate(model, &spec) {
        Ok(r) => verdict_of(&r, 1.0 / o.frequency, o),
        Err(_) => Verdict { pass: false, max_pos_error: f64::INFINITY, max_ang_error: f64::INFINITY, contacts: 0 },
    }
}

fn verdict_of<const N: usize>(r: &SimResult<N>, after: f64, o: &AmplitudeOptions) -> Verdict {
    let (mut ep, mut ea) = (0.0f64, 0.0f64);
    for s in r.samples.iter().filter(|s| s.t >= after) {
        ep = ep.max(s.pos_error);
        ea = ea.max(s.ang_error);
    }
    let contacts = r.summary.contact_cycles;
    Verdict {
        pass: ep <= o.tol_position && ea <= o.tol_angle && contacts == 0 && r.summary.faults == 0,
        max_pos_error: ep,
        max_ang_error: ea,
        contacts,
    }
}

/// Bisection for the boundary of a pass/fail predicate that passes at `lo` and (if it does
/// not pass at `hi`) fails at `hi`; stops when the bracket is narrower than
/// max(`relative`·upper end, `absolute`). Returns the largest passing value found, the
/// smallest failing one (None if `hi` passes) and the number of evaluations.
pub fn bisect(mut pass: impl FnMut(f64) -> bool, lo: f64, hi: f64, relative: f64, absolute: f64) -> (f64, Option<f64>, usize) {
    let mut n = 1;
    if pass(hi) {
        return (hi, None, n);
    }
    let (mut a, mut b) = (lo, hi);
    while b - a > (relative * b).max(absolute) {
        let mid = 0.5 * (a + b);
        n += 1;
        if pass(mid) {
            a = mid;
        } else {
            b = mid;
        }
    }
    (a, Some(b), n)
}

/// One cell of the table.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Cell {
    /// Pose component (0..6).
    pub axis: usize,
    /// Objective name.
    pub objective: String,
    /// Gradient gain used.
    pub k_g: f64,
    /// Largest passing amplitude (m or rad).
    pub amplitude: f64,
    /// Smallest failing amplitude found (None: the search maximum passed).
    pub first_fail: Option<f64>,
    /// Simulations run for this cell.
    pub simulations: usize,
}

/// Smallest gradient gain k_g (from a geometric grid, refined by bisection in log space) with
/// which eq. 10 runs without any limit contact; None if none up to `max_gain` does.
pub fn calibrate_gain<const N: usize>(
    model: &Model<N>,
    base: &ControllerConfig,
    objective: Objective,
    max_gain: f64,
) -> (Option<f64>, usize) {
    let clean = |k_g: f64| {
        let cfg = ControllerConfig { objective, k_g, ..*base };
        simulate(model, &SimSpec::new(cfg, Trajectory::eq10())).map(|r| r.summary.contact_cycles == 0).unwrap_or(false)
    };
    let mut n = 0;
    let mut lo = 1e-4;
    let mut g = 1e-3;
    while g <= max_gain {
        n += 1;
        if clean(g) {
            // Refine in (lo, g]: the smallest clean gain.
            let (mut a, mut b) = (lo, g);
            while b / a > 1.05 {
                let mid = (a * b).sqrt();
                n += 1;
                if clean(mid) {
                    b = mid;
                } else {
                    a = mid;
                }
            }
            return (Some(b), n);
        }
        lo = g;
        g *= 3.0;
    }
    (None, n)
}

/// Largest gradient gain the calibration tries.
pub const CALIBRATION_MAX_GAIN: f64 = 1000.0;

/// How the gain of an objective's column was chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GainChoice {
    /// The objective has no gradient (gain 0).
    NoGradient,
    /// Given by the user.
    Fixed,
    /// The smallest gain keeping eq. 10 off every range limit, after `runs` simulations.
    Calibrated {
        /// Simulations of the calibration.
        runs: usize,
    },
    /// No gain up to [`CALIBRATION_MAX_GAIN`] keeps eq. 10 off the limits; the fallback is used.
    NotFound {
        /// Simulations of the calibration.
        runs: usize,
    },
}

impl GainChoice {
    /// Simulations the choice took.
    pub fn runs(&self) -> usize {
        match *self {
            GainChoice::Calibrated { runs } | GainChoice::NotFound { runs } => runs,
            _ => 0,
        }
    }
}

/// The gain for `objective`'s column: 0 without a gradient, `fixed` if given, else calibrated
/// on eq. 10 ([`calibrate_gain`]), `fallback` if that finds none.
pub fn choose_gain<const N: usize>(
    model: &Model<N>,
    base: &ControllerConfig,
    objective: Objective,
    fixed: Option<f64>,
    fallback: f64,
) -> (f64, GainChoice) {
    match (objective, fixed) {
        (Objective::None, _) => (0.0, GainChoice::NoGradient),
        (_, Some(g)) => (g, GainChoice::Fixed),
        _ => match calibrate_gain(model, base, objective, CALIBRATION_MAX_GAIN) {
            (Some(g), runs) => (g, GainChoice::Calibrated { runs }),
            (None, runs) => (fallback, GainChoice::NotFound { runs }),
        },
    }
}

/// The whole table: every (axis, objective) cell in parallel. `objectives` carry the gain
/// to use with them.
pub fn table<const N: usize>(
    model: &Model<N>,
    base: &ControllerConfig,
    axes: &[usize],
    objectives: &[(Objective, f64)],
    o: &AmplitudeOptions,
) -> Vec<Cell> {
    let jobs: Vec<(usize, Objective, f64)> = axes.iter().flat_map(|&a| objectives.iter().map(move |&(ob, g)| (a, ob, g))).collect();
    jobs.par_iter()
        .map(|&(axis, objective, k_g)| {
            let cfg = ControllerConfig { objective, k_g, ..*base };
            let hi = if axis < 3 { o.max_position } else { o.max_angle };
            let (amplitude, first_fail, simulations) =
                bisect(|a| judge(model, &cfg, axis, a, o).pass, 0.0, hi, o.relative_resolution, o.absolute_resolution);
            Cell { axis, objective: objective.name().to_string(), k_g, amplitude, first_fail, simulations }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_finds_a_synthetic_boundary() {
        let mut calls = 0;
        let (a, b, n) = bisect(
            |x| {
                calls += 1;
                x <= 0.37
            },
            0.0,
            1.0,
            1e-4,
            0.0,
        );
        assert!(a <= 0.37 && b.unwrap() > 0.37 && b.unwrap() - a <= 1e-4);
        assert_eq!(n, calls);
        assert!(n < 20);
        let (a, b, _) = bisect(|_| true, 0.0, 2.0, 1e-3, 0.0);
        assert_eq!((a, b), (2.0, None));
        // Failing everywhere: the absolute floor ends the search near zero.
        let (a, b, n) = bisect(|x| x == 0.0, 0.0, 1.0, 0.01, 1e-3);
        assert_eq!(a, 0.0);
        assert!(b.unwrap() <= 1e-3 && n < 15, "{b:?} after {n}");
    }
}
