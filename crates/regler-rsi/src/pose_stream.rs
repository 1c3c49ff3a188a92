//! Desired poses from the experiment program: one small UDP datagram per pose.
//!
//! Message (UTF-8 JSON, one object per datagram, at most 1024 bytes):
//! ```json
//! {"seq": 17, "t": 0.068, "pose": [1.74, -0.01, 3.95, 0.0, 0.0, 0.0], "vel": [0, 0, 0, 0, 0, 0]}
//! ```
//! * `seq` — unsigned, strictly increasing; a message with `seq` ≤ the last accepted one is
//!   stale or out of order and is dropped (counted);
//! * `t` — the sender's time stamp (s), logged, not trusted for timing;
//! * `pose` — x, y, z (m, robot base frame), r, p, h (rad, ZYX Euler: KUKA C, B, A);
//! * `vel` — optional pose rate (m/s, rad/s), the feed-forward; zeros if absent.
//!
//! Malformed messages or ones with NaN/∞ are dropped and counted. The daemon treats the
//! stream as lost when no message has been accepted for its timeout.

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Largest pose datagram accepted (bytes).
pub const MAX_POSE_MESSAGE: usize = 1024;

/// One pose message.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PoseMessage {
    /// Sequence number.
    pub seq: u64,
    /// Sender time stamp (s).
    #[serde(default)]
    pub t: f64,
    /// Desired pose (m, rad).
    pub pose: [f64; 6],
    /// Desired pose rate (m/s, rad/s).
    #[serde(default)]
    pub vel: [f64; 6],
}

/// Why a pose message was dropped.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub enum PoseError {
    /// Not JSON of the documented shape.
    #[error("malformed pose message: {0}")]
    Malformed(String),
    /// NaN or ∞.
    #[error("pose message has a NaN or infinite value")]
    NotFinite,
    /// Too large.
    #[error("pose message larger than {MAX_POSE_MESSAGE} bytes")]
    Oversized,
}

/// Parse and validate one datagram.
pub fn parse_pose(bytes: &[u8]) -> Result<PoseMessage, PoseError> {
    if bytes.len() > MAX_POSE_MESSAGE {
        return Err(PoseError::Oversized);
    }
    let m: PoseMessage = serde_json::from_slice(bytes).map_err(|e| PoseError::Malformed(e.to_string()))?;
    if m.pose.iter().chain(m.vel.iter()).any(|v| !v.is_finite()) || !m.t.is_finite() {
        return Err(PoseError::NotFinite);
    }
    Ok(m)
}

/// The latest accepted pose and when it arrived.
#[derive(Clone, Copy, Debug)]
pub struct Latest {
    /// The message.
    pub msg: PoseMessage,
    /// Local receive time.
    pub at: Instant,
}

/// Counters of the pose stream.
#[derive(Debug, Default)]
pub struct PoseCounters {
    /// Accepted messages.
    pub accepted: AtomicU64,
    /// Dropped: seq not increasing.
    pub stale: AtomicU64,
    /// Dropped: malformed, oversized or not finite.
    pub invalid: AtomicU64,
}

/// Shared state between the receiver thread and the control loop.
#[derive(Debug, Default)]
pub struct PoseInbox {
    latest: Mutex<Option<Latest>>,
    /// Counters.
    pub counters: PoseCounters,
}

impl PoseInbox {
    /// Offer a datagram; returns whether it was accepted.
    pub fn offer(&self, bytes: &[u8], now: Instant) -> bool {
        let msg = match parse_pose(bytes) {
            Ok(m) => m,
            Err(_) => {
                self.counters.invalid.fetch_add(1, Ordering::Relaxed);
                return false;
            }
        };
        let mut g = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(l) = *g {
            if msg.seq <= l.msg.seq {
                self.counters.stale.fetch_add(1, Ordering::Relaxed);
                return false;
            }
        }
        *g = Some(Latest { msg, at: now });
        self.counters.accepted.fetch_add(1, Ordering::Relaxed);
        true
    }
    /// The latest pose if it arrived within `timeout` before `now`.
    pub fn fresh(&self, now: Instant, timeout: Duration) -> Option<PoseMessage> {
        let g = self.latest.lock().unwrap_or_else(|e| e.into_inner());
        g.filter(|l| now.saturating_duration_since(l.at) <= timeout).map(|l| l.msg)
    }
}

/// Receive pose datagrams on `socket` into `inbox` until `stop` is set.
pub fn spawn_receiver(socket: UdpSocket, inbox: Arc<PoseInbox>, stop: Arc<AtomicBool>) -> std::io::Result<std::thread::JoinHandle<()>> {
    socket.set_read_timeout(Some(Duration::from_millis(20)))?;
    std::thread::Builder::new().name("pose-stream".into()).spawn(move || {
        let mut buf = [0u8; MAX_POSE_MESSAGE + 1];
        while !stop.load(Ordering::Relaxed) {
            match socket.recv_from(&mut buf) {
                Ok((n, _)) => {
                    inbox.offer(&buf[..n], Instant::now());
                }
                Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                Err(_) => std::thread::sleep(Duration::from_millis(1)),
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_in_order_drops_stale_and_invalid() {
        let inbox = PoseInbox::default();
        let now = Instant::now();
        let m = |seq: u64, x: &str| format!("{{\"seq\":{seq},\"t\":0.1,\"pose\":[{x},0,3.9,0,0,0]}}");
        assert!(inbox.offer(m(1, "1.7").as_bytes(), now));
        assert!(inbox.offer(m(3, "1.8").as_bytes(), now));
        assert!(!inbox.offer(m(2, "1.9").as_bytes(), now), "out of order");
        assert!(!inbox.offer(m(3, "1.9").as_bytes(), now), "repeated");
        assert!(!inbox.offer(b"{\"seq\":9}", now), "no pose");
        assert!(!inbox.offer(b"garbage", now));
        assert!(!inbox.offer(&[b' '; MAX_POSE_MESSAGE + 1], now));
        assert!(matches!(parse_pose(b"{\"seq\":5,\"pose\":[1e999,0,0,0,0,0]}"), Err(PoseError::Malformed(_))));
        let c = &inbox.counters;
        assert_eq!((c.accepted.load(Ordering::Relaxed), c.stale.load(Ordering::Relaxed), c.invalid.load(Ordering::Relaxed)), (2, 2, 3));
        assert_eq!(inbox.fresh(now, Duration::from_millis(100)).unwrap().pose[0], 1.8);
        assert!(inbox.fresh(now + Duration::from_millis(101), Duration::from_millis(100)).is_none());
    }
}
