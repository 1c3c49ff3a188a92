//! One closed-loop inverse-kinematics (CLIK) cycle per call (SPEC §5).
//!
//! ```text
//! e  = x_d − x(q)                                   (angles wrapped)
//! q̇  = J⁺_λ·(ẋ_d + K·e) + k_g·∇w(q)                  Mode::Paper (gradient not projected)
//! q̇  = J⁺_λ·(ẋ_d + K·e) + (I − J⁺_λ·J)·k_n·∇w(q)     Mode::NullSpace
//! q_next = q_base + Ts·q̇, then limit shaping (see [`crate::limits`])
//! ```
//! Two solvers ([`Solver`]): the paper's (the step above, then [`crate::limits::shape`]
//! clamps it) and the default [`Solver::Sns`], which solves the task rows in priority levels
//! ([`crate::task::Priorities`]: cabin orientation, then position, then heading) with each
//! joint's admissible velocity interval *inside* the solve ([`crate::solver`]): joints that
//! cannot move are replaced by the others, a too-fast wish is scaled along its own direction,
//! an unreachable pose is approached as closely as the ranges allow. Before either solve the
//! desired pose is clamped into the model's cabin envelope and shaped by its rate limits
//! ([`crate::envelope`]). The shaper still runs after the SNS solve as a last line of
//! defence; [`CycleStatus::last_line`] says when it changed anything (it should not).
//!
//! The paper solver's step knows nothing of the cabin's tilt, and on paths through forbidden
//! poses it would turn the cabin upside down. It runs under a tilt guard: a cycle whose
//! set-point, braked to rest at the acceleration limits, would tilt the cabin to within
//! [`TILT_GUARD_MARGIN`] of the envelope's roll or pitch bound takes the SNS step instead (until
//! the paper's step keeps [`TILT_GUARD_RELEASE`] inside), or brakes where even that would pass
//! the bound ([`CycleStatus::tilt_guard`]).
//!
//! `q` is the joint vector fed back to the controller: the robot's measured angles in closed
//! loop; e and J are evaluated there. `q_base` is chosen by [`Integration`]: the last
//! set-point (default) or the fed-back q (the paper's literal form). The shaper works on the
//! sequence of set-points the controller has sent, so the guarantee on range, velocity and
//! acceleration holds for that sequence whatever `q` says.

pub use super::cycle::{CycleInput, CycleOutput, CycleStatus, Fault};
use crate::envelope::{self, EnvelopeFlags, Reference};
use crate::kinematics::{self, Jacobian, JointsN};
use crate::limits::{self, Bounds, JointLimits, LimitFlags, Shaped};
use crate::linalg::Gram;
use crate::model::{Model, N_JOINTS};
use crate::objective::{self, Objective, Terms};
use crate::solver::{self, GradientUse, LevelDamping};
use crate::task::{self, Priorities, Task};
use nalgebra::Vector6;

/// How the joint step is computed from the task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// Task priorities with the joint bounds inside the solve (SNS, task scaling).
    #[default]
    Sns,
    /// The paper's: the unconstrained step J⁺_λ·(ẋ_d + K·e) (+ gradient), then clamped by the
    /// limit shaper. Kept to rerun the paper as it ran, under the tilt guard (module docs).
    Paper,
}

impl Solver {
    /// Name on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Solver::Sns => "sns",
            Solver::Paper => "paper",
        }
    }
}

/// How the objective gradient enters the joint velocity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The paper's mode: k_g·∇w added unprojected, so the arm may leave the path where w
    /// changes (close to a singularity or a limit for ω′).
    Paper,
    /// Gradient projected into the null space of the task: the task is not disturbed.
    NullSpace,
}

/// Which joint vector the step q̇·Ts is added to.
///
/// With an ideal servo both are the same. With a real one they differ: integrating from the
/// measured q turns any steady servo offset δ (actual = command + δ) into a ramp of δ per
/// cycle that only the task feedback can hold back, leaving an error of about δ/(K·Ts) —
/// for δ = 0.5° on A2 that is metres. Integrating from the last set-point while computing e
/// and J at the measured q rejects such an offset, and is the default.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integration {
    /// q_next = q_setpoint,prev + Ts·q̇ (feedback enters through e and J at the measured q).
    #[default]
    Setpoint,
    /// q_next = q_measured + Ts·q̇ (SPEC §5 literally).
    Measured,
}

/// Damping of the least-squares inverse J⁺_λ = Jᵀ(J·Jᵀ + λ²I)⁻¹.
///
/// λ² = λ_max²·(1 − (w/w_0)²) for w = √det(J·Jᵀ) < w_0, and 0 above (Nakamura & Hanafusa):
/// no damping away from singularities, full damping at one.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Damping {
    /// Largest damping λ_max (m or rad, the unit of the task rows).
    pub lambda_max: f64,
    /// Manipulability w_0 below which damping starts (paper solver).
    pub w_threshold: f64,
    /// Smallest singular value σ₀ of a priority level below which the SNS solver damps it:
    /// λ² = λ_max²·(1 − (σ/σ₀)²).
    #[serde(default = "default_sigma_threshold")]
    pub sigma_threshold: f64,
}

/// Default σ₀ of the SNS damping (m or rad per rad): the position level's smallest singular
/// value is 0.14–0.37 on the paper's paths and 0.016 three degrees from the stretched elbow.
pub const DEFAULT_SIGMA_THRESHOLD: f64 = 0.05;

fn default_sigma_threshold() -> f64 {
    DEFAULT_SIGMA_THRESHOLD
}

/// Controller configuration (all SI: s, 1/s, rad).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControllerConfig {
    /// Task rows followed.
    #[serde(default = "Task::five_d")]
    pub task: Task,
    /// How the gradient is used.
    pub mode: Mode,
    /// Objective climbed.
    pub objective: Objective,
    /// Task-space feedback gain K (1/s); the discrete loop needs 0 < K·Ts < 2.
    pub k: f64,
    /// Gradient gain in paper mode (rad/s per unit of ∇w).
    pub k_g: f64,
    /// Gradient gain in null-space mode.
    pub k_n: f64,
    /// Damping of the pseudo-inverse.
    pub damping: Damping,
    /// Cycle time Ts (s): 0.004 for KR C4 RSI, 0.012 for KR C2.
    pub ts: f64,
    /// What the step is added to.
    #[serde(default)]
    pub integration: Integration,
    /// How the step is solved.
    #[serde(default)]
    pub solver: Solver,
    /// Priority levels of the task rows (SNS solver).
    #[serde(default)]
    pub priorities: Priorities,
}

/// Default ω′ sharpness for joint limits, k1 (P is at most 0.25⁴ ≈ 0.0039 on the KR 500 and
/// about 0.001 on the paper's paths, so ω′ ≈ 1 there).
///
/// The defaults (K = 50/s, k_g = 0.1, k1 = 20000, k2 = 20, λ_max = 0.2, w_0 = 0.5) were chosen
/// by a grid search on eq. 10 and eq. 12: they keep every joint off its range on eq. 10 and
/// leave eq. 12 undisturbed (see docs/choices.md, “Tuning”).
pub const DEFAULT_K1: f64 = 20000.0;
/// Default ω′ sharpness for singularities, k2 (D = det(J·Jᵀ) of the 5-D task is 1…6 on the
/// paper's paths and 0 at the stretched elbow or A5 = 0).
pub const DEFAULT_K2: f64 = 20.0;

/// The task feedback gain K (1/s) of a controller whose plant follows its set-points (an ideal
/// or a simulated plant).
pub const DEFAULT_K: f64 = 50.0;

/// The task feedback gain K (1/s) where the plant lags (a real robot, its stand-in, the
/// lagging plant): below the 12 ms lag's stability limit with margin.
pub const DEFAULT_K_LAGGING: f64 = 20.0;

/// The one table of the controller's defaults: the CLI's flags, [`crate::options`] and the
/// Python package take theirs from here.
impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            task: Task::five_d(),
            mode: Mode::Paper,
            objective: Objective::Modified { k1: DEFAULT_K1, k2: DEFAULT_K2 },
            k: DEFAULT_K,
            k_g: 0.1,
            k_n: 1.0,
            damping: Damping { lambda_max: 0.2, w_threshold: 0.5, sigma_threshold: DEFAULT_SIGMA_THRESHOLD },
            ts: 0.004,
            integration: Integration::Setpoint,
            solver: Solver::Sns,
            priorities: Priorities::default(),
        }
    }
}

/// How far outside a range (deg) [`Controller::reset`] still takes a joint, to ease it in:
/// KUKA's home A3 = 90° and ROS-Industrial's start A5 = 90° lie 12° and 32° outside the KR 500
/// simulator's ranges. The daemon's default plausibility margin is the same.
pub const RESET_MARGIN_DEG: f64 = 40.0;

/// Why [`Controller::reset`] refuses a q.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum ResetError {
    /// NaN or ∞.
    #[error("joint {} = {value} is not a finite number", joint + 1)]
    NotFinite {
        /// 0-based.
        joint: usize,
        /// The value.
        value: f64,
    },
    /// Beyond [`RESET_MARGIN_DEG`] outside the range.
    #[error("joint {} = {value} lies more than {RESET_MARGIN_DEG}° (0.4 m for a prismatic joint) outside its range [{lo}, {hi}]", joint + 1)]
    FarOutside {
        /// 0-based.
        joint: usize,
        /// The value.
        value: f64,
        /// The range.
        lo: f64,
        /// The range.
        hi: f64,
    },
}

/// Why a configuration is refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConfigError {
    /// A number that must be finite and positive is not.
    #[error("{0} must be a finite positive number, got {1}")]
    NotPositive(&'static str, f64),
    /// A number that must be finite and non-negative is not.
    #[error("{0} must be a finite number ≥ 0, got {1}")]
    Negative(&'static str, f64),
    /// Discrete stability 0 < K·Ts < 2 violated.
    #[error("K·Ts = {0} must lie in (0, 2) for a stable loop (K = {1} 1/s, Ts = {2} s)")]
    Unstable(f64, f64, f64),
}

impl ControllerConfig {
    /// Check the numbers.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let pos = |n, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { Err(ConfigError::NotPositive(n, v)) };
        let nonneg = |n, v: f64| if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(ConfigError::Negative(n, v)) };
        pos("ts", self.ts)?;
        pos("k", self.k)?;
        nonneg("k_g", self.k_g)?;
        nonneg("k_n", self.k_n)?;
        nonneg("lambda_max", self.damping.lambda_max)?;
        nonneg("w_threshold", self.damping.w_threshold)?;
        nonneg("sigma_threshold", self.damping.sigma_threshold)?;
        if let Some((name, v)) = self.objective.bad_parameter() {
            return Err(ConfigError::NotPositive(name, v));
        }
        let kt = self.k * self.ts;
        if kt >= 2.0 {
            return Err(ConfigError::Unstable(kt, self.k, self.ts));
        }
        Ok(())
    }
}

/// One cycle as every solver starts it ([`Controller::cycle`]).
struct Prepared<const N: usize> {
    /// The state the cycle starts from.
    st: State<N>,
    fault: Option<Fault>,
    desired_ok: bool,
    /// The envelope's rate limiter after this cycle's desired pose.
    reference: Option<Reference>,
    /// The tool pose at the fed-back q.
    pose: Vector6<f64>,
    full_j: Jacobian<N>,
    /// The task's rows of the Jacobian.
    j: Jacobian<N>,
    gram: Gram,
    x_followed: Vector6<f64>,
    xd_followed: Vector6<f64>,
    /// What the envelope changed.
    envelope: EnvelopeFlags,
    no_objective: bool,
    p: f64,
    objective: f64,
    grad: JointsN<N>,
    /// The error of every pose component; `error` its task rows.
    e6: Vector6<f64>,
    error: Vector6<f64>,
    offset: JointsN<N>,
    bounds: Bounds<N>,
}

/// What a solver's cycle gives.
struct Solved<const N: usize> {
    shaped: Shaped<N>,
    limits: [LimitFlags; N],
    task_scale: f64,
    out_of_reach: bool,
    last_line: bool,
    tilt_guard: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct State<const N: usize> {
    q: JointsN<N>,
    v: JointsN<N>,
    /// The envelope's rate-limiter state, set at the first cycle.
    reference: Option<Reference>,
    /// The tilt guard replaced the paper solver's step last cycle.
    tilt_guard: bool,
}

impl<const N: usize> State<N> {
    /// At rest at `q`, no desired-pose reference yet, the tilt guard off.
    fn at_rest(q: JointsN<N>) -> State<N> {
        State { q, v: JointsN::<N>::zeros(), reference: None, tilt_guard: false }
    }
}

/// A controller's running state, for a checkpoint or a copy: the set-point and its velocity
/// of the last cycle, the envelope's reference, the tilt guard and the speed fraction. As
/// plain numbers with [`ControllerState::to_numbers`] (a restored controller continues bit for
/// bit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerState<const N: usize = N_JOINTS> {
    state: Option<State<N>>,
    speed_fraction: f64,
}

/// Why [`ControllerState::from_numbers`] or [`Controller::restore`] refuses a state.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum StateError {
    /// Not the layout [`ControllerState::to_numbers`] writes.
    #[error("a controller state of {joints} joints is {expected} numbers ({what}), got {got}")]
    Layout {
        /// Joints of the controller.
        joints: usize,
        /// Numbers expected.
        expected: usize,
        /// What was wrong.
        what: &'static str,
        /// Numbers given.
        got: usize,
    },
    /// The set-point cannot be started from ([`Controller::reset`]'s rules).
    #[error("the state's set-point: {0}")]
    SetPoint(#[from] ResetError),
    /// A velocity that is not finite or beyond the model's limit.
    #[error("the state's velocity of joint {} = {value} is not finite or beyond its limit {limit}", joint + 1)]
    Velocity {
        /// 0-based.
        joint: usize,
        /// The value.
        value: f64,
        /// The model's limit.
        limit: f64,
    },
}

impl<const N: usize> ControllerState<N> {
    /// The numbers: 2 (none / speed fraction) without a state, else 1 + N (q) + N (v) + 1
    /// (tilt guard 0/1) + 1 (reference given 0/1) + 18 (reference) + 1 (speed fraction).
    pub fn to_numbers(&self) -> Vec<f64> {
        match &self.state {
            None => vec![0.0, self.speed_fraction],
            Some(s) => {
                let mut out = vec![1.0];
                out.extend(s.q.iter().chain(s.v.iter()));
                out.push(s.tilt_guard as u8 as f64);
                out.push(s.reference.is_some() as u8 as f64);
                match &s.reference {
                    Some(r) => out.extend(r.numbers()),
                    None => out.extend([0.0; 18]),
                }
                out.push(self.speed_fraction);
                out
            }
        }
    }

    /// From [`ControllerState::to_numbers`]; checked by [`Controller::restore`].
    pub fn from_numbers(n: &[f64]) -> Result<ControllerState<N>, StateError> {
        let full = 2 * N + 22;
        let bad = |what| StateError::Layout { joints: N, expected: if n.first() == Some(&0.0) { 2 } else { full }, what, got: n.len() };
        let flag = |x: f64| x == 0.0 || x == 1.0;
        match n.first() {
            Some(&0.0) if n.len() == 2 => Ok(ControllerState { state: None, speed_fraction: speed_fraction(n[1]) }),
            Some(&1.0) if n.len() == full => {
                let (tg, has_ref) = (n[1 + 2 * N], n[2 + 2 * N]);
                if !flag(tg) || !flag(has_ref) {
                    return Err(bad("flags 0 or 1"));
                }
                let r = &n[3 + 2 * N..21 + 2 * N];
                let reference = if has_ref == 1.0 { Some(Reference::from_numbers(r).ok_or(bad("a finite reference"))?) } else { None };
                let state = State {
                    q: JointsN::<N>::from_column_slice(&n[1..1 + N]),
                    v: JointsN::<N>::from_column_slice(&n[1 + N..1 + 2 * N]),
                    reference,
                    tilt_guard: tg == 1.0,
                };
                Ok(ControllerState { state: Some(state), speed_fraction: speed_fraction(n[full - 1]) })
            }
            _ => Err(bad("first 0 (no state) or 1")),
        }
    }
}

/// A fraction of the limits as [`Controller::set_speed_fraction`] takes it: clamped to
/// [0.01, 1], full speed if not finite.
pub fn speed_fraction(fraction: f64) -> f64 {
    if fraction.is_finite() {
        fraction.clamp(0.01, 1.0)
    } else {
        1.0
    }
}

/// Tolerance (rad/s) within which the last-line shaper counts as not having changed a step.
pub const LAST_LINE_TOLERANCE: f64 = 1e-9;

/// A CLIK controller: its model, configuration and the last set-point (its only state).
#[derive(Clone, Debug)]
pub struct Controller<const N: usize = N_JOINTS> {
    model: std::sync::Arc<Model<N>>,
    config: ControllerConfig,
    /// An objective of the user's, climbed instead of `config.objective`.
    custom: Option<std::sync::Arc<dyn objective::ObjectiveFn<N>>>,
    limits: JointLimits<N>,
    /// The limits at full speed (the model's and the user's); `limits` is these with the
    /// velocity and acceleration limits scaled by [`Controller::set_speed_fraction`].
    full_limits: JointLimits<N>,
    /// D = W^(−1/2), 1/√wᵢ of the model's step weights ([`Model::inverse_step_weights`]), for
    /// the SNS step's weighted minimum norm; None: all weights 1.
    step_scale: Option<JointsN<N>>,
    state: Option<State<N>>,
    /// Fraction of the velocity and acceleration limits in force (1: full speed).
    speed_fraction: f64,
}

impl<const N: usize> Controller<N> {
    /// A controller for `model`; the first cycle starts at rest at the fed-back q.
    ///
    /// The paper solver runs with the paper's limits: ranges, velocity and acceleration, but no
    /// joint barrier (the stretched-elbow barrier of the KR 500 is not in the paper).
    pub fn new(model: impl Into<std::sync::Arc<Model<N>>>, config: ControllerConfig) -> Result<Controller<N>, ConfigError> {
        config.validate()?;
        let model = model.into();
        let mut limits = JointLimits::of(&model);
        if config.solver == Solver::Paper {
            limits.barrier = [None; N];
        }
        let step_scale = model.inverse_step_weights().map(|w| w.map(f64::sqrt));
        Ok(Controller { model, config, custom: None, limits, full_limits: limits, step_scale, state: None, speed_fraction: 1.0 })
    }

    /// Climb `f` instead of the configuration's objective (gains and mode as configured).
    pub fn set_objective(&mut self, f: std::sync::Arc<dyn objective::ObjectiveFn<N>>) {
        self.custom = Some(f);
    }

    /// Add a joint limit of the user's: the controller's limits become the intersection with
    /// it, never wider than the model's ([`JointLimits::with`]).
    pub fn add_limit(&mut self, limit: crate::limits::Limit) -> Result<(), crate::limits::LimitError> {
        self.full_limits = self.full_limits.with(limit)?;
        self.set_speed_fraction(self.speed_fraction);
        Ok(())
    }

    /// Run at `fraction` (clamped to [0.01, 1]) of every joint's velocity and acceleration
    /// limit, e.g. a slow first approach with a person in the cabin. Raise it while moving;
    /// lower it only at rest (a set-point velocity above a lowered velocity limit is not
    /// braked gently).
    pub fn set_speed_fraction(&mut self, fraction: f64) {
        let f = speed_fraction(fraction);
        self.speed_fraction = f;
        self.limits =
            JointLimits { v_max: self.full_limits.v_max.map(|v| v * f), a_max: self.full_limits.a_max.map(|a| a * f), ..self.full_limits };
    }

    /// The fraction of the velocity and acceleration limits in force.
    pub fn speed_fraction(&self) -> f64 {
        self.speed_fraction
    }

    /// The model the controller runs.
    pub fn model(&self) -> &Model<N> {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The limits the shaper enforces.
    pub fn limits(&self) -> &JointLimits<N> {
        &self.limits
    }

    /// The limits at a speed fraction of 1: the model's, narrowed by [`Controller::add_limit`].
    pub fn full_limits(&self) -> &JointLimits<N> {
        &self.full_limits
    }

    /// The running state, to restore later or in a copy ([`Controller::restore`]).
    pub fn running_state(&self) -> ControllerState<N> {
        ControllerState { state: self.state, speed_fraction: self.speed_fraction }
    }

    /// Continue from a saved running state: the next cycle is the one the saved controller
    /// would have run. Refused, the state left as it was: a set-point [`Controller::reset`]
    /// refuses, or a velocity beyond the model's limit.
    pub fn restore(&mut self, s: &ControllerState<N>) -> Result<(), StateError> {
        if let Some(st) = &s.state {
            self.start_at(&st.q)?;
            for i in 0..N {
                let limit = self.full_limits.v_max[i];
                if !(st.v[i].is_finite() && st.v[i].abs() <= limit * (1.0 + 1e-9)) {
                    return Err(StateError::Velocity { joint: i, value: st.v[i], limit });
                }
            }
        }
        self.state = s.state;
        self.set_speed_fraction(s.speed_fraction);
        Ok(())
    }

    /// Restart at rest at `q` (rad; m for a prismatic joint). Returns which joints start
    /// outside their range (the cycles then ease them in, within the velocity and
    /// acceleration limits, as the daemon does with a robot's start outside a range). Refused,
    /// the state left as it was: a non-finite value, or one further outside a range than
    /// [`RESET_MARGIN_DEG`] (a hundredth of it in metres for a prismatic joint).
    pub fn reset(&mut self, q: JointsN<N>) -> Result<[bool; N], ResetError> {
        let outside = self.start_at(&q)?;
        self.state = Some(State::at_rest(q));
        Ok(outside)
    }

    /// Whether the cycles can start at `q` ([`Controller::reset`]'s rules): which joints lie
    /// outside their range.
    fn start_at(&self, q: &JointsN<N>) -> Result<[bool; N], ResetError> {
        let mut outside = [false; N];
        for (i, o) in outside.iter_mut().enumerate() {
            let x = q[i];
            if !x.is_finite() {
                return Err(ResetError::NotFinite { joint: i, value: x });
            }
            let margin = match self.model.joints[i].kind {
                crate::model::JointKind::Revolute => RESET_MARGIN_DEG.to_radians(),
                crate::model::JointKind::Prismatic => RESET_MARGIN_DEG / 100.0,
            };
            if let Some((lo, hi)) = self.model.joints[i].range {
                if x < lo - margin || x > hi + margin {
                    return Err(ResetError::FarOutside { joint: i, value: x, lo, hi });
                }
                *o = x < lo || x > hi;
            }
        }
        Ok(outside)
    }

    /// The robot held its set-point `q` for `held_cycles` robot cycles (e.g. after replies it
    /// did not apply, HOLDON); `v` is the set-point velocity with which it reached `q`.
    /// Continue from `q` with the velocity its servo can still have, each joint's `v` braked
    /// by its full acceleration limit over the held cycles (to zero at most), instead of from
    /// rest; then clamped to the velocity limits in force.
    /// Braking from there stays inside the ranges wherever it did from `q` with `v`: no joint
    /// is faster, none turns.
    pub fn resume_at(&mut self, q: JointsN<N>, v: JointsN<N>, held_cycles: u64) {
        if self.state.is_none() {
            self.state = Some(State::at_rest(q));
        }
        let dt = self.config.ts * held_cycles as f64;
        // The full acceleration limits, not a reduced speed fraction's: the servo brakes at
        // its own rate, and assuming the slower braking would resume too fast.
        let a_max = self.full_limits.a_max;
        let st = self.state.as_mut().expect("set above");
        let v_max = self.limits.v_max;
        st.q = q;
        st.v = JointsN::<N>::from_fn(|i, _| v[i].signum() * (v[i].abs() - a_max[i] * dt).max(0.0).min(v_max[i]));
    }

    /// Last set-point and its velocity, if any cycle ran.
    pub fn last_setpoint(&self) -> Option<(JointsN<N>, JointsN<N>)> {
        self.state.map(|s| (s.q, s.v))
    }

    /// Brake: one cycle toward rest within the acceleration limits (no kinematics).
    pub fn brake(&mut self, fallback_q: &JointsN<N>) -> Shaped<N> {
        let st = *self.state.get_or_insert(State::at_rest(*fallback_q));
        let s = limits::shape(&self.limits, &st.q, &st.v, &JointsN::<N>::zeros(), self.config.ts);
        // The desired motion restarts from rest where the cabin is when the cycles resume.
        self.state = Some(State { v: s.v, ..State::at_rest(s.q) });
        s
    }

    /// Run one control cycle. Before any state (no [`Controller::reset`], no cycle yet) a
    /// fed-back q that [`Controller::reset`] would refuse has nothing to move from: the output
    /// is no set-point (q NaN, velocity 0) with [`Fault::MeasuredNotFinite`] or
    /// [`Fault::MeasuredFarOutside`], and the state stays unset.
    pub fn cycle(&mut self, input: &CycleInput<N>) -> CycleOutput<N> {
        let st = match self.state {
            Some(s) => s,
            // No valid measurement yet and nothing to move from: no set-point (NaN), a fault;
            // the robot holds where it is. The first valid q starts the cycles at rest there.
            None => match self.start_at(&input.q) {
                Ok(_) => State::at_rest(input.q),
                Err(ResetError::NotFinite { .. }) => return CycleOutput::hold(Fault::MeasuredNotFinite),
                Err(ResetError::FarOutside { .. }) => return CycleOutput::hold(Fault::MeasuredFarOutside),
            },
        };
        self.state = Some(st);
        let c = self.prepare(input, st);
        // One cycle per solver, each from the same prepared cycle.
        let d = match self.config.solver {
            Solver::Sns => self.sns_cycle(&c),
            Solver::Paper => self.paper_cycle(&c),
        };
        let s = d.shaped;
        self.state = Some(State { q: s.q, v: s.v, reference: if c.desired_ok { c.reference } else { None }, tilt_guard: d.tilt_guard });
        CycleOutput {
            q_setpoint: s.q,
            v_setpoint: s.v,
            pose: c.pose,
            error: c.error,
            det: c.gram.det,
            p: c.p,
            objective: c.objective,
            x_followed: c.x_followed,
            status: CycleStatus {
                fault: c.fault,
                limits: d.limits,
                task_scale: d.task_scale,
                out_of_reach: d.out_of_reach,
                last_line: d.last_line,
                tilt_guard: d.tilt_guard,
                envelope: c.envelope,
            },
        }
    }

    /// What every solver's cycle starts from: the fed-back q (or the last set-point where it is
    /// not finite), its kinematics, the desired pose through the envelope, the objective's
    /// gradient, the error and the joint bounds of this cycle.
    fn prepare(&self, input: &CycleInput<N>, st: State<N>) -> Prepared<N> {
        let model: &Model<N> = &self.model;
        let q_ok = input.q.iter().all(|x| x.is_finite());
        let desired_ok = input.x_desired.iter().chain(input.xd_desired.iter()).all(|x| x.is_finite());
        let fault = if !desired_ok {
            Some(Fault::DesiredNotFinite)
        } else if !q_ok {
            Some(Fault::MeasuredNotFinite)
        } else {
            None
        };
        let q = if q_ok { input.q } else { st.q };
        let cfg = &self.config;
        let task = &cfg.task;
        let m = task.dim();
        let frames = kinematics::forward(model, &q);
        let pose = kinematics::tool_pose(&frames);
        let full_j = task::full_jacobian(&frames, task.kind);
        let j = task.rows_of(&full_j);
        let gram = Gram::new(&j, m);

        // Desired pose through the envelope (clamp, then rate limits).
        let mut reference = st.reference;
        let (x_followed, xd_followed, envelope) = if desired_ok {
            let (xc, mut f) = envelope::clamp(&model.cabin, &input.x_desired);
            let r = reference.get_or_insert_with(|| Reference::at_rest(pose));
            let (x, v, limited) = r.step(&model.cabin, &xc, &input.xd_desired, cfg.ts, task.select_mask());
            if limited {
                f |= EnvelopeFlags::RATE;
            }
            (x, v, f)
        } else {
            (pose, Vector6::zeros(), EnvelopeFlags::empty())
        };

        let obj: &dyn objective::ObjectiveFn<N> = match &self.custom {
            Some(f) => &**f,
            None => &cfg.objective,
        };
        let terms = if obj.is_none() {
            None
        } else if obj.needs_det_gradient(gram.det) {
            Some(Terms::from_frames(model, &q, task, &frames, &j, &gram))
        } else {
            Some(Terms::without_det_gradient(model, &q, gram.det))
        };
        let p = terms.map_or_else(|| objective::limit_product(model, &q).0, |t| t.p);
        let (objective, grad) = terms.map_or((0.0, JointsN::<N>::zeros()), |t| obj.evaluate(model, &q, &t));
        // Error of every pose component (angles wrapped); the task's rows are `error`.
        let e6 = if desired_ok { Task::full().error(&x_followed, &pose) } else { Vector6::zeros() };
        let error = task.select(&e6);
        // Set-point velocity offset of the literal closed loop (q_next = q_measured + Ts·q̇).
        let offset = match cfg.integration {
            Integration::Setpoint => JointsN::<N>::zeros(),
            Integration::Measured => (q - st.q) / cfg.ts,
        };
        let bounds = Bounds::new(&self.limits, &st.q, &st.v, cfg.ts);
        Prepared {
            st,
            fault,
            desired_ok,
            reference,
            pose,
            full_j,
            j,
            gram,
            x_followed,
            xd_followed,
            envelope,
            no_objective: obj.is_none(),
            p,
            objective,
            grad,
            e6,
            error,
            offset,
            bounds,
        }
    }

    /// The SNS step: the task rows by priority within this cycle's joint bounds (braking as
    /// hard as they allow on a fault), then the last-line shaper, which should change nothing.
    fn sns_cycle(&self, c: &Prepared<N>) -> Solved<N> {
        let cfg = &self.config;
        let (wish, task_scale, out_of_reach) = match c.fault {
            Some(_) => (c.bounds.brake(), 1.0, false),
            None => self.sns_step(&c.full_j, &self.sns_wish(c), &c.bounds, &c.offset, &c.grad, c.no_objective),
        };
        let shaped = limits::shape_within(&self.limits, &c.bounds, &c.st.q, &c.st.v, &wish, cfg.ts);
        let last_line = (shaped.v - wish).amax() > LAST_LINE_TOLERANCE;
        Solved { limits: bound_flags(&c.bounds, &shaped.v), shaped, task_scale, out_of_reach, last_line, tilt_guard: false }
    }

    /// The paper's step (unconstrained, damped near singularities; on a fault none), shaped
    /// into the limits, under the tilt guard: the step knows nothing of the cabin's tilt.
    /// Where its set-point, braked to rest from there, would tilt the cabin to within
    /// TILT_GUARD_MARGIN of the envelope's bound, the SNS step (orientation first) replaces it,
    /// until the paper's step would again stay TILT_GUARD_RELEASE inside the bound. Where the
    /// SNS step, braked to rest, would tilt the cabin beyond the bound (or, outside it, further
    /// than it is), the cycle brakes: every set-point taken has a braking motion that keeps the
    /// cabin within its bound.
    fn paper_cycle(&self, c: &Prepared<N>) -> Solved<N> {
        let (model, cfg) = (&self.model, &self.config);
        let task = &cfg.task;
        let st = &c.st;
        let wish = match c.fault {
            Some(_) => JointsN::<N>::zeros(),
            None => {
                // The damping λ² of the least-squares inverse, from √det(J·Jᵀ) below w0.
                let w = c.gram.det.sqrt();
                let w0 = cfg.damping.w_threshold;
                let lambda2 = if w < w0 { cfg.damping.lambda_max.powi(2) * (1.0 - (w / w0).powi(2)) } else { 0.0 };
                self.paper_step(&c.j, &c.gram, lambda2, &(task.select(&c.xd_followed) + c.error * cfg.k), &c.grad)
                    .map_or(JointsN::<N>::zeros(), |qdot| qdot + c.offset)
            }
        };
        let mut s = limits::shape_within(&self.limits, &c.bounds, &st.q, &st.v, &wish, cfg.ts);
        let (mut task_scale, mut out_of_reach, mut tilt_guard) = (1.0, false, false);
        let allowed = if st.tilt_guard { -TILT_GUARD_RELEASE } else { -TILT_GUARD_MARGIN };
        if c.fault.is_none() && envelope::stop_tilt_excess(model, &self.limits, &s.q, &s.v) > allowed {
            tilt_guard = true;
            let (v, scale, oor) = self.sns_step(&c.full_j, &self.sns_wish(c), &c.bounds, &c.offset, &c.grad, c.no_objective);
            let sns = limits::shape_within(&self.limits, &c.bounds, &st.q, &st.v, &v, cfg.ts);
            if envelope::stop_tilt_excess(model, &self.limits, &sns.q, &sns.v) <= envelope::tilt_excess(&model.cabin, &c.pose).max(0.0) {
                s = sns;
                task_scale = scale;
                out_of_reach = oor;
            } else {
                s = limits::shape_within(&self.limits, &c.bounds, &st.q, &st.v, &c.bounds.brake(), cfg.ts);
                task_scale = 0.0;
            }
        }
        Solved { limits: s.active, shaped: s, task_scale, out_of_reach, last_line: false, tilt_guard }
    }

    /// The wished rate of every pose component for an SNS step (only the task's rows are used):
    /// the desired rate plus the feedback, capped by the envelope's rate limits.
    fn sns_wish(&self, c: &Prepared<N>) -> Vector6<f64> {
        let cfg = &self.config;
        c.xd_followed + envelope::capped_feedback(&self.model.cabin, &c.e6, cfg.k, cfg.task.select_mask())
    }

    /// The SNS step for the wished pose rate `y_full` (all six components; the task's rows are
    /// used) inside `bounds`, the set-point offset of [`Integration::Measured`] included.
    /// Returns the joint velocity, the smallest level scale and whether a level was out of reach.
    fn sns_step(
        &self,
        full_j: &Jacobian<N>,
        y_full: &Vector6<f64>,
        bounds: &Bounds<N>,
        offset: &JointsN<N>,
        grad: &JointsN<N>,
        no_objective: bool,
    ) -> (JointsN<N>, f64, bool) {
        let cfg = &self.config;
        let (masks, n) = cfg.priorities.levels(&cfg.task);
        // A weighted minimum norm Σ wᵢ·q̇ᵢ² is the plain one in u = D⁻¹·q̇, D = W^(−1/2): the
        // solve runs on J·D with bounds D⁻¹·(lo, hi), and q̇ = D·u. The gradient term stays
        // k·∇ω in joint space.
        let d = self.step_scale;
        let scaled = d.map(|d| kinematics::columns_scaled(full_j, &d));
        let levels = solver::levels_of(&masks[..n], scaled.as_ref().unwrap_or(full_j), y_full);
        let mut b = *bounds;
        for i in 0..N {
            b.lo[i] -= offset[i];
            b.hi[i] -= offset[i];
            if let Some(d) = &d {
                b.lo[i] /= d[i];
                b.hi[i] /= d[i];
            }
        }
        let grad = match &d {
            Some(d) => grad.component_div(d),
            None => *grad,
        };
        let gradient = match cfg.mode {
            _ if no_objective => GradientUse::None,
            Mode::Paper => GradientUse::Unprojected(grad * cfg.k_g),
            Mode::NullSpace => GradientUse::NullSpace(grad * cfg.k_n),
        };
        let damping = LevelDamping { lambda_max: cfg.damping.lambda_max, sigma_threshold: cfg.damping.sigma_threshold };
        let sol = solver::solve(&levels[..n], &b, &damping, gradient);
        let qdot = match &d {
            Some(d) => sol.qdot.component_mul(d),
            None => sol.qdot,
        };
        // The solve is inside the bounds up to rounding (limits::ROUNDING_TOLERANCE): remove
        // that rounding here, so that the shaper sees a step it need not change.
        let v = JointsN::<N>::from_fn(|i, _| (qdot[i] + offset[i]).clamp(bounds.lo[i], bounds.hi[i]));
        (v, sol.min_scale(), sol.out_of_reach())
    }

    /// The paper's unconstrained step J⁺_λ·y + gradient term (None if J·Jᵀ + λ²I has no
    /// Cholesky factor): the plain minimum norm, whatever the model's step weights (weighted,
    /// the unconstrained step on the rail model left eq. 10 by metres).
    fn paper_step(&self, j: &Jacobian<N>, gram: &Gram, lambda2: f64, y: &Vector6<f64>, grad: &JointsN<N>) -> Option<JointsN<N>> {
        let cfg = &self.config;
        let inverse = gram.damped(j, lambda2)?;
        let mut qdot = inverse.apply(y);
        match cfg.mode {
            Mode::Paper => qdot += grad * cfg.k_g,
            Mode::NullSpace => qdot += inverse.null_space() * grad * cfg.k_n,
        }
        Some(qdot)
    }
}

/// Distance (rad) inside the envelope's roll and pitch bounds at which the paper solver's step
/// is replaced by the SNS step ([`CycleStatus::tilt_guard`]).
pub const TILT_GUARD_MARGIN: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// Distance (rad) inside the bounds the paper solver's step must keep to take over again.
pub const TILT_GUARD_RELEASE: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// Per joint, the limit a set-point velocity `v` sits on.
fn bound_flags<const N: usize>(b: &Bounds<N>, v: &JointsN<N>) -> [LimitFlags; N] {
    std::array::from_fn(|i| {
        let tol = 1e-9 * (1.0 + v[i].abs());
        let mut f = LimitFlags::empty();
        if v[i] >= b.hi[i] - tol && b.hi[i] > b.lo[i] + tol {
            f |= b.fhi[i];
        }
        if v[i] <= b.lo[i] + tol && b.hi[i] > b.lo[i] + tol {
            f |= b.flo[i];
        }
        if b.hi[i] <= b.lo[i] + tol {
            f |= b.flo[i] | b.fhi[i];
        }
        f
    })
}
