//! regler: closed-loop, singularity-aware inverse kinematics for a serial arm used as a motion
//! simulator (default: the 6-axis KUKA KR 500; 7 and 8 joints, a rail among them, too).
//!
//! Pure computation, no I/O in the control path. Units: m, rad, s; poses are
//! (x, y, z, r, p, h) with ZYX Euler angles, all in the robot base frame.
//!
//! * [`model`] — robot data (TOML, KR 500 embedded)
//! * [`kinematics`], [`euler`], [`task`] — FK, Jacobians and their derivatives
//! * [`objective`] — ω1, ω2, P, ω, ω_NK, ω′ with exact gradients
//! * [`limits`] — range / velocity / acceleration shaping
//! * [`controller`] — one CLIK cycle per call
//! * [`options`] — run options by name (the CLI's flags, the Python keyword arguments)
//! * [`ik`] — start configuration on a trajectory's first point
//! * [`trajectory`], [`sim`] — desired motions, plants, closed and open loops
//! * [`stream`] — which numbered message of a sender to take (pose stream, live input)

pub mod controller;
pub mod cueing;
mod dense;
pub mod envelope;
pub mod euler;
pub mod experiments;
pub mod feasibility;
pub mod ik;
pub mod kinematics;
pub mod limits;
pub mod model;
pub mod objective;
pub mod options;
pub mod rng;
pub mod sim;
pub mod solver;
pub mod stream;
pub mod task;
pub mod trajectory;
pub mod urdf;
mod urdf_scan;

#[cfg(test)]
pub(crate) mod testutil;

pub use controller::{Controller, ControllerConfig, CycleInput, CycleOutput, Mode};
pub use model::Model;
pub use objective::Objective;
pub use task::Task;

/// Serialize a fixed-size array of any length as a sequence (serde's own impls stop at 32 and
/// are not generic over the length).
pub(crate) fn serde_array<S: serde::Serializer, T: serde::Serialize, const N: usize>(a: &[T; N], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(a.iter())
}
