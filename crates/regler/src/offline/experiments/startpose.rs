//! Best start pose (paper fig. 4): from a singular configuration, keep the cabin level
//! (task r = p = 0, position free) and climb (1 + ω1)·ω2 of the full 6×6 geometric Jacobian
//! in the null space of the level task until it stops improving.

use crate::kinematics::{forward, tool_pose, Joints};
use crate::model::{Model, StartSearch};
use crate::objective::{evaluate, Objective, Terms};
use crate::task::{JacobianKind, Task};
use nalgebra::{Matrix6, Vector6};
use std::f64::consts::PI;

/// Where the search starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SingularStart {
    /// The model's wrist-singular start (`[start_search] wrist_deg`; the KR 500: A5 = 0 with
    /// the cabin level, A2 = −60°, A3 = +60°, the forearm horizontal).
    Wrist,
    /// Stretched elbow: the model's `elbow_joint` at its barrier (the KR 500: A3 =
    /// atan(0.055/1.025) ≈ +3.07°), levelled by the model's rule with its first other
    /// `level_sum` joint nearest its centre and the levelling joint inside its range (on the
    /// KR 500: A2 = −56.1°, A5 = 53°).
    Elbow,
    /// Given joint angles (rad).
    Given(Joints),
}

/// A singular preset asked of a model without `[start_search]`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("model `{0}` has no [start_search] table: its singular starts and level rule are model data (see models/kr500.toml); give the start angles instead")]
pub struct NoStartSearch(pub String);

/// `q` levelled by the model's rule: the zero joints at 0, the levelling joint cancelling the
/// sum (then clamped to the ranges).
fn levelled(model: &Model, ss: &StartSearch, q: &Joints) -> Joints {
    let mut q = *q;
    for &i in &ss.level_zero {
        q[i] = 0.0;
    }
    q[ss.level_joint] = -ss.level_sum.iter().map(|&i| q[i]).sum::<f64>();
    crate::ik::clamp_to_ranges(model, &mut q);
    q
}

impl SingularStart {
    /// The start joints (rad) on `model`.
    pub fn joints(&self, model: &Model) -> Result<Joints, NoStartSearch> {
        let preset = || model.start_search.as_ref().ok_or_else(|| NoStartSearch(model.name.clone()));
        Ok(match *self {
            SingularStart::Wrist => preset()?.wrist,
            SingularStart::Elbow => {
                let ss = preset()?;
                let e = ss.elbow_joint;
                let (barrier, _) = model.joints[e].barrier.expect("checked when the model was loaded");
                // The free joint of the level sum nearest its centre with the levelling joint
                // inside its range (5° from either end), so the start is inside every range.
                let mut q = Joints::zeros();
                q[e] = barrier;
                let fixed = if ss.level_sum.contains(&e) { barrier } else { 0.0 };
                if let Some(&free) = ss.level_sum.iter().find(|&&i| i != e) {
                    let margin = 5f64.to_radians();
                    let (f_lo, f_hi) = model.joints[free].range.unwrap_or((-PI, PI));
                    let (l_lo, l_hi) = model.joints[ss.level_joint].range.unwrap_or((-PI, PI));
                    let (lo, hi) = ((-(l_hi - margin) - fixed).max(f_lo + margin), (-(l_lo + margin) - fixed).min(f_hi - margin));
                    let centre = model.joints[free].centre;
                    q[free] = if lo <= hi { centre.clamp(lo, hi) } else { centre };
                }
                levelled(model, ss, &q)
            }
            SingularStart::Given(q) => q,
        })
    }
}

/// Search options.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StartPoseOptions {
    /// Largest number of iterations.
    pub max_iterations: usize,
    /// Gradient step α (rad per unit gradient).
    pub step: f64,
    /// Stop when the objective has improved by less than this (relative) over `window` iterations.
    pub tolerance: f64,
    /// Iterations compared for the stop test.
    pub window: usize,
}

impl Default for StartPoseOptions {
    fn default() -> Self {
        StartPoseOptions { max_iterations: 20000, step: 0.05, tolerance: 1e-10, window: 50 }
    }
}

/// Outcome of one climb.
#[derive(Clone, Debug, PartialEq)]
pub struct StartPoseResult {
    /// Start joints (rad), after the small push off the singularity.
    pub start: Joints,
    /// Final joints (rad).
    pub q: Joints,
    /// Objective (1 + ω1)·ω2 at every iteration.
    pub history: Vec<f64>,
    /// True if it stopped because it no longer improved (not the iteration limit).
    pub converged: bool,
}

impl StartPoseResult {
    /// Final objective value.
    pub fn value(&self) -> f64 {
        *self.history.last().unwrap_or(&0.0)
    }
}

/// The full 6×6 geometric task used for ω2 in the start-pose search.
pub fn full_task() -> Task {
    Task::from_components(&[0, 1, 2, 3, 4, 5], JacobianKind::Geometric).expect("valid")
}

/// (1 + ω1)·ω2 and its gradient at q.
pub fn objective(model: &Model, q: &Joints) -> (f64, Vector6<f64>) {
    let task = full_task();
    let tj = task.jacobian_with_derivatives(&forward(model, q));
    evaluate(&Objective::StartPose, &Terms::new(model, q, &tj, 6))
}

/// Null-space projector of the level task at q and the level-task correction step.
fn level_step(model: &Model, q: &Joints) -> (Matrix6<f64>, Vector6<f64>) {
    let level = Task::level();
    let f = forward(model, q);
    let e = level.error(&Vector6::zeros(), &tool_pose(&f));
    let j = level.jacobian(&f);
    let inverse = crate::linalg::Gram::new(&j, level.dim()).damped(&j, 1e-10).expect("padded Gram matrix is positive definite");
    (inverse.null_space(), inverse.apply(&e))
}

/// Gradient of (1 + ω1)·ω2 projected onto the level-keeping directions.
pub fn projected_gradient(model: &Model, q: &Joints) -> Vector6<f64> {
    let (n, _) = level_step(model, q);
    n * objective(model, q).1
}

/// Climb from `start`. At an exact singularity ω2 = |…| has a kink and no gradient, so the
/// start is first pushed 10⁻⁴ rad toward the range centres (+10⁻⁴ where it is at the centre).
pub fn climb(model: &Model, start: &Joints, opts: &StartPoseOptions) -> StartPoseResult {
    let mut q = *start;
    for (i, j) in model.joints.iter().enumerate() {
        if j.objective_range().is_some() {
            let d = j.centre - q[i];
            q[i] += if d.abs() < 1e-12 { 1e-4 } else { 1e-4 * d.signum() };
        }
    }
    crate::ik::clamp_to_ranges(model, &mut q);
    let pushed = q;
    let mut step = opts.step;
    let (mut w, mut g) = objective(model, &q);
    let mut history = vec![w];
    let mut converged = false;
    for it in 0..opts.max_iterations {
        let (n, corr) = level_step(model, &q);
        let mut dq = n * g * step + corr;
        let big = dq.amax();
        if big > 0.02 {
            dq *= 0.02 / big;
        }
        let mut qn = q + dq;
        crate::ik::clamp_to_ranges(model, &mut qn);
        let (wn, gn) = objective(model, &qn);
        if wn + 1e-15 < w && step > 1e-8 {
            // Overshot: shorter steps, keep the point.
            step *= 0.5;
            continue;
        }
        q = qn;
        w = wn;
        g = gn;
        history.push(w);
        if it >= opts.window && history.len() > opts.window {
            let old = history[history.len() - 1 - opts.window];
            if (w - old).abs() <= opts.tolerance * w.abs().max(1e-12) {
                converged = true;
                break;
            }
        }
    }
    StartPoseResult { start: pushed, q, history, converged }
}

/// Several climbs: the presets and `n_random` random level starts (seeded).
pub fn global_search(model: &Model, n_random: usize, seed: u64, opts: &StartPoseOptions) -> Result<Vec<StartPoseResult>, NoStartSearch> {
    use rayon::prelude::*;
    let ss = model.start_search.as_ref().ok_or_else(|| NoStartSearch(model.name.clone()))?;
    let mut starts = vec![SingularStart::Wrist.joints(model)?, SingularStart::Elbow.joints(model)?];
    let mut rng = crate::rng::XorShift::new(seed);
    let mut next = move || rng.next_f64();
    while starts.len() < n_random + 2 {
        let q = Joints::from_fn(|i, _| {
            let (lo, hi) = model.joints[i].objective_range().unwrap_or((-0.5, 0.5));
            lo + (hi - lo) * next()
        });
        // Level the cabin by the model's rule (the KR 500: A2 + A3 + A5 = 0 with A4 = A6 = 0).
        starts.push(levelled(model, ss, &q));
    }
    Ok(starts.par_iter().map(|q| climb(model, q, opts)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrist_start_is_singular_and_level() {
        let m = Model::kr500();
        let q = SingularStart::Wrist.joints(&m).unwrap();
        assert_eq!(q[4], 0.0);
        assert!(objective(&m, &q).0.abs() < 1e-6);
        let q = SingularStart::Elbow.joints(&m).unwrap();
        assert!((q[2].to_degrees() - 3.07).abs() < 0.01);
        assert!(objective(&m, &q).0.abs() < 1e-6);
        let p = tool_pose(&forward(&m, &q));
        assert!(p[3].abs() < 1e-12 && p[4].abs() < 1e-12);
    }
}
