//! The best-possible bound of cueing on an arm: the optimal control problem of the joint-space
//! MPC ([`super::ocp`]) over the whole manoeuvre at once, with the whole future known, its
//! objective the score itself, iterated to convergence, within the arm's own limits: every
//! joint's velocity and acceleration limit and the cabin's envelope at their whole values, not
//! the fraction the MPC leaves the controller, and every range narrowed by its barrier and the
//! MPC's range margin (the band where the controller's barrier would bend a path: with none,
//! the bound's path through the controller touches the ranges for 293 cycles on the slalom
//! and is felt worse than a still cabin). No cueing on this arm that keeps that margin can
//! come closer to the vehicle than the path it finds, except by what a local optimum and its
//! step of [`JointMpcParams::step`] leave (it starts from the MPC's own path, which keeps to
//! narrower bounds, so it is never worse than the MPC).
//!
//! Each iteration linearises the cabin's outputs along the present path and solves one QP
//! (sequential quadratic programming). The score adds the channels' RMS errors (in units of
//! their thresholds; a silent channel only its motion felt beyond its threshold), not their
//! squares: the QP charges each channel's squared error with the weight 1/(threshold · RMS)
//! of the present path (iteratively reweighted least squares, whose fixed point is the
//! score's optimum), a silent channel through a dead zone at its threshold. A trust region
//! keeps the step where the linearisation holds; the step is taken only as far as it lowers
//! the score of the path the arm actually follows (a line search on
//! [`super::score::combined_score`] of the path through the controller's last line,
//! [`crate::sim::follow_joints`]): a path at the whole acceleration limit, which the last line
//! (at the same limits, scaling a whole step to keep its direction) cannot follow without
//! falling behind, is refused as the plant would make it, not scored as planned.

use super::joint_mpc::{self, cycles_per_step, JointMpcParams};
use super::ocp::{self, Node, Problem, VestibularStep, NS};
use super::score::{self, cabin_motion, THRESHOLDS};
use super::vehicle::VehicleMotion;
use super::vestibular::{Canals, Otoliths};
use crate::kinematics::{forward, tool_pose, JointsN};
use crate::model::Model;
use nalgebra::Vector6;

/// How the bound was found.
#[derive(Clone, Debug)]
pub struct BoundRun<const N: usize> {
    /// The joints, one per vehicle sample.
    pub q: Vec<JointsN<N>>,
    /// The cabin poses.
    pub poses: Vec<Vector6<f64>>,
    /// The combined score of the path after each iteration (the first: the start path).
    pub scores: Vec<f64>,
    /// QPs that failed (the iteration then stopped).
    pub failures: usize,
}

/// The path at every vehicle sample from rest at `x0` through `nodes` (each `h` after the
/// last, the acceleration linear between them).
pub fn sample<const N: usize>(x0: &Node<N>, nodes: &[Node<N>], h: f64, dt: f64, len: usize) -> Vec<Node<N>> {
    let per = (h / dt).round().max(1.0) as usize;
    (0..len)
        .map(|k| {
            let (i, r) = (k / per, k % per);
            let a = if i == 0 { *x0 } else { nodes[(i - 1).min(nodes.len() - 1)] };
            match nodes.get(i) {
                Some(b) => a.between(b, h, r as f64 * dt),
                None => Node::rest(a.q),
            }
        })
        .collect()
}

/// The combined score of a joint path as the arm follows it: the path through the
/// controller's last line onto an ideal plant ([`crate::sim::follow_joints`]), the cabin's
/// poses by forward kinematics of where the plant is; infinite if it cannot be run.
fn path_score<const N: usize>(model: &Model<N>, v: &VehicleMotion, path: &[Node<N>]) -> (f64, Vec<Vector6<f64>>) {
    let q: Vec<JointsN<N>> = path.iter().map(|x| x.q).collect();
    let cfg = crate::controller::ControllerConfig { ts: v.dt, ..Default::default() };
    let Ok(run) = crate::sim::follow_joints(model, &cfg, &q, crate::sim::PlantKind::Ideal) else {
        return (f64::INFINITY, Vec::new());
    };
    let poses: Vec<Vector6<f64>> = run.samples.iter().map(|s| s.actual).collect();
    let (vv, cabin) = score::along_path(v, &poses);
    (score::combined_score(&vv, &cabin, &Otoliths::default(), &Canals::default()), poses)
}

/// The bound for the vehicle's motion on `model` from rest at `q0`, within the arm's limits
/// (of `p` its step, the QP's, and its range margin; not its limit fraction, nor its
/// weights), at most `iterations` QPs.
pub fn bound<const N: usize>(model: &Model<N>, v: &VehicleMotion, p: &JointMpcParams, q0: &JointsN<N>, iterations: usize) -> BoundRun<N> {
    let per = cycles_per_step(p.step, v.dt);
    let h = per as f64 * v.dt;
    let len = v.len();
    let n = len.div_ceil(per).max(1);
    let steps = vec![h; n];
    let (oto, canals) = (Otoliths::default(), Canals::default());
    // Every limit at its whole value; the ranges keep the MPC's margin.
    let b = joint_mpc::bounds(model, q0, p.range_margin_deg, 1.0);
    let fv = v.specific_force();
    let x0 = Node::rest(*q0);
    let vehicle: Vec<[f64; 6]> = (0..=n).map(|i| joint_mpc::vehicle_at(&fv, v, i * per)).collect();
    // The vehicle's perceived motion at the nodes (through the QP's models) and the score's
    // own view of which channels it uses (through the score's models, at its step).
    let dev = |y: &[f64; 6]| -> [f64; 6] { std::array::from_fn(|c| y[c] - ocp::REST[c]) };
    let vm = VestibularStep::new(&oto, &canals, h);
    let mut st = [0.0; NS];
    let pv: Vec<[f64; 6]> = (0..n)
        .map(|i| {
            st = vm.advance(&st, &dev(&vehicle[i]), &dev(&vehicle[i + 1]));
            vm.perceived(&st, &dev(&vehicle[i + 1]))
        })
        .collect();
    let still = score::score(v, &cabin_motion(&vec![tool_pose(&forward(model, q0)); len], v.dt), &oto, &canals);
    let active: Vec<bool> = still.channels.iter().map(|c| c.active).collect();
    // The start: the MPC's own path (on the same grid), or rest where it fails.
    let mpc = joint_mpc::cue(model, v, &JointMpcParams { preview: super::mpc::Preview::Perfect, ..*p }, q0);
    let mut nodes: Vec<Node<N>> = (1..=n)
        .map(|i| {
            let k = i * per;
            if k < len && mpc.nodes.len() > k {
                mpc.nodes[k]
            } else {
                Node::rest(mpc.nodes.last().map_or(*q0, |x| x.q))
            }
        })
        .collect();
    let mut path = sample(&x0, &nodes, h, v.dt, len);
    let (mut best, mut poses) = path_score(model, v, &path);
    let mut scores = vec![best];
    let mut failures = 0;
    let mut trust = 1e-3;
    for _ in 0..iterations {
        // The weights of the present path: 1 / (threshold · RMS) per channel.
        let (vv, cabin) = score::along_path(v, &poses);
        let sc = score::score(&vv, &cabin, &oto, &canals);
        let mut w = joint_mpc::weights(
            model,
            &b,
            &JointMpcParams { w_position: 0.0, w_velocity: 0.0, w_acceleration: 1e-6, w_jerk: 1e-6, w_trust: 0.0, leak: 0.0, ..*p },
        );
        for (c, ch) in sc.channels.iter().enumerate() {
            let thr = THRESHOLDS[c];
            let rms = if active[c] { ch.rms_error } else { ch.rms_excess };
            w.perceived[c] = 1.0 / (thr * rms.max(0.05 * thr) * n as f64);
            w.deadzone[c] = (!active[c]).then_some(thr);
        }
        w.proximity = trust;
        let problem = Problem {
            model,
            steps: &steps,
            x0,
            s0: [0.0; NS],
            nominal: &nodes,
            vehicle: &vehicle,
            vehicle_perceived: &pv,
            neutral: *q0,
            weights: &w,
            bounds: &b,
            terminal_rest: false,
            otoliths: oto,
            canals,
        };
        let Ok(plan) = ocp::solve(&problem) else {
            failures += 1;
            break;
        };
        // The line search: the step as far as it lowers the path's own score.
        let mut improved = false;
        for alpha in [1.0, 0.5, 0.25, 0.125] {
            let cand: Vec<Node<N>> = nodes
                .iter()
                .zip(&plan.nodes)
                .map(|(a, b)| Node { q: a.q + (b.q - a.q) * alpha, qd: a.qd + (b.qd - a.qd) * alpha, qdd: a.qdd + (b.qdd - a.qdd) * alpha })
                .collect();
            let cp = sample(&x0, &cand, h, v.dt, len);
            let (s, ps) = path_score(model, v, &cp);
            if s < best {
                (nodes, path, best, poses, improved) = (cand, cp, s, ps, true);
                trust = if alpha == 1.0 { trust * 0.5 } else { trust * 2.0 };
                break;
            }
        }
        scores.push(best);
        if !improved {
            trust *= 10.0;
            if trust > 10.0 {
                break;
            }
        } else if scores.len() > 3 && scores[scores.len() - 2] - best < 1e-4 * best {
            break;
        }
    }
    BoundRun { q: path.iter().map(|x| x.q).collect(), poses, scores, failures }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cueing::washout::{classical, WashoutParams};
    use crate::cueing::{mpc, tuning};

    #[test]
    fn no_algorithm_beats_the_bound() {
        // The lane change: the joint-space MPC (perfect and no preview), the washout and the
        // linear MPC, each scored on its path; the bound on its own.
        let m = Model::kr500();
        let q0 = joint_mpc::neutral_joints(&m).unwrap();
        let v = VehicleMotion::scenario("lane-change", 0.012).unwrap();
        let p = JointMpcParams::default();
        let b = bound(&m, &v, &p, &q0, 15);
        let best = *b.scores.last().unwrap();
        assert!(b.scores.windows(2).all(|w| w[1] <= w[0]), "{:?}", b.scores);
        let cfg = crate::controller::ControllerConfig { ts: v.dt, task: crate::task::Task::full(), ..Default::default() };
        let neutral = crate::trajectory::centre_pose();
        let mut others = vec![
            ("washout", tuning::closed_loop(&m, &cfg, &v, &classical(&v, &WashoutParams::default(), &neutral), &neutral).unwrap().score),
            ("linear MPC", tuning::closed_loop(&m, &cfg, &v, &mpc::cue(&v, &Default::default(), &neutral).poses, &neutral).unwrap().score),
        ];
        // The MPC with every preview, and with every limit at its whole value (as the bound's).
        let wide = JointMpcParams { limit_fraction: 1.0, ..p };
        for params in [mpc::Preview::Perfect, mpc::Preview::Constant, mpc::Preview::Decaying]
            .map(|preview| JointMpcParams { preview, ..p })
            .into_iter()
            .chain([wide])
        {
            let run = joint_mpc::cue(&m, &v, &params, &q0);
            let (vv, c) = score::along_path(&v, &run.poses);
            others.push(("joint MPC", score::combined_score(&vv, &c, &Otoliths::default(), &Canals::default())));
        }
        for (who, s) in others {
            assert!(best <= s, "{who}: {s} below the bound {best}");
        }
        assert!(best < 0.3, "{best}");
    }
}
