//! The control daemon: answers every RSI packet of the robot with one controller cycle.
//!
//! Per packet: receive → check the sender → parse (allocation-free) → reject stale IPOCs →
//! measured axes → one CLIK cycle toward the latest desired pose (or a braking cycle when
//! the pose stream is lost) → correction → reply echoing the IPOC → log record handed to a
//! writer thread without blocking. Nothing in this path allocates.

use crate::latency::{Histogram, Percentiles};
use crate::pose_stream::{self, PoseInbox};
use crate::protocol::{self, CorrectionMode, ParseError, Parsed, ProtocolConfig, ReplyBuffer};
use nalgebra::Vector6;
use regler::controller::{ControllerConfig, CycleInput};
use regler::kinematics::Joints;
use regler::trajectory::Trajectory;
use regler::{Controller, Model};
use std::io::Write;
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Where desired poses come from.
#[derive(Clone, Debug)]
pub enum PoseSource {
    /// UDP pose messages ([`crate::pose_stream`]) on this address.
    Udp(SocketAddr),
    /// A trajectory played back on the robot's clock (t from the IPOC).
    Playback(Trajectory),
}

/// Daemon configuration.
#[derive(Clone, Debug)]
pub struct DaemonConfig {
    /// Address the RSI socket binds (the robot sends here).
    pub bind: SocketAddr,
    /// Only packets from this address are accepted; `None`: the first sender is locked in.
    pub robot: Option<IpAddr>,
    /// Names and correction mode.
    pub protocol: ProtocolConfig,
    /// The robot.
    pub model: Model,
    /// The controller.
    pub controller: ControllerConfig,
    /// Desired poses.
    pub poses: PoseSource,
    /// The pose stream counts as lost after this long without an accepted message.
    pub stream_timeout: Duration,
    /// Seconds per IPOC unit: 0.001 on KR C4 (IPOC in ms), the cycle time on KR C2.
    pub ipoc_seconds: f64,
    /// Per-cycle CSV log.
    pub log: Option<PathBuf>,
    /// Stop after this long without a robot packet once the robot has started (None: never).
    pub idle_stop: Option<Duration>,
    /// Run the control thread under SCHED_FIFO with this priority and lock memory.
    pub rt_priority: Option<i32>,
}

/// Counters and latency of a run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DaemonReport {
    /// Robot packets answered.
    pub replies: u64,
    /// Short/empty frames ignored.
    pub ignored_short: u64,
    /// Datagrams from another address than the robot's.
    pub rejected_address: u64,
    /// Datagrams rejected by the parser, per reason.
    pub rejected_parse: Vec<(String, u64)>,
    /// Packets whose IPOC was not newer than the last one (dropped, no reply).
    pub stale_ipoc: u64,
    /// Gaps seen: an IPOC skipped a cycle or the robot's Delay counter rose (the robot held
    /// its set-point; the controller restarts from rest there).
    pub gaps: u64,
    /// Receive errors survived (the loop goes on).
    pub receive_errors: u64,
    /// Cycles run as braking because no fresh desired pose was there.
    pub braking_cycles: u64,
    /// Controller faults flagged (NaN/∞ input).
    pub controller_faults: u64,
    /// Log records dropped because the writer fell behind.
    pub log_dropped: u64,
    /// Pose messages accepted / stale / invalid.
    pub poses_accepted: u64,
    /// Pose messages dropped as stale or out of order.
    pub poses_stale: u64,
    /// Pose messages dropped as invalid.
    pub poses_invalid: u64,
    /// Receive-to-reply latency.
    pub latency: Percentiles,
    /// Robot address served.
    pub robot: Option<String>,
}

/// The daemon could not run.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// Socket trouble.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// OS error.
        source: std::io::Error,
    },
    /// Configuration refused.
    #[error("controller configuration: {0}")]
    Config(#[from] regler::controller::ConfigError),
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> DaemonError {
    let what = what.into();
    move |source| DaemonError::Io { what, source }
}

/// One cycle's log record (all angles deg).
#[derive(Clone, Copy, Debug)]
struct Record {
    ipoc: u64,
    t: f64,
    latency_us: f64,
    measured: [f64; 6],
    setpoint: [f64; 6],
    correction: [f64; 6],
    desired: [f64; 6],
    braking: bool,
}

/// Column header of the daemon log.
pub const LOG_HEADER: &str = "ipoc,t_s,latency_us,aipos1_deg,aipos2_deg,aipos3_deg,aipos4_deg,aipos5_deg,aipos6_deg,\
set1_deg,set2_deg,set3_deg,set4_deg,set5_deg,set6_deg,ak1_deg,ak2_deg,ak3_deg,ak4_deg,ak5_deg,ak6_deg,\
x_m,y_m,z_m,r_rad,p_rad,h_rad,braking";

fn spawn_logger(path: PathBuf) -> Result<(SyncSender<Record>, std::thread::JoinHandle<std::io::Result<()>>), DaemonError> {
    let file = std::fs::File::create(&path).map_err(io(format!("{}: cannot create log", path.display())))?;
    let (tx, rx) = sync_channel::<Record>(16384);
    let h = std::thread::Builder::new()
        .name("rsi-log".into())
        .spawn(move || {
            let mut w = std::io::BufWriter::new(file);
            writeln!(w, "{LOG_HEADER}")?;
            for r in rx {
                write!(w, "{},{:.4},{:.1}", r.ipoc, r.t, r.latency_us)?;
                for v in r.measured.iter().chain(&r.setpoint).chain(&r.correction) {
                    write!(w, ",{v:.5}")?;
                }
                for v in r.desired {
                    write!(w, ",{v:.6}")?;
                }
                writeln!(w, ",{}", r.braking as u8)?;
            }
            w.flush()
        })
        .map_err(io("cannot start the log thread"))?;
    Ok((tx, h))
}

/// Log a rejected datagram to stderr: the 1st, 10th, 100th, … of each kind, so that a flood
/// cannot slow the loop down.
fn log_rejection(from: &SocketAddr, why: &dyn std::fmt::Display, count: u64) {
    let mut c = count;
    while c % 10 == 0 && c > 1 {
        c /= 10;
    }
    if c == 1 {
        eprintln!("regler serve: dropped a datagram from {from}: {why} ({count} so far)");
    }
}

fn to_deg(q: &Joints) -> [f64; 6] {
    std::array::from_fn(|i| q[i].to_degrees())
}

/// Run the daemon until `stop` is set (or the robot went quiet for `idle_stop`).
pub fn run(cfg: &DaemonConfig, stop: Arc<AtomicBool>) -> Result<DaemonReport, DaemonError> {
    let sock = UdpSocket::bind(cfg.bind).map_err(io(format!("cannot bind the RSI port {}", cfg.bind)))?;
    run_on(sock, cfg, stop)
}

/// Run on an already bound socket.
pub fn run_on(sock: UdpSocket, cfg: &DaemonConfig, stop: Arc<AtomicBool>) -> Result<DaemonReport, DaemonError> {
    sock.set_read_timeout(Some(Duration::from_millis(20))).map_err(io("socket timeout"))?;
    if let Some(prio) = cfg.rt_priority {
        match crate::realtime::make_realtime(prio) {
            Ok(msg) => eprintln!("regler serve: control thread {msg}"),
            Err(e) => eprintln!("regler serve: warning: {e}; running without real-time scheduling"),
        }
    }
    let mut ctl = Controller::new(&cfg.model, cfg.controller)?;
    let inbox = Arc::new(PoseInbox::default());
    let receiver = match &cfg.poses {
        PoseSource::Udp(addr) => {
            let s = UdpSocket::bind(addr).map_err(io(format!("cannot bind the pose port {addr}")))?;
            Some(pose_stream::spawn_receiver(s, inbox.clone(), stop.clone()).map_err(io("cannot start the pose receiver"))?)
        }
        PoseSource::Playback(_) => None,
    };
    let logger = match &cfg.log {
        Some(p) => Some(spawn_logger(p.clone())?),
        None => None,
    };
    let mut hist = Histogram::default();
    let mut buf = [0u8; protocol::MAX_PACKET + 1];
    let mut reply = ReplyBuffer::default();
    let mut robot = cfg.robot;
    let mut rejected = [0u64; ParseError::COUNT];
    let (mut replies, mut short, mut wrong_addr, mut stale, mut braking, mut faults, mut log_dropped) =
        (0u64, 0u64, 0u64, 0u64, 0u64, 0u64, 0u64);
    let mut start: Option<(u64, Joints)> = None;
    let mut last_ipoc: Option<u64> = None;
    let mut last_delay: Option<u64> = None;
    let mut gaps = 0u64;
    let mut recv_errors = 0u64;
    // IPOC units per control cycle (4 on KR C4, 1 on KR C2).
    let step = (cfg.controller.ts / cfg.ipoc_seconds).round().max(1.0) as u64;
    let mut prev_set = Joints::zeros();
    let mut last_packet = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let (n, from) = match sock.recv_from(&mut buf) {
            Ok(x) => x,
            Err(e)
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted) =>
            {
                if let (Some(idle), Some(_)) = (cfg.idle_stop, start) {
                    if last_packet.elapsed() > idle {
                        break;
                    }
                }
                continue;
            }
            Err(e) => {
                // E.g. an ICMP error surfacing on the socket: never a reason to stop serving.
                recv_errors += 1;
                log_rejection(&cfg.bind, &format_args!("receive error: {e}"), recv_errors);
                std::thread::sleep(Duration::from_millis(1));
                continue;
            }
        };
        let t_recv = Instant::now();
        match robot {
            Some(ip) if ip != from.ip() => {
                wrong_addr += 1;
                log_rejection(&from, &"sender is not the robot", wrong_addr);
                continue;
            }
            _ => {}
        }
        let p = match protocol::parse(&buf[..n], &cfg.protocol) {
            Ok(Parsed::Packet(p)) => p,
            Ok(Parsed::Ignored) => {
                short += 1;
                continue;
            }
            Err(e) => {
                let n = &mut rejected[e.index()];
                *n += 1;
                log_rejection(&from, &e, *n);
                continue;
            }
        };
        if last_ipoc.is_some_and(|l| p.ipoc <= l) {
            stale += 1;
            log_rejection(&from, &"IPOC not newer than the last one", stale);
            continue;
        }
        robot.get_or_insert(from.ip());
        let skipped = last_ipoc.is_some_and(|l| p.ipoc > l + step);
        let delayed = matches!((p.delay, last_delay), (Some(d), Some(l)) if d > l);
        if skipped || delayed {
            gaps += 1;
            ctl.hold();
        }
        last_delay = p.delay;
        last_ipoc = Some(p.ipoc);
        last_packet = t_recv;
        let aipos = p.aipos.expect("parser guarantees AIPos");
        let q_meas = Joints::from_fn(|i, _| aipos[i].to_radians());
        let (ipoc0, q0) = *start.get_or_insert_with(|| {
            let s = p.aspos.unwrap_or(aipos);
            let q0 = Joints::from_fn(|i, _| s[i].to_radians());
            ctl.reset(q0);
            prev_set = q0;
            (p.ipoc, q0)
        });
        let t = (p.ipoc - ipoc0) as f64 * cfg.ipoc_seconds;
        let desired = match &cfg.poses {
            PoseSource::Playback(tr) => Some(tr.sample(t)),
            PoseSource::Udp(_) => inbox.fresh(t_recv, cfg.stream_timeout).map(|m| (Vector6::from(m.pose), Vector6::from(m.vel))),
        };
        let (set, is_braking) = match desired {
            Some((x, v)) => {
                let out = ctl.cycle(&cfg.model, &CycleInput { q: q_meas, x_desired: x, xd_desired: v });
                if out.fault.is_some() {
                    faults += 1;
                }
                (out.q_setpoint, false)
            }
            None => {
                braking += 1;
                (ctl.brake(&q_meas).q, true)
            }
        };
        let ak_rad = match cfg.protocol.mode {
            CorrectionMode::Absolute => set - q0,
            CorrectionMode::Relative => set - prev_set,
        };
        prev_set = set;
        let ak = to_deg(&ak_rad);
        if protocol::build_reply(&mut reply, &cfg.protocol, &ak, p.ipoc).is_ok() {
            // A failed send is not retried: the next packet comes within one cycle.
            if sock.send_to(reply.as_bytes(), from).is_ok() {
                replies += 1;
            }
        }
        let lat = t_recv.elapsed();
        hist.record(lat.as_nanos() as u64);
        if let Some((tx, _)) = &logger {
            let d = desired.map(|(x, _)| std::array::from_fn(|i| x[i])).unwrap_or([f64::NAN; 6]);
            let rec = Record {
                ipoc: p.ipoc,
                t,
                latency_us: lat.as_secs_f64() * 1e6,
                measured: aipos,
                setpoint: to_deg(&set),
                correction: ak,
                desired: d,
                braking: is_braking,
            };
            if let Err(TrySendError::Full(_)) = tx.try_send(rec) {
                log_dropped += 1;
            }
        }
    }
    stop.store(true, Ordering::Relaxed);
    if let Some(h) = receiver {
        let _ = h.join();
    }
    if let Some((tx, h)) = logger {
        drop(tx);
        match h.join() {
            Ok(r) => r.map_err(io("writing the log"))?,
            Err(_) => return Err(DaemonError::Io { what: "log thread".into(), source: std::io::Error::other("panicked") }),
        }
    }
    let names = [
        "oversized",
        "not_utf8",
        "malformed",
        "truncated",
        "wrong_root",
        "missing_ipoc",
        "bad_ipoc",
        "missing_axes",
        "bad_number",
        "not_finite",
        "missing_attribute",
    ];
    let c = &inbox.counters;
    Ok(DaemonReport {
        replies,
        ignored_short: short,
        rejected_address: wrong_addr,
        rejected_parse: names.iter().zip(rejected).filter(|(_, n)| *n > 0).map(|(s, n)| (s.to_string(), n)).collect(),
        stale_ipoc: stale,
        gaps,
        receive_errors: recv_errors,
        braking_cycles: braking,
        controller_faults: faults,
        log_dropped,
        poses_accepted: c.accepted.load(Ordering::Relaxed),
        poses_stale: c.stale.load(Ordering::Relaxed),
        poses_invalid: c.invalid.load(Ordering::Relaxed),
        latency: hist.percentiles(),
        robot: robot.map(|r| r.to_string()),
    })
}

impl DaemonReport {
    /// Total parser rejections.
    pub fn total_rejected(&self) -> u64 {
        self.rejected_parse.iter().map(|(_, n)| n).sum()
    }
}
