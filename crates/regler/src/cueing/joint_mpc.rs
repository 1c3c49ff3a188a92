//! Model-predictive cueing on the arm's own joints: every MPC step, the joint accelerations
//! over a horizon that make the cabin's perceived specific force and angular velocity closest
//! to the vehicle's, all six channels, through the arm's exact kinematics, within every
//! joint's range (narrowed by its barrier), velocity and acceleration limit and the cabin
//! envelope ([`super::ocp`]). Real-time iteration: one QP per step, its outputs linearised
//! along the previous plan shifted by one step; the first step of the plan is run. The plan
//! ends at rest inside every bound, so the previous plan, shifted, is always a safe one: it is
//! what runs when a solve fails (counted).

use super::mpc::Preview;
use super::ocp::{self, Bounds, Node, Problem, VestibularStep, Weights, NS, NY, Y_A, Y_AB, Y_RP, Y_V, Y_WB};
use super::score::THRESHOLDS;
use super::vehicle::VehicleMotion;
use super::vestibular::{Canals, Otoliths};
use crate::kinematics::{forward, tool_pose, JointsN};
use crate::limits::JointLimits;
use crate::model::{JointKind, Model};
use nalgebra::Vector6;

/// The joint-space MPC's parameters (s, weights; the bounds are the model's).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointMpcParams {
    /// MPC step (s), rounded to a whole number of cycles: the QP is solved once per step.
    pub step: f64,
    /// Horizon (s): the nodes are `fine_steps` steps apart at first, then twice as far,
    /// `fine_steps` at a time, four times, …, up to the horizon ([`schedule`]).
    pub horizon: f64,
    /// Nodes at each spacing.
    pub fine_steps: usize,
    /// Weight of the perceived specific-force error (per channel, in units of its threshold).
    pub w_force: f64,
    /// Weight of the perceived vertical specific-force error (in units of its threshold).
    pub w_vertical: f64,
    /// Weight of the perceived angular-velocity error (per channel, in units of its threshold).
    pub w_rotation: f64,
    /// Weight of the joints' distance from the neutral pose (each in units of its half range):
    /// the washout.
    pub w_position: f64,
    /// Weight of the joint velocities (in units of their limits).
    pub w_velocity: f64,
    /// Weight of the joint accelerations (in units of their limits).
    pub w_acceleration: f64,
    /// Weight of the change of the joint accelerations per step (in units of their limits).
    pub w_jerk: f64,
    /// Weight of the plan's change from the last plan (shifted by a step), per variable: a
    /// trust region that keeps the outputs near where they were linearised.
    pub w_trust: f64,
    /// Distance kept from every joint's range and barrier (deg; m for a prismatic joint: the
    /// value / 100).
    pub range_margin_deg: f64,
    /// Fraction of every velocity and acceleration limit (joints and envelope) the plan uses:
    /// the rest is the controller's to correct with.
    pub limit_fraction: f64,
    /// Channels the vehicle leaves silent over the horizon are charged only for the cabin's
    /// motion felt beyond their thresholds (as the score charges them), not for all of it.
    pub dead_zones: bool,
    /// What the MPC knows of the vehicle's future.
    pub preview: Preview,
}

impl Default for JointMpcParams {
    fn default() -> Self {
        JointMpcParams {
            step: 0.096,
            horizon: 2.0,
            fine_steps: 6,
            w_force: 1.0,
            w_vertical: 1.0,
            w_rotation: 1.0,
            w_position: 1.0,
            w_velocity: 0.1,
            w_acceleration: 0.01,
            w_jerk: 0.01,
            w_trust: 3.0,
            range_margin_deg: 2.0,
            limit_fraction: 0.9,
            dead_zones: true,
            preview: Preview::Perfect,
        }
    }
}

/// The step lengths from node to node over the horizon at a cycle of `dt`: `fine_steps` of
/// the MPC step, then `fine_steps` of twice it, of four times it, …, the last cut to reach the
/// horizon; every one a whole number of cycles.
pub fn schedule(p: &JointMpcParams, dt: f64) -> Vec<f64> {
    let h = cycles_per_step(p.step, dt) as f64 * dt;
    let mut steps = Vec::new();
    let (mut t, mut mult) = (0.0, 1.0f64);
    while t < p.horizon - 1e-9 && steps.len() < 10_000 {
        for _ in 0..p.fine_steps.max(1) {
            if t >= p.horizon - 1e-9 {
                break;
            }
            let left = ((p.horizon - t) / h - 1e-9).ceil();
            let s = mult.min(left.max(1.0)) * h;
            steps.push(s);
            t += s;
        }
        mult *= 2.0;
    }
    steps
}

/// Where a plan (nodes at the ends of `steps` from `x0`) is `t` s after its start; at rest at
/// its last node beyond its end.
fn plan_at<const N: usize>(x0: &Node<N>, nodes: &[Node<N>], steps: &[f64], t: f64) -> Node<N> {
    let mut start = (0.0, *x0);
    for (node, h) in nodes.iter().zip(steps) {
        if t <= start.0 + h + 1e-12 {
            return start.1.between(node, *h, t - start.0);
        }
        start = (start.0 + h, *node);
    }
    Node::rest(start.1.q)
}

/// Cycles per MPC step.
pub fn cycles_per_step(step: f64, dt: f64) -> usize {
    (step / dt).round().max(1.0) as usize
}

/// The bounds a plan keeps on `model`, starting at `q0` (the barrier side is `q0`'s).
pub fn bounds<const N: usize>(model: &Model<N>, q0: &JointsN<N>, margin_deg: f64, fraction: f64) -> Bounds<N> {
    let l = JointLimits::of(model);
    let mut q_lo = [f64::NEG_INFINITY; N];
    let mut q_hi = [f64::INFINITY; N];
    for i in 0..N {
        let m = match model.joints[i].kind {
            JointKind::Revolute => margin_deg.to_radians(),
            JointKind::Prismatic => margin_deg / 100.0,
        };
        let (lo, hi) = l.range_at(i, q0[i]);
        q_lo[i] = lo + m;
        q_hi[i] = hi - m;
    }
    let env = &model.cabin;
    let mut y_max = [f64::INFINITY; NY];
    for i in 0..3 {
        y_max[Y_V + i] = env.max_speed.unwrap_or(f64::INFINITY) * fraction;
        y_max[Y_A + i] = env.max_acceleration.unwrap_or(f64::INFINITY) * fraction;
        y_max[Y_WB + i] = env.max_angular_speed.unwrap_or(f64::INFINITY) * fraction;
        y_max[Y_AB + i] = env.max_angular_acceleration.unwrap_or(f64::INFINITY) * fraction;
    }
    y_max[Y_RP] = env.max_roll * fraction;
    y_max[Y_RP + 1] = env.max_pitch * fraction;
    Bounds {
        q_lo,
        q_hi,
        qd_max: std::array::from_fn(|i| model.joints[i].max_velocity * fraction),
        qdd_max: std::array::from_fn(|i| model.joints[i].max_acceleration * fraction),
        y_max,
    }
}

/// The cost's weights of `p` on `model` (no dead zones); each joint's washout, velocity,
/// acceleration and jerk weights scaled by its step weight ([`crate::model::Joint::step_weight`]).
pub fn weights<const N: usize>(model: &Model<N>, b: &Bounds<N>, p: &JointMpcParams) -> Weights<N> {
    let half = |i: usize| {
        let (lo, hi) = (b.q_lo[i], b.q_hi[i]);
        if lo.is_finite() && hi.is_finite() && hi > lo {
            0.5 * (hi - lo)
        } else {
            std::f64::consts::PI
        }
    };
    // A joint the model lets carry more of the motion (a smaller step weight: a rail) costs
    // that much less to move, as in the controller's minimum-norm step.
    let w = |i: usize| model.joints[i].step_weight;
    Weights {
        perceived: std::array::from_fn(|c| {
            [p.w_force, p.w_force, p.w_vertical, p.w_rotation, p.w_rotation, p.w_rotation][c] / (THRESHOLDS[c] * THRESHOLDS[c])
        }),
        deadzone: [None; 6],
        position: std::array::from_fn(|i| w(i) * p.w_position / half(i).powi(2)),
        velocity: std::array::from_fn(|i| w(i) * p.w_velocity / b.qd_max[i].powi(2)),
        acceleration: std::array::from_fn(|i| w(i) * p.w_acceleration / b.qdd_max[i].powi(2)),
        jerk: std::array::from_fn(|i| w(i) * p.w_jerk / b.qdd_max[i].powi(2)),
        proximity: p.w_trust,
    }
}

/// The vehicle's (f, ω) at sample `k`.
pub fn vehicle_at(fv: &[[f64; 3]], v: &VehicleMotion, k: usize) -> [f64; 6] {
    let k = k.min(v.len() - 1);
    [fv[k][0], fv[k][1], fv[k][2], v.omega[k][0], v.omega[k][1], v.omega[k][2]]
}

/// What a joint-space MPC run gives.
#[derive(Clone, Debug)]
pub struct JointRun<const N: usize> {
    /// The joints with their velocities and accelerations, one per vehicle sample.
    pub nodes: Vec<Node<N>>,
    /// The joints, one per vehicle sample.
    pub q: Vec<JointsN<N>>,
    /// The cabin poses (forward kinematics of `q`).
    pub poses: Vec<Vector6<f64>>,
    /// Wall time of each solve (s).
    pub solve_times: Vec<f64>,
    /// Interior-point iterations of each solve.
    pub iterations: Vec<u32>,
    /// Solves that failed (the previous plan, shifted, ran instead).
    pub failures: usize,
}

/// Runs the MPC over the vehicle's motion from rest at `q0` (the neutral joints, on the side
/// of every barrier the plan keeps to).
pub fn cue<const N: usize>(model: &Model<N>, v: &VehicleMotion, p: &JointMpcParams, q0: &JointsN<N>) -> JointRun<N> {
    let per = cycles_per_step(p.step, v.dt);
    let h = per as f64 * v.dt;
    let steps = schedule(p, v.dt);
    let n = steps.len();
    let node_t: Vec<f64> = steps
        .iter()
        .scan(0.0, |t, s| {
            *t += s;
            Some(*t)
        })
        .collect();
    let (oto, canals) = (Otoliths::default(), Canals::default());
    let fine = VestibularStep::new(&oto, &canals, v.dt);
    let b = bounds(model, q0, p.range_margin_deg, p.limit_fraction);
    let w = weights(model, &b, p);
    let fv = v.specific_force();
    let mut x = Node::rest(*q0);
    let mut s = [0.0; NS];
    let mut e_prev = [0.0; 6];
    // The vehicle's own perceived motion (its deviation from rest through the same models).
    let dev = |y: &[f64; 6]| -> [f64; 6] { std::array::from_fn(|c| y[c] - ocp::REST[c]) };
    let mut sv = [0.0; NS];
    let mut used = [false; 6];
    let mut trend = super::mpc::Trend::new(ocp::REST);
    let mut yv_prev = dev(&vehicle_at(&fv, v, 0));
    let node_models: Vec<VestibularStep> = steps.iter().map(|h| VestibularStep::new(&oto, &canals, *h)).collect();
    let mut plan: Vec<Node<N>> = vec![x; n];
    let mut qp = ocp::Workspace::default();
    // The running step: from `plan_start`, `t_in` s into the segment to the plan's first node.
    let (mut plan_start, mut t_in) = (x, 0.0);
    let mut run = JointRun {
        nodes: Vec::with_capacity(v.len()),
        q: Vec::with_capacity(v.len()),
        poses: Vec::with_capacity(v.len()),
        solve_times: Vec::new(),
        iterations: Vec::new(),
        failures: 0,
    };
    for k in 0..v.len() {
        let y = ocp::output(model, &x).y;
        let yv = vehicle_at(&fv, v, k);
        let e: [f64; 6] = std::array::from_fn(|c| y[c] - yv[c]);
        if k > 0 {
            s = fine.advance(&s, &e_prev, &e);
            sv = fine.advance(&sv, &yv_prev, &dev(&yv));
        }
        yv_prev = dev(&yv);
        trend.step(&yv, v.dt);
        e_prev = e;
        run.q.push(x.q);
        run.nodes.push(x);
        run.poses.push(tool_pose(&forward(model, &x.q)));
        if k % per == 0 {
            // The previous plan shifted by one step: the nominal path, and the fallback.
            let nominal: Vec<Node<N>> = node_t.iter().map(|t| plan_at(&plan_start, &plan, &steps, h + t)).collect();
            let ahead = |i: usize| if i == 0 { 0.0 } else { node_t[i - 1] };
            let now = vehicle_at(&fv, v, k);
            let vehicle: Vec<[f64; 6]> = (0..=n)
                .map(|i| {
                    let recorded = vehicle_at(&fv, v, k + (ahead(i) / v.dt).round() as usize);
                    std::array::from_fn(|c| p.preview.predict(now[c], recorded[c], trend.value[c], ahead(i)))
                })
                .collect();
            // The vehicle's perceived motion at the nodes, and the channels it leaves silent
            // over the horizon: those are charged only for the cabin's motion felt beyond
            // their thresholds, as the score charges them.
            let mut pv = Vec::with_capacity(n);
            let mut st = sv;
            for i in 0..n {
                let (a, b) = (dev(&vehicle[i]), dev(&vehicle[i + 1]));
                st = node_models[i].advance(&st, &a, &b);
                pv.push(node_models[i].perceived(&st, &b));
            }
            // A channel counts as used from the first time the vehicle is felt in it (as the
            // score's `active`: felt above threshold anywhere), now or within the horizon.
            let mut w = w.clone();
            for c in 0..6 {
                used[c] |= pv.iter().any(|x| x[c].abs() >= THRESHOLDS[c]);
                if p.dead_zones && !used[c] {
                    w.deadzone[c] = Some(THRESHOLDS[c]);
                }
            }
            let problem = Problem {
                model,
                steps: &steps,
                x0: x,
                s0: s,
                nominal: &nominal,
                vehicle: &vehicle,
                vehicle_perceived: &pv,
                neutral: *q0,
                weights: &w,
                bounds: &b,
                terminal_rest: true,
                otoliths: oto,
                canals,
            };
            let t0 = std::time::Instant::now();
            let solved = qp.solve(&problem);
            run.solve_times.push(t0.elapsed().as_secs_f64());
            plan = match solved {
                Ok(pl) => {
                    run.iterations.push(pl.iterations);
                    pl.nodes
                }
                Err(_) => {
                    run.failures += 1;
                    nominal
                }
            };
            (plan_start, t_in) = (x, 0.0);
        }
        t_in += v.dt;
        x = plan_start.between(&plan[0], h, t_in);
    }
    run
}

/// The neutral joints of `model`: the cabin at the paper's centre, level, by the start IK.
pub fn neutral_joints<const N: usize>(model: &Model<N>) -> Result<JointsN<N>, crate::ik::IkError> {
    crate::ik::start_configuration(model, &crate::task::Task::full(), &crate::trajectory::centre_pose(), None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cueing::score::{cabin_motion, score, Score};
    use crate::cueing::washout::{classical, WashoutParams};
    use crate::cueing::{mpc, tuning};
    use crate::sim::{follow_joints, PlantKind};

    fn scored(v: &VehicleMotion, poses: &[Vector6<f64>]) -> Score {
        score(v, &cabin_motion(poses, v.dt), &Default::default(), &Default::default())
    }

    #[test]
    fn braking_is_felt_within_every_limit_and_better_than_by_the_washout_or_the_linear_mpc() {
        let m = Model::kr500();
        let q0 = neutral_joints(&m).unwrap();
        let v = VehicleMotion::scenario("braking", 0.012).unwrap();
        let p = JointMpcParams::default();
        let run = cue(&m, &v, &p, &q0);
        assert_eq!(run.failures, 0);
        // Every sample keeps most of the plan's margin (its bounds hold at the nodes; between
        // them the path may pass them by a little), and the plant that follows the joints
        // never touches a range.
        let b = bounds(&m, &q0, p.range_margin_deg, p.limit_fraction);
        let half = 0.5 * p.range_margin_deg.to_radians();
        for x in &run.nodes {
            for j in 0..6 {
                assert!(x.q[j] >= b.q_lo[j] - half && x.q[j] <= b.q_hi[j] + half, "A{} at {:.2}°", j + 1, x.q[j].to_degrees());
                assert!(x.qd[j].abs() <= b.qd_max[j] * 1.01 && x.qdd[j].abs() <= b.qdd_max[j] * 1.01, "A{}", j + 1);
            }
        }
        let cfg = crate::controller::ControllerConfig { ts: v.dt, ..Default::default() };
        let r = follow_joints(&m, &cfg, &run.q, PlantKind::Ideal).unwrap();
        assert_eq!(r.summary.contact_cycles, 0);
        let s = scored(&v, &run.poses);
        let fx = s.channel("f_x").unwrap();
        assert!(fx.relative <= 0.5 && fx.correlation >= 0.85, "{fx:?}");
        let neutral = crate::trajectory::centre_pose();
        let wash = tuning::closed_loop(&m, &cfg, &v, &classical(&v, &WashoutParams::default(), &neutral), &neutral).unwrap();
        let lin = tuning::closed_loop(&m, &cfg, &v, &mpc::cue(&v, &Default::default(), &neutral).poses, &neutral).unwrap();
        assert!(
            s.combined < 0.5 * wash.score.min(lin.score),
            "joint MPC {} against washout {} and linear MPC {}",
            s.combined,
            wash.score,
            lin.score
        );
    }

    #[test]
    fn the_schedule_reaches_the_horizon_in_whole_cycles() {
        for (step, horizon, fine, dt) in [(0.096, 2.0, 100, 0.004), (0.048, 2.2, 5, 0.012), (0.1, 2.0, 3, 0.004)] {
            let p = JointMpcParams { step, horizon, fine_steps: fine, ..Default::default() };
            let s = schedule(&p, dt);
            let total: f64 = s.iter().sum();
            let h = cycles_per_step(step, dt) as f64 * dt;
            assert!(total >= horizon - 1e-9 && total < horizon + s.last().unwrap(), "{s:?}");
            assert!(s.iter().all(|x| ((x / dt).round() * dt - x).abs() < 1e-9 && *x >= h - 1e-12), "{s:?}");
            // Growing, but for the last, cut to the horizon.
            assert!(s[..s.len() - 1].windows(2).all(|w| w[1] >= w[0] - 1e-12), "{s:?}");
        }
    }

    #[test]
    fn a_plan_is_followed_exactly_between_its_nodes() {
        // plan_at at the nodes gives the nodes; between them it is the cubic of `between`.
        let q = JointsN::<6>::from_fn(|i, _| 0.1 * i as f64);
        let x0 = Node::rest(q);
        let steps = [0.1, 0.2];
        // Nodes that keep the dynamics: the end of a step from the one before.
        let next = |x: &Node<6>, qdd: f64, h: f64| Node {
            qdd: JointsN::from_element(qdd),
            ..x.between(&Node { qdd: JointsN::from_element(qdd), ..*x }, h, h)
        };
        let a = next(&x0, 1.0, steps[0]);
        let b = next(&a, -1.0, steps[1]);
        assert!((plan_at(&x0, &[a, b], &steps, 0.1).q - a.q).amax() < 1e-12);
        assert!((plan_at(&x0, &[a, b], &steps, 0.3).q - b.q).amax() < 1e-12);
        assert_eq!(plan_at(&x0, &[a, b], &steps, 5.0), Node::rest(b.q));
        let mid = plan_at(&x0, &[a, b], &steps, 0.2);
        assert!((mid.qdd - (a.qdd + b.qdd) * 0.5).amax() < 1e-12);
    }
}
