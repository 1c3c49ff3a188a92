//! The reachability bound: per sample of a trajectory, the smallest deviation that *any*
//! controller keeping the joints inside their ranges could achieve — the closest pose the
//! arm can take, in priority order (cabin orientation first, then position).
//!
//! Per sample the pose error is minimised over q in the ranges by Gauss–Newton steps solved
//! with the same priority solver as the controller ([`crate::solver`]), with the step bounded
//! by the ranges (and 0.1 rad per iteration): joints at a range are held there and the others
//! take over, so each iteration is a least-squares step of the constrained problem, shortened
//! until it improves the error in priority order (backtracking). Each
//! sample starts from the previous sample's optimum (warm start) and, every
//! [`ReachOptions::restart_every`] samples, also from the range centres, the model's home pose and
//! random configurations (multi-start); the best result counts. Velocity and acceleration
//! limits play no part: the bound is geometric.

use crate::controller::ControllerConfig;
use crate::kinematics::{forward, tool_pose, JointsN};
use crate::limits::{Bounds, LimitFlags};
use crate::model::{Model, N_JOINTS};
use crate::solver::{self, GradientUse, LevelDamping};
use crate::task::{self, Task};
use crate::trajectory::Trajectory;
use nalgebra::Vector6;

/// Search options.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ReachOptions {
    /// Time between samples (s).
    pub stride: f64,
    /// Gauss–Newton iterations per start.
    pub iterations: usize,
    /// Every this many samples the multi-start runs too (the first sample always).
    pub restart_every: usize,
    /// Random starts of a multi-start (besides centres and home).
    pub random_starts: usize,
}

impl Default for ReachOptions {
    fn default() -> Self {
        ReachOptions { stride: 0.02, iterations: 150, restart_every: 25, random_starts: 6 }
    }
}

/// The closest reachable pose at one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReachSample<const N: usize = N_JOINTS> {
    /// Time (s).
    pub t: f64,
    /// Joints of the closest pose (rad).
    pub q: JointsN<N>,
    /// Its position error |p_d − p| over the task's position rows (m).
    pub pos_error: f64,
    /// Its largest angle error over the task's angle rows (rad).
    pub ang_error: f64,
}

/// Position and angle error of `q` against `target` on the task's rows.
fn errors<const N: usize>(model: &Model<N>, task: &Task, target: &Vector6<f64>, q: &JointsN<N>) -> (f64, f64) {
    task.error_norms(&task.error(target, &tool_pose(&forward(model, q))))
}

/// True if (pos, ang) is better than `b` in priority order (orientation first, to 10⁻⁹ rad):
/// the test of one Gauss–Newton step.
fn better(a: (f64, f64), b: (f64, f64)) -> bool {
    better_within(a, b, 1e-9)
}

/// Angle errors closer than this (rad) are the same orientation when the seeds' optima are
/// compared: an optimum whose orientation is converged to 10⁻⁸ rad instead of 10⁻⁹ must not
/// lose to a far one (on the rail model a restart's 2.77 m away, orientation 4·10⁻⁹ rad, beat
/// the warm start's 24 mm).
const SAME_ORIENTATION: f64 = 1e-6;

/// Priority order with angle errors within `tie` (rad) counting as equal.
fn better_within(a: (f64, f64), b: (f64, f64), tie: f64) -> bool {
    if (a.1 - b.1).abs() > tie {
        a.1 < b.1
    } else {
        a.0 < b.0
    }
}

/// Largest joint step per Gauss–Newton iteration (rad).
const MAX_STEP: f64 = 0.1;

/// Minimise the error toward `target` from `seed`, inside the ranges.
pub fn closest_from<const N: usize>(
    model: &Model<N>,
    cfg: &ControllerConfig,
    target: &Vector6<f64>,
    seed: &JointsN<N>,
    iterations: usize,
) -> JointsN<N> {
    let (q_min, q_max) = model.range_arrays();
    let mut q = *seed;
    for i in 0..N {
        q[i] = q[i].clamp(q_min[i], q_max[i]);
    }
    let (masks, n) = cfg.priorities.levels(&cfg.task);
    let damping = LevelDamping { lambda_max: cfg.damping.lambda_max, sigma_threshold: cfg.damping.sigma_threshold };
    for _ in 0..iterations {
        let f = forward(model, &q);
        let e6 = Task::full().error(target, &tool_pose(&f));
        let full_j = task::full_jacobian(&f, cfg.task.kind);
        let levels = solver::levels_of(&masks[..n], &full_j, &e6);
        let mut b = Bounds { lo: [0.0; N], hi: [0.0; N], flo: [LimitFlags::RANGE; N], fhi: [LimitFlags::RANGE; N] };
        for i in 0..N {
            b.lo[i] = (q_min[i] - q[i]).clamp(-MAX_STEP, 0.0);
            b.hi[i] = (q_max[i] - q[i]).clamp(0.0, MAX_STEP);
            if b.lo[i] == -MAX_STEP {
                b.flo[i] = LimitFlags::VELOCITY;
            }
            if b.hi[i] == MAX_STEP {
                b.fhi[i] = LimitFlags::VELOCITY;
            }
        }
        let dq = solver::solve(&levels[..n], &b, &damping, GradientUse::None).qdot;
        // Backtracking: accept the largest step 2⁻ᵏ·Δq that improves the error in priority
        // order (a full Gauss–Newton step can jump across the stretched elbow and back).
        let now = errors(model, &cfg.task, target, &q);
        let mut alpha = 1.0;
        let accepted = loop {
            let mut qn = q + dq * alpha;
            for i in 0..N {
                qn[i] = qn[i].clamp(q_min[i], q_max[i]);
            }
            if better(errors(model, &cfg.task, target, &qn), now) {
                break Some(qn);
            }
            alpha *= 0.5;
            if alpha < 1e-4 {
                break None;
            }
        };
        match accepted {
            Some(qn) if (qn - q).amax() >= 1e-10 => q = qn,
            _ => break,
        }
    }
    q
}

/// The bound along `trajectory` for `duration` seconds, with the task and priorities of `cfg`.
pub fn bound<const N: usize>(
    model: &Model<N>,
    cfg: &ControllerConfig,
    trajectory: &Trajectory,
    duration: f64,
    o: &ReachOptions,
) -> Vec<ReachSample<N>> {
    let n = (duration / o.stride).floor() as usize + 1;
    let mut rng = crate::rng::XorShift::new(11);
    let (q_min, q_max) = model.range_arrays();
    let mut prev: Option<JointsN<N>> = None;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * o.stride;
        let target = trajectory.sample(t).0;
        let mut seeds: Vec<JointsN<N>> = prev.into_iter().collect();
        if prev.is_none() || k % o.restart_every.max(1) == 0 {
            seeds.push(model.centres());
            seeds.extend(model.home);
            for _ in 0..o.random_starts {
                seeds.push(JointsN::<N>::from_fn(|i, _| {
                    let (lo, hi) = model.joints[i]
                        .objective_range()
                        .unwrap_or((q_min[i].max(-std::f64::consts::PI), q_max[i].min(std::f64::consts::PI)));
                    lo + (hi - lo) * rng.next_f64()
                }));
            }
        }
        let mut best: Option<(JointsN<N>, (f64, f64))> = None;
        for s in &seeds {
            let q = closest_from(model, cfg, &target, s, o.iterations);
            let e = errors(model, &cfg.task, &target, &q);
            if best.is_none_or(|(_, be)| better_within(e, be, SAME_ORIENTATION)) {
                best = Some((q, e));
            }
        }
        let (q, (pos_error, ang_error)) = best.expect("at least one seed");
        prev = Some(q);
        out.push(ReachSample { t, q, pos_error, ang_error });
    }
    out
}

/// The largest bound deviation after `t0` seconds (m, rad).
pub fn max_after<const N: usize>(samples: &[ReachSample<N>], t0: f64) -> (f64, f64) {
    samples.iter().filter(|s| s.t >= t0).fold((0.0, 0.0), |(p, a), s| (p.max(s.pos_error), a.max(s.ang_error)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Joints;

    #[test]
    fn reachable_target_gives_zero_and_unreachable_its_distance() {
        let m = Model::kr500();
        let cfg = ControllerConfig::default();
        // A pose the arm can take: the bound is zero.
        let q = Joints::new(0.1, -1.4, 0.8, 0.0, 0.6, 0.0);
        let x = tool_pose(&forward(&m, &q));
        let r = bound(&m, &cfg, &Trajectory::Constant(x), 0.0, &ReachOptions::default());
        assert!(r[0].pos_error < 1e-6 && r[0].ang_error < 1e-6, "{:?}", r[0]);
        assert!(m.within_range(&r[0].q));
        // 10 m up: level cabin, the closest point is straight below; its distance is at least
        // 10 m minus the arm's height reach.
        let far = Vector6::new(1.74, -0.01, 14.0, 0.0, 0.0, 0.0);
        let r = bound(&m, &cfg, &Trajectory::Constant(far), 0.0, &ReachOptions::default());
        assert!(r[0].ang_error < 1e-3, "cabin kept level: {:?}", r[0]);
        let z = tool_pose(&forward(&m, &r[0].q))[2];
        assert!((r[0].pos_error - (14.0 - z)).abs() < 0.05, "{:?} z {z}", r[0]);
        assert!(m.within_range(&r[0].q));
    }

    #[test]
    fn no_sampled_configuration_beats_the_bound() {
        // Independent check: random configurations in the ranges never get closer than the
        // bound to an unreachable target (up to the search's tolerance).
        let m = Model::kr500();
        let cfg = ControllerConfig::default();
        let target = Vector6::new(2.6, 0.2, 4.3, 0.0, 0.0, 0.0);
        let r = bound(&m, &cfg, &Trajectory::Constant(target), 0.0, &ReachOptions::default())[0];
        let (q_min, q_max) = m.range_arrays();
        let mut rng = crate::rng::XorShift::new(5);
        for _ in 0..20000 {
            let q = Joints::from_fn(|i, _| {
                let (lo, hi) = (q_min[i].max(-3.2), q_max[i].min(3.2));
                lo + (hi - lo) * rng.next_f64()
            });
            let (p, a) = errors(&m, &cfg.task, &target, &q);
            // Only level-enough samples compete on position.
            if a < 1f64.to_radians() {
                assert!(p > r.pos_error - 0.02, "sample at {p} m beats the bound {} m", r.pos_error);
            }
        }
    }
}
