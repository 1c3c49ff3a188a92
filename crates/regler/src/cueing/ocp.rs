//! The optimal control problem of cueing on the arm's own joints, as one sparse QP: joint
//! positions, velocities and accelerations at the nodes of a horizon, the acceleration linear
//! between nodes (its jerk held over a step, so the cabin's specific force never jumps); the
//! cabin's specific force and angular velocity through the exact kinematics
//! ([`output`]), linearised along a nominal path; the otolith and canal models on the error
//! against the vehicle's; every joint's range (narrowed by its barrier), velocity and
//! acceleration limit and the cabin envelope as constraints (the joints' velocity and
//! acceleration over the whole path, the others at the nodes). The model-predictive cueing
//! ([`super::joint_mpc`]) solves it once per step over a short horizon (real-time iteration);
//! the bound ([`super::bound`]) over the whole manoeuvre, iterated to convergence.
//!
//! Per node k the variables are x_k = (q, q̇, q̈) and the vestibular states s_k of the
//! perceived error (two per otolith channel, one per canal channel); node 0 is the present,
//! known. Between nodes, over a step h with q̈ linear:
//! q_{k+1} = q_k + h q̇_k + h² (q̈_k/3 + q̈_{k+1}/6), q̇_{k+1} = q̇_k + h (q̈_k + q̈_{k+1})/2,
//! and s_{k+1} = A s_k + B₀ e_k + B₁ e_{k+1} (the vestibular models with the error e linear
//! over the step), e_k = y(x_k) − y_vehicle,k, y the cabin's (f, ω).

// Index loops read like the formulas they build.
#![allow(clippy::needless_range_loop)]

use super::vestibular::{Canals, Otoliths};
use super::G;
use crate::kinematics::{forward, geometric_jacobian, geometric_jacobian_derivatives, Jacobian, JointsN};
use crate::model::Model;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// The QP's tolerances (Clarabel's gap and feasibility, relative): a real-time iteration's
/// own linearisation error is larger. Measured against 1e-5: one or two interior-point
/// iterations fewer, every built-in scenario's score within 0.001 (city 0.086 → 0.043).
const TOL: f64 = 1e-3;

/// The QP's feasibility tolerance (relative): the plan keeps its dynamics and bounds closely.
const TOL_FEAS: f64 = 1e-6;
/// Passes of the QP's scaling ([`Triplets::scaled`]) and the norms it divides by at most.
const RUIZ_PASSES: usize = 3;
const RUIZ_MIN: f64 = 1e-4;
const RUIZ_MAX: f64 = 1e4;

/// Clarabel's sparse LDLᵀ: QDLDL, on one thread 15–30 % faster on these QPs than faer's
/// supernodal factorisation (measured with the symbolic factorisation kept).
const LDL: &str = "qdldl";

/// An envelope output joins the QP when the nominal path takes it to this fraction of its
/// limit, and leaves it below [`WATCH_OFF`].
const WATCH_ON: f64 = 0.5;
/// See [`WATCH_ON`].
const WATCH_OFF: f64 = 0.25;

/// Number of outputs of [`output`].
pub const NY: usize = 20;
/// Output index: the cabin's specific force (cabin frame, m/s², 3).
pub const Y_F: usize = 0;
/// Output index: the cabin's angular velocity (cabin frame, rad/s, 3).
pub const Y_W: usize = 3;
/// Output index: the cabin point's velocity (base frame, m/s, 3).
pub const Y_V: usize = 6;
/// Output index: the cabin point's acceleration (base frame, m/s², 3).
pub const Y_A: usize = 9;
/// Output index: the rates of the cabin's Euler angles r, p, h (rad/s, 3), what the
/// envelope's angular speed limit bounds.
pub const Y_WB: usize = 12;
/// Output index: the second derivatives of the Euler angles (rad/s², 3), what the envelope's
/// angular acceleration limit bounds.
pub const Y_AB: usize = 15;
/// Output index: roll and pitch (rad, 2).
pub const Y_RP: usize = 18;

/// The outputs [`Y_F`] and [`Y_W`] (f, ω) of a cabin or a vehicle at rest, level.
pub const REST: [f64; 6] = [0.0, 0.0, G, 0.0, 0.0, 0.0];

/// Vestibular states per node: two per otolith channel (x, y, z), one per canal channel.
pub const NS: usize = 9;

/// One node: joint positions, velocities, accelerations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Node<const N: usize> {
    /// Positions (rad; m for a prismatic joint).
    pub q: JointsN<N>,
    /// Velocities.
    pub qd: JointsN<N>,
    /// Accelerations.
    pub qdd: JointsN<N>,
}

impl<const N: usize> Node<N> {
    /// At rest at `q`.
    pub fn rest(q: JointsN<N>) -> Node<N> {
        Node { q, qd: JointsN::zeros(), qdd: JointsN::zeros() }
    }

    /// Where the path from `self` to `next` (q̈ linear over `h`) is `t` s after `self`.
    pub fn between(&self, next: &Node<N>, h: f64, t: f64) -> Node<N> {
        let jerk = (next.qdd - self.qdd) / h;
        Node {
            q: self.q + self.qd * t + self.qdd * (0.5 * t * t) + jerk * (t * t * t / 6.0),
            qd: self.qd + self.qdd * t + jerk * (0.5 * t * t),
            qdd: self.qdd + jerk * t,
        }
    }
}

/// The outputs at one node and their exact derivatives by the velocities and accelerations
/// (the outputs are quadratic in q̇ and linear in q̈).
pub struct Output<const N: usize> {
    /// The outputs ([`Y_F`] … [`Y_RP`]).
    pub y: [f64; NY],
    /// ∂y/∂q̇.
    pub dqd: [[f64; N]; NY],
    /// ∂y/∂q̈.
    pub dqdd: [[f64; N]; NY],
}

/// What the cabin does at node `x`: specific force and angular velocity in the cabin frame
/// (as [`super::arm::felt`]), its point's velocity and acceleration in the base frame, the
/// first and second derivatives of its Euler angles, roll and pitch; and their derivatives by
/// q̇ and q̈. The Euler angles' rates are φ̇ = E ω and φ̈ = E α + Ė ω, ω and α the base-frame
/// angular velocity and acceleration, E = T⁻¹ ([`crate::euler::rate_map`]), Ė = ∂E/∂p ṗ +
/// ∂E/∂h ḣ.
pub fn output<const N: usize>(model: &Model<N>, x: &Node<N>) -> Output<N> {
    let fr = forward(model, &x.q);
    let j = geometric_jacobian(&fr);
    let d = geometric_jacobian_derivatives(&fr, &j);
    let mut jdot = Jacobian::<N>::zeros();
    for (k, dk) in d.iter().enumerate() {
        jdot += dk * x.qd[k];
    }
    let acc = j * x.qdd + jdot * x.qd;
    let vel = j * x.qd;
    let rt = fr.tool_rot.transpose();
    let f = rt * (acc.fixed_rows::<3>(0) + nalgebra::Vector3::new(0.0, 0.0, G));
    let wb = vel.fixed_rows::<3>(3).into_owned();
    let ab = acc.fixed_rows::<3>(3).into_owned();
    let w = rt * wb;
    let (e, dp, dh) = crate::euler::rate_map(&fr.tool_euler);
    let er = e * wb;
    let edot = dp * er.y + dh * er.z;
    let ea = e * ab + edot * wb;
    let mut y = [0.0; NY];
    for i in 0..3 {
        y[Y_F + i] = f[i];
        y[Y_W + i] = w[i];
        y[Y_V + i] = vel[i];
        y[Y_A + i] = acc[i];
        y[Y_WB + i] = er[i];
        y[Y_AB + i] = ea[i];
    }
    y[Y_RP] = fr.tool_euler.x;
    y[Y_RP + 1] = fr.tool_euler.y;
    // ∂(J̇ q̇)/∂q̇_c = ∂J/∂q_c q̇ + J̇[:, c] (J̇ = Σ_k ∂J/∂q_k q̇_k).
    let mut dqd = [[0.0; N]; NY];
    let mut dqdd = [[0.0; N]; NY];
    for c in 0..N {
        let da = d[c] * x.qd + jdot.column(c);
        let jc = j.column(c);
        let (fa, wv) = (rt * da.fixed_rows::<3>(0), rt * jc.fixed_rows::<3>(3));
        let fq = rt * jc.fixed_rows::<3>(0);
        let (jw, daw) = (jc.fixed_rows::<3>(3).into_owned(), da.fixed_rows::<3>(3).into_owned());
        let ejw = e * jw;
        // φ̈ = E α + Ė ω: α and ω both move with q̇, and Ė through φ̇ = E ω.
        let ea_qd = e * daw + edot * jw + (dp * ejw.y + dh * ejw.z) * wb;
        for i in 0..3 {
            dqd[Y_F + i][c] = fa[i];
            dqd[Y_W + i][c] = wv[i];
            dqd[Y_V + i][c] = jc[i];
            dqd[Y_A + i][c] = da[i];
            dqd[Y_WB + i][c] = ejw[i];
            dqd[Y_AB + i][c] = ea_qd[i];
            dqdd[Y_F + i][c] = fq[i];
            dqdd[Y_A + i][c] = jc[i];
            dqdd[Y_AB + i][c] = ejw[i];
        }
    }
    Output { y, dqd, dqdd }
}

/// The outputs at `x` linearised in all of x: y ≈ y(x̄) + G (x − x̄), G = [∂y/∂q, ∂y/∂q̇,
/// ∂y/∂q̈]; ∂y/∂q by central differences (step 1e-6), the others exact.
pub struct Linear<const N: usize> {
    /// y(x̄).
    pub y: [f64; NY],
    /// ∂y/∂q.
    pub dq: [[f64; N]; NY],
    /// ∂y/∂q̇.
    pub dqd: [[f64; N]; NY],
    /// ∂y/∂q̈.
    pub dqdd: [[f64; N]; NY],
}

/// [`output`] linearised at `x`.
pub fn linearise<const N: usize>(model: &Model<N>, x: &Node<N>) -> Linear<N> {
    let o = output(model, x);
    let h = 1e-6;
    let mut dq = [[0.0; N]; NY];
    for c in 0..N {
        let (mut xp, mut xm) = (*x, *x);
        xp.q[c] += h;
        xm.q[c] -= h;
        let (yp, ym) = (output(model, &xp).y, output(model, &xm).y);
        for i in 0..NY {
            let mut dy = yp[i] - ym[i];
            if i == Y_RP || i == Y_RP + 1 {
                dy = crate::euler::wrap(dy);
            }
            dq[i][c] = dy / (2.0 * h);
        }
    }
    Linear { y: o.y, dq, dqd: o.dqd, dqdd: o.dqdd }
}

/// The otolith model in controllable canonical form, y = (b₁ s + b₀)/(s² + a₁ s + a₀) e:
/// ([b₁, b₀], [a₁, a₀]).
pub fn otolith_continuous(o: &Otoliths) -> ([f64; 2], [f64; 2]) {
    // K (τa s + 1) / (τL τS s² + (τL + τS) s + 1), normalised to a monic denominator.
    let den = o.tau_long * o.tau_short;
    ([o.gain * o.tau_lead / den, o.gain / den], [(o.tau_long + o.tau_short) / den, 1.0 / den])
}

/// The vestibular models over one step with the error linear over it: s' = A s + B₀ e₀ + B₁ e₁
/// per channel. Otolith (states o₁, o₂, perceived b₀ o₁ + b₁ o₂); canal over the cueing band
/// as one time constant, ω̂ = τ_L s/(τ_L s + 1) ω (state z, perceived e − z).
#[derive(Clone, Copy, Debug)]
pub struct VestibularStep {
    /// Otolith: A, B₀, B₁.
    pub oa: [[f64; 2]; 2],
    /// Otolith: B₀.
    pub ob0: [f64; 2],
    /// Otolith: B₁.
    pub ob1: [f64; 2],
    /// Otolith: perceived = oc·o.
    pub oc: [f64; 2],
    /// Canal: A, B₀, B₁.
    pub ca: f64,
    /// Canal: B₀.
    pub cb0: f64,
    /// Canal: B₁.
    pub cb1: f64,
}

impl VestibularStep {
    /// Over `h` s, by 200 RK4 sub-steps (exact to rounding for these slow models).
    pub fn new(oto: &Otoliths, canals: &Canals, h: f64) -> VestibularStep {
        let ([b1, b0], [a1, a0]) = otolith_continuous(oto);
        let tau = canals.tau_long;
        // State (o1, o2, z), input e(t) = e0 (1 − t/h) + e1 t/h for one channel of each kind.
        let rhs = |s: [f64; 3], e: f64| [s[1], -a0 * s[0] - a1 * s[1] + e, (e - s[2]) / tau];
        let run = |s0: [f64; 3], e0: f64, e1: f64| {
            let n = 200;
            let dt = h / n as f64;
            let mut s = s0;
            let e = |t: f64| e0 + (e1 - e0) * t / h;
            for i in 0..n {
                let t = i as f64 * dt;
                let k1 = rhs(s, e(t));
                let k2 = rhs(std::array::from_fn(|j| s[j] + 0.5 * dt * k1[j]), e(t + 0.5 * dt));
                let k3 = rhs(std::array::from_fn(|j| s[j] + 0.5 * dt * k2[j]), e(t + 0.5 * dt));
                let k4 = rhs(std::array::from_fn(|j| s[j] + dt * k3[j]), e(t + dt));
                s = std::array::from_fn(|j| s[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]));
            }
            s
        };
        let (c1, c2) = (run([1.0, 0.0, 0.0], 0.0, 0.0), run([0.0, 1.0, 0.0], 0.0, 0.0));
        let (u0, u1) = (run([0.0; 3], 1.0, 0.0), run([0.0; 3], 0.0, 1.0));
        let cz = run([0.0, 0.0, 1.0], 0.0, 0.0);
        VestibularStep {
            oa: [[c1[0], c2[0]], [c1[1], c2[1]]],
            ob0: [u0[0], u0[1]],
            ob1: [u1[0], u1[1]],
            oc: [b0, b1],
            ca: cz[2],
            cb0: u0[2],
            cb1: u1[2],
        }
    }

    /// The states after the step, the error going from `e0` to `e1` (f_x, f_y, f_z, ω_x, ω_y, ω_z).
    pub fn advance(&self, s: &[f64; NS], e0: &[f64; 6], e1: &[f64; 6]) -> [f64; NS] {
        let mut out = [0.0; NS];
        for i in 0..3 {
            let (o1, o2) = (s[2 * i], s[2 * i + 1]);
            for m in 0..2 {
                out[2 * i + m] = self.oa[m][0] * o1 + self.oa[m][1] * o2 + self.ob0[m] * e0[i] + self.ob1[m] * e1[i];
            }
            out[6 + i] = self.ca * s[6 + i] + self.cb0 * e0[3 + i] + self.cb1 * e1[3 + i];
        }
        out
    }

    /// The perceived error per channel from the states and the error `e` at the same instant.
    pub fn perceived(&self, s: &[f64; NS], e: &[f64; 6]) -> [f64; 6] {
        let mut p = [0.0; 6];
        for i in 0..3 {
            p[i] = self.oc[0] * s[2 * i] + self.oc[1] * s[2 * i + 1];
            p[3 + i] = e[3 + i] - s[6 + i];
        }
        p
    }
}

/// The bounds the plan keeps (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds<const N: usize> {
    /// Joint positions: lowest, highest.
    pub q_lo: [f64; N],
    /// Joint positions: highest.
    pub q_hi: [f64; N],
    /// Joint velocity limits (±).
    pub qd_max: [f64; N],
    /// Joint acceleration limits (±).
    pub qdd_max: [f64; N],
    /// Limits of the outputs [`Y_V`] … [`Y_RP`] (±; ∞: none), indexed by output.
    pub y_max: [f64; NY],
    /// How far (s) the controller's set-points run ahead of the plan when they follow it on a
    /// lagging servo (0: not at all). The set-point leads the arm by about this lag, so its
    /// velocity is q̇ + lead·q̈ and its acceleration q̈ + lead·q⃛: the plan keeps both within
    /// the joint limits as well, at the nodes and (q̈ linear, q⃛ constant over a step) at both
    /// ends of every step.
    pub lead: f64,
    /// The cabin point's velocity and acceleration limits ([`Y_V`], [`Y_A`]) bound their
    /// norms (the speed, the acceleration's magnitude: second-order cones), not each base-frame
    /// component (a box, through which a cabin moving diagonally would go √2–√3 times as fast).
    /// The norm's limit is the triple's first entry of `y_max` ([`super::joint_mpc::bounds`]
    /// gives the three the same).
    pub norms: bool,
}

/// The cost's weights. The perceived error per channel is charged `perceived[c]·p²` at every
/// node; a channel with a `deadzone[c]` (its threshold) is charged only for the cabin's
/// perceived motion beyond it (`perceived[c]·σ²`, σ ≥ |p_cabin| − threshold, σ ≥ 0), the
/// vehicle's perceived motion `vehicle_perceived` known.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights<const N: usize> {
    /// Per channel (f_x, f_y, f_z, ω_x, ω_y, ω_z).
    pub perceived: [f64; 6],
    /// Per channel: charged only beyond this threshold.
    pub deadzone: [Option<f64>; 6],
    /// A channel in a dead zone is charged this fraction of its weight for its whole
    /// perceived error as well (it may be felt later, and then all of its error counts).
    pub leak: f64,
    /// Per joint: (q − q_neutral)².
    pub position: [f64; N],
    /// Per joint: q̇².
    pub velocity: [f64; N],
    /// Per joint: q̈².
    pub acceleration: [f64; N],
    /// Per joint: (q̈_{k+1} − q̈_k)².
    pub jerk: [f64; N],
    /// (x − x̄)², all variables of every node: a trust region around the nominal path.
    pub proximity: f64,
}

/// One problem: from the present node over `steps` (s) to the horizon's end.
pub struct Problem<'a, const N: usize> {
    /// The arm.
    pub model: &'a Model<N>,
    /// The step lengths, node k to k + 1 (k = 0 … n − 1).
    pub steps: &'a [f64],
    /// The present (node 0).
    pub x0: Node<N>,
    /// The vestibular states of the perceived error at node 0.
    pub s0: [f64; NS],
    /// The nominal path, nodes 1 … n, the outputs linearised along it.
    pub nominal: &'a [Node<N>],
    /// The vehicle's (f, ω) at nodes 0 … n.
    pub vehicle: &'a [[f64; 6]],
    /// The vehicle's perceived motion at nodes 1 … n through the same models (for the dead
    /// zones; may be empty if there are none).
    pub vehicle_perceived: &'a [[f64; 6]],
    /// The joints the cabin is washed back to.
    pub neutral: JointsN<N>,
    /// The cost's weights.
    pub weights: &'a Weights<N>,
    /// The bounds.
    pub bounds: &'a Bounds<N>,
    /// The last node at rest (q̇ = q̈ = 0): the plan ends where the arm can stay.
    pub terminal_rest: bool,
    /// The vestibular models.
    pub otoliths: Otoliths,
    /// The vestibular models.
    pub canals: Canals,
}

/// Why a problem has no plan.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum OcpError {
    /// Sizes of the inputs disagree.
    #[error("the problem's sizes disagree: {0}")]
    Size(String),
    /// The solver found no usable solution.
    #[error("the QP solver stopped with {0}")]
    Solver(String),
}

/// A plan: nodes 1 … n, the solver's iterations.
#[derive(Clone, Debug)]
pub struct Plan<const N: usize> {
    /// Nodes 1 … n.
    pub nodes: Vec<Node<N>>,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Sparse QP under construction: ½ zᵀPz + qᵀz, A z + s = b (equalities first).
struct Qp {
    pi: Vec<usize>,
    pj: Vec<usize>,
    pv: Vec<f64>,
    q: Vec<f64>,
    eq: Rows,
    ineq: Rows,
    /// Second-order cones of four rows each: (t, x) with t ≥ |x|.
    soc: Rows,
}

#[derive(Default)]
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    /// Σ row · z (+ s) = b. Zeros are kept: the pattern is the same from one problem to
    /// the next (see [`Workspace`]).
    fn push(&mut self, row: &[(usize, f64)], b: f64) {
        self.push_signed(row, 1.0, b);
    }

    /// Σ sign · row · z (+ s) = b.
    fn push_signed(&mut self, row: &[(usize, f64)], sign: f64, b: f64) {
        let r = self.b.len();
        for &(j, v) in row {
            self.i.push(r);
            self.j.push(j);
            self.v.push(sign * v);
        }
        self.b.push(b);
    }

    /// `other`'s rows below these.
    fn append(&mut self, other: Rows) {
        let offset = self.b.len();
        self.i.extend(other.i.iter().map(|r| r + offset));
        self.j.extend(other.j);
        self.v.extend(other.v);
        self.b.extend(other.b);
    }

    /// lo ≤ row · z ≤ hi as inequality rows (an infinite side left out).
    fn push_within(&mut self, row: &[(usize, f64)], lo: f64, hi: f64) {
        if hi.is_finite() {
            self.push_signed(row, 1.0, hi);
        }
        if lo.is_finite() {
            self.push_signed(row, -1.0, -lo);
        }
    }
}

impl Qp {
    /// Adds w (row·z + c)² to the cost (½ zᵀPz: P += 2w row rowᵀ); zeros kept as in
    /// [`Rows::push`].
    fn square(&mut self, row: &[(usize, f64)], c: f64, w: f64) {
        if w == 0.0 {
            return;
        }
        for (a, &(i, vi)) in row.iter().enumerate() {
            self.q[i] += 2.0 * w * c * vi;
            for &(j, vj) in &row[a..] {
                let (r, s) = if i <= j { (i, j) } else { (j, i) };
                self.pi.push(r);
                self.pj.push(s);
                // The upper triangle holds each pair once, at the full matrix's value.
                self.pv.push(2.0 * w * vi * vj);
            }
        }
    }
}

/// Solves the problem: the plan of nodes 1 … n (a fresh [`Workspace`]).
pub fn solve<const N: usize>(p: &Problem<N>) -> Result<Plan<N>, OcpError> {
    Workspace::default().solve(p)
}

/// The QP as triplets: ½ zᵀPz + qᵀz (P's upper triangle, duplicates summed), A z + s = b with
/// s = 0 on the first `n_eq` rows, s ≥ 0 on the `n_in` after them and s in a second-order
/// cone of dimension 4 on each of the `n_soc` blocks of four rows after those.
struct Triplets {
    nz: usize,
    n_eq: usize,
    n_in: usize,
    n_soc: usize,
    pi: Vec<usize>,
    pj: Vec<usize>,
    pv: Vec<f64>,
    q: Vec<f64>,
    ai: Vec<usize>,
    aj: Vec<usize>,
    av: Vec<f64>,
    b: Vec<f64>,
}

impl Triplets {
    /// The same QP in scaled variables z = D·z̃ and rows E·(A z + s) = E·b, and D (a solution
    /// z̃ of the scaled QP is z = D·z̃). D and E come from the problem's own numbers (Ruiz's
    /// equilibration: a few passes towards unit ∞-norms of every column of [P Aᵀ] and every row
    /// of A). Clarabel's own equilibration is off (its scaling is the first problem's of a kept
    /// solver, so a result would depend on what came before); this one is each problem's.
    fn scaled(mut self) -> (Triplets, Vec<f64>) {
        let (nz, m) = (self.nz, self.n_eq + self.n_in + 4 * self.n_soc);
        let cones = self.n_eq + self.n_in;
        let (mut d, mut e) = (vec![1.0f64; nz], vec![1.0f64; m]);
        let mut col = vec![0.0f64; nz];
        let mut row = vec![0.0f64; m];
        for _ in 0..RUIZ_PASSES {
            col.iter_mut().for_each(|x| *x = 0.0);
            row.iter_mut().for_each(|x| *x = 0.0);
            for ((i, j), v) in self.pi.iter().zip(&self.pj).zip(&self.pv) {
                let x = (v * d[*i] * d[*j]).abs();
                col[*i] = col[*i].max(x);
                col[*j] = col[*j].max(x);
            }
            for ((r, j), v) in self.ai.iter().zip(&self.aj).zip(&self.av) {
                let x = (v * e[*r] * d[*j]).abs();
                col[*j] = col[*j].max(x);
                row[*r] = row[*r].max(x);
            }
            for (dj, c) in d.iter_mut().zip(&col) {
                *dj /= c.clamp(RUIZ_MIN, RUIZ_MAX).sqrt();
            }
            // A cone's rows are scaled alike (a cone scaled unevenly is another cone).
            for block in row[cones..].chunks_mut(4) {
                let x = block.iter().copied().fold(0.0, f64::max);
                block.iter_mut().for_each(|r| *r = x);
            }
            for (er, r) in e.iter_mut().zip(&row) {
                *er /= r.clamp(RUIZ_MIN, RUIZ_MAX).sqrt();
            }
        }
        for ((i, j), v) in self.pi.iter().zip(&self.pj).zip(self.pv.iter_mut()) {
            *v *= d[*i] * d[*j];
        }
        for (qj, dj) in self.q.iter_mut().zip(&d) {
            *qj *= dj;
        }
        for ((r, j), v) in self.ai.iter().zip(&self.aj).zip(self.av.iter_mut()) {
            *v *= e[*r] * d[*j];
        }
        for (br, er) in self.b.iter_mut().zip(&e) {
            *br *= er;
        }
        (self, d)
    }
}

/// A sparse pattern and where each triplet's value goes in it.
struct Pattern {
    rows: Vec<usize>,
    cols: Vec<usize>,
    /// Triplet t adds to the matrix's nonzero `map[t]` (column-major).
    map: Vec<usize>,
    matrix: CscMatrix<f64>,
}

impl Pattern {
    /// The column-major pattern of an m × n matrix given by triplets (duplicates summed).
    fn new(m: usize, n: usize, rows: &[usize], cols: &[usize]) -> Pattern {
        let mut order: Vec<usize> = (0..rows.len()).collect();
        order.sort_unstable_by_key(|&t| (cols[t], rows[t]));
        let mut map = vec![0; rows.len()];
        let (mut colptr, mut rowval) = (vec![0usize; n + 1], Vec::with_capacity(rows.len()));
        let mut last = None;
        for &t in &order {
            if last != Some((cols[t], rows[t])) {
                last = Some((cols[t], rows[t]));
                rowval.push(rows[t]);
                colptr[cols[t] + 1] += 1;
            }
            map[t] = rowval.len() - 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        let nnz = rowval.len();
        Pattern { rows: rows.to_vec(), cols: cols.to_vec(), map, matrix: CscMatrix::new(m, n, colptr, rowval, vec![0.0; nnz]) }
    }

    /// Whether triplets at these places have this pattern.
    fn fits(&self, rows: &[usize], cols: &[usize]) -> bool {
        self.rows == rows && self.cols == cols
    }

    /// The nonzeros of the matrix with these triplet values.
    fn values(&self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.matrix.nzval.len()];
        for (t, x) in v.iter().enumerate() {
            out[self.map[t]] += x;
        }
        out
    }
}

/// The QP solver kept from one solve to the next: while a problem's sparsity is one of the
/// last few, Clarabel's set-up (its KKT system's ordering and symbolic factorisation,
/// 1.5–4 ms) is kept and only the data are replaced. Without Clarabel's equilibration, so that
/// a solve's result is the same with or without what came before: each problem is scaled by
/// its own numbers instead ([`Triplets::scaled`]).
///
/// [`Workspace::default`] screens the envelope's outputs (see [`Workspace::solve`]): for long
/// problems solved once (the bound), where the rows left out save the most.
/// [`Workspace::every_output`] keeps every output in every QP: for the real-time iteration,
/// whose problems then have one sparsity from step to step and no second solve, so its
/// slowest steps are not the ones that also set Clarabel up again (8-axis emergency-stop, one
/// run: p99 of the solve 13.6 ms screened, 7.5 ms with every output and the scaling).
#[derive(Default)]
pub struct Workspace {
    /// Solvers by sparsity, the most recently used last.
    kept: Vec<Kept>,
    /// The envelope's outputs in the QP (see [`Workspace::solve`]).
    watch: [bool; NY],
    /// Every limited output in every QP (no screening).
    all: bool,
    /// Clarabel's set-ups so far.
    setups: usize,
}

/// How many sparsities a [`Workspace`] keeps.
const KEPT: usize = 8;

struct Kept {
    shape: (usize, usize, usize, usize),
    p: Pattern,
    a: Pattern,
    solver: DefaultSolver<f64>,
}

impl Kept {
    fn new(t: &Triplets) -> Result<Kept, OcpError> {
        let fail = |e: &dyn std::fmt::Debug| OcpError::Solver(format!("{e:?}"));
        let mut p = Pattern::new(t.nz, t.nz, &t.pi, &t.pj);
        let mut a = Pattern::new(t.n_eq + t.n_in + 4 * t.n_soc, t.nz, &t.ai, &t.aj);
        p.matrix.nzval = p.values(&t.pv);
        a.matrix.nzval = a.values(&t.av);
        let mut cones = vec![SupportedConeT::ZeroConeT(t.n_eq), SupportedConeT::NonnegativeConeT(t.n_in)];
        cones.extend(std::iter::repeat_n(SupportedConeT::SecondOrderConeT(4), t.n_soc));
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(60)
            .tol_gap_abs(TOL)
            .tol_gap_rel(TOL)
            .tol_feas(TOL_FEAS)
            .iterative_refinement_enable(false)
            .presolve_enable(false)
            .equilibrate_enable(false)
            .input_sparse_dropzeros(false)
            .direct_solve_method(LDL.to_string())
            .max_threads(1)
            .build()
            .map_err(|e| fail(&e))?;
        let solver = DefaultSolver::new(&p.matrix, &t.q, &a.matrix, &t.b, &cones, settings).map_err(|e| fail(&e))?;
        Ok(Kept { shape: (t.nz, t.n_eq, t.n_in, t.n_soc), p, a, solver })
    }

    fn fits(&self, t: &Triplets) -> bool {
        self.shape == (t.nz, t.n_eq, t.n_in, t.n_soc) && self.p.fits(&t.pi, &t.pj) && self.a.fits(&t.ai, &t.aj)
    }

    fn update(&mut self, t: &Triplets) -> Result<(), OcpError> {
        let fail = |e: &dyn std::fmt::Debug| OcpError::Solver(format!("{e:?}"));
        let (pv, av) = (self.p.values(&t.pv), self.a.values(&t.av));
        self.solver.update_P(&pv).map_err(|e| fail(&e))?;
        self.solver.update_A(&av).map_err(|e| fail(&e))?;
        self.solver.update_q(&t.q).map_err(|e| fail(&e))?;
        self.solver.update_b(&t.b).map_err(|e| fail(&e))
    }
}

impl Workspace {
    /// A workspace that keeps every limited output in every QP (no screening).
    pub fn every_output() -> Workspace {
        Workspace { all: true, ..Workspace::default() }
    }

    /// How many times Clarabel has been set up (a sparsity not among the kept ones).
    pub fn setups(&self) -> usize {
        self.setups
    }

    fn solve_qp(&mut self, t: Triplets) -> Result<(Vec<f64>, u32), OcpError> {
        match self.kept.iter().position(|k| k.fits(&t)) {
            Some(i) => {
                let mut k = self.kept.remove(i);
                k.update(&t)?;
                self.kept.push(k);
            }
            None => {
                if self.kept.len() == KEPT {
                    self.kept.remove(0);
                }
                self.kept.push(Kept::new(&t)?);
                self.setups += 1;
            }
        }
        let k = self.kept.last_mut().expect("kept");
        k.solver.solve();
        let sol = &k.solver.solution;
        let ok = matches!(sol.status, SolverStatus::Solved | SolverStatus::AlmostSolved);
        if !ok || sol.x.len() != t.nz || !sol.x.iter().all(|v| v.is_finite()) {
            let e = OcpError::Solver(format!("{:?}", sol.status));
            self.kept.pop();
            return Err(e);
        }
        Ok((sol.x.clone(), sol.iterations))
    }

    /// Solves the problem: the plan of nodes 1 … n.
    pub fn solve<const N: usize>(&mut self, p: &Problem<N>) -> Result<Plan<N>, OcpError> {
        let ws = self;
        let n = p.steps.len();
        if p.nominal.len() != n || p.vehicle.len() != n + 1 {
            return Err(OcpError::Size(format!(
                "{} steps, {} nominal nodes, {} vehicle samples (want n, n, n + 1)",
                n,
                p.nominal.len(),
                p.vehicle.len()
            )));
        }
        let dead: Vec<usize> = (0..6).filter(|c| p.weights.deadzone[*c].is_some()).collect();
        if !dead.is_empty() && p.vehicle_perceived.len() != n {
            return Err(OcpError::Size(format!("{} perceived vehicle samples for {n} nodes", p.vehicle_perceived.len())));
        }
        let stride = 3 * N + NS;
        let n_main = stride * n;
        // Variables past the joints' and vestibular states: the dead zones' σ, then the
        // envelope's outputs in the QP (see below).
        let envelope_base = n_main + dead.len() * n;
        let base = |k: usize| (k - 1) * stride;
        let (iq, iqd, iqdd, is) = (
            |k: usize, j: usize| base(k) + j,
            |k: usize, j: usize| base(k) + N + j,
            |k: usize, j: usize| base(k) + 2 * N + j,
            |k: usize, m: usize| base(k) + 3 * N + m,
        );
        let sigma = |k: usize, d: usize| n_main + d * n + (k - 1);
        // The linearised outputs at nodes 1 … n: y_k ≈ row·z + constant.
        let lin: Vec<Linear<N>> = p.nominal.iter().map(|x| linearise(p.model, x)).collect();
        let y_row = |k: usize, i: usize| -> (Vec<(usize, f64)>, f64) {
            let l = &lin[k - 1];
            let x = &p.nominal[k - 1];
            let mut row = Vec::with_capacity(3 * N);
            let mut c = l.y[i];
            for j in 0..N {
                row.push((iq(k, j), l.dq[i][j]));
                row.push((iqd(k, j), l.dqd[i][j]));
                row.push((iqdd(k, j), l.dqdd[i][j]));
                c -= l.dq[i][j] * x.q[j] + l.dqd[i][j] * x.qd[j] + l.dqdd[i][j] * x.qdd[j];
            }
            (row, c)
        };
        // Unless the workspace keeps every output, the envelope's outputs far from their
        // limits along the nominal path are left out of the QP (each costs a variable and a
        // dense row per node); if the solution takes one beyond its limit, it joins and the
        // QP is solved again. A convex QP's solution that keeps the left-out rows is the
        // solution with them, so this changes the time, not the plan.
        // With norms, the cabin point's velocity and acceleration are bounded as vectors, each
        // a lifted triple in every QP (their components lie within the norm).
        let normed: Vec<(usize, f64)> = if p.bounds.norms {
            [Y_V, Y_A].into_iter().map(|i| (i, p.bounds.y_max[i])).filter(|(_, l)| l.is_finite()).collect()
        } else {
            Vec::new()
        };
        let limited: Vec<usize> =
            (Y_V..NY).filter(|i| p.bounds.y_max[*i].is_finite() && !normed.iter().any(|(g, _)| (*g..*g + 3).contains(i))).collect();
        let mut watch = ws.watch;
        for (g, _) in &normed {
            watch[*g..*g + 3].iter_mut().for_each(|w| *w = true);
        }
        for &i in &limited {
            let near = lin.iter().map(|l| l.y[i].abs()).fold(0.0, f64::max) / p.bounds.y_max[i];
            if near >= WATCH_ON || ws.all {
                watch[i] = true;
            } else if near < WATCH_OFF {
                watch[i] = false;
            }
        }
        let mut iterations = 0;
        let z = loop {
            // Each envelope output in the QP is a variable of its own at every node, equal to
            // its linearisation (one dense row) and bounded by two rows of one variable each,
            // rather than two dense rows (8-axis steps 10–17 % faster).
            let in_qp: Vec<usize> = limited.iter().copied().filter(|i| watch[*i]).collect();
            let norm_base = envelope_base + in_qp.len() * n;
            let nz = norm_base + 3 * normed.len() * n;
            let envelope = |k: usize, m: usize| envelope_base + (k - 1) * in_qp.len() + m;
            let normed_var = |k: usize, g: usize, c: usize| norm_base + ((k - 1) * normed.len() + g) * 3 + c;
            let mut qp = Qp {
                pi: Vec::new(),
                pj: Vec::new(),
                pv: Vec::new(),
                q: vec![0.0; nz],
                eq: Rows::default(),
                ineq: Rows::default(),
                soc: Rows::default(),
            };
            // The error at node 0, known.
            let y0 = output(p.model, &p.x0).y;
            let e0: [f64; 6] = std::array::from_fn(|c| y0[c] - p.vehicle[0][c]);
            let mut cache: Vec<(f64, VestibularStep)> = Vec::new();
            let mut vest = |h: f64| -> VestibularStep {
                if let Some((_, v)) = cache.iter().find(|(hh, _)| (hh - h).abs() < 1e-12) {
                    return *v;
                }
                let v = VestibularStep::new(&p.otoliths, &p.canals, h);
                cache.push((h, v));
                v
            };
            let w = p.weights;
            let mut terms: Vec<(usize, f64)> = Vec::with_capacity(4 * N + 4);
            for k in 0..n {
                let h = p.steps[k];
                let v = vest(h);
                let k1 = k + 1;
                // The joints: q and q̇ from node k to k + 1.
                for j in 0..N {
                    let (mut rhs_q, mut rhs_qd) = (0.0, 0.0);
                    terms.clear();
                    terms.push((iq(k1, j), 1.0));
                    terms.push((iqdd(k1, j), -h * h / 6.0));
                    if k == 0 {
                        rhs_q = p.x0.q[j] + h * p.x0.qd[j] + h * h / 3.0 * p.x0.qdd[j];
                    } else {
                        terms.extend([(iq(k, j), -1.0), (iqd(k, j), -h), (iqdd(k, j), -h * h / 3.0)]);
                    }
                    qp.eq.push(&terms, rhs_q);
                    terms.clear();
                    terms.push((iqd(k1, j), 1.0));
                    terms.push((iqdd(k1, j), -0.5 * h));
                    if k == 0 {
                        rhs_qd = p.x0.qd[j] + 0.5 * h * p.x0.qdd[j];
                    } else {
                        terms.extend([(iqd(k, j), -1.0), (iqdd(k, j), -0.5 * h)]);
                    }
                    qp.eq.push(&terms, rhs_qd);
                }
                // The vestibular states: s_{k+1} − A s_k − B₀ e_k − B₁ e_{k+1} = 0.
                for m in 0..NS {
                    let ch = if m < 6 { m / 2 } else { m - 3 };
                    let (b0, b1) = if m < 6 { (v.ob0[m % 2], v.ob1[m % 2]) } else { (v.cb0, v.cb1) };
                    let mut row: Vec<(usize, f64)> = vec![(is(k1, m), 1.0)];
                    let mut rhs = 0.0;
                    if m < 6 {
                        let i = m / 2;
                        for l in 0..2 {
                            let a = v.oa[m % 2][l];
                            if k == 0 {
                                rhs += a * p.s0[2 * i + l];
                            } else {
                                row.push((is(k, 2 * i + l), -a));
                            }
                        }
                    } else if k == 0 {
                        rhs += v.ca * p.s0[m];
                    } else {
                        row.push((is(k, m), -v.ca));
                    }
                    if k == 0 {
                        rhs += b0 * e0[ch];
                    } else {
                        let (r, c) = y_row(k, ch);
                        row.extend(r.iter().map(|&(j, x)| (j, -b0 * x)));
                        rhs += b0 * (c - p.vehicle[k][ch]);
                    }
                    let (r, c) = y_row(k1, ch);
                    row.extend(r.iter().map(|&(j, x)| (j, -b1 * x)));
                    rhs += b1 * (c - p.vehicle[k1][ch]);
                    qp.eq.push(&row, rhs);
                }
                // The cost at node k + 1.
                for ch in 0..6 {
                    // The perceived error as row·z + c.
                    let (row, c): (Vec<(usize, f64)>, f64) = if ch < 3 {
                        (vec![(is(k1, 2 * ch), v.oc[0]), (is(k1, 2 * ch + 1), v.oc[1])], 0.0)
                    } else {
                        let (mut r, c) = y_row(k1, ch);
                        r.push((is(k1, 6 + ch - 3), -1.0));
                        (r, c - p.vehicle[k1][ch])
                    };
                    match dead.iter().position(|d| *d == ch) {
                        None => qp.square(&row, c, w.perceived[ch]),
                        Some(d) => {
                            // σ ≥ ±(p + p_vehicle) − threshold, σ ≥ 0: the cabin's perceived motion
                            // beyond the threshold.
                            let thr = w.deadzone[ch].unwrap_or(0.0);
                            let pv = p.vehicle_perceived[k][ch];
                            let s = sigma(k1, d);
                            for sign in [1.0, -1.0] {
                                let mut r: Vec<(usize, f64)> = row.iter().map(|&(j, x)| (j, sign * x)).collect();
                                r.push((s, -1.0));
                                qp.ineq.push(&r, thr - sign * (c + pv));
                            }
                            qp.ineq.push(&[(s, -1.0)], 0.0);
                            qp.square(&[(s, 1.0)], 0.0, w.perceived[ch]);
                            qp.square(&row, c, w.leak * w.perceived[ch]);
                        }
                    }
                }
                let prev_qdd = |j: usize| if k == 0 { None } else { Some(iqdd(k, j)) };
                for j in 0..N {
                    qp.square(&[(iq(k1, j), 1.0)], -p.neutral[j], w.position[j]);
                    qp.square(&[(iqd(k1, j), 1.0)], 0.0, w.velocity[j]);
                    qp.square(&[(iqdd(k1, j), 1.0)], 0.0, w.acceleration[j]);
                    match prev_qdd(j) {
                        None => qp.square(&[(iqdd(k1, j), 1.0)], -p.x0.qdd[j], w.jerk[j]),
                        Some(i) => qp.square(&[(iqdd(k1, j), 1.0), (i, -1.0)], 0.0, w.jerk[j]),
                    }
                    if w.proximity > 0.0 {
                        let x = &p.nominal[k];
                        qp.square(&[(iq(k1, j), 1.0)], -x.q[j], w.proximity);
                        qp.square(&[(iqd(k1, j), 1.0)], -x.qd[j], w.proximity);
                        qp.square(&[(iqdd(k1, j), 1.0)], -x.qdd[j], w.proximity);
                    }
                }
                // The bounds at node k + 1.
                let b = p.bounds;
                // With a lead the node's own velocity lies between the set-point's (q̇ + lead·q̈)
                // and the step's middle Bernstein coefficient (q̇ − h q̈/2), and, with a lead of
                // at most the step, its acceleration between the set-point's at the step's two
                // ends (below): rows of its own would repeat those.
                let lead = b.lead > 0.0;
                for j in 0..N {
                    qp.ineq.push_within(&[(iq(k1, j), 1.0)], b.q_lo[j], b.q_hi[j]);
                    if !lead {
                        qp.ineq.push_within(&[(iqd(k1, j), 1.0)], -b.qd_max[j], b.qd_max[j]);
                    }
                    if !lead || b.lead > h {
                        qp.ineq.push_within(&[(iqdd(k1, j), 1.0)], -b.qdd_max[j], b.qdd_max[j]);
                    }
                    // Between nodes q̇ is quadratic in t (q̈ linear) and lies within the hull of its
                    // Bernstein coefficients over the step: the nodes' values and, between them,
                    // q̇_{k+1} − h q̈_{k+1}/2 (= q̇_k + h q̈_k/2). Bounding that one too, the velocity
                    // limit holds over the whole path, not only at its nodes (at the nodes alone a
                    // plan at the whole limit passed it by 1 % between them, and the last line,
                    // slowing every joint with the one, threw the slalom's cabin 2.8 m off its
                    // path). q̈ is linear: its nodes bound it. q is cubic and may pass its bound by
                    // a little between nodes: the range margin takes that up.
                    qp.ineq.push_within(&[(iqd(k1, j), 1.0), (iqdd(k1, j), -0.5 * h)], -b.qd_max[j], b.qd_max[j]);
                    if lead {
                        let (c, am, vm) = (b.lead / h, b.qdd_max[j], b.qd_max[j]);
                        qp.ineq.push_within(&[(iqd(k1, j), 1.0), (iqdd(k1, j), b.lead)], -vm, vm);
                        // q̈ + lead·(q̈_{k+1} − q̈_k)/h at the step's end and at its start: |a·q̈_{k+1} +
                        // b·q̈_k| ≤ am, q̈_0 the present's (a constant).
                        let mut within = |a: f64, b: f64| match prev_qdd(j) {
                            Some(i) => qp.ineq.push_within(&[(iqdd(k1, j), a), (i, b)], -am, am),
                            None => qp.ineq.push_within(&[(iqdd(k1, j), a)], -am - b * p.x0.qdd[j], am - b * p.x0.qdd[j]),
                        };
                        within(1.0 + c, -c);
                        within(c, 1.0 - c);
                    }
                }
                // Output i at node k1 as variable w: w − (its linearisation's row) = constant.
                let lift = |eq: &mut Rows, w: usize, i: usize| {
                    let (row, c) = y_row(k1, i);
                    let mut r: Vec<(usize, f64)> = vec![(w, 1.0)];
                    r.extend(row.iter().map(|&(j, x)| (j, -x)));
                    eq.push(&r, c);
                };
                for (m, &i) in in_qp.iter().enumerate() {
                    let w = envelope(k1, m);
                    lift(&mut qp.eq, w, i);
                    qp.ineq.push_within(&[(w, 1.0)], -b.y_max[i], b.y_max[i]);
                }
                for (g, &(i0, lim)) in normed.iter().enumerate() {
                    qp.soc.push(&[], lim);
                    for c in 0..3 {
                        let w = normed_var(k1, g, c);
                        lift(&mut qp.eq, w, i0 + c);
                        qp.soc.push(&[(w, -1.0)], 0.0);
                    }
                }
            }
            if p.terminal_rest {
                for j in 0..N {
                    qp.eq.push(&[(iqd(n, j), 1.0)], 0.0);
                    qp.eq.push(&[(iqdd(n, j), 1.0)], 0.0);
                }
            }
            // A tiny weight on every variable keeps P positive definite (the states' own weights
            // may be zero).
            for z in 0..nz {
                qp.pi.push(z);
                qp.pj.push(z);
                qp.pv.push(1e-9);
            }
            let (n_eq, n_in, n_soc) = (qp.eq.b.len(), qp.ineq.b.len(), qp.soc.b.len() / 4);
            let mut a = qp.eq;
            a.append(qp.ineq);
            a.append(qp.soc);
            let qp = Triplets { nz, n_eq, n_in, n_soc, pi: qp.pi, pj: qp.pj, pv: qp.pv, q: qp.q, ai: a.i, aj: a.j, av: a.v, b: a.b };
            let (qp, d) = qp.scaled();
            let (mut z, it) = ws.solve_qp(qp)?;
            z.iter_mut().zip(&d).for_each(|(x, d)| *x *= d);
            iterations += it;
            let mut missed = false;
            let left_out: Vec<usize> = limited.iter().copied().filter(|i| !watch[*i]).collect();
            for i in left_out {
                for k in 1..=n {
                    let (row, c) = y_row(k, i);
                    let y = c + row.iter().map(|&(j, x)| x * z[j]).sum::<f64>();
                    if y.abs() > p.bounds.y_max[i] {
                        watch[i] = true;
                        missed = true;
                    }
                }
            }
            if !missed {
                break z;
            }
        };
        ws.watch = watch;
        let nodes = (1..=n)
            .map(|k| Node {
                q: JointsN::from_fn(|j, _| z[iq(k, j)]),
                qd: JointsN::from_fn(|j, _| z[iqd(k, j)]),
                qdd: JointsN::from_fn(|j, _| z[iqdd(k, j)]),
            })
            .collect();
        Ok(Plan { nodes, iterations })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cueing::arm::felt;
    use crate::testutil::{models_with_rails, random_joints};
    use nalgebra::Vector6;

    fn nodes(m: &Model, n: usize, seed: u64) -> Vec<Node<6>> {
        let mut rng = crate::rng::XorShift::new(seed);
        let mut r = move |s: f64| s * (2.0 * rng.next_f64() - 1.0);
        random_joints(m, n, seed)
            .into_iter()
            .map(|q| Node { q, qd: Vector6::from_fn(|_, _| r(1.0)), qdd: Vector6::from_fn(|_, _| r(2.0)) })
            .collect()
    }

    #[test]
    fn the_outputs_are_the_felt_motion_and_their_derivatives_are_the_finite_differences() {
        for m in models_with_rails() {
            for x in nodes(&m, 25, 5) {
                let o = output(&m, &x);
                let f = felt(&m, &x.q, &x.qd, &x.qdd);
                for i in 0..3 {
                    assert!((o.y[Y_F + i] - f.f[i]).abs() < 1e-12 && (o.y[Y_W + i] - f.omega[i]).abs() < 1e-12, "{}", m.name);
                }
                // The Euler angles' rates and accelerations: differences along the path.
                let e_at = |t: f64| forward(&m, &(x.q + x.qd * t + x.qdd * (0.5 * t * t))).tool_euler;
                let dt = 1e-4;
                let (em, e0, ep) = (e_at(-dt), e_at(0.0), e_at(dt));
                for i in 0..3 {
                    let rate = crate::euler::wrap(ep[i] - em[i]) / (2.0 * dt);
                    let acc = crate::euler::wrap(ep[i] - e0[i] - crate::euler::wrap(e0[i] - em[i])) / (dt * dt);
                    assert!(
                        (o.y[Y_WB + i] - rate).abs() < 1e-6 * (1.0 + rate.abs()),
                        "{}: Euler rate {i}: {} against {rate}",
                        m.name,
                        o.y[Y_WB + i]
                    );
                    assert!(
                        (o.y[Y_AB + i] - acc).abs() < 1e-3 * (1.0 + acc.abs()),
                        "{}: Euler acceleration {i}: {} against {acc}",
                        m.name,
                        o.y[Y_AB + i]
                    );
                }
                // ∂y/∂q̇ and ∂y/∂q̈ by central differences (y is quadratic in q̇, linear in q̈:
                // exact up to rounding); ∂y/∂q of `linearise` by central differences too.
                let h = 1e-5;
                let lin = linearise(&m, &x);
                for c in 0..6 {
                    for (which, exact) in [(0usize, &lin.dq), (1, &o.dqd), (2, &o.dqdd)] {
                        let at = |s: f64| {
                            let mut xs = x;
                            match which {
                                0 => xs.q[c] += s,
                                1 => xs.qd[c] += s,
                                _ => xs.qdd[c] += s,
                            }
                            output(&m, &xs).y
                        };
                        let (yp, ym) = (at(h), at(-h));
                        for i in 0..NY {
                            // The Euler angles' rates near gimbal lock (|p| near 90°, far outside
                            // any envelope) are too ill-conditioned for differences.
                            if (Y_WB..Y_AB + 3).contains(&i) && o.y[Y_RP + 1].cos().abs() < 0.5 {
                                continue;
                            }
                            let fd = crate::euler::wrap(yp[i] - ym[i]) / (2.0 * h);
                            // ∂y/∂q by central differences at 1e-6 against 1e-5 here (to
                            // 1e-5 of the output's own size).
                            let tol = if which == 0 { 1e-5 * (1.0 + fd.abs() + o.y[i].abs()) } else { 1e-7 * (1.0 + fd.abs()) };
                            assert!((exact[i][c] - fd).abs() < tol, "{}: ∂y{i}/∂x{which}{c}: {} against {fd}", m.name, exact[i][c]);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_second_order_cone_keeps_its_shape_through_the_scaling() {
        // min Σ w_j (z_j − t_j)² subject to |z| ≤ r, the weights 16 times apart (so the
        // scaling divides the cone's rows by different norms unless it keeps them alike). By
        // hand: z_j = w_j t_j / (w_j + λ), λ ≥ 0 where |z| = r (found by bisection).
        let (w, t, r) = ([4.0, 1.0, 0.25], [3.0, -4.0, 12.0], 2.0);
        let z_of = |l: f64| -> [f64; 3] { std::array::from_fn(|j| w[j] * t[j] / (w[j] + l)) };
        let norm = |z: &[f64]| z.iter().map(|x| x * x).sum::<f64>().sqrt();
        let (mut lo, mut hi) = (0.0, 1e9);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if norm(&z_of(mid)) > r {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let want = z_of(0.5 * (lo + hi));
        let t3 = Triplets {
            nz: 3,
            n_eq: 0,
            n_in: 0,
            n_soc: 1,
            pi: vec![0, 1, 2],
            pj: vec![0, 1, 2],
            pv: w.iter().map(|w| 2.0 * w).collect(),
            q: (0..3).map(|j| -2.0 * w[j] * t[j]).collect(),
            // (r, z) in the cone: the first row constant, then s = z.
            ai: vec![1, 2, 3],
            aj: vec![0, 1, 2],
            av: vec![-1.0; 3],
            b: vec![r, 0.0, 0.0, 0.0],
        };
        let copy = Triplets {
            pi: t3.pi.clone(),
            pj: t3.pj.clone(),
            pv: t3.pv.clone(),
            q: t3.q.clone(),
            ai: t3.ai.clone(),
            aj: t3.aj.clone(),
            av: t3.av.clone(),
            b: t3.b.clone(),
            ..t3
        };
        let (plain, _) = Workspace::default().solve_qp(copy).unwrap();
        let (scaled, d) = t3.scaled();
        assert!(d.iter().fold(0.0f64, |a, x| a.max(*x)) > 2.0 * d.iter().fold(f64::INFINITY, |a, x| a.min(*x)), "{d:?}: even");
        let (mut z, _) = Workspace::default().solve_qp(scaled).unwrap();
        z.iter_mut().zip(&d).for_each(|(x, d)| *x *= d);
        // On the cone's surface to the solver's tolerance (|z| = 0.9999 r seen; a cone scaled
        // unevenly is an ellipsoid's: off it by up to a factor of the scales) and, to the
        // QP's relative gap, at the least cost.
        let cost = |z: &[f64]| (0..3).map(|j| w[j] * (z[j] - t[j]).powi(2)).sum::<f64>();
        for got in [&plain, &z] {
            assert!((norm(got) - r).abs() < 1e-3 * r, "{got:?}: |z| = {} against {r}", norm(got));
            assert!((cost(got) - cost(&want)).abs() < 2.0 * TOL * cost(&want), "{got:?} against {want:?}");
        }
    }

    #[test]
    fn the_scaled_qp_has_the_same_solution_and_more_even_norms() {
        // An equality-constrained QP with badly scaled columns and rows (as the MPC's: cost
        // weights of 1/threshold², rows in rad, m/s and m/s²), solved densely through its KKT
        // system as given and as scaled; z = D·z̃ maps one solution onto the other.
        use nalgebra::{DMatrix, DVector};
        let mut rng = crate::rng::XorShift::new(7);
        let (nz, n_eq) = (9, 4);
        let col: Vec<f64> = (0..nz).map(|j| 10f64.powi(j as i32 % 5 - 2)).collect();
        let row: Vec<f64> = (0..n_eq).map(|r| 10f64.powi(2 - r as i32)).collect();
        let mut t = Triplets {
            nz,
            n_eq,
            n_in: 0,
            n_soc: 0,
            pi: Vec::new(),
            pj: Vec::new(),
            pv: Vec::new(),
            q: (0..nz).map(|j| (rng.next_f64() - 0.5) * col[j]).collect(),
            ai: Vec::new(),
            aj: Vec::new(),
            av: Vec::new(),
            b: (0..n_eq).map(|r| (rng.next_f64() - 0.5) * row[r]).collect(),
        };
        // P = LᵀL + I, scaled: positive definite; its upper triangle, the diagonal given twice
        // in halves (duplicates are summed).
        let l = DMatrix::from_fn(nz, nz, |_, _| rng.next_f64() - 0.5);
        let d0 = DMatrix::from_fn(nz, nz, |i, j| if i == j { col[i] } else { 0.0 });
        let p = &d0 * (l.transpose() * &l + DMatrix::identity(nz, nz)) * &d0;
        for j in 0..nz {
            for i in 0..=j {
                let parts = if i == j { 2 } else { 1 };
                for _ in 0..parts {
                    t.pi.push(i);
                    t.pj.push(j);
                    t.pv.push(p[(i, j)] / parts as f64);
                }
            }
        }
        for r in 0..n_eq {
            for j in 0..nz {
                if (r + j) % 3 != 0 {
                    t.ai.push(r);
                    t.aj.push(j);
                    t.av.push((rng.next_f64() - 0.5) * row[r] * col[j]);
                }
            }
        }
        let kkt = |t: &Triplets| -> DVector<f64> {
            let m = nz + n_eq;
            let mut k = DMatrix::zeros(m, m);
            for ((i, j), v) in t.pi.iter().zip(&t.pj).zip(&t.pv) {
                k[(*i, *j)] += v;
                if i != j {
                    k[(*j, *i)] += v;
                }
            }
            for ((r, j), v) in t.ai.iter().zip(&t.aj).zip(&t.av) {
                k[(nz + r, *j)] += v;
                k[(*j, nz + r)] += v;
            }
            let rhs = DVector::from_fn(m, |i, _| if i < nz { -t.q[i] } else { t.b[i - nz] });
            k.lu().solve(&rhs).expect("a regular KKT system").rows(0, nz).into_owned()
        };
        let spread = |t: &Triplets| {
            let mut c = vec![0.0f64; nz];
            for ((i, j), v) in t.pi.iter().zip(&t.pj).zip(&t.pv) {
                c[*i] = c[*i].max(v.abs());
                c[*j] = c[*j].max(v.abs());
            }
            for (j, v) in t.aj.iter().zip(&t.av) {
                c[*j] = c[*j].max(v.abs());
            }
            c.iter().fold(0.0f64, |a, x| a.max(*x)) / c.iter().fold(f64::INFINITY, |a, x| a.min(*x))
        };
        let z = kkt(&t);
        let before = spread(&t);
        let (scaled, d) = t.scaled();
        let zs = kkt(&scaled);
        for j in 0..nz {
            assert!((zs[j] * d[j] - z[j]).abs() <= 1e-9 * z.amax(), "z_{j}: {} against {}", zs[j] * d[j], z[j]);
        }
        let after = spread(&scaled);
        assert!(before > 1e3 && after < 10.0, "columns' ∞-norms spread {before:.3e} before, {after:.3e} after");
    }

    #[test]
    fn the_vestibular_step_is_the_scores_vestibular_filters() {
        // The QP's models over 1 ms steps against the score's filters (Tustin at 1 ms), on a
        // 0.5 Hz and a 2 Hz specific force and angular velocity: the otoliths agree exactly
        // (the same model), the canals over the cueing band (one time constant of three).
        let (oto, canals, dt) = (Otoliths::default(), Canals::default(), 1e-3);
        let v = VestibularStep::new(&oto, &canals, dt);
        for hz in [0.5, 2.0] {
            let sig: Vec<f64> = (0..20_000).map(|k| (2.0 * std::f64::consts::PI * hz * k as f64 * dt).sin()).collect();
            let (mut s, mut prev) = ([0.0; NS], [0.0; 6]);
            let mut ours = (Vec::new(), Vec::new());
            for x in &sig {
                let e = [*x, 0.0, 0.0, *x, 0.0, 0.0];
                s = v.advance(&s, &prev, &e);
                prev = e;
                let p = v.perceived(&s, &e);
                ours.0.push(p[0]);
                ours.1.push(p[3]);
            }
            let want_f = oto.filter(dt).run(&sig);
            let want_w = canals.filter(dt).run(&sig);
            let tail = |a: &[f64], b: &[f64]| a[10_000..].iter().zip(&b[10_000..]).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(tail(&ours.0, &want_f) < 2e-3, "otolith at {hz} Hz: {}", tail(&ours.0, &want_f));
            // The QP's canal leaves out τ_S = 5 ms: a phase lag of ωτ_S, 0.016 rad at 0.5 Hz and
            // 0.063 rad at 2 Hz, is the difference.
            let allowed = 1.2 * 2.0 * std::f64::consts::PI * hz * canals.tau_short + 0.005;
            assert!(tail(&ours.1, &want_w) < allowed, "canal at {hz} Hz: {} (allowed {allowed})", tail(&ours.1, &want_w));
        }
    }

    /// A problem from rest at the neutral joints `q0`, no dead zones.
    fn braking<'a>(
        m: &'a Model,
        q0: JointsN<6>,
        steps: &'a [f64],
        nominal: &'a [Node<6>],
        vehicle: &'a [[f64; 6]],
        w: &'a Weights<6>,
        b: &'a Bounds<6>,
    ) -> Problem<'a, 6> {
        Problem {
            model: m,
            steps,
            x0: Node::rest(q0),
            s0: [0.0; NS],
            nominal,
            vehicle,
            vehicle_perceived: &[],
            neutral: q0,
            weights: w,
            bounds: b,
            terminal_rest: true,
            otoliths: Otoliths::default(),
            canals: Canals::default(),
        }
    }

    #[test]
    fn leaving_far_envelope_outputs_out_changes_the_time_not_the_plan() {
        // Braking hard along real-time iterations: the screened QPs (outputs far from their
        // limits left out, re-solved if one is crossed) against QPs with every output.
        let m = Model::kr500();
        let q0 = crate::cueing::joint_mpc::neutral_joints(&m).unwrap();
        let p = crate::cueing::joint_mpc::JointMpcParams::default();
        let b = crate::cueing::joint_mpc::bounds(&m, &q0, 2.0, 0.9);
        let w = crate::cueing::joint_mpc::weights(&m, &b, &p);
        let n = 13;
        let steps = vec![0.096; n];
        let vehicle: Vec<[f64; 6]> = (0..=n).map(|k| [if k > 2 { -8.0 } else { 0.0 }, 1.5, G, 0.0, 0.0, 0.2]).collect();
        let x0 = Node::rest(q0);
        let (mut screened, mut all) = (Workspace::default(), Workspace::every_output());
        let mut nominal = vec![x0; n];
        let mut left_out = 0;
        for _ in 0..5 {
            let problem = braking(&m, q0, &steps, &nominal, &vehicle, &w, &b);
            let (a, c) = (screened.solve(&problem).unwrap(), all.solve(&problem).unwrap());
            left_out += (Y_V..NY).filter(|i| !screened.watch[*i]).count();
            assert!((Y_V..NY).all(|i| all.watch[i]));
            // The same plan to the QP's tolerances (relative gap 1e-3): accelerations within
            // 0.5 % of their limits (at most 0.3 % seen), joints within 3e-4 rad (1.0e-4 seen
            // with the cabin's speed and acceleration bounded in magnitude, 2.5e-5 without).
            for (x, y) in a.nodes.iter().zip(&c.nodes) {
                let dqdd = (0..6).map(|j| (x.qdd[j] - y.qdd[j]).abs() / b.qdd_max[j]).fold(0.0, f64::max);
                assert!(
                    dqdd < 5e-3 && (x.q - y.q).amax() < 3e-4,
                    "{dqdd:.2e} of a limit, {:.2e} rad: {:?} against {:?}",
                    (x.q - y.q).amax(),
                    x.qdd,
                    y.qdd
                );
            }
            nominal = a.nodes;
        }
        assert!(left_out >= 10, "only {left_out} outputs left out: nothing screened");
        // With every output the QPs along the iterations have one sparsity: Clarabel is set up
        // once; screened, again whenever the outputs in the QP change.
        assert_eq!(all.setups(), 1);
        assert!(screened.setups() >= 2, "{} set-ups screened", screened.setups());
    }

    #[test]
    fn with_a_lead_the_set_points_velocity_and_acceleration_keep_the_limits_too() {
        // Braking hard, the plan at its limits: with a lead of 40 ms the set-point's velocity
        // q̇ + lead·q̈ and acceleration q̈ + lead·q⃛ (at both ends of each step) keep the
        // limits, and so do the nodes' own q̇ and q̈, which have no rows of their own then;
        // without it the plan's own accelerations do, and the set-point's would not.
        let m = Model::kr500();
        let q0 = crate::cueing::joint_mpc::neutral_joints(&m).unwrap();
        let p = crate::cueing::joint_mpc::JointMpcParams::default();
        let n = 21;
        let steps = vec![0.096; n];
        let vehicle: Vec<[f64; 6]> = (0..=n).map(|k| [if k > 2 { -8.0 } else { 0.0 }, 3.0, G, 0.0, 0.0, 0.0]).collect();
        let x0 = Node::rest(q0);
        let nominal = vec![x0; n];
        let lead = 0.04;
        // The set-point's largest velocity and acceleration (40 ms ahead), over the limits, of
        // the plan made with `planned_lead`.
        let worst = |planned_lead: f64| {
            let b = Bounds { lead: planned_lead, ..crate::cueing::joint_mpc::bounds(&m, &q0, 2.0, 0.95) };
            let w = crate::cueing::joint_mpc::weights(&m, &b, &p);
            let plan = solve(&braking(&m, q0, &steps, &nominal, &vehicle, &w, &b)).unwrap();
            let (mut v, mut a, mut own): (f64, f64, f64) = (0.0, 0.0, 0.0);
            let mut prev = x0;
            for (k, x) in plan.nodes.iter().enumerate() {
                let jerk = (x.qdd - prev.qdd) / steps[k];
                for j in 0..6 {
                    v = v.max((x.qd[j] + lead * x.qdd[j]).abs() / b.qd_max[j]);
                    a = a.max((x.qdd[j] + lead * jerk[j]).abs().max((prev.qdd[j] + lead * jerk[j]).abs()) / b.qdd_max[j]);
                    own = own.max((x.qd[j] / b.qd_max[j]).abs().max((x.qdd[j] / b.qdd_max[j]).abs()));
                }
                prev = *x;
            }
            (v, a, own)
        };
        let (v, a, own) = worst(lead);
        assert!(v <= 1.0 + 1e-4 && a <= 1.0 + 1e-4, "set-point at {v:.4} of the velocity, {a:.4} of the acceleration limit");
        assert!(own <= 1.0 + 1e-4 && own > 0.9, "the nodes' own velocity and acceleration at {own:.4} of their limits");
        let (v, a, _) = worst(0.0);
        assert!(v.max(a) > 1.05, "without the lead the set-point stays within ({v:.3}, {a:.3}): the check is idle");
    }

    #[test]
    fn a_plan_keeps_every_bound_and_the_dynamics_and_ends_at_rest() {
        // Braking hard: the vehicle asks for more than the arm gives, so bounds are active.
        // Sequential QPs from rest need the stronger trust region to converge (3; with the MPC's
        // default 0.1 the cabin's acceleration is still 4.8 m/s² against 1.8 after 30 of them):
        // the MPC itself starts each step from its last plan, one QP a step.
        let m = Model::kr500();
        let q0 = crate::cueing::joint_mpc::neutral_joints(&m).unwrap();
        let p = crate::cueing::joint_mpc::JointMpcParams { w_trust: 3.0, ..Default::default() };
        let b = crate::cueing::joint_mpc::bounds(&m, &q0, 2.0, 0.9);
        let w = crate::cueing::joint_mpc::weights(&m, &b, &p);
        let n = 21;
        let steps = vec![0.096; n];
        let vehicle: Vec<[f64; 6]> = (0..=n).map(|k| [if k > 2 { -8.0 } else { 0.0 }, 0.0, G, 0.0, 0.0, 0.0]).collect();
        let x0 = Node::rest(q0);
        let nominal = vec![x0; n];
        let problem = braking(&m, q0, &steps, &nominal, &vehicle, &w, &b);
        // The constraints hold on the outputs as linearised; the outputs themselves once the
        // linearisation is along the plan (iterated, as the MPC re-linearises along its last
        // plan every step).
        let mut plan = solve(&problem).unwrap();
        let check = |plan: &Plan<6>, nominal: &[Node<6>]| {
            let mut worst: f64 = 0.0;
            for (x, xb) in plan.nodes.iter().zip(nominal) {
                let l = linearise(&m, xb);
                // The cabin's acceleration is bounded as a vector (its magnitude).
                let pred: [f64; 3] = std::array::from_fn(|c| {
                    let i = Y_A + c;
                    let mut pred = l.y[i];
                    for j in 0..6 {
                        pred +=
                            l.dq[i][j] * (x.q[j] - xb.q[j]) + l.dqd[i][j] * (x.qd[j] - xb.qd[j]) + l.dqdd[i][j] * (x.qdd[j] - xb.qdd[j]);
                    }
                    pred
                });
                let norm = pred.iter().map(|x| x * x).sum::<f64>().sqrt();
                // Clarabel keeps a constraint to its feasibility tolerance (relative).
                assert!(norm <= b.y_max[Y_A] * (1.0 + TOL), "linearised acceleration {norm}");
                let y = output(&m, x).y;
                worst = worst.max((y[Y_A].powi(2) + y[Y_A + 1].powi(2) + y[Y_A + 2].powi(2)).sqrt());
            }
            worst
        };
        check(&plan, &nominal);
        for _ in 0..6 {
            let next = solve(&Problem { nominal: &plan.nodes, ..problem }).unwrap();
            check(&next, &plan.nodes);
            plan = next;
        }
        let worst = check(&solve(&Problem { nominal: &plan.nodes, ..problem }).unwrap(), &plan.nodes);
        assert!(worst <= b.y_max[Y_A] * 1.01, "cabin acceleration {worst} against {}", b.y_max[Y_A]);
        // Within Clarabel's feasibility tolerance (relative, of the scaled QP: 1e-5 here is
        // 0.0006° or 0.0006°/s, against a range margin of 2°).
        let mut prev = x0;
        for (k, x) in plan.nodes.iter().enumerate() {
            let h = steps[k];
            let want = prev.between(x, h, h);
            assert!((want.q - x.q).amax() < 1e-5 && (want.qd - x.qd).amax() < 1e-5, "node {k}: the dynamics");
            for j in 0..6 {
                let (lo, hi) = (b.q_lo[j], b.q_hi[j]);
                assert!(x.q[j] >= lo - 1e-5 && x.q[j] <= hi + 1e-5, "node {k}: A{} at {} in [{lo}, {hi}]", j + 1, x.q[j]);
                assert!(x.qd[j].abs() <= b.qd_max[j] + 1e-5 && x.qdd[j].abs() <= b.qdd_max[j] + 1e-5, "node {k}: A{}", j + 1);
            }
            prev = *x;
        }
        let last = plan.nodes.last().unwrap();
        assert!(last.qd.amax() < 1e-6 && last.qdd.amax() < 1e-6);
        // It cues: once the vehicle brakes the planned specific force points its way (before
        // that the plan may move the other way to gain room), within the envelope: from the
        // fifth step after the vehicle brakes on (the seventh node; the fifth with the cabin's
        // acceleration bounded per component instead of in magnitude).
        let f: Vec<f64> = plan.nodes.iter().map(|x| output(&m, x).y[Y_F]).collect();
        assert!(f[7..18].iter().all(|fx| *fx < -3.0), "f_x {f:?}");
    }
}
