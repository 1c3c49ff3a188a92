//! regler-rsi: the real-time link to a KUKA controller through the Robot Sensor Interface
//! (RSI) over UDP, and a robot emulator speaking the same protocol.
//!
//! * [`protocol`] — parse `<Rob>` packets, build `<Sen>` replies, allocation-free.
pub mod protocol;
