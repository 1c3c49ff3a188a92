//! The kinodynamic reach bound: how closely *any* controller could follow a cabin trajectory
//! with the joints inside their ranges (narrowed by their barriers) **and** within their
//! velocity and acceleration limits — not only geometrically ([`super::reach`]), but along a
//! path the arm can drive.
//!
//! Over the whole trajectory at once: the joints at nodes `step` apart, the acceleration linear
//! between nodes ([`crate::cueing::ocp::Node`]), from rest at the geometric bound's first
//! configuration. The objective is the sum over the nodes of the squared task error
//! (position in m, angles in rad times `angle_weight`, the task's components), linearised along the present path
//! (the pose Jacobian [J_v; E·J_ω]); one QP per iteration (Clarabel) with a trust region, the
//! step kept as far as it lowers the true error (a line search), iterated to convergence from
//! the geometric bound's path. The result bounds any controller's RMS error over the nodes
//! (to the local optimum and the step); its largest error is that of the path that minimises
//! the RMS, a reference, not a bound on the maximum.

// Index loops read like the QP's rows they build.
#![allow(clippy::needless_range_loop)]

use crate::controller::ControllerConfig;
use crate::cueing::ocp::Node;
use crate::kinematics::{forward, geometric_jacobian, tool_pose, JointsN};
use crate::limits::JointLimits;
use crate::model::Model;
use crate::trajectory::Trajectory;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{SMatrix, Vector6};

/// The bound along a trajectory.
#[derive(Clone, Debug)]
pub struct DynamicReach<const N: usize> {
    /// Node times (s).
    pub t: Vec<f64>,
    /// The path's joints at the nodes.
    pub q: Vec<JointsN<N>>,
    /// Position error at the nodes (m).
    pub pos_error: Vec<f64>,
    /// Largest angle error over the task's angles at the nodes (rad).
    pub ang_error: Vec<f64>,
    /// The objective (Σ squared task error) after each iteration, the first the start's.
    pub objective: Vec<f64>,
}

impl<const N: usize> DynamicReach<N> {
    /// RMS of the position and angle errors at the nodes from `t0` on (m, rad).
    pub fn rms_after(&self, t0: f64) -> (f64, f64) {
        let sel: Vec<usize> = (0..self.t.len()).filter(|&k| self.t[k] >= t0).collect();
        let n = sel.len().max(1) as f64;
        let r = |v: &[f64]| (sel.iter().map(|&k| v[k] * v[k]).sum::<f64>() / n).sqrt();
        (r(&self.pos_error), r(&self.ang_error))
    }
    /// The largest position and angle errors from `t0` on (m, rad).
    pub fn max_after(&self, t0: f64) -> (f64, f64) {
        (0..self.t.len())
            .filter(|&k| self.t[k] >= t0)
            .fold((0.0, 0.0), |(p, a), k| (f64::max(p, self.pos_error[k]), f64::max(a, self.ang_error[k])))
    }
}

/// The angle weight that puts orientation first, as the controller's task priority does: a
/// degree of angle error costs as much as 1.75 m of position error.
pub const ORIENTATION_FIRST: f64 = 100.0;

/// The task error at `q` against `target`, the pose's Jacobian there (rows x, y, z, r, p, h),
/// the angle rows weighted by `w` (m per rad).
fn linear<const N: usize>(
    model: &Model<N>,
    cfg: &ControllerConfig,
    target: &Vector6<f64>,
    q: &JointsN<N>,
    w: f64,
) -> (Vector6<f64>, SMatrix<f64, 6, N>) {
    let f = forward(model, q);
    let j = geometric_jacobian(&f);
    let (e_map, _, _) = crate::euler::rate_map(&f.tool_euler);
    let mut jp = SMatrix::<f64, 6, N>::zeros();
    jp.fixed_rows_mut::<3>(0).copy_from(&j.fixed_rows::<3>(0));
    jp.fixed_rows_mut::<3>(3).copy_from(&(e_map * j.fixed_rows::<3>(3) * w));
    let mut e = cfg.task.error(target, &tool_pose(&f));
    e.fixed_rows_mut::<3>(3).scale_mut(w);
    (e, jp)
}

/// Σ over the nodes of the squared task error (angles weighted by `w`, m per rad), and the
/// errors per node.
fn objective<const N: usize>(
    model: &Model<N>,
    cfg: &ControllerConfig,
    targets: &[Vector6<f64>],
    q: &[JointsN<N>],
    w: f64,
) -> (f64, Vec<(f64, f64)>) {
    let mut sum = 0.0;
    let mut per = Vec::with_capacity(q.len());
    for (x, qk) in targets.iter().zip(q) {
        let e = cfg.task.error(x, &tool_pose(&forward(model, qk)));
        sum += e.fixed_rows::<3>(0).norm_squared() + w * w * e.fixed_rows::<3>(3).norm_squared();
        per.push(cfg.task.error_norms(&e));
    }
    (sum, per)
}

/// The bound along `trajectory` for `duration` s with nodes `step` apart, the task of `cfg`,
/// from rest at `start` (the geometric bound's first configuration), at most `iterations` QPs;
/// `angle_weight` (m per rad) prices an angle error against a position error: 1 weighs a
/// radian as a metre, [`ORIENTATION_FIRST`] puts orientation first as the controller's task
/// does.
#[allow(clippy::too_many_arguments)]
pub fn bound<const N: usize>(
    model: &Model<N>,
    cfg: &ControllerConfig,
    trajectory: &Trajectory,
    duration: f64,
    step: f64,
    start: &JointsN<N>,
    iterations: usize,
    angle_weight: f64,
) -> Result<DynamicReach<N>, String> {
    let n = (duration / step).floor() as usize;
    if n == 0 {
        return Err(format!("{duration} s is shorter than one step of {step} s"));
    }
    let t: Vec<f64> = (0..=n).map(|k| k as f64 * step).collect();
    let targets: Vec<Vector6<f64>> = t.iter().map(|&s| trajectory.sample(s).0).collect();
    let l = JointLimits::of(model);
    let range: Vec<(f64, f64)> = (0..N).map(|i| l.range_at(i, start[i])).collect();
    let x0 = Node::rest(*start);
    // The start: rest at the first configuration (every node there).
    let mut nodes: Vec<Node<N>> = vec![x0; n];
    let qs = |nodes: &[Node<N>]| -> Vec<JointsN<N>> { std::iter::once(*start).chain(nodes.iter().map(|x| x.q)).collect() };
    let (mut best, _) = objective(model, cfg, &targets, &qs(&nodes), angle_weight);
    let mut history = vec![best];
    let mut trust = 1e-2;
    let stride = 3 * N;
    let (iq, iqd, iqdd) = (
        |k: usize, j: usize| (k - 1) * stride + j,
        |k: usize, j: usize| (k - 1) * stride + N + j,
        |k: usize, j: usize| (k - 1) * stride + 2 * N + j,
    );
    let nz = stride * n;
    for _ in 0..iterations {
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        let mut q = vec![0.0; nz];
        let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut row = 0usize;
        let mut eq_row = |ai: &mut Vec<usize>, aj: &mut Vec<usize>, av: &mut Vec<f64>, terms: &[(usize, f64)]| {
            for &(c, v) in terms {
                ai.push(row);
                aj.push(c);
                av.push(v);
            }
            row += 1;
        };
        for k in 0..n {
            let k1 = k + 1;
            for j in 0..N {
                // The dynamics, q̈ linear over the step (as `Node::between`).
                let mut t1 = vec![(iq(k1, j), 1.0), (iqdd(k1, j), -step * step / 6.0)];
                let mut t2 = vec![(iqd(k1, j), 1.0), (iqdd(k1, j), -0.5 * step)];
                if k == 0 {
                    b.push(x0.q[j] + step * x0.qd[j] + step * step / 3.0 * x0.qdd[j]);
                    eq_row(&mut ai, &mut aj, &mut av, &t1);
                    b.push(x0.qd[j] + 0.5 * step * x0.qdd[j]);
                    eq_row(&mut ai, &mut aj, &mut av, &t2);
                } else {
                    t1.extend([(iq(k, j), -1.0), (iqd(k, j), -step), (iqdd(k, j), -step * step / 3.0)]);
                    t2.extend([(iqd(k, j), -1.0), (iqdd(k, j), -0.5 * step)]);
                    b.push(0.0);
                    eq_row(&mut ai, &mut aj, &mut av, &t1);
                    b.push(0.0);
                    eq_row(&mut ai, &mut aj, &mut av, &t2);
                }
            }
            // The cost at node k + 1: |e(q̄) − Jp (q − q̄)|² + the trust region.
            let xb = nodes[k];
            let (e, jp) = linear(model, cfg, &targets[k1], &xb.q, angle_weight);
            for r in 0..6 {
                if e[r] == 0.0 && jp.row(r).iter().all(|v| *v == 0.0) {
                    continue;
                }
                // (c − Jp_r q)² with c = e_r + Jp_r q̄: P += 2 Jp_rᵀ Jp_r, q −= 2 c Jp_r.
                let c = e[r] + (0..N).map(|j| jp[(r, j)] * xb.q[j]).sum::<f64>();
                for a in 0..N {
                    q[iq(k1, a)] -= 2.0 * c * jp[(r, a)];
                    for bb in a..N {
                        pi.push(iq(k1, a));
                        pj.push(iq(k1, bb));
                        pv.push(2.0 * jp[(r, a)] * jp[(r, bb)]);
                    }
                }
            }
            for j in 0..N {
                for (col, val) in [(iq(k1, j), xb.q[j]), (iqd(k1, j), xb.qd[j]), (iqdd(k1, j), xb.qdd[j])] {
                    pi.push(col);
                    pj.push(col);
                    pv.push(2.0 * trust);
                    q[col] -= 2.0 * trust * val;
                }
            }
        }
        let n_eq = row;
        // The limits: ranges, velocities, accelerations.
        for k in 1..=n {
            for j in 0..N {
                let (lo, hi) = range[j];
                let jt = &model.joints[j];
                for (col, lo, hi) in [
                    (iq(k, j), lo, hi),
                    (iqd(k, j), -jt.max_velocity, jt.max_velocity),
                    (iqdd(k, j), -jt.max_acceleration, jt.max_acceleration),
                ] {
                    if hi.is_finite() {
                        ai.push(row);
                        aj.push(col);
                        av.push(1.0);
                        b.push(hi);
                        row += 1;
                    }
                    if lo.is_finite() {
                        ai.push(row);
                        aj.push(col);
                        av.push(-1.0);
                        b.push(-lo);
                        row += 1;
                    }
                }
            }
        }
        let p = CscMatrix::new_from_triplets(nz, nz, pi, pj, pv);
        let a = CscMatrix::new_from_triplets(row, nz, ai, aj, av);
        let cones = [SupportedConeT::ZeroConeT(n_eq), SupportedConeT::NonnegativeConeT(row - n_eq)];
        let settings = DefaultSettingsBuilder::default().verbose(false).max_iter(60).build().map_err(|e| format!("{e:?}"))?;
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| format!("{e:?}"))?;
        solver.solve();
        if !matches!(solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            break;
        }
        let z = &solver.solution.x;
        let plan: Vec<Node<N>> = (1..=n)
            .map(|k| Node {
                q: JointsN::from_fn(|j, _| z[iq(k, j)]),
                qd: JointsN::from_fn(|j, _| z[iqd(k, j)]),
                qdd: JointsN::from_fn(|j, _| z[iqdd(k, j)]),
            })
            .collect();
        let mut improved = false;
        for alpha in [1.0, 0.5, 0.25] {
            let cand: Vec<Node<N>> = nodes
                .iter()
                .zip(&plan)
                .map(|(a, b)| Node { q: a.q + (b.q - a.q) * alpha, qd: a.qd + (b.qd - a.qd) * alpha, qdd: a.qdd + (b.qdd - a.qdd) * alpha })
                .collect();
            let (s, _) = objective(model, cfg, &targets, &qs(&cand), angle_weight);
            if s < best {
                (nodes, best, improved) = (cand, s, true);
                trust = if alpha == 1.0 { trust * 0.3 } else { trust * 3.0 };
                break;
            }
        }
        history.push(best);
        if !improved {
            trust *= 10.0;
            if trust > 1e3 {
                break;
            }
        } else if history.len() > 3 && history[history.len() - 2] - best < 1e-6 * best.max(1e-12) {
            break;
        }
    }
    let q = qs(&nodes);
    let (_, per) = objective(model, cfg, &targets, &q, angle_weight);
    Ok(DynamicReach {
        t,
        q,
        pos_error: per.iter().map(|e| e.0).collect(),
        ang_error: per.iter().map(|e| e.1).collect(),
        objective: history,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slow_reachable_path_is_followed_and_a_fast_one_is_bounded_by_the_joints_limits() {
        let m = Model::kr500();
        let cfg = ControllerConfig { task: crate::task::Task::full(), ..Default::default() };
        let start = crate::cueing::joint_mpc::neutral_joints(&m).unwrap();
        // A slow roll sine (5° at 0.1 Hz): the arm follows it to well under a millimetre.
        let slow = Trajectory::parse("sin:r:5:0.1").unwrap();
        let b = bound(&m, &cfg, &slow, 6.0, 0.02, &start, 20, 1.0).unwrap();
        let (p, a) = b.max_after(1.0);
        assert!(p < 1e-3 && a < 0.1f64.to_radians(), "slow: {p} m, {}°", a.to_degrees());
        assert!(b.objective.windows(2).all(|w| w[1] <= w[0]));
        // Every node within the limits the bound keeps (velocities by differences).
        let l = JointLimits::of(&m);
        for w in b.q.windows(2) {
            for j in 0..6 {
                let (lo, hi) = l.range_at(j, start[j]);
                assert!(w[1][j] >= lo - 1e-6 && w[1][j] <= hi + 1e-6);
                assert!(((w[1][j] - w[0][j]) / 0.02).abs() <= m.joints[j].max_velocity * 1.05);
            }
        }
        // The same sine at 35° and 0.25 Hz asks for a roll rate of 55°/s: geometrically
        // reachable, and the arm can drive it closely; with every joint's velocity limit cut to
        // a quarter it cannot, and the bound says so.
        let fast = Trajectory::parse("sin:r:35:0.25").unwrap();
        let (_, full) = bound(&m, &cfg, &fast, 6.0, 0.02, &start, 30, 1.0).unwrap().rms_after(1.0);
        let mut slow_arm = m.clone();
        for j in slow_arm.joints.iter_mut() {
            j.max_velocity *= 0.25;
        }
        let (_, cut) = bound(&slow_arm, &cfg, &fast, 6.0, 0.02, &start, 30, 1.0).unwrap().rms_after(1.0);
        assert!(
            full < 1f64.to_radians() && cut > 4f64.to_radians() && cut > 5.0 * full,
            "{}° against {}°",
            full.to_degrees(),
            cut.to_degrees()
        );
    }

    #[test]
    fn orientation_first_trades_position_for_angle() {
        // A fast pitch sine the arm cannot follow in full: weighing a radian as a metre, the
        // drivable path gives up degrees of pitch to stay near in position; orientation first,
        // it keeps the pitch to hundredths of a degree and pays in position.
        let m = Model::kr500();
        let cfg = ControllerConfig::default();
        let start = crate::cueing::joint_mpc::neutral_joints(&m).unwrap();
        let fast = Trajectory::parse("sin:p:40:0.2").unwrap();
        let (p1, a1) = bound(&m, &cfg, &fast, 6.0, 0.02, &start, 20, 1.0).unwrap().rms_after(1.0);
        let (p100, a100) = bound(&m, &cfg, &fast, 6.0, 0.02, &start, 20, ORIENTATION_FIRST).unwrap().rms_after(1.0);
        assert!(a1 > 1f64.to_radians() && a100 < 0.05f64.to_radians(), "{}° against {}°", a1.to_degrees(), a100.to_degrees());
        assert!(p100 > 1.5 * p1, "{p100} m against {p1} m");
    }
}
