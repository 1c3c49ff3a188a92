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
    /// trust region that keeps the outputs near where they were linearised. 0.1 (3.0 until
    /// 2026-12-24): the plan may move further from the last; with the dead zones' leak and the
    /// set-points' lead the ten built-in scenarios sum to 1.95 instead of 2.18 (turbulence
    /// 0.310 → 0.159, sweep 0.043 → 0.020). Measured at 0.98 of the limits without the lead:
    /// 0.01–0.3 all within ±0.005 of 0.1.
    pub w_trust: f64,
    /// Distance kept from every joint's range and barrier (deg; m for a prismatic joint: the
    /// value / 100).
    pub range_margin_deg: f64,
    /// Fraction of every velocity and acceleration limit (joints and envelope) the plan uses:
    /// the rest is the controller's to correct with. 0.95: the MPC's poses through the
    /// controller (full pose, a servo lagging 12 ms behind 2 cycles of dead time, K = 20) are
    /// followed within 3.0 mm one second in and felt within 0.003 of the plan's score on every
    /// built-in scenario (with [`Self::setpoint_lead`]); lane-change-120 at 0.96 is followed
    /// within 2.0 mm too, at 0.98 it falls 10 mm behind (53 rate-shaped cycles; with the cabin's
    /// speed bounded per axis, until 2026-12-24: one shaped cycle at 0.96, 23 mm at 0.98). Without the lead 0.9 was needed, and the
    /// felt scores summed 2.020 over the ten scenarios against 1.952.
    pub limit_fraction: f64,
    /// How far (s) the controller's set-points run ahead of the plan when they follow it on a
    /// lagging servo ([`ocp::Bounds::lead`]): the plan keeps q̇ + lead·q̈ and q̈ + lead·q⃛
    /// within the limits too, so that a change of acceleration leaves the controller room.
    /// 0.04 (twice the lagging servo's 12 ms and two 4 ms cycles of dead time): at 0.98 of the
    /// limits without it the slalom was felt 0.439 for 0.258 planned; with it 0.258 for 0.258,
    /// the plan's own score within 0.002 of the plan without it on every built-in scenario.
    pub setpoint_lead: f64,
    /// Channels the vehicle leaves silent over the horizon are charged only for the cabin's
    /// motion felt beyond their thresholds (as the score charges them), not for all of it.
    pub dead_zones: bool,
    /// The fraction of its weight a channel in its dead zone is charged for all of its
    /// perceived error as well ([`ocp::Weights::leak`]). The score charges a channel the
    /// vehicle uses anywhere in the run for its whole error, so a channel silent so far is not
    /// free below its threshold: without the leak the plan spends it before the vehicle turns
    /// (the city drive 0.083 against 0.025 with it, its f_y error 0.114 × a still cabin's
    /// against 0.009).
    pub leak: f64,
    /// Exponent of the channels' balance (0: off): each channel's weight is scaled by
    /// (threshold / RMS of its perceived error so far)^balance, normalised over the channels,
    /// so that the channel felt most wrongly is not traded for one already felt well
    /// (iteratively reweighted least squares, as the bound's; the score adds RMS, not squares).
    pub balance: f64,
    /// The smallest RMS error (in units of the threshold) the balance divides by.
    pub balance_floor: f64,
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
            w_trust: 0.1,
            range_margin_deg: 2.0,
            limit_fraction: 0.95,
            setpoint_lead: 0.04,
            dead_zones: true,
            leak: 0.1,
            balance: 1.0,
            balance_floor: 0.1,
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
        lead: 0.0,
        norms: true,
    }
}

/// `b` narrowed to keep every joint with a singular angle ([`crate::model::Joint::singular`])
/// on the side `q0` is on, at least its margin from it (or as near as `q0` is). The bound
/// ([`super::bound`]) does not narrow: it may cross a singularity, as the plant may.
pub fn off_singularities<const N: usize>(model: &Model<N>, q0: &JointsN<N>, mut b: Bounds<N>) -> Bounds<N> {
    for i in 0..N {
        if let Some((s, m)) = model.joints[i].singular {
            if q0[i] >= s {
                b.q_lo[i] = b.q_lo[i].max((s + m).min(q0[i]));
            } else {
                b.q_hi[i] = b.q_hi[i].min((s - m).max(q0[i]));
            }
        }
    }
    b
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
        leak: p.leak,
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

/// What stays the same from one MPC step to the next: the arm, the schedule of nodes, the
/// bounds, the weights, the vestibular models. A solver thread holds its own copy.
#[derive(Clone, Debug)]
pub struct Setup<const N: usize> {
    /// The arm.
    pub model: Model<N>,
    /// The parameters.
    pub params: JointMpcParams,
    /// The cycle (s).
    pub dt: f64,
    /// The neutral joints (the washout's goal; the barrier side of every range).
    pub neutral: JointsN<N>,
    /// The step lengths from node to node ([`schedule`]).
    pub steps: Vec<f64>,
    /// The bounds every plan keeps.
    pub bounds: Bounds<N>,
    /// The cost's weights (the dead zones are each request's).
    pub weights: Weights<N>,
    otoliths: Otoliths,
    canals: Canals,
}

impl<const N: usize> Setup<N> {
    /// The MPC of `p` on `model` at a cycle of `dt` s from rest at `q0` (the neutral joints).
    pub fn new(model: &Model<N>, p: &JointMpcParams, dt: f64, q0: &JointsN<N>) -> Setup<N> {
        let plain = Bounds { lead: p.setpoint_lead, ..bounds(model, q0, p.range_margin_deg, p.limit_fraction) };
        // The washout weighs each joint by its whole (barrier-narrowed) range, the plan keeps
        // off the singular angles too.
        let weights = weights(model, &plain, p);
        let bounds = off_singularities(model, q0, plain);
        Setup {
            model: model.clone(),
            params: *p,
            dt,
            neutral: *q0,
            steps: schedule(p, dt),
            bounds,
            weights,
            otoliths: Otoliths::default(),
            canals: Canals::default(),
        }
    }

    /// Solves one request: the plan of nodes 1 … n.
    pub fn solve(&self, r: &Request<N>, qp: &mut ocp::Workspace) -> Result<ocp::Plan<N>, ocp::OcpError> {
        qp.solve(&Problem {
            model: &self.model,
            steps: &self.steps,
            x0: r.x0,
            s0: r.s0,
            nominal: &r.nominal,
            vehicle: &r.vehicle,
            vehicle_perceived: &r.perceived,
            neutral: self.neutral,
            weights: &r.weights,
            bounds: &self.bounds,
            terminal_rest: true,
            otoliths: self.otoliths,
            canals: self.canals,
        })
    }
}

/// One MPC step's QP, asked for `lead` cycles before the plan starts (owned: it may go to a
/// solver thread).
#[derive(Clone, Debug)]
pub struct Request<const N: usize> {
    /// Which request (the answer names it).
    pub id: u64,
    /// The state at the plan's start, along the running plan.
    pub x0: Node<N>,
    /// The vestibular states of the perceived error there.
    pub s0: [f64; NS],
    /// The running plan shifted by one step: the nominal path, and the fallback.
    pub nominal: Vec<Node<N>>,
    /// The vehicle's (f, ω) at nodes 0 … n, recorded or predicted.
    pub vehicle: Vec<[f64; 6]>,
    /// The vehicle's perceived motion at nodes 1 … n.
    pub perceived: Vec<[f64; 6]>,
    /// The weights, with the dead zones of the channels still silent.
    pub weights: Weights<N>,
}

/// The joint-space MPC cycle by cycle. Each cycle: [`Stepper::node`] is where the arm is,
/// [`Stepper::sense`] takes the vehicle's sample (and may ask for a plan), at a step's start
/// ([`Stepper::due`]) [`Stepper::adopt`] takes the plan asked for `lead` cycles before, or none
/// (late or failed: the running plan, shifted, runs on: it ends at rest inside every bound), and
/// [`Stepper::advance`] goes to the next cycle. With a lead of 0 a plan is asked for and adopted
/// in the same cycle (an offline run); a live run asks `lead` cycles ahead, from the state the
/// running plan reaches then, so that a solve has that long and the adopted plan starts
/// exactly where the arm is.
pub struct Stepper<const N: usize> {
    setup: Setup<N>,
    lead: usize,
    per: usize,
    h: f64,
    node_t: Vec<f64>,
    fine: VestibularStep,
    node_models: Vec<VestibularStep>,
    k: usize,
    x: Node<N>,
    s: [f64; NS],
    e_prev: [f64; 6],
    sv: [f64; NS],
    yv_prev: [f64; 6],
    trend: super::mpc::Trend<6>,
    used: [bool; 6],
    err2: [f64; 6],
    plan: Vec<Node<N>>,
    plan_start: Node<N>,
    t_in: f64,
    asked: Option<(u64, Node<N>, Vec<Node<N>>)>,
    next_id: u64,
}

/// The vehicle's deviation from rest (what the vestibular models see).
fn dev(y: &[f64; 6]) -> [f64; 6] {
    std::array::from_fn(|c| y[c] - ocp::REST[c])
}

impl<const N: usize> Stepper<N> {
    /// At rest at the setup's neutral joints; plans asked for `lead` cycles before they start
    /// (less than a step).
    pub fn new(setup: Setup<N>, lead: usize) -> Stepper<N> {
        let per = cycles_per_step(setup.params.step, setup.dt);
        let h = per as f64 * setup.dt;
        let node_t: Vec<f64> = setup
            .steps
            .iter()
            .scan(0.0, |t, s| {
                *t += s;
                Some(*t)
            })
            .collect();
        let (oto, canals) = (setup.otoliths, setup.canals);
        let fine = VestibularStep::new(&oto, &canals, setup.dt);
        let node_models = setup.steps.iter().map(|h| VestibularStep::new(&oto, &canals, *h)).collect();
        let x = Node::rest(setup.neutral);
        let n = setup.steps.len();
        Stepper {
            lead: lead.min(per - 1),
            per,
            h,
            node_t,
            fine,
            node_models,
            k: 0,
            x,
            s: [0.0; NS],
            e_prev: [0.0; 6],
            sv: [0.0; NS],
            yv_prev: [0.0; 6],
            trend: super::mpc::Trend::new(ocp::REST),
            used: [false; 6],
            err2: [0.0; 6],
            plan: vec![x; n],
            plan_start: x,
            t_in: 0.0,
            asked: None,
            next_id: 0,
            setup,
        }
    }

    /// The setup.
    pub fn setup(&self) -> &Setup<N> {
        &self.setup
    }

    /// Where the arm is this cycle.
    pub fn node(&self) -> Node<N> {
        self.x
    }

    /// This cycle's vehicle sample `yv` (f, ω); `recorded(t)`: the vehicle `t` s later where a
    /// scripted run knows it (only a perfect preview looks). Returns the QP this cycle asks for.
    pub fn sense(&mut self, yv: [f64; 6], recorded: &dyn Fn(f64) -> [f64; 6]) -> Option<Request<N>> {
        let dt = self.setup.dt;
        let y = ocp::output(&self.setup.model, &self.x).y;
        let e: [f64; 6] = std::array::from_fn(|c| y[c] - yv[c]);
        if self.k == 0 {
            self.yv_prev = dev(&yv);
        } else {
            self.s = self.fine.advance(&self.s, &self.e_prev, &e);
            self.sv = self.fine.advance(&self.sv, &self.yv_prev, &dev(&yv));
        }
        self.yv_prev = dev(&yv);
        self.trend.step(&yv, dt);
        self.e_prev = e;
        // The perceived error so far (a silent channel's motion beyond its threshold).
        let pe = self.fine.perceived(&self.s, &e);
        for c in 0..6 {
            let x = if self.used[c] { pe[c].abs() } else { (pe[c].abs() - THRESHOLDS[c]).max(0.0) };
            self.err2[c] += x * x;
        }
        if (self.k + self.lead) % self.per != 0 {
            return None;
        }
        let p = &self.setup.params;
        let lead_t = self.lead as f64 * dt;
        let (trend, preview) = (self.trend.value, p.preview);
        let vehicle_in = |t: f64| -> [f64; 6] {
            let r = recorded(t);
            std::array::from_fn(|c| preview.predict(yv[c], r[c], trend[c], t))
        };
        let (steps, h) = (&self.setup.steps, self.h);
        let at = |t: f64| plan_at(&self.plan_start, &self.plan, steps, t);
        // The state and the vestibular states where the plan will start, `lead` cycles on.
        let x0 = at(self.t_in + lead_t);
        let (mut s0, mut sv, mut e_prev, mut yv_prev) = (self.s, self.sv, e, dev(&yv));
        for j in 1..=self.lead {
            let (xj, vj) = (at(self.t_in + j as f64 * dt), vehicle_in(j as f64 * dt));
            let yj = ocp::output(&self.setup.model, &xj).y;
            let ej: [f64; 6] = std::array::from_fn(|c| yj[c] - vj[c]);
            s0 = self.fine.advance(&s0, &e_prev, &ej);
            sv = self.fine.advance(&sv, &yv_prev, &dev(&vj));
            (e_prev, yv_prev) = (ej, dev(&vj));
        }
        // The plan starts a step after the running one did.
        let nominal: Vec<Node<N>> = self.node_t.iter().map(|t| at(h + t)).collect();
        let ahead = |i: usize| if i == 0 { 0.0 } else { self.node_t[i - 1] };
        let n = steps.len();
        let vehicle: Vec<[f64; 6]> = (0..=n).map(|i| vehicle_in(lead_t + ahead(i))).collect();
        // The vehicle's perceived motion at the nodes, and the channels it leaves silent over
        // the horizon: those are charged only for the cabin's motion felt beyond their
        // thresholds, as the score charges them.
        let mut perceived = Vec::with_capacity(n);
        for i in 0..n {
            let (a, b) = (dev(&vehicle[i]), dev(&vehicle[i + 1]));
            sv = self.node_models[i].advance(&sv, &a, &b);
            perceived.push(self.node_models[i].perceived(&sv, &b));
        }
        // A channel counts as used from the first time the vehicle is felt in it (as the
        // score's `active`: felt above threshold anywhere), now or within the horizon.
        let mut weights = self.setup.weights.clone();
        for c in 0..6 {
            self.used[c] |= perceived.iter().any(|x| x[c].abs() >= THRESHOLDS[c]);
            if p.dead_zones && !self.used[c] {
                weights.deadzone[c] = Some(THRESHOLDS[c]);
            }
        }
        if p.balance > 0.0 {
            // One second of error at the threshold as the prior.
            let prior = 1.0 / dt;
            let f: [f64; 6] = std::array::from_fn(|c| {
                let rms = ((self.err2[c] + prior * THRESHOLDS[c].powi(2)) / (self.k as f64 + 1.0 + prior)).sqrt();
                (THRESHOLDS[c] / rms.max(p.balance_floor * THRESHOLDS[c])).powf(p.balance)
            });
            // Normalised over the channels in use: the balance moves weight between them, and
            // the cabin's motion keeps its price against the washout's and the joints' terms.
            let (sum, count) = (0..6).filter(|c| self.used[*c]).fold((0.0, 0usize), |(s, n), c| (s + f[c], n + 1));
            let mean = if count == 0 { 1.0 } else { sum / count as f64 };
            for (w, f) in weights.perceived.iter_mut().zip(f) {
                *w *= f / mean;
            }
        }
        let id = self.next_id;
        self.next_id += 1;
        self.asked = Some((id, x0, nominal.clone()));
        Some(Request { id, x0, s0, nominal, vehicle, perceived, weights })
    }

    /// The id of the request waiting for its answer.
    pub fn asked(&self) -> Option<u64> {
        self.asked.as_ref().map(|a| a.0)
    }

    /// Whether this cycle starts a step: a plan asked for is to be adopted ([`Stepper::adopt`]).
    pub fn due(&self) -> bool {
        self.k % self.per == 0 && self.asked.is_some()
    }

    /// The answer to the request asked for (its id and nodes), or None: late, failed, or an
    /// answer to another request; then the running plan, shifted, runs on. Returns whether the
    /// answer was adopted.
    pub fn adopt(&mut self, answer: Option<(u64, Vec<Node<N>>)>) -> bool {
        let Some((id, x0, nominal)) = self.asked.take() else { return false };
        let (plan, adopted) = match answer {
            Some((a, nodes)) if a == id && nodes.len() == nominal.len() => (nodes, true),
            _ => (nominal, false),
        };
        self.plan = plan;
        self.plan_start = x0;
        self.x = x0;
        self.t_in = 0.0;
        adopted
    }

    /// To the next cycle.
    pub fn advance(&mut self) {
        self.k += 1;
        self.t_in += self.setup.dt;
        self.x = self.plan_start.between(&self.plan[0], self.h, self.t_in);
    }
}

/// Runs the MPC over the vehicle's motion from rest at `q0` (the neutral joints, on the side
/// of every barrier the plan keeps to), each plan asked for and adopted in the same cycle.
pub fn cue<const N: usize>(model: &Model<N>, v: &VehicleMotion, p: &JointMpcParams, q0: &JointsN<N>) -> JointRun<N> {
    cue_ahead(model, v, p, q0, 0)
}

/// As [`cue`], each plan asked for `lead` cycles before it starts, from what is known then (as
/// a live run does).
pub fn cue_ahead<const N: usize>(model: &Model<N>, v: &VehicleMotion, p: &JointMpcParams, q0: &JointsN<N>, lead: usize) -> JointRun<N> {
    let fv = v.specific_force();
    let mut st = Stepper::new(Setup::new(model, p, v.dt, q0), lead);
    let mut qp = ocp::Workspace::every_output();
    let mut run = JointRun {
        nodes: Vec::with_capacity(v.len()),
        q: Vec::with_capacity(v.len()),
        poses: Vec::with_capacity(v.len()),
        solve_times: Vec::new(),
        iterations: Vec::new(),
        failures: 0,
    };
    let mut answer = None;
    for k in 0..v.len() {
        let x = st.node();
        run.q.push(x.q);
        run.nodes.push(x);
        run.poses.push(tool_pose(&forward(model, &x.q)));
        let recorded = |t: f64| vehicle_at(&fv, v, k + (t / v.dt).round() as usize);
        if let Some(r) = st.sense(vehicle_at(&fv, v, k), &recorded) {
            let t0 = std::time::Instant::now();
            let solved = st.setup().solve(&r, &mut qp);
            run.solve_times.push(t0.elapsed().as_secs_f64());
            answer = match solved {
                Ok(pl) => {
                    run.iterations.push(pl.iterations);
                    Some((r.id, pl.nodes))
                }
                Err(_) => {
                    run.failures += 1;
                    None
                }
            };
        }
        if st.due() {
            st.adopt(answer.take());
        }
        st.advance();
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
    fn the_default_limit_fraction_leaves_the_controller_room_to_follow_the_poses_on_a_lagging_servo() {
        // The MPC's cabin poses through the controller (full pose, K = 20, a servo 12 ms behind
        // two cycles of dead time), as a live run in front of `regler serve`: at the default
        // fraction and lead followed as planned.
        use crate::sim::{simulate, LoopKind, SimSpec};
        let m = Model::kr500();
        let q0 = neutral_joints(&m).unwrap();
        let v = VehicleMotion::scenario("lane-change-120", 0.004).unwrap();
        let through_controller = |fraction: f64, lead: f64| {
            let run = cue(&m, &v, &JointMpcParams { limit_fraction: fraction, setpoint_lead: lead, ..Default::default() }, &q0);
            let t: Vec<f64> = (0..run.poses.len()).map(|k| k as f64 * v.dt).collect();
            let cfg = crate::controller::ControllerConfig { ts: v.dt, task: crate::task::Task::full(), k: 20.0, ..Default::default() };
            let plant = PlantKind::Lag { tau: 0.012, dead_cycles: 2, disturbance: [0.0; 6], disturbance_start: 0.0 };
            let trajectory = crate::trajectory::Trajectory::Table { t, x: run.poses.clone() };
            let spec = SimSpec::<6> {
                duration: v.duration(),
                plant,
                loop_kind: LoopKind::Closed,
                start: Some(q0),
                ..SimSpec::new(cfg, trajectory)
            };
            let r = simulate(&m, &spec).unwrap();
            (scored(&v, &run.poses).combined, scored(&v, &r.samples.iter().map(|s| s.actual).collect::<Vec<_>>()).combined, r.summary)
        };
        let d = JointMpcParams::default();
        let (planned, followed, s) = through_controller(d.limit_fraction, d.setpoint_lead);
        assert_eq!((s.last_line_interventions, s.rate_shaped_cycles, s.contact_cycles), (0, 0, 0));
        assert!(s.max_pos_error_after_1s < 0.005, "{:.1} mm behind", s.max_pos_error_after_1s * 1e3);
        assert!((followed - planned).abs() < 0.01, "planned {planned:.3}, felt {followed:.3}");
        // Without the set-points' lead, at the whole limits: a change of acceleration leaves
        // the controller nothing to correct with (at 0.98 without the lead: 58 shaped cycles,
        // 5.1 mm behind, felt 0.008 worse than planned).
        let (planned, followed, s) = through_controller(1.0, 0.0);
        assert!(s.rate_shaped_cycles > 50 && s.max_pos_error_after_1s > 0.01, "{s:?}");
        assert!(followed > planned + 0.02, "planned {planned:.3}, felt {followed:.3}");
    }

    #[test]
    fn through_the_controller_in_null_space_mode_the_plan_is_felt_as_planned_and_the_paper_s_gradient_pulls_it_off() {
        // The roundabout takes A1 to within 3° of its range end, inside the MPC's margin. The
        // paper's mode adds ω′'s gradient unprojected, and with the full pose on six axes there
        // is no null space: it pulls the cabin off the plan the MPC made within the ranges and
        // the feedback pulls it back, cycle by cycle. Projected into the null space (empty
        // here) it leaves the plan alone.
        use crate::controller::Mode;
        use crate::sim::{simulate, LoopKind, SimSpec};
        let m = Model::kr500();
        let q0 = neutral_joints(&m).unwrap();
        let v = VehicleMotion::scenario("roundabout", 0.004).unwrap();
        // The plan of the stronger trust region (3, the default until 2026-12-24), which goes
        // that close to A1's range end; today's default stays further. (At 0.98 of the limits,
        // as then, the plan now rides an acceleration limit: 123 rate-shaped cycles.)
        let run = cue(&m, &v, &JointMpcParams { w_trust: 3.0, ..Default::default() }, &q0);
        let planned = scored(&v, &run.poses).combined;
        let t: Vec<f64> = (0..run.poses.len()).map(|k| k as f64 * v.dt).collect();
        let felt = |mode: Mode| {
            let cfg = crate::controller::ControllerConfig { ts: v.dt, task: crate::task::Task::full(), mode, ..Default::default() };
            let trajectory = crate::trajectory::Trajectory::Table { t: t.clone(), x: run.poses.clone() };
            let spec =
                SimSpec::<6> { duration: v.duration(), loop_kind: LoopKind::Closed, start: Some(q0), ..SimSpec::new(cfg, trajectory) };
            let r = simulate(&m, &spec).unwrap();
            (scored(&v, &r.samples.iter().map(|s| s.actual).collect::<Vec<_>>()).combined, r.summary.rate_shaped_cycles)
        };
        let (null_space, shaped) = felt(Mode::NullSpace);
        assert!((null_space - planned).abs() < 0.005 && shaped == 0, "planned {planned:.3}, felt {null_space:.3}, {shaped} shaped");
        let (paper, shaped) = felt(Mode::Paper);
        assert!(paper > planned + 0.02 && shaped > 100, "planned {planned:.3}, felt {paper:.3}, {shaped} shaped");
    }

    #[test]
    fn the_plan_keeps_off_the_wrist_singularity_on_the_side_it_starts_on() {
        // Braking with preview: with A5's singular angle (the KR 500's wrist, A5 = 0) every
        // sample of the plan keeps A5 at 5° or more, on the side it starts on (35°); without it
        // the plan crosses A5 = 0 (to −2.4°), where a controller following its poses cannot
        // know how it splits A4 and A6. (Without preview it came within 1° until the cabin's
        // speed was bounded in magnitude; now 2.3°. Take-off without preview crosses to −4.3°.)
        let m = Model::kr500();
        let q0 = neutral_joints(&m).unwrap();
        assert!(q0[4] > 0.3, "A5 starts at {:.1}°", q0[4].to_degrees());
        let v = VehicleMotion::scenario("braking", 0.012).unwrap();
        let p = JointMpcParams { preview: mpc::Preview::Perfect, ..Default::default() };
        let lowest = |m: &Model| cue(m, &v, &p, &q0).q.iter().map(|q| q[4]).fold(f64::INFINITY, f64::min).to_degrees();
        let kept = lowest(&m);
        assert!(kept >= 4.9, "A5 down to {kept:.2}°");
        let mut free = m.clone();
        free.joints[4].singular = None;
        let crossed = lowest(&free);
        assert!(crossed < 0.0, "without the singular angle A5 stays at {crossed:.2}° or more: the check is idle");
    }

    #[test]
    fn clarabel_is_set_up_once_for_each_set_of_dead_zones_and_not_again() {
        // The real-time iteration's QPs keep every envelope output, so their sparsity changes
        // only when a silent channel is first used (its dead zone's variables go): Clarabel is
        // set up once for each set of dead zones the run asks with, however near its limits
        // the plan comes (emergency-stop: the arm against its limits; city: channels released
        // one by one).
        let m = Model::kr500();
        let q0 = neutral_joints(&m).unwrap();
        for sc in ["emergency-stop", "city"] {
            let v = VehicleMotion::scenario(sc, 0.004).unwrap();
            let fv = v.specific_force();
            let mut st = Stepper::new(Setup::new(&m, &JointMpcParams::default(), v.dt, &q0), 0);
            let mut qp = ocp::Workspace::every_output();
            let (mut sets, mut answer): (Vec<[bool; 6]>, _) = (Vec::new(), None);
            for k in 0..v.len() {
                let recorded = |t: f64| vehicle_at(&fv, &v, k + (t / v.dt).round() as usize);
                if let Some(r) = st.sense(vehicle_at(&fv, &v, k), &recorded) {
                    let set = std::array::from_fn(|c| r.weights.deadzone[c].is_some());
                    if !sets.contains(&set) {
                        sets.push(set);
                    }
                    answer = Some((r.id, st.setup().solve(&r, &mut qp).expect("a solve").nodes));
                }
                if st.due() {
                    st.adopt(answer.take());
                }
                st.advance();
            }
            assert!(sets.len() >= 2 || sc == "emergency-stop", "{sc}: {sets:?}");
            assert_eq!(qp.setups(), sets.len(), "{sc}: {} set-ups for {} sets of dead zones", qp.setups(), sets.len());
        }
    }

    #[test]
    fn every_sample_of_every_built_in_scenario_keeps_the_envelope_and_the_joint_limits() {
        // The plan keeps the envelope as linearised, at its nodes, at a fraction of it; the
        // cabin's actual motion (exact outputs of every 4 ms sample) keeps the whole envelope,
        // and the joints their whole limits.
        let m = Model::kr500();
        let q0 = neutral_joints(&m).unwrap();
        let whole = bounds(&m, &q0, 0.0, 1.0);
        let mut highest: f64 = 0.0;
        for sc in crate::cueing::vehicle::SCENARIOS {
            let v = VehicleMotion::scenario(sc, 0.004).unwrap();
            let run = cue(&m, &v, &JointMpcParams::default(), &q0);
            let mut worst: f64 = 0.0;
            for x in &run.nodes {
                let y = ocp::output(&m, x).y;
                for (yi, lim) in y[Y_V..].iter().zip(&whole.y_max[Y_V..]) {
                    if lim.is_finite() {
                        worst = worst.max(yi.abs() / lim);
                    }
                }
                // The cabin point's speed and acceleration as vectors (the plan bounds their
                // magnitudes).
                for i in [Y_V, Y_A] {
                    let norm = (y[i].powi(2) + y[i + 1].powi(2) + y[i + 2].powi(2)).sqrt();
                    worst = worst.max(norm / whole.y_max[i]);
                }
                for j in 0..6 {
                    worst = worst.max(x.qd[j].abs() / whole.qd_max[j]).max(x.qdd[j].abs() / whole.qdd_max[j]);
                    assert!(x.q[j] >= whole.q_lo[j] && x.q[j] <= whole.q_hi[j], "{sc}: A{} out of its range", j + 1);
                }
            }
            assert!(worst <= 1.0, "{sc}: at {worst:.4} of a limit");
            highest = highest.max(worst);
        }
        // Not idle: the plan does go near some limit.
        assert!(highest > 0.9, "at most {highest:.3} of a limit anywhere");
    }

    #[test]
    fn a_channel_silent_so_far_is_not_spent_below_its_threshold() {
        // The city drive turns late; until then f_y is silent and its dead zone charges only
        // what is felt beyond the threshold. The score charges it for its whole error, the
        // vehicle being felt turning later: without the leak the plan spends that channel
        // below the threshold for whatever helps the others.
        let m = Model::kr500();
        let q0 = neutral_joints(&m).unwrap();
        let v = VehicleMotion::scenario("city", 0.004).unwrap();
        let with = scored(&v, &cue(&m, &v, &JointMpcParams::default(), &q0).poses);
        let without = scored(&v, &cue(&m, &v, &JointMpcParams { leak: 0.0, ..Default::default() }, &q0).poses);
        assert!(with.combined + 0.02 < without.combined, "with the leak {:.3}, without {:.3}", with.combined, without.combined);
    }

    #[test]
    fn at_the_whole_limits_the_plan_keeps_the_velocity_limit_between_its_nodes_and_the_arm_follows_it() {
        // Every limit at its whole value (nothing left to the controller). On the slalom, with
        // the velocity bounded at the nodes only, A4 passed its 70°/s by 0.8°/s between two of
        // them, the last line slowed every joint with it and the cabin ended 2.8 m off its path.
        // With the cabin's speed bounded in magnitude the slalom's joints stay at 0.96 of their
        // limits; the roundabout takes one to 0.994.
        let m = Model::kr500();
        let q0 = neutral_joints(&m).unwrap();
        let v = VehicleMotion::scenario("roundabout", 0.004).unwrap();
        let p = JointMpcParams { limit_fraction: 1.0, w_trust: 0.3, ..Default::default() };
        let run = cue(&m, &v, &p, &q0);
        assert_eq!(run.failures, 0);
        // Every 4 ms sample, not only the nodes: within the limits but for the solver's
        // feasibility tolerance.
        let mut fastest: f64 = 0.0;
        for x in &run.nodes {
            for j in 0..6 {
                let (v_max, a_max) = (m.joints[j].max_velocity, m.joints[j].max_acceleration);
                fastest = fastest.max(x.qd[j].abs() / v_max);
                assert!(x.qd[j].abs() <= v_max * (1.0 + 1e-4), "A{}: {:.3}°/s", j + 1, x.qd[j].to_degrees());
                assert!(x.qdd[j].abs() <= a_max * (1.0 + 1e-4), "A{}: {:.3}°/s²", j + 1, x.qdd[j].to_degrees());
            }
        }
        // The plan does use the whole limit somewhere: the check is not idle.
        assert!(fastest > 0.99, "fastest joint at {fastest:.3} of its limit");
        let cfg = crate::controller::ControllerConfig { ts: v.dt, ..Default::default() };
        let r = follow_joints(&m, &cfg, &run.q, PlantKind::Ideal).unwrap();
        assert_eq!(r.summary.last_line_interventions, 0);
        assert_eq!(r.summary.contact_cycles, 0);
        assert!(r.summary.max_pos_error < 1e-3, "cabin {:.4} m off its path", r.summary.max_pos_error);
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
        // The plan is within the limits to its end: the last line never changes it.
        assert_eq!(r.summary.last_line_interventions, 0);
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
    fn live_the_mpc_predicting_the_future_beats_the_washout_on_every_scenario() {
        // As live: no future known (the present decaying to its trend), each plan asked for
        // 24 ms before it starts; the washout through the controller; both scored on the
        // cabin's path, the same score.
        let m = Model::kr500();
        let q0 = neutral_joints(&m).unwrap();
        let p = JointMpcParams { preview: mpc::Preview::Decaying, ..Default::default() };
        let neutral = crate::trajectory::centre_pose();
        for sc in crate::cueing::vehicle::SCENARIOS {
            let v = VehicleMotion::scenario(sc, 0.012).unwrap();
            let run = cue_ahead(&m, &v, &p, &q0, 2);
            assert_eq!(run.failures, 0, "{sc}");
            let (vv, c) = crate::cueing::score::along_path(&v, &run.poses);
            let live = crate::cueing::score::combined_score(&vv, &c, &Otoliths::default(), &Canals::default());
            let cfg = crate::controller::ControllerConfig { ts: v.dt, task: crate::task::Task::full(), ..Default::default() };
            let wash = tuning::closed_loop(&m, &cfg, &v, &classical(&v, &WashoutParams::default(), &neutral), &neutral).unwrap().score;
            assert!(live < wash, "{sc}: live MPC {live:.3}, washout {wash:.3}");
        }
    }

    #[test]
    fn balancing_the_channels_lowers_the_score_where_the_mpc_traded_one_for_another() {
        // The score adds the channels' RMS errors; a fixed quadratic weight lets the MPC trade
        // a channel felt badly for one felt well. On the slalom (the whole future 2 s ahead)
        // and the 120 km/h lane change (none of it: a live stream), the balanced MPC is felt
        // closer to the vehicle than the unbalanced one, and live on the lane change closer
        // than a still cabin.
        let m = Model::kr500();
        let q0 = neutral_joints(&m).unwrap();
        let felt = |sc: &str, p: &JointMpcParams| {
            let v = VehicleMotion::scenario(sc, 0.012).unwrap();
            let run = cue(&m, &v, p, &q0);
            assert_eq!(run.failures, 0, "{sc}");
            scored(&v, &run.poses).combined
        };
        for (sc, preview) in [("slalom", mpc::Preview::Perfect), ("lane-change-120", mpc::Preview::Decaying)] {
            let p = JointMpcParams { preview, ..Default::default() };
            let (balanced, fixed) = (felt(sc, &p), felt(sc, &JointMpcParams { balance: 0.0, ..p }));
            assert!(balanced < 0.95 * fixed, "{sc}: balanced {balanced:.3}, fixed weights {fixed:.3}");
            if preview == mpc::Preview::Decaying {
                assert!(balanced < 1.0, "{sc}: live {balanced:.3} worse than a still cabin");
            }
        }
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
