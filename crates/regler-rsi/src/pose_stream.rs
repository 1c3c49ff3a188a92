//! Desired poses from the experiment program: one small UDP datagram per pose.
//!
//! Message (UTF-8 JSON, one object per datagram, at most 1024 bytes):
//! ```json
//! {"seq": 17, "t": 0.068, "pose": [1.74, -0.01, 3.95, 0.0, 0.0, 0.0], "vel": [0, 0, 0, 0, 0, 0]}
//! ```
//! * `seq` — unsigned, strictly increasing; a message with `seq` ≤ the last accepted one is
//!   stale or out of order and is dropped (counted), and so is one more than
//!   [`MAX_SEQ_JUMP`] ahead of it (an absurd number);
//! * `session` — optional: a sender that restarts may send a new value, and its `seq` starts
//!   again;
//! * `t` — the sender's time stamp (s), logged, not trusted for timing;
//! * `pose` — x, y, z (m, robot base frame), r, p, h (rad, ZYX Euler: KUKA C, B, A);
//! * `vel` — optional pose rate (m/s, rad/s), the feed-forward; zeros if absent.
//!
//! Malformed messages or ones with NaN/∞ are dropped and counted. The daemon treats the
//! stream as lost when no message has been accepted for its timeout.
//!
//! **One sender.** The stream belongs to one sender (address and port): the first one
//! accepted, or only the one named ([`SenderRule::Only`], `regler serve --pose-from`).
//! Datagrams from any other sender are refused and counted. The stream passes to another
//! sender, or starts again from any `seq` (a restarted sender), only after
//! [`SENDER_SILENCE`] without an accepted message, or at once when the sender's `session`
//! changes. Each change is printed.

use regler::stream::Step;
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Largest pose datagram accepted (bytes).
pub const MAX_POSE_MESSAGE: usize = 1024;

pub use regler::stream::MAX_SEQ_JUMP;

/// Silence after which the stream may pass to another sender, or start again from any `seq`
/// ([`regler::stream`]'s rule).
pub const SENDER_SILENCE: Duration = Duration::from_millis(regler::stream::RESTART_SILENCE_MS);

/// A `session` value for a sender starting now (ms since the Unix epoch): a restarted sender
/// gets a new one, so the daemon accepts it at once.
pub fn new_session_id() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

/// Which senders the pose port accepts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SenderRule {
    /// The first sender, locked (address and port) until a silence or a new session.
    #[default]
    First,
    /// Only this address (and port, if given).
    Only(IpAddr, Option<u16>),
}

impl SenderRule {
    /// Parse `ADDRESS` or `ADDRESS:PORT`.
    pub fn parse(s: &str) -> Result<SenderRule, String> {
        if let Ok(a) = s.parse::<SocketAddr>() {
            return Ok(SenderRule::Only(a.ip(), Some(a.port())));
        }
        s.parse::<IpAddr>().map(|ip| SenderRule::Only(ip, None)).map_err(|_| format!("{s:?} is not an IP address or ADDRESS:PORT"))
    }
    fn admits(&self, from: SocketAddr) -> bool {
        match *self {
            SenderRule::First => true,
            SenderRule::Only(ip, port) => ip == from.ip() && port.is_none_or(|p| p == from.port()),
        }
    }
}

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
    /// The sender's session (optional): a new value starts the stream again.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session: Option<u64>,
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
    /// Dropped: from another sender than the stream's.
    pub wrong_sender: AtomicU64,
    /// Dropped: `seq` more than [`MAX_SEQ_JUMP`] ahead.
    pub absurd: AtomicU64,
    /// Senders (or sender sessions) the stream was given to.
    pub senders: AtomicU64,
}

/// The stream's owner and its newest message.
#[derive(Debug, Default)]
struct Stream {
    latest: Option<Latest>,
    sender: Option<SocketAddr>,
}

/// What [`PoseInbox::offer`] did with a datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Offer {
    /// Accepted.
    Accepted,
    /// Accepted, and the stream passed to this sender (or started again): print it.
    NewSender {
        /// The sender now.
        to: SocketAddr,
        /// The sender before, if any.
        from: Option<SocketAddr>,
        /// Why: silence (ms) since the last accepted message, or None for a new session.
        silence_ms: Option<u64>,
    },
    /// Malformed, oversized or not finite.
    Invalid,
    /// Another sender than the stream's.
    WrongSender,
    /// `seq` not above the last one.
    Stale,
    /// `seq` more than [`MAX_SEQ_JUMP`] ahead.
    Absurd,
}

/// Shared state between the receiver thread and the control loop.
#[derive(Debug, Default)]
pub struct PoseInbox {
    stream: Mutex<Stream>,
    rule: SenderRule,
    /// Counters.
    pub counters: PoseCounters,
}

impl PoseInbox {
    /// An inbox that accepts senders by `rule`.
    pub fn new(rule: SenderRule) -> PoseInbox {
        PoseInbox { rule, ..PoseInbox::default() }
    }

    /// Offer a datagram from `from`.
    pub fn offer(&self, bytes: &[u8], from: SocketAddr, now: Instant) -> Offer {
        let c = &self.counters;
        if !self.rule.admits(from) {
            c.wrong_sender.fetch_add(1, Ordering::Relaxed);
            return Offer::WrongSender;
        }
        let msg = match parse_pose(bytes) {
            Ok(m) => m,
            Err(_) => {
                c.invalid.fetch_add(1, Ordering::Relaxed);
                return Offer::Invalid;
            }
        };
        let mut g = self.stream.lock().unwrap_or_else(|e| e.into_inner());
        let silence = g.latest.map(|l| now.saturating_duration_since(l.at));
        let quiet = silence.is_none_or(|s| s > SENDER_SILENCE);
        let new_session = g.latest.is_some_and(|l| g.sender == Some(from) && msg.session != l.msg.session);
        let verdict = match (g.sender, g.latest) {
            (Some(s), Some(l)) if s == from => match regler::stream::judge(l.msg.seq, msg.seq, new_session, quiet) {
                Step::Next => Offer::Accepted,
                Step::Restart if new_session => Offer::NewSender { to: from, from: Some(s), silence_ms: None },
                // A restarted sender: its seq starts again after a silence.
                Step::Restart => Offer::NewSender { to: from, from: Some(s), silence_ms: silence.map(|d| d.as_millis() as u64) },
                Step::Absurd => Offer::Absurd,
                Step::Stale => Offer::Stale,
            },
            (Some(_), _) if !quiet => Offer::WrongSender,
            (old, _) => Offer::NewSender { to: from, from: old, silence_ms: silence.map(|d| d.as_millis() as u64) },
        };
        match verdict {
            Offer::Accepted => {}
            Offer::NewSender { .. } => {
                g.sender = Some(from);
                c.senders.fetch_add(1, Ordering::Relaxed);
            }
            Offer::WrongSender => {
                c.wrong_sender.fetch_add(1, Ordering::Relaxed);
                return verdict;
            }
            Offer::Absurd => {
                c.absurd.fetch_add(1, Ordering::Relaxed);
                return verdict;
            }
            Offer::Stale => {
                c.stale.fetch_add(1, Ordering::Relaxed);
                return verdict;
            }
            Offer::Invalid => return verdict,
        }
        g.latest = Some(Latest { msg, at: now });
        c.accepted.fetch_add(1, Ordering::Relaxed);
        verdict
    }
    /// The latest pose if it arrived within `timeout` before `now`.
    pub fn fresh(&self, now: Instant, timeout: Duration) -> Option<PoseMessage> {
        let g = self.stream.lock().unwrap_or_else(|e| e.into_inner());
        g.latest.filter(|l| now.saturating_duration_since(l.at) <= timeout).map(|l| l.msg)
    }
}

/// Receive pose datagrams on `socket` into `inbox` until `stop` is set.
pub fn spawn_receiver(socket: UdpSocket, inbox: Arc<PoseInbox>, stop: Arc<AtomicBool>) -> std::io::Result<std::thread::JoinHandle<()>> {
    socket.set_read_timeout(Some(Duration::from_millis(20)))?;
    std::thread::Builder::new().name("pose-stream".into()).spawn(move || {
        let mut buf = [0u8; MAX_POSE_MESSAGE + 1];
        while !stop.load(Ordering::Relaxed) {
            match socket.recv_from(&mut buf) {
                Ok((n, from)) => match inbox.offer(&buf[..n], from, Instant::now()) {
                    Offer::NewSender { to, from: None, .. } => eprintln!("regler serve: pose stream from {to}"),
                    Offer::NewSender { to, from: Some(old), silence_ms: Some(ms) } if old == to => {
                        eprintln!("regler serve: pose stream from {to} started again after {ms} ms of silence")
                    }
                    Offer::NewSender { to, from: Some(_), silence_ms: None } => {
                        eprintln!("regler serve: pose stream from {to}: a new session")
                    }
                    Offer::NewSender { to, from: Some(old), silence_ms } => {
                        eprintln!("regler serve: pose stream passes from {old} to {to} after {} ms of silence", silence_ms.unwrap_or(0))
                    }
                    Offer::WrongSender => {
                        let n = inbox.counters.wrong_sender.load(Ordering::Relaxed);
                        if n.is_power_of_two() {
                            eprintln!("regler serve: refused a pose datagram from {from}: not the stream's sender ({n} so far)");
                        }
                    }
                    Offer::Absurd => {
                        let n = inbox.counters.absurd.load(Ordering::Relaxed);
                        if n.is_power_of_two() {
                            eprintln!("regler serve: refused a pose datagram from {from}: seq more than {MAX_SEQ_JUMP} ahead ({n} so far)");
                        }
                    }
                    _ => {}
                },
                Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                Err(_) => std::thread::sleep(Duration::from_millis(1)),
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: &str = "127.0.0.1:5000";

    fn m(seq: u64, x: &str) -> String {
        format!("{{\"seq\":{seq},\"t\":0.1,\"pose\":[{x},0,3.9,0,0,0]}}")
    }

    #[test]
    fn accepts_in_order_drops_stale_and_invalid() {
        let inbox = PoseInbox::default();
        let now = Instant::now();
        let a: SocketAddr = A.parse().unwrap();
        assert!(matches!(inbox.offer(m(1, "1.7").as_bytes(), a, now), Offer::NewSender { from: None, .. }));
        assert_eq!(inbox.offer(m(3, "1.8").as_bytes(), a, now), Offer::Accepted);
        assert_eq!(inbox.offer(m(2, "1.9").as_bytes(), a, now), Offer::Stale, "out of order");
        assert_eq!(inbox.offer(m(3, "1.9").as_bytes(), a, now), Offer::Stale, "repeated");
        assert_eq!(inbox.offer(b"{\"seq\":9}", a, now), Offer::Invalid, "no pose");
        assert_eq!(inbox.offer(b"garbage", a, now), Offer::Invalid);
        assert_eq!(inbox.offer(&[b' '; MAX_POSE_MESSAGE + 1], a, now), Offer::Invalid);
        assert!(matches!(parse_pose(b"{\"seq\":5,\"pose\":[1e999,0,0,0,0,0]}"), Err(PoseError::Malformed(_))));
        let c = &inbox.counters;
        assert_eq!((c.accepted.load(Ordering::Relaxed), c.stale.load(Ordering::Relaxed), c.invalid.load(Ordering::Relaxed)), (2, 2, 3));
        assert_eq!(inbox.fresh(now, Duration::from_millis(100)).unwrap().pose[0], 1.8);
        assert!(inbox.fresh(now + Duration::from_millis(101), Duration::from_millis(100)).is_none());
    }

    #[test]
    fn the_stream_belongs_to_its_first_sender_until_a_silence_or_a_new_session() {
        let inbox = PoseInbox::new(SenderRule::First);
        let t0 = Instant::now();
        let ms = |n: u64| t0 + Duration::from_millis(n);
        let a: SocketAddr = A.parse().unwrap();
        let other: SocketAddr = "127.0.0.1:5001".parse().unwrap();
        for k in 1..=10 {
            assert!(matches!(inbox.offer(m(k, "1.7").as_bytes(), a, ms(4 * k)), Offer::Accepted | Offer::NewSender { .. }));
        }
        // Another port with an absurd seq: refused, and the stream goes on.
        assert_eq!(inbox.offer(m(18_000_000_000_000_000_000, "9").as_bytes(), other, ms(41)), Offer::WrongSender);
        assert_eq!(inbox.offer(m(11, "1.7").as_bytes(), a, ms(44)), Offer::Accepted);
        // The sender's own absurd seq is refused too, never obeyed.
        assert_eq!(inbox.offer(m(11 + MAX_SEQ_JUMP + 1, "1.7").as_bytes(), a, ms(45)), Offer::Absurd);
        assert_eq!(inbox.offer(m(12, "1.7").as_bytes(), a, ms(48)), Offer::Accepted);
        // A restarted sender (seq back to 1): stale while the stream is live, accepted after
        // the silence.
        assert_eq!(inbox.offer(m(1, "1.7").as_bytes(), a, ms(100)), Offer::Stale);
        assert!(matches!(inbox.offer(m(1, "1.7").as_bytes(), a, ms(48 + 501)), Offer::NewSender { silence_ms: Some(501), .. }));
        assert_eq!(inbox.offer(m(2, "1.7").as_bytes(), a, ms(552)), Offer::Accepted);
        // A new session field: at once.
        let s = "{\"seq\":1,\"session\":7,\"pose\":[1.7,0,3.9,0,0,0]}";
        assert!(matches!(inbox.offer(s.as_bytes(), a, ms(556)), Offer::NewSender { silence_ms: None, .. }));
        // Another sender after a silence takes the stream over.
        assert_eq!(inbox.offer(m(1, "1.7").as_bytes(), other, ms(600)), Offer::WrongSender);
        assert!(matches!(inbox.offer(m(1, "1.7").as_bytes(), other, ms(1100)), Offer::NewSender { .. }));
        assert_eq!(inbox.offer(m(50, "1.7").as_bytes(), a, ms(1104)), Offer::WrongSender);
        let c = &inbox.counters;
        assert_eq!(
            (c.wrong_sender.load(Ordering::Relaxed), c.absurd.load(Ordering::Relaxed), c.senders.load(Ordering::Relaxed)),
            (3, 1, 4)
        );
    }

    #[test]
    fn a_named_sender_is_the_only_one() {
        let inbox = PoseInbox::new(SenderRule::parse("127.0.0.1:5000").unwrap());
        let now = Instant::now();
        assert_eq!(inbox.offer(m(1, "1.7").as_bytes(), "127.0.0.1:5001".parse().unwrap(), now), Offer::WrongSender);
        assert_eq!(inbox.offer(m(1, "1.7").as_bytes(), "127.0.0.2:5000".parse().unwrap(), now), Offer::WrongSender);
        assert!(matches!(inbox.offer(m(1, "1.7").as_bytes(), A.parse().unwrap(), now), Offer::NewSender { .. }));
        let any_port = PoseInbox::new(SenderRule::parse("127.0.0.1").unwrap());
        assert!(matches!(any_port.offer(m(1, "1.7").as_bytes(), "127.0.0.1:6000".parse().unwrap(), now), Offer::NewSender { .. }));
        assert!(SenderRule::parse("robot").is_err());
    }
}
