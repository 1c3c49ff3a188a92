//! Offline simulation: a plant (the robot's joint servos) and the controller in closed or
//! open loop.

use crate::controller::{Controller, ControllerConfig, CycleInput, CycleStatus};
use crate::envelope::EnvelopeFlags;
use crate::kinematics::{forward, tool_pose, JointsN};
use crate::limits::LimitFlags;
use crate::model::{Model, N_JOINTS};
use crate::trajectory::Trajectory;
use nalgebra::Vector6;
use std::collections::VecDeque;

/// The joint servo model.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PlantKind<const N: usize = N_JOINTS> {
    /// Measured = commanded, at once.
    Ideal,
    /// First-order lag with time constant `tau` (s) behind a dead time of `dead_cycles`
    /// cycles, plus a constant joint `disturbance` (rad) from `disturbance_start` (s) on.
    Lag {
        /// Servo time constant (s).
        tau: f64,
        /// Dead time in cycles.
        dead_cycles: usize,
        /// Joint offset added to the actual angles (rad).
        #[serde(serialize_with = "crate::serde_array")]
        disturbance: [f64; N],
        /// Time the disturbance starts (s).
        disturbance_start: f64,
    },
}

impl<const N: usize> PlantKind<N> {
    /// A KUKA-like servo: 3 cycles dead time, 12 ms lag, no disturbance.
    pub fn kuka_like() -> PlantKind<N> {
        PlantKind::Lag { tau: 0.012, dead_cycles: 3, disturbance: [0.0; N], disturbance_start: 0.0 }
    }
}

/// A simulated robot.
#[derive(Clone, Debug)]
pub struct Plant<const N: usize = N_JOINTS> {
    kind: PlantKind<N>,
    servo: JointsN<N>,
    queue: VecDeque<JointsN<N>>,
    t: f64,
}

impl<const N: usize> Plant<N> {
    /// A plant at rest at `q`.
    pub fn new(kind: PlantKind<N>, q: JointsN<N>) -> Plant<N> {
        let n = match kind {
            PlantKind::Ideal => 0,
            PlantKind::Lag { dead_cycles, .. } => dead_cycles,
        };
        Plant { kind, servo: q, queue: std::iter::repeat_n(q, n).collect(), t: 0.0 }
    }
    /// Actual (= measured) joint angles (rad).
    pub fn measured(&self) -> JointsN<N> {
        match self.kind {
            PlantKind::Ideal => self.servo,
            PlantKind::Lag { disturbance, disturbance_start, .. } => {
                if self.t >= disturbance_start {
                    self.servo + JointsN::<N>::from(disturbance)
                } else {
                    self.servo
                }
            }
        }
    }
    /// Apply a set-point for one cycle of `ts` seconds.
    pub fn step(&mut self, setpoint: &JointsN<N>, ts: f64) {
        self.t += ts;
        match self.kind {
            PlantKind::Ideal => self.servo = *setpoint,
            PlantKind::Lag { tau, .. } => {
                self.queue.push_back(*setpoint);
                let target = self.queue.pop_front().unwrap_or(*setpoint);
                let alpha = if tau > 0.0 { 1.0 - (-ts / tau).exp() } else { 1.0 };
                self.servo += (target - self.servo) * alpha;
            }
        }
    }
}

/// Closed loop (feed back the measured joints) or open loop (feed back own commands).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LoopKind {
    /// Regelung: the controller sees the plant's measured q.
    Closed,
    /// Steuerung: the controller integrates its own set-points and never sees the plant.
    Open,
}

/// One recorded cycle.
#[derive(Clone, Copy, Debug)]
pub struct Sample<const N: usize = N_JOINTS> {
    /// Time (s).
    pub t: f64,
    /// Desired pose.
    pub desired: Vector6<f64>,
    /// Actual tool pose of the plant.
    pub actual: Vector6<f64>,
    /// Actual joints of the plant (rad).
    pub q: JointsN<N>,
    /// Set-point sent (rad).
    pub q_cmd: JointsN<N>,
    /// Set-point velocity (rad/s).
    pub v_cmd: JointsN<N>,
    /// Position error |p_d − p| of the plant (m).
    pub pos_error: f64,
    /// Largest orientation error over the task's angle rows (rad).
    pub ang_error: f64,
    /// ω (eq. 11) at the fed-back q.
    pub omega: f64,
    /// ω′ (eq. 9) at the fed-back q (with the run's k1, k2).
    pub omega_prime: f64,
    /// det(J·Jᵀ) of the task Jacobian.
    pub det: f64,
    /// What the cycle did (the controller's status; for [`follow_joints`] the shaper's flags
    /// and whether it changed the plan).
    pub status: CycleStatus<N>,
}

/// What to simulate.
#[derive(Clone, Debug)]
pub struct SimSpec<const N: usize = N_JOINTS> {
    /// Controller configuration.
    pub controller: ControllerConfig,
    /// Desired trajectory.
    pub trajectory: Trajectory,
    /// Plant.
    pub plant: PlantKind<N>,
    /// Loop kind.
    pub loop_kind: LoopKind,
    /// Duration (s).
    pub duration: f64,
    /// Start joints (rad); `None`: IK on the trajectory's first point.
    pub start: Option<JointsN<N>>,
    /// The robot's true kinematics, if it differs from the controller's model (a wrong link
    /// length or joint offset); the actual cabin pose is computed with it.
    pub plant_model: Option<Model<N>>,
}

impl<const N: usize> SimSpec<N> {
    /// Closed loop on an ideal plant, start by IK, 20 s.
    pub fn new(controller: ControllerConfig, trajectory: Trajectory) -> SimSpec<N> {
        SimSpec {
            controller,
            trajectory,
            plant: PlantKind::Ideal,
            loop_kind: LoopKind::Closed,
            duration: 20.0,
            start: None,
            plant_model: None,
        }
    }
}

/// Margin (rad) within which a joint counts as touching its range limit (0.1°).
pub const CONTACT_MARGIN: f64 = 0.1 * std::f64::consts::PI / 180.0;

/// Aggregates of a run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary<const N: usize = N_JOINTS> {
    /// Number of cycles.
    pub cycles: usize,
    /// Largest position error over the whole run (m).
    pub max_pos_error: f64,
    /// Largest position error after the first second (m). This and the other `_after_1s`
    /// figures are NaN for a run with no cycle after its first second (None in Python's
    /// summary, "—" on the command line).
    pub max_pos_error_after_1s: f64,
    /// RMS position error after the first second (m).
    pub rms_pos_error_after_1s: f64,
    /// Largest orientation error after the first second (rad).
    pub max_ang_error_after_1s: f64,
    /// RMS orientation error after the first second (rad).
    pub rms_ang_error_after_1s: f64,
    /// Largest error of the full pose (x, y, z; r, p, h) after the first second, whatever the
    /// task follows: position (m) and largest angle (rad).
    pub max_full_pos_error_after_1s: f64,
    /// See `max_full_pos_error_after_1s` (rad).
    pub max_full_ang_error_after_1s: f64,
    /// Smallest ω (eq. 11).
    pub min_omega: f64,
    /// Smallest ω′ (eq. 9).
    pub min_omega_prime: f64,
    /// Cycles in which some set-point was within [`CONTACT_MARGIN`] of its range limit, per joint.
    #[serde(serialize_with = "crate::serde_array")]
    pub limit_contacts: [usize; N],
    /// Cycles in which any joint was in contact (as `limit_contacts`, counted once a cycle).
    pub contact_cycles: usize,
    /// Cycles in which the velocity or acceleration bound shaped any joint.
    pub rate_shaped_cycles: usize,
    /// Cycles in which the range/braking bound shaped a joint, per joint.
    #[serde(serialize_with = "crate::serde_array")]
    pub range_shaping: [usize; N],
    /// Cycles in which the velocity or acceleration bound shaped a joint, per joint.
    #[serde(serialize_with = "crate::serde_array")]
    pub rate_shaping: [usize; N],
    /// Smallest distance of any limited revolute joint's set-point to its range limit (rad; a
    /// rail's distance is in m and left out).
    pub min_limit_distance: f64,
    /// Cycles with a fault flag.
    pub faults: usize,
    /// Cycles in which the last-line shaper changed the solver's output (SNS: expected 0).
    pub last_line_interventions: usize,
    /// Paper solver: cycles in which the tilt guard replaced its step by the SNS step.
    pub tilt_guard_cycles: usize,
    /// Cycles in which some SNS level was scaled below 1 (the cabin slowed down).
    pub scaled_cycles: usize,
    /// Cycles in which some SNS level was out of reach (least squares).
    pub out_of_reach_cycles: usize,
    /// Cycles in which the envelope clamped the desired roll/pitch or position.
    pub envelope_clamped: usize,
    /// Cycles in which the envelope's rate limits shaped the desired motion.
    pub rate_limited: usize,
    /// Largest |roll| and |pitch| of the actual cabin (rad).
    pub max_abs_roll_pitch: f64,
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct SimResult<const N: usize = N_JOINTS> {
    /// Start joints used (rad).
    pub start: JointsN<N>,
    /// Every cycle.
    pub samples: Vec<Sample<N>>,
    /// Aggregates.
    pub summary: Summary<N>,
}

/// Why a simulation did not run.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Controller configuration refused.
    #[error("controller configuration: {0}")]
    Config(#[from] crate::controller::ConfigError),
    /// No start configuration.
    #[error("start configuration: {0}")]
    Start(#[from] crate::ik::IkError),
    /// The start joints refused ([`Controller::reset`]).
    #[error("start joints: {0}")]
    Reset(#[from] crate::controller::ResetError),
    /// Duration not positive.
    #[error("duration must be a positive number of seconds, got {0}")]
    Duration(f64),
    /// Stopped on request ([`simulate_until`]).
    #[error("stopped after {cycles} cycles")]
    Stopped {
        /// Cycles run.
        cycles: usize,
    },
    /// Shorter than half a cycle: nothing would run.
    #[error("a duration of {duration} s is less than half a cycle (Ts = {ts} s): no cycle to run")]
    NoCycle {
        /// Requested duration (s).
        duration: f64,
        /// Cycle time (s).
        ts: f64,
    },
    /// More cycles than a run keeps in memory.
    #[error("a duration of {duration} s is {cycles:.3e} cycles at Ts = {ts} s; a run keeps at most {MAX_CYCLES} cycles in memory ({:.1} h at this Ts)", MAX_CYCLES as f64 * ts / 3600.0)]
    TooLong {
        /// Requested duration (s).
        duration: f64,
        /// Cycles it needs.
        cycles: f64,
        /// Cycle time (s).
        ts: f64,
    },
}

/// Most cycles one simulation records (a sample takes 312 bytes: 10⁷ cycles, 11 h at 4 ms,
/// take 3.1 GB).
pub const MAX_CYCLES: usize = 10_000_000;

pub use crate::objective::monitor_gains;

/// Run a simulation.
pub fn simulate<const N: usize>(model: &Model<N>, spec: &SimSpec<N>) -> Result<SimResult<N>, SimError> {
    simulate_until(model, spec, &std::sync::atomic::AtomicBool::new(false))
}

/// [`simulate`], stopped early when `stop` turns true (Ctrl-C in a front end): checked every
/// 256 cycles, the run ends with [`SimError::Stopped`].
pub fn simulate_until<const N: usize>(
    model: &Model<N>,
    spec: &SimSpec<N>,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<SimResult<N>, SimError> {
    if !(spec.duration.is_finite() && spec.duration > 0.0) {
        return Err(SimError::Duration(spec.duration));
    }
    let cfg = spec.controller;
    let cycles = spec.duration / cfg.ts;
    if cycles.is_finite() && cycles > MAX_CYCLES as f64 {
        return Err(SimError::TooLong { duration: spec.duration, cycles, ts: cfg.ts });
    }
    if (spec.duration / cfg.ts).round() < 1.0 {
        return Err(SimError::NoCycle { duration: spec.duration, ts: cfg.ts });
    }
    let mut ctl = Controller::<N>::new(model.clone(), cfg)?;
    let start = match spec.start {
        Some(q) => q,
        None => crate::ik::start_configuration(model, &cfg.task, &spec.trajectory.sample(0.0).0, None)?,
    };
    ctl.reset(start)?;
    let mut plant = Plant::new(spec.plant, start);
    let mut own = start;
    let (k1, k2) = monitor_gains(&cfg.objective);
    let n = (spec.duration / cfg.ts).round() as usize;
    let mut samples = Vec::with_capacity(n);
    let (lo, hi) = model.range_arrays();
    for k in 0..n {
        if k % 256 == 0 && stop.load(std::sync::atomic::Ordering::Relaxed) {
            return Err(SimError::Stopped { cycles: k });
        }
        let t = k as f64 * cfg.ts;
        let (xd, vd) = spec.trajectory.sample(t);
        let measured = plant.measured();
        let fed = match spec.loop_kind {
            LoopKind::Closed => measured,
            LoopKind::Open => own,
        };
        let out = ctl.cycle(&CycleInput { q: fed, x_desired: xd, xd_desired: vd });
        own = out.q_setpoint;
        let actual = match (&spec.plant_model, spec.loop_kind) {
            (Some(true_model), _) => tool_pose(&forward(true_model, &measured)),
            (None, LoopKind::Closed) => out.pose,
            (None, LoopKind::Open) => tool_pose(&forward(model, &measured)),
        };
        let (pos_error, ang_error) = cfg.task.error_norms(&cfg.task.error(&xd, &actual));
        let (omega, omega_prime) = crate::objective::monitors(out.p, out.det, k1, k2);
        samples.push(Sample {
            t,
            desired: xd,
            actual,
            q: measured,
            q_cmd: out.q_setpoint,
            v_cmd: out.v_setpoint,
            pos_error,
            ang_error,
            omega,
            omega_prime,
            det: out.det,
            status: out.status,
        });
        plant.step(&out.q_setpoint, cfg.ts);
    }
    let revolute = std::array::from_fn(|i| model.joints[i].kind == crate::model::JointKind::Revolute);
    let summary = summarize(&samples, &lo, &hi, &revolute);
    Ok(SimResult { start, samples, summary })
}

/// Joint set-points straight to the plant: a cueing that plans the joints themselves (the
/// joint-space MPC) needs no controller to find them, only its limits as the last line. Each
/// cycle the set-point moves toward the next planned joints as fast as
/// [`crate::limits::shape`] allows (the ranges with their barriers, velocity and acceleration
/// limits); the plant follows the set-points. The samples carry what [`simulate`] records:
/// the desired pose is the plan's, the actual the plant's, ω and ω′ at the measured joints
/// (the controller's objective `cfg.objective`, its task `cfg.task`).
pub fn follow_joints<const N: usize>(
    model: &Model<N>,
    cfg: &ControllerConfig,
    plan: &[JointsN<N>],
    plant: PlantKind<N>,
) -> Result<SimResult<N>, SimError> {
    let Some(start) = plan.first().copied() else {
        return Err(SimError::Duration(0.0));
    };
    let limits = crate::limits::JointLimits::of(model);
    let mut plant = Plant::new(plant, start);
    let (mut q_cmd, mut v_cmd) = (start, JointsN::<N>::zeros());
    let (k1, k2) = monitor_gains(&cfg.objective);
    let m = cfg.task.dim();
    let (lo, hi) = model.range_arrays();
    let mut samples = Vec::with_capacity(plan.len());
    for (k, q_plan) in plan.iter().enumerate() {
        let measured = plant.measured();
        // Past the plan's end, its last velocity for one more cycle: asking to stop within one
        // cycle would have the last line brake the arm at the run's end.
        let next = match (plan.get(k + 1), k.checked_sub(1)) {
            (Some(n), _) => *n,
            (None, Some(p)) => q_plan * 2.0 - plan[p],
            (None, None) => *q_plan,
        };
        let wish = (next - q_cmd) / cfg.ts;
        let shaped = crate::limits::shape(&limits, &q_cmd, &v_cmd, &wish, cfg.ts);
        let last_line = (shaped.q - next).amax() > 1e-9;
        (q_cmd, v_cmd) = (shaped.q, shaped.v);
        let desired = tool_pose(&forward(model, q_plan));
        let frames = forward(model, &measured);
        let actual = tool_pose(&frames);
        let det = crate::linalg::gram_det(&cfg.task.jacobian(&frames), m);
        let p = crate::objective::limit_product(model, &measured).0;
        let (pos_error, ang_error) = cfg.task.error_norms(&cfg.task.error(&desired, &actual));
        let (omega, omega_prime) = crate::objective::monitors(p, det, k1, k2);
        samples.push(Sample {
            t: k as f64 * cfg.ts,
            desired,
            actual,
            q: measured,
            q_cmd,
            v_cmd,
            pos_error,
            ang_error,
            omega,
            omega_prime,
            det,
            status: CycleStatus {
                fault: None,
                limits: shaped.active,
                task_scale: 1.0,
                out_of_reach: false,
                last_line,
                tilt_guard: false,
                envelope: EnvelopeFlags::empty(),
            },
        });
        plant.step(&q_cmd, cfg.ts);
    }
    let revolute = std::array::from_fn(|i| model.joints[i].kind == crate::model::JointKind::Revolute);
    let summary = summarize(&samples, &lo, &hi, &revolute);
    Ok(SimResult { start, samples, summary })
}

fn summarize<const N: usize>(samples: &[Sample<N>], lo: &[f64; N], hi: &[f64; N], revolute: &[bool; N]) -> Summary<N> {
    let mut s = Summary {
        cycles: samples.len(),
        max_pos_error: 0.0,
        max_pos_error_after_1s: 0.0,
        rms_pos_error_after_1s: 0.0,
        max_ang_error_after_1s: 0.0,
        rms_ang_error_after_1s: 0.0,
        max_full_pos_error_after_1s: 0.0,
        max_full_ang_error_after_1s: 0.0,
        min_omega: f64::INFINITY,
        min_omega_prime: f64::INFINITY,
        limit_contacts: [0; N],
        contact_cycles: 0,
        rate_shaped_cycles: 0,
        range_shaping: [0; N],
        rate_shaping: [0; N],
        min_limit_distance: f64::INFINITY,
        faults: 0,
        last_line_interventions: 0,
        tilt_guard_cycles: 0,
        scaled_cycles: 0,
        out_of_reach_cycles: 0,
        envelope_clamped: 0,
        rate_limited: 0,
        max_abs_roll_pitch: 0.0,
    };
    let (mut n1, mut sp, mut sa) = (0usize, 0.0, 0.0);
    let full = crate::task::Task::full();
    for x in samples {
        s.max_pos_error = s.max_pos_error.max(x.pos_error);
        if x.t >= 1.0 {
            n1 += 1;
            s.max_pos_error_after_1s = s.max_pos_error_after_1s.max(x.pos_error);
            s.max_ang_error_after_1s = s.max_ang_error_after_1s.max(x.ang_error);
            let (fp, fa) = full.error_norms(&full.error(&x.desired, &x.actual));
            s.max_full_pos_error_after_1s = s.max_full_pos_error_after_1s.max(fp);
            s.max_full_ang_error_after_1s = s.max_full_ang_error_after_1s.max(fa);
            sp += x.pos_error * x.pos_error;
            sa += x.ang_error * x.ang_error;
        }
        s.min_omega = s.min_omega.min(x.omega);
        s.min_omega_prime = s.min_omega_prime.min(x.omega_prime);
        let (mut contact, mut rate) = (false, false);
        for i in 0..N {
            let d = (x.q_cmd[i] - lo[i]).min(hi[i] - x.q_cmd[i]);
            if revolute[i] {
                s.min_limit_distance = s.min_limit_distance.min(d);
            }
            if d < CONTACT_MARGIN {
                s.limit_contacts[i] += 1;
                contact = true;
            }
            if x.status.limits[i].contains(LimitFlags::RANGE) {
                s.range_shaping[i] += 1;
            }
            if x.status.limits[i].intersects(LimitFlags::VELOCITY | LimitFlags::ACCELERATION) {
                s.rate_shaping[i] += 1;
                rate = true;
            }
        }
        s.contact_cycles += contact as usize;
        s.rate_shaped_cycles += rate as usize;
        let st = &x.status;
        if st.fault.is_some() {
            s.faults += 1;
        }
        s.last_line_interventions += st.last_line as usize;
        s.tilt_guard_cycles += st.tilt_guard as usize;
        s.scaled_cycles += (st.task_scale < 1.0) as usize;
        s.out_of_reach_cycles += st.out_of_reach as usize;
        s.envelope_clamped += st.envelope.intersects(EnvelopeFlags::ORIENTATION | EnvelopeFlags::POSITION) as usize;
        s.rate_limited += st.envelope.contains(EnvelopeFlags::RATE) as usize;
        s.max_abs_roll_pitch = s.max_abs_roll_pitch.max(crate::euler::wrap(x.actual[3]).abs()).max(crate::euler::wrap(x.actual[4]).abs());
    }
    if n1 > 0 {
        s.rms_pos_error_after_1s = (sp / n1 as f64).sqrt();
        s.rms_ang_error_after_1s = (sa / n1 as f64).sqrt();
    } else {
        // A run of 1 s or less has nothing after its first second: not 0, unknown.
        for v in [
            &mut s.max_pos_error_after_1s,
            &mut s.rms_pos_error_after_1s,
            &mut s.max_ang_error_after_1s,
            &mut s.rms_ang_error_after_1s,
            &mut s.max_full_pos_error_after_1s,
            &mut s.max_full_ang_error_after_1s,
        ] {
            *v = f64::NAN;
        }
    }
    s
}

impl<const N: usize> Summary<N> {
    /// Joints in contact and their cycles, e.g. "A2 120, A3 7" (empty if none).
    pub fn contacts_per_joint(&self, model: &Model<N>) -> String {
        let parts: Vec<String> = (0..N)
            .filter(|&i| self.limit_contacts[i] > 0)
            .map(|i| format!("{} {}", model.joints[i].name, self.limit_contacts[i]))
            .collect();
        parts.join(", ")
    }
}

/// Largest task gain K (1/s) for which the closed loop around `plant` at cycle `ts` is stable
/// (per task row, with the set-point integration q_next = q_setpoint + Ts·K·e): found by
/// bisection on the scalar loop u ← u + Ts·K·(1 − y), y = the plant's response to u. The ideal
/// plant gives 2/Ts.
pub fn stable_gain_limit<const N: usize>(plant: &PlantKind<N>, ts: f64) -> f64 {
    let decays = |k: f64| {
        let mut p = Plant::new(*plant, JointsN::<N>::zeros());
        let mut u = 0.0;
        let n = 6000;
        let mut late: f64 = 0.0;
        for i in 0..n {
            let y = p.measured()[0];
            u += ts * k * (1.0 - y);
            if !u.is_finite() || u.abs() > 1e6 {
                return false;
            }
            p.step(&JointsN::<N>::repeat(u), ts);
            if i > n - 500 {
                late = late.max((1.0 - y).abs());
            }
        }
        late < 1e-3
    };
    let (mut lo, mut hi) = (0.0, 2.0 / ts);
    if decays(hi * 0.999) {
        return hi;
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if decays(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

#[cfg(test)]
mod stability_tests {
    use super::*;

    #[test]
    fn a_plan_followed_to_its_end_keeps_its_last_velocity_and_the_last_line_out() {
        // A1 at 20°/s (a third of its limit) until the plan ends: the set-points follow it to the
        // last sample, which keeps the plan's velocity (asking to stop within one cycle there
        // would have the last line brake it).
        let m = Model::kr500();
        let cfg = ControllerConfig::default();
        let q0 = JointsN::<6>::from_row_slice(&[0.0, -90f64.to_radians(), 60f64.to_radians(), 0.0, 0.0, 0.0]);
        let v = 20f64.to_radians();
        // From rest at half the acceleration limit (50°/s²) to 20°/s in 0.4 s, then on.
        let a = 50f64.to_radians();
        let at = |t: f64| if t < v / a { 0.5 * a * t * t } else { v * t - 0.5 * v * v / a };
        let plan: Vec<JointsN<6>> =
            (0..500).map(|k| q0 + JointsN::<6>::from_row_slice(&[at(k as f64 * cfg.ts), 0.0, 0.0, 0.0, 0.0, 0.0])).collect();
        let r = follow_joints(&m, &cfg, &plan, PlantKind::Ideal).unwrap();
        let last = r.samples.last().unwrap();
        assert!((last.v_cmd[0] - v).abs() < 1e-9, "{} °/s", last.v_cmd[0].to_degrees());
        assert_eq!(r.summary.last_line_interventions, 0);
    }

    #[test]
    fn a_run_too_long_for_memory_is_refused_before_allocating() {
        let m = Model::kr500();
        let spec = SimSpec { duration: 1e12, ..SimSpec::new(ControllerConfig::default(), Trajectory::eq12()) };
        match simulate(&m, &spec) {
            Err(e @ SimError::TooLong { .. }) => assert!(e.to_string().contains("2.500e14 cycles"), "{e}"),
            other => panic!("{:?}", other.map(|r| r.summary.cycles)),
        }
    }

    #[test]
    fn a_run_of_no_cycle_is_refused_and_a_short_one_has_nothing_after_its_first_second() {
        let m = Model::kr500();
        let spec = SimSpec { duration: 1e-9, ..SimSpec::new(ControllerConfig::default(), Trajectory::eq12()) };
        assert!(matches!(simulate(&m, &spec), Err(SimError::NoCycle { .. })));
        let spec = SimSpec { duration: 0.5, ..spec };
        let s = simulate(&m, &spec).unwrap().summary;
        assert_eq!(s.cycles, 125);
        assert!(s.max_pos_error_after_1s.is_nan() && s.rms_pos_error_after_1s.is_nan() && s.max_full_ang_error_after_1s.is_nan());
        assert!(s.min_omega.is_finite() && s.max_pos_error.is_finite());
        let spec = SimSpec { duration: 1.5, ..spec };
        let s = simulate(&m, &spec).unwrap().summary;
        assert!(s.max_pos_error_after_1s.is_finite() && s.rms_pos_error_after_1s.is_finite());
    }

    #[test]
    fn lag_plant_gain_limit() {
        // Ideal plant: the discrete integrator is stable for K·Ts < 2.
        assert!((stable_gain_limit(&PlantKind::<6>::Ideal, 0.004) - 500.0).abs() < 1.0);
        // 12 ms lag + 3 cycles dead time at 4 ms: the limit lies between 2·20 and 2·50, so the
        // gain margin of 2 holds at K = 20 and fails at K = 50.
        let k = stable_gain_limit(&PlantKind::<6>::kuka_like(), 0.004);
        assert!(k > 40.0 && k < 100.0, "{k}");
        // A longer dead time lowers it.
        let slow = PlantKind::Lag { tau: 0.012, dead_cycles: 6, disturbance: [0.0; 6], disturbance_start: 0.0 };
        assert!(stable_gain_limit(&slow, 0.004) < k);
    }
}
