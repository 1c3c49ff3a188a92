//! Motion cueing: from a vehicle's motion to cabin poses the controller follows, and how a
//! person would perceive either.
//!
//! * [`arm`] — the cabin's specific force and angular velocity from the arm's joint motion
//! * [`filters`] — transfer functions run at a fixed step (Tustin), and their exact response
//! * [`vestibular`] — otolith and semicircular-canal models (perceived specific force and
//!   angular velocity)
//! * [`vehicle`] — vehicle motion (CSV, built-in scenarios)
//! * [`live`] — which live vehicle samples to take, and the time each stands for
//! * [`washout`] — the classical washout with tilt coordination
//! * [`score`] — perceived-motion error of a cabin motion against the vehicle's
//! * [`tuning`] — the same search for every algorithm, scored on the closed-loop path
//!
//! Frames: the vehicle frame is x forward, y left, z up; the cabin's is the tool frame of the
//! model at the neutral pose (the KR 500's is aligned with the base: x forward, z up). Units
//! m, s, rad; specific force f = a − g (m/s², (0, 0, 9.81) at rest).

pub mod arm;
pub mod bound;
pub mod filters;
pub mod joint_mpc;
pub mod live;
pub mod mpc;
pub mod ocp;
pub mod score;
pub mod tuning;
pub mod vehicle;
pub mod vestibular;
pub mod washout;

/// Standard gravity (m/s²).
pub const G: f64 = 9.81;
