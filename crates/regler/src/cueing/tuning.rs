//! Tuning on level terms: every cueing algorithm searched over every parameter that matters,
//! with the same number of closed-loop evaluations, each scored on the cabin's actual path
//! through the controller (not on the desired poses).
//!
//! A search space is a list of parameter ranges by field name ([`WASHOUT_SPACE`],
//! [`MPC_SPACE`]); [`sample`] draws the same number of points from each (a seeded Latin
//! hypercube, log-uniform where a range spans decades), and [`closed_loop`] scores one set of
//! cabin poses: the controller follows them on the model (closed loop, ideal servo), the
//! actual path must keep off every joint range and within the travel bound, and its
//! perceived motion is scored against the vehicle's ([`super::score::combined_score`]).

use super::score::{along_path, combined_score};
use super::vehicle::VehicleMotion;
use super::vestibular::{Canals, Otoliths};
use crate::controller::ControllerConfig;
use crate::model::Model;
use crate::rng::XorShift;
use crate::sim::{simulate, SimSpec};
use crate::trajectory::Trajectory;
use nalgebra::Vector6;

/// One searched parameter: field name, lowest and highest value, searched log-uniformly.
pub type Range = (&'static str, f64, f64, bool);

/// The classical washout's parameters that matter, every one searched: the scales, the
/// translational high-pass (frequency, damping, its first-order break), the tilt low-pass
/// (frequency, damping), the tilt-rate limit and the limit of the rotation the tilt makes felt,
/// the rotational high-pass.
pub const WASHOUT_SPACE: [Range; 11] = [
    ("translation_scale", 0.2, 1.0, false),
    ("translation_hp_omega", 0.5, 5.0, true),
    ("translation_hp_zeta", 0.5, 1.5, false),
    ("translation_hp_break", 0.0, 1.0, false),
    ("tilt_scale", 0.0, 1.0, false),
    ("tilt_lp_omega", 0.5, 8.0, true),
    ("tilt_lp_zeta", 0.5, 1.5, false),
    ("tilt_rate_max_deg_s", 1.0, 6.0, false),
    // Up to the lowest rotation threshold (2.6°/s, yaw): the tilt is never felt.
    ("tilt_felt_max_deg_s", 1.0, 2.5, false),
    ("rotation_scale", 0.3, 1.0, false),
    ("rotation_hp_omega", 0.1, 2.0, true),
];

/// The MPC's parameters that matter, every one searched: the weights of its cost, its tilt-rate
/// and felt-rotation limits and its rotational channel (its other bounds are the envelope's,
/// not tuning). Neither algorithm may make its tilt felt above 2.5°/s.
pub const MPC_SPACE: [Range; 10] = [
    ("w_position", 0.2, 10.0, true),
    ("w_velocity", 0.05, 5.0, true),
    ("w_tilt", 0.01, 1.0, true),
    ("w_acceleration", 0.001, 0.1, true),
    ("w_tilt_rate", 0.01, 1.0, true),
    ("w_rotation", 50.0, 10_000.0, true),
    ("max_tilt_rate_deg_s", 1.0, 6.0, false),
    ("max_felt_tilt_deg_s", 1.0, 2.5, false),
    ("rotation_scale", 0.3, 1.0, false),
    ("rotation_hp_omega", 0.1, 2.0, true),
];

/// The joint-space MPC's parameters that matter, every one searched: the weights of its cost
/// (its bounds are the arm's and the envelope's, not tuning).
pub const JOINT_MPC_SPACE: [Range; 7] = [
    ("w_force", 0.2, 5.0, true),
    ("w_vertical", 0.2, 5.0, true),
    ("w_rotation", 0.2, 5.0, true),
    ("w_position", 0.1, 10.0, true),
    ("w_velocity", 0.01, 1.0, true),
    ("w_acceleration", 0.001, 0.1, true),
    ("w_jerk", 0.001, 0.1, true),
];

/// Why a space does not fit a parameter type.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SpaceError {
    /// A field the parameters do not have (or not a number).
    #[error("no numeric parameter `{0}`")]
    Field(String),
}

/// `n` parameter sets from `base` with the fields of `space` drawn by a Latin hypercube
/// (each range cut into `n` strata, one point per stratum, strata shuffled per field; seeded).
pub fn sample<P: serde::Serialize + serde::de::DeserializeOwned>(
    base: &P,
    space: &[Range],
    n: usize,
    seed: u64,
) -> Result<Vec<P>, SpaceError> {
    // Through a TOML table: the parameter types are read from and written to TOML anyway.
    let base = toml::Table::try_from(base).map_err(|e| SpaceError::Field(e.to_string()))?;
    for (name, ..) in space {
        if !base.get(*name).is_some_and(|v| v.is_float() || v.is_integer()) {
            return Err(SpaceError::Field(name.to_string()));
        }
    }
    let mut rng = XorShift::new(seed);
    // Per field a permutation of the strata.
    let strata: Vec<Vec<usize>> = space
        .iter()
        .map(|_| {
            let mut p: Vec<usize> = (0..n).collect();
            for i in (1..n).rev() {
                let j = (rng.next_f64() * (i + 1) as f64) as usize;
                p.swap(i, j.min(i));
            }
            p
        })
        .collect();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let mut v = base.clone();
        for ((name, lo, hi, log), perm) in space.iter().zip(&strata) {
            let u = (perm[k] as f64 + rng.next_f64()) / n as f64;
            let x = if *log { (lo.ln() + u * (hi.ln() - lo.ln())).exp() } else { lo + u * (hi - lo) };
            v.insert(name.to_string(), toml::Value::Float(x));
        }
        out.push(toml::Value::Table(v).try_into().map_err(|e: toml::de::Error| SpaceError::Field(e.to_string()))?);
    }
    Ok(out)
}

/// How a closed-loop evaluation went.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Evaluation {
    /// The combined perceived-motion score of the cabin's actual path (1: a still cabin).
    pub score: f64,
    /// The actual path's largest travel from the neutral pose (m).
    pub travel: f64,
    /// Cycles in contact with a joint range.
    pub contact_cycles: usize,
}

/// The cabin poses `poses` (at the vehicle's step, around `neutral`) followed by the
/// controller `cfg` on `model` in closed loop (ideal servo, start by IK on the first pose),
/// and the actual path scored. Err: the controller could not run (no start pose).
pub fn closed_loop<const N: usize>(
    model: &Model<N>,
    cfg: &ControllerConfig,
    v: &VehicleMotion,
    poses: &[Vector6<f64>],
    neutral: &Vector6<f64>,
) -> Result<Evaluation, String> {
    let t: Vec<f64> = (0..poses.len()).map(|k| k as f64 * v.dt).collect();
    let cfg = ControllerConfig { ts: v.dt, ..*cfg };
    let spec = SimSpec::<N> { duration: v.duration(), ..SimSpec::new(cfg, Trajectory::Table { t, x: poses.to_vec() }) };
    let r = simulate(model, &spec).map_err(|e| e.to_string())?;
    let actual: Vec<Vector6<f64>> = r.samples.iter().map(|s| s.actual).collect();
    let (vv, cabin) = along_path(v, &actual);
    let score = combined_score(&vv, &cabin, &Otoliths::default(), &Canals::default());
    let travel = actual.iter().map(|p| (p.fixed_rows::<3>(0) - neutral.fixed_rows::<3>(0)).norm()).fold(0.0, f64::max);
    Ok(Evaluation { score, travel, contact_cycles: r.summary.contact_cycles })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cueing::mpc::MpcParams;
    use crate::cueing::washout::WashoutParams;

    #[test]
    fn every_field_of_both_spaces_is_sampled_within_its_range_one_point_per_stratum() {
        let w = sample(&WashoutParams::default(), &WASHOUT_SPACE, 16, 7).unwrap();
        let m = sample(&MpcParams::default(), &MPC_SPACE, 16, 7).unwrap();
        assert_eq!((w.len(), m.len()), (16, 16));
        for (name, lo, hi, log) in WASHOUT_SPACE {
            let xs: Vec<f64> = w.iter().map(|p| serde_json::to_value(p).unwrap()[name].as_f64().unwrap()).collect();
            assert!(xs.iter().all(|x| (lo..=hi).contains(x)), "{name}: {xs:?}");
            // One point in each of the 16 strata.
            let mut strata: Vec<usize> = xs
                .iter()
                .map(|x| {
                    let u = if log { (x.ln() - lo.ln()) / (hi.ln() - lo.ln()) } else { (x - lo) / (hi - lo) };
                    ((u * 16.0).floor() as usize).min(15)
                })
                .collect();
            strata.sort();
            assert_eq!(strata, (0..16).collect::<Vec<_>>(), "{name}");
        }
        // Unsearched fields keep the base's values.
        assert!(m.iter().all(|p| p.max_travel == MpcParams::default().max_travel && p.horizon == MpcParams::default().horizon));
        assert_eq!(
            sample(&WashoutParams::default(), &[("no_such", 0.0, 1.0, false)], 4, 1).unwrap_err(),
            SpaceError::Field("no_such".into())
        );
    }

    #[test]
    fn a_still_cabin_evaluates_to_one_in_closed_loop() {
        let v = VehicleMotion::scenario("braking", 0.012).unwrap();
        let neutral = crate::trajectory::centre_pose();
        let cfg = ControllerConfig { task: crate::task::Task::full(), ..Default::default() };
        let e = closed_loop(&Model::kr500(), &cfg, &v, &vec![neutral; v.len()], &neutral).unwrap();
        // The controller settles from its IK start by micrometres.
        assert!((e.score - 1.0).abs() < 1e-4 && e.travel < 1e-5 && e.contact_cycles == 0, "{e:?}");
    }
}
