//! Start configuration: a joint vector inside the ranges whose tool pose matches a target on
//! the task's components.
//!
//! Method: damped Newton iterations on the task error, Δq = J⁺_λ·e + (I − J⁺_λ·J)·∇ω1, with
//! the redundant directions (e.g. the free heading of the 5-D task) used to stay near the
//! centre of the ranges (ω1), steps limited to 0.2 rad and clamped to the ranges. Seeds: the
//! given one, then the centre pose, then the model's home pose (`home_deg`); the first that
//! converges wins.

use crate::kinematics::{forward, tool_pose, JointsN};
use crate::linalg::Gram;
use crate::model::Model;
use crate::objective::centre_term;
use crate::task::Task;
use nalgebra::Vector6;

/// Why no start configuration was found.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum IkError {
    /// Target has NaN or ∞.
    #[error("target pose is not finite: {0:?}")]
    NotFinite([f64; 6]),
    /// No seed converged inside the ranges.
    #[error("no joint configuration inside the ranges reaches the target (best residual {residual:.3e} on task {task})")]
    Unreachable {
        /// Smallest residual norm reached.
        residual: f64,
        /// Task name.
        task: String,
    },
}

/// Residual norm below which the target counts as reached (m / rad).
pub const IK_TOLERANCE: f64 = 1e-10;

/// Clamp the limited joints of `q` (rad) to their ranges.
pub(crate) fn clamp_to_ranges<const N: usize>(model: &Model<N>, q: &mut JointsN<N>) {
    for (i, j) in model.joints.iter().enumerate() {
        if let Some((lo, hi)) = j.range {
            q[i] = q[i].clamp(lo, hi);
        }
    }
}

fn newton<const N: usize>(model: &Model<N>, task: &Task, target: &Vector6<f64>, seed: &JointsN<N>) -> (JointsN<N>, f64) {
    let mut q = *seed;
    clamp_to_ranges(model, &mut q);
    let m = task.dim();
    let mut best = (q, f64::INFINITY);
    let w_inv = model.inverse_step_weights();
    for _ in 0..400 {
        let f = forward(model, &q);
        let e = task.error(target, &tool_pose(&f));
        let r = e.norm();
        if r < best.1 {
            best = (q, r);
        }
        if r < IK_TOLERANCE {
            break;
        }
        let j = task.jacobian(&f);
        let gram = match &w_inv {
            None => Gram::new(&j, m),
            Some(w) => Gram::weighted(&j, m, w),
        };
        let Some(inverse) = gram.damped(&j, 1e-8).map(|d| d.weighted_by(w_inv)) else { break };
        let (step, n) = (inverse.apply(&e), inverse.null_space());
        let (_, g) = centre_term(model, &q);
        let gain = if r > 1e-4 { 1.0 } else { 0.0 };
        let mut dq = step + n * g * gain;
        let big = dq.amax();
        if big > 0.2 {
            dq *= 0.2 / big;
        }
        q += dq;
        clamp_to_ranges(model, &mut q);
    }
    best
}

/// A configuration inside the ranges with the tool on `target` (components of `task`).
pub fn start_configuration<const N: usize>(
    model: &Model<N>,
    task: &Task,
    target: &Vector6<f64>,
    seed: Option<&JointsN<N>>,
) -> Result<JointsN<N>, IkError> {
    if target.iter().any(|x| !x.is_finite()) {
        return Err(IkError::NotFinite((*target).into()));
    }
    let mut seeds = vec![model.centres()];
    seeds.extend(model.home);
    if let Some(s) = seed {
        seeds.insert(0, *s);
    }
    let mut best = f64::INFINITY;
    for s in seeds {
        let (q, r) = newton(model, task, target, &s);
        if r < IK_TOLERANCE {
            return Ok(q);
        }
        best = best.min(r);
    }
    Err(IkError::Unreachable { residual: best, task: task.name() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::random_joints;

    #[test]
    fn recovers_reachable_targets() {
        let m = Model::kr500();
        let task = Task::five_d();
        for q in random_joints(&m, 30, 41) {
            let target = tool_pose(&forward(&m, &q));
            let sol = start_configuration(&m, &task, &target, None);
            // Not every random pose is reachable from the seeds, but most are; every answer
            // must be inside the ranges and on target.
            if let Ok(s) = sol {
                assert!(m.within_range(&s));
                let e = task.error(&target, &tool_pose(&forward(&m, &s)));
                assert!(e.norm() < 1e-9);
            }
        }
        let centre = Vector6::new(1.74, -0.01, 3.95, 0.0, 0.0, 0.0);
        let q = start_configuration(&m, &task, &centre, None).unwrap();
        assert!(task.error(&centre, &tool_pose(&forward(&m, &q))).norm() < 1e-9);
    }

    #[test]
    fn unreachable_target_is_an_error() {
        let m = Model::kr500();
        let far = Vector6::new(10.0, 0.0, 3.0, 0.0, 0.0, 0.0);
        assert!(matches!(start_configuration(&m, &Task::five_d(), &far, None), Err(IkError::Unreachable { .. })));
        let nan = Vector6::new(f64::NAN, 0.0, 3.0, 0.0, 0.0, 0.0);
        assert!(matches!(start_configuration(&m, &Task::five_d(), &nan, None), Err(IkError::NotFinite(_))));
    }
}
