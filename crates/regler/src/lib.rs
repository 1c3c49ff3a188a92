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

// By role: the model (data and its files), kinematics, the control cycle and its parts,
// offline work (simulation, start poses, feasibility, the paper's experiments), motion
// cueing; the dense linear algebra they share. Each module is also reachable at the top
// level (`regler::controller`, `regler::urdf`, …), as it always was.
pub mod kinematics;
pub mod model;
/// The control cycle and its parts: task, objectives, solver, limits, envelope, controller.
pub mod control {
    pub mod controller;
    pub mod cycle;
    pub mod envelope;
    pub mod limits;
    pub mod objective;
    pub mod solver;
    pub mod task;
}
/// Offline work: desired trajectories, simulation, start configurations, feasibility, the
/// paper's experiments.
pub mod offline {
    pub mod experiments;
    pub mod feasibility;
    pub mod ik;
    pub mod sim;
    pub mod trajectory;
}
pub mod cueing;
pub mod linalg;
pub mod options;
pub mod rng;
pub mod stream;

pub use control::{controller, envelope, limits, objective, solver, task};
pub use kinematics::euler;
pub use model::urdf;
pub use offline::{experiments, feasibility, ik, sim, trajectory};

#[cfg(test)]
pub(crate) mod testutil;

pub use controller::{Controller, ControllerConfig, CycleInput, CycleOutput, CycleStatus, Mode};
pub use model::Model;
pub use objective::Objective;
pub use task::Task;

/// Serialize a fixed-size array of any length as a sequence (serde's own impls stop at 32 and
/// are not generic over the length).
pub(crate) fn serde_array<S: serde::Serializer, T: serde::Serialize, const N: usize>(a: &[T; N], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(a.iter())
}
