//! regler-rsi: the real-time link to a KUKA controller through the Robot Sensor Interface
//! (RSI) over UDP, and a robot emulator speaking the same protocol.
//!
//! * [`protocol`] — parse `<Rob>` packets, build `<Sen>` replies, allocation-free;
//! * [`daemon`] — the control loop answering the robot's packets;
//! * [`responder`] — the answer to one robot packet, without a socket;
//! * [`session`] — the RSI session lifecycle, IPOC rules and plausibility checks;
//! * [`robot_config`] — the robot-side RSI configuration matching the daemon;
//! * [`pose_stream`] — desired poses from the experiment program (UDP);
//! * [`emulator`] — a robot stand-in for tests and demos;
//! * [`latency`] — a fixed-size latency histogram;
//! * [`realtime`] — SCHED_FIFO and locked memory for the control thread.

pub mod arrival;
pub mod daemon;
pub mod emulator;
pub mod latency;
pub mod pose_stream;
pub mod protocol;
pub mod realtime;
pub mod responder;
pub mod robot_config;
pub mod session;
