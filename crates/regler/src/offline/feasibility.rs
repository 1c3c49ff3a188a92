//! A look at a trajectory before it runs: does it ask for more than the arm and the cabin
//! envelope allow? Each finding is a warning (the controller stays inside every limit
//! anyway, so the cabin lags or leaves the path there); the command line prints them.
//!
//! * Cabin envelope: roll or pitch beyond ±max, the cabin point outside the position box, a
//!   cabin speed or acceleration (per axis, from the trajectory's own rates) beyond the
//!   envelope's rate limits.
//! * `JointsN<N>`: along the path, sampled every `step` s, the configuration inside the ranges that
//!   reaches the pose (Newton from the previous one, the task's components); a pose none
//!   reaches, or joint rates beyond the velocity limits or accelerations beyond the
//!   acceleration limits between the samples (finite differences).

use crate::ik::start_configuration;
use crate::kinematics::JointsN;
use crate::model::Model;
use crate::task::{Task, AXIS_NAMES};
use crate::trajectory::Trajectory;

/// What a trajectory asks for beyond the limits; `t` is the first time it does (s).
#[derive(Clone, Debug, PartialEq)]
pub enum Finding {
    /// |roll| or |pitch| beyond the envelope (rad).
    Angle {
        /// "r" or "p".
        axis: &'static str,
        /// Largest |angle| asked (rad).
        asked: f64,
        /// The envelope's bound (rad).
        limit: f64,
        /// First time beyond (s).
        t: f64,
    },
    /// A cabin-point or angle rate beyond the envelope's rate limit (m/s or rad/s; m/s², rad/s²).
    Rate {
        /// Pose component name (x, y, z, r, p, h).
        axis: &'static str,
        /// "speed" or "acceleration".
        what: &'static str,
        /// Largest value asked.
        asked: f64,
        /// The envelope's limit.
        limit: f64,
        /// First time beyond (s).
        t: f64,
    },
    /// No configuration inside the joint ranges reaches the pose, from `t` to `until` (s).
    Unreachable {
        /// First time (s).
        t: f64,
        /// Last time of that stretch (s).
        until: f64,
    },
    /// A joint rate beyond the joint's limit (rad/s or rad/s²).
    Joint {
        /// Joint name.
        joint: String,
        /// "velocity" or "acceleration".
        what: &'static str,
        /// Largest value asked.
        asked: f64,
        /// The limit.
        limit: f64,
        /// First time beyond (s).
        t: f64,
    },
}

impl std::fmt::Display for Finding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Finding::Angle { axis, asked, limit, t } => write!(
                f,
                "the trajectory tilts the cabin to {axis} = {:.1}° from t = {t:.2} s, beyond the envelope's ±{:.1}° (the controller follows the clamped pose)",
                asked.to_degrees(),
                limit.to_degrees()
            ),
            Finding::Rate { axis, what, asked, limit, t } => {
                let (unit, k) = match (*axis, *what) {
                    ("x" | "y" | "z", "speed") => ("m/s", 1.0),
                    ("x" | "y" | "z", _) => ("m/s²", 1.0),
                    (_, "speed") => ("°/s", 180.0 / std::f64::consts::PI),
                    _ => ("°/s²", 180.0 / std::f64::consts::PI),
                };
                write!(f, "the trajectory asks a cabin {what} of {:.2} {unit} on {axis} from t = {t:.2} s, beyond the envelope's {:.2} {unit} (the motion is slowed there)", asked * k, limit * k)
            }
            Finding::Unreachable { t, until } => write!(
                f,
                "no configuration inside the joint ranges reaches the trajectory's pose from t = {t:.2} s to {until:.2} s: the cabin leaves the path there"
            ),
            Finding::Joint { joint, what, asked, limit, t } => {
                let unit = if *what == "velocity" { "°/s" } else { "°/s²" };
                write!(
                    f,
                    "the trajectory needs {joint} at {:.1} {unit} ({what}) from t = {t:.2} s, beyond its limit of {:.1} {unit}: the cabin lags there",
                    asked.to_degrees(),
                    limit.to_degrees()
                )
            }
        }
    }
}

/// The findings on `trajectory` over `duration` s, joints sampled every `step` s; empty if
/// nothing exceeds a limit.
pub fn check<const N: usize>(model: &Model<N>, task: &Task, trajectory: &Trajectory, duration: f64, step: f64) -> Vec<Finding> {
    let mut out = Vec::new();
    let n = (duration / step).floor().max(0.0) as usize + 1;
    let times: Vec<f64> = (0..n).map(|i| i as f64 * step).collect();
    let samples: Vec<_> = times.iter().map(|&t| trajectory.sample(t)).collect();
    let env = &model.cabin;
    for (axis, c, limit) in [("r", 3, env.max_roll), ("p", 4, env.max_pitch)] {
        let over: Vec<(f64, f64)> =
            times.iter().zip(&samples).map(|(t, s)| (*t, s.0[c].abs())).filter(|(_, a)| *a > limit + 1e-9).collect();
        if let Some(&(t, _)) = over.first() {
            out.push(Finding::Angle { axis, asked: over.iter().map(|o| o.1).fold(0.0, f64::max), limit, t });
        }
    }
    let rate_limits = [(0..3, "speed", env.max_speed), (3..6, "speed", env.max_angular_speed)];
    for (range, what, limit) in rate_limits {
        let Some(limit) = limit else { continue };
        for c in range {
            if let Some((t, asked)) = first_over(times.iter().zip(&samples).map(|(t, s)| (*t, s.1[c].abs())), limit) {
                out.push(Finding::Rate { axis: AXIS_NAMES[c], what, asked, limit, t });
            }
        }
    }
    let acc_limits = [(0..3, env.max_acceleration), (3..6, env.max_angular_acceleration)];
    for (range, limit) in acc_limits {
        let Some(limit) = limit else { continue };
        for c in range {
            let acc = times.iter().zip(samples.windows(2)).map(|(t, w)| (*t, ((w[1].1[c] - w[0].1[c]) / step).abs()));
            if let Some((t, asked)) = first_over(acc, limit) {
                out.push(Finding::Rate { axis: AXIS_NAMES[c], what: "acceleration", asked, limit, t });
            }
        }
    }
    // JointsN<N> along the path: Newton from the previous configuration.
    let mut qs: Vec<Option<JointsN<N>>> = Vec::with_capacity(n);
    let mut seed: Option<JointsN<N>> = None;
    for s in &samples {
        let q = start_configuration(model, task, &s.0, seed.as_ref()).ok();
        if q.is_some() {
            seed = q;
        }
        qs.push(q);
    }
    let mut i = 0;
    while i < n {
        if qs[i].is_none() {
            let start = i;
            while i + 1 < n && qs[i + 1].is_none() {
                i += 1;
            }
            out.push(Finding::Unreachable { t: times[start], until: times[i] });
        }
        i += 1;
    }
    // Next to a stretch no configuration reaches, the solutions switch branch: those rates say
    // nothing about the path (which is left there anyway), so samples within 0.1 s are not used.
    let guard = (0.1 / step).ceil() as usize;
    let near_gap: Vec<bool> = (0..n).map(|k| (k.saturating_sub(guard)..(k + guard + 1).min(n)).any(|i| qs[i].is_none())).collect();
    let qs: Vec<Option<JointsN<N>>> = qs.iter().zip(&near_gap).map(|(q, &g)| if g { None } else { *q }).collect();
    for j in 0..N {
        let joint = &model.joints[j];
        // Rates between consecutive reachable samples only.
        let v: Vec<(f64, f64)> = (1..n).filter_map(|k| Some((times[k], (qs[k]?[j] - qs[k - 1]?[j]) / step))).collect();
        if let Some((t, asked)) = first_over(v.iter().map(|&(t, x)| (t, x.abs())), joint.max_velocity) {
            out.push(Finding::Joint { joint: joint.name.clone(), what: "velocity", asked, limit: joint.max_velocity, t });
        }
        let a: Vec<(f64, f64)> =
            v.windows(2).filter(|w| (w[1].0 - w[0].0 - step).abs() < 1e-9).map(|w| (w[1].0, (w[1].1 - w[0].1) / step)).collect();
        if let Some((t, asked)) = first_over(a.iter().map(|&(t, x)| (t, x.abs())), joint.max_acceleration) {
            out.push(Finding::Joint { joint: joint.name.clone(), what: "acceleration", asked, limit: joint.max_acceleration, t });
        }
    }
    out
}

/// Over (time, value) pairs: the first time a value exceeds `limit` and the largest value
/// (None if none does).
fn first_over(values: impl Iterator<Item = (f64, f64)>, limit: f64) -> Option<(f64, f64)> {
    let mut first = None;
    let mut max: f64 = 0.0;
    for (t, v) in values {
        if v > limit * (1.0 + 1e-9) {
            first.get_or_insert(t);
            max = max.max(v);
        }
    }
    first.map(|t| (t, max))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Trajectory;

    #[test]
    fn eq12_asks_nothing_beyond_the_limits() {
        let m = Model::kr500();
        assert_eq!(check(&m, &Task::five_d(), &Trajectory::eq12(), 20.0, 0.02), vec![]);
    }

    #[test]
    fn eq10_leaves_the_ranges_and_a_fast_sine_the_velocity_limits() {
        let m = Model::kr500();
        let f = check(&m, &Task::five_d(), &Trajectory::eq10(), 20.0, 0.02);
        assert!(f.iter().any(|f| matches!(f, Finding::Unreachable { .. })), "{f:?}");
        // 0.3 m at 2 Hz on y: 3.8 m/s at the cabin, far beyond A1's 79°/s at that reach.
        let fast = check(&m, &Task::five_d(), &Trajectory::sinusoid(1, 0.3, 2.0), 2.0, 0.004);
        assert!(fast.iter().any(|f| matches!(f, Finding::Joint { what: "velocity", .. })), "{fast:?}");
        let text = fast.iter().find(|f| matches!(f, Finding::Joint { what: "velocity", .. })).unwrap().to_string();
        assert!(text.contains("beyond its limit of"), "{text}");
        // 50° of pitch: beyond the envelope's ±40°.
        let tilt = check(&m, &Task::five_d(), &Trajectory::sinusoid(4, 50f64.to_radians(), 0.1), 10.0, 0.02);
        assert!(tilt.iter().any(|f| matches!(f, Finding::Angle { axis: "p", .. })), "{tilt:?}");
    }
}
