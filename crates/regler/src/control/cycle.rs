//! What one control cycle takes and gives: [`CycleInput`], and [`CycleOutput`] with its data
//! (set-point, pose, error, the objective's terms) beside a [`CycleStatus`] (fault, which limit
//! shaped each joint, the SNS task scale, out of reach, last line, tilt guard, envelope) — as
//! ruckig's `update()` gives a result beside its output parameters.

use crate::envelope::EnvelopeFlags;
use crate::kinematics::JointsN;
use crate::limits::LimitFlags;
use crate::model::N_JOINTS;
use nalgebra::Vector6;

/// What the controller is given each cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleInput<const N: usize = N_JOINTS> {
    /// Fed-back joint angles (rad): measured in closed loop.
    pub q: JointsN<N>,
    /// Desired pose (x, y, z m; r, p, h rad).
    pub x_desired: Vector6<f64>,
    /// Desired pose rate (m/s, rad/s of the Euler angles); zeros if unknown.
    pub xd_desired: Vector6<f64>,
}

/// Faults the cycle detected (the output is then a braking, safe set-point).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fault {
    /// The desired pose or rate had NaN or ∞.
    DesiredNotFinite,
    /// The fed-back joint angles had NaN or ∞ (the last set-point is used instead; before any
    /// valid one, there is none: no set-point, see [`crate::Controller::cycle`]).
    MeasuredNotFinite,
    /// Before any state: the fed-back joint angles lay more than [`crate::controller::RESET_MARGIN_DEG`] outside
    /// a range (no set-point).
    MeasuredFarOutside,
}

/// What one cycle returns: the data, and beside it what the cycle did ([`CycleStatus`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleOutput<const N: usize = N_JOINTS> {
    /// Next joint set-point (rad), inside every limit.
    pub q_setpoint: JointsN<N>,
    /// Set-point velocity (rad/s).
    pub v_setpoint: JointsN<N>,
    /// Tool pose at the fed-back q.
    pub pose: Vector6<f64>,
    /// Task error e (first m entries).
    pub error: Vector6<f64>,
    /// det(J·Jᵀ) of the task Jacobian at q.
    pub det: f64,
    /// Joint-limit product P at q.
    pub p: f64,
    /// Value of the configured objective at q.
    pub objective: f64,
    /// The desired pose after the envelope (what the controller followed).
    pub x_followed: Vector6<f64>,
    /// What the cycle did.
    pub status: CycleStatus<N>,
}

/// What one cycle did, beside its data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleStatus<const N: usize = N_JOINTS> {
    /// Fault, if any (the set-point then brakes; before any state there is none: see
    /// [`crate::Controller::cycle`]).
    pub fault: Option<Fault>,
    /// Which limit shaped each joint's set-point.
    pub limits: [LimitFlags; N],
    /// Smallest task scale of the SNS levels (1: every level met; 1 for the paper solver).
    pub task_scale: f64,
    /// Some SNS level was out of reach and solved in the least-squares sense.
    pub out_of_reach: bool,
    /// The last-line shaper changed the solver's output (never expected with SNS).
    pub last_line: bool,
    /// Paper solver only: its step would have tilted the cabin to the envelope's bound (set-point
    /// braked to rest), and the SNS step or braking replaced it
    /// ([`crate::controller::TILT_GUARD_MARGIN`], [`crate::controller::TILT_GUARD_RELEASE`]).
    pub tilt_guard: bool,
    /// What the envelope changed in the desired pose.
    pub envelope: EnvelopeFlags,
}

impl<const N: usize> CycleOutput<N> {
    /// No set-point (NaN) and no motion: what a cycle returns with nothing to move from.
    pub(crate) fn hold(fault: Fault) -> CycleOutput<N> {
        let nan = Vector6::from_element(f64::NAN);
        CycleOutput {
            q_setpoint: JointsN::<N>::from_element(f64::NAN),
            v_setpoint: JointsN::<N>::zeros(),
            pose: nan,
            error: nan,
            det: f64::NAN,
            p: f64::NAN,
            objective: f64::NAN,
            x_followed: nan,
            status: CycleStatus {
                fault: Some(fault),
                limits: [LimitFlags::empty(); N],
                task_scale: 0.0,
                out_of_reach: false,
                last_line: false,
                tilt_guard: false,
                envelope: EnvelopeFlags::empty(),
            },
        }
    }
}
