//! Best start pose (paper fig. 4): from a singular configuration, keep the cabin level
//! (task r = p = 0, position free) and climb (1 + ω1)·ω2 of the full 6×6 geometric Jacobian
//! in the null space of the level task until it stops improving.

use crate::kinematics::{forward, tool_pose, Joints};
use crate::model::Model;
use crate::objective::{evaluate, Objective, Terms};
use crate::task::{JacobianKind, Task};
use nalgebra::{Matrix6, Vector6};
use std::f64::consts::PI;

/// Where the search starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SingularStart {
    /// Wrist singularity: A5 = 0 (A4 and A6 aligned) with the cabin level, A2 = −60°,
    /// A3 = +60° (forearm horizontal).
    Wrist,
    /// Stretched elbow: A3 = atan(0.055/1.025) ≈ +3.07°, flange level, A2 nearest its centre
    /// with A5 = −(A2 + A3) inside its range (on the KR 500: A2 = −56.1°, A5 = 53°).
    Elbow,
    /// Given joint angles (rad).
    Given(Joints),
}

impl SingularStart {
    /// The start joints (rad) on `model` (the elbow angle from the model's A4 offset and
    /// wrist distance).
    pub fn joints(&self, model: &Model) -> Joints {
        match *self {
            SingularStart::Wrist => Joints::new(0.0, -60f64.to_radians(), 60f64.to_radians(), 0.0, 0.0, 0.0),
            SingularStart::Elbow => {
                let o = model.joints[3].origin.z;
                let l = model.joints[4].origin.x;
                let a3 = (o / l).atan();
                // A5 = −(A2 + A3) keeps the flange level: take A2 nearest its centre with A5
                // inside its range (5° from either end) so the start is inside every range.
                let margin = 5f64.to_radians();
                let (a2_lo, a2_hi) = model.joints[1].range.unwrap_or((-PI, PI));
                let (a5_lo, a5_hi) = model.joints[4].range.unwrap_or((-PI, PI));
                let (lo, hi) = ((-(a5_hi - margin) - a3).max(a2_lo + margin), (-(a5_lo + margin) - a3).min(a2_hi - margin));
                let centre = model.joints[1].centre;
                let a2 = if lo <= hi { centre.clamp(lo, hi) } else { centre };
                Joints::new(0.0, a2, a3, 0.0, -(a2 + a3), 0.0)
            }
            SingularStart::Given(q) => q,
        }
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
    let (step, n) = crate::ik::dls_step(&level.jacobian(&f), level.dim(), &e, 1e-10).expect("padded Gram matrix is positive definite");
    (n, step)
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
pub fn global_search(model: &Model, n_random: usize, seed: u64, opts: &StartPoseOptions) -> Vec<StartPoseResult> {
    use rayon::prelude::*;
    let mut starts = vec![SingularStart::Wrist.joints(model), SingularStart::Elbow.joints(model)];
    let mut rng = crate::rng::XorShift::new(seed);
    let mut next = move || rng.next_f64();
    while starts.len() < n_random + 2 {
        let q = Joints::from_fn(|i, _| {
            let (lo, hi) = model.joints[i].objective_range().unwrap_or((-0.5, 0.5));
            lo + (hi - lo) * next()
        });
        // Level the cabin by moving A5 (A2 + A3 + A5 = 0 with A4 = A6 = 0).
        let mut q = Joints::new(q[0], q[1], q[2], 0.0, -(q[1] + q[2]), 0.0);
        crate::ik::clamp_to_ranges(model, &mut q);
        starts.push(q);
    }
    starts.par_iter().map(|q| climb(model, q, opts)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrist_start_is_singular_and_level() {
        let m = Model::kr500();
        let q = SingularStart::Wrist.joints(&m);
        assert_eq!(q[4], 0.0);
        assert!(objective(&m, &q).0.abs() < 1e-6);
        let q = SingularStart::Elbow.joints(&m);
        assert!((q[2].to_degrees() - 3.07).abs() < 0.01);
        assert!(objective(&m, &q).0.abs() < 1e-6);
        let p = tool_pose(&forward(&m, &q));
        assert!(p[3].abs() < 1e-12 && p[4].abs() < 1e-12);
    }
}
