//! The control daemon: answers the robot's RSI packets, at most one controller cycle per
//! robot cycle.
//!
//! Per packet: receive → check the sender (robot address, session lock) → parse
//! (allocation-free) → the session machine ([`crate::session`]) decides: a new session (reset
//! at the reference, zero correction), a cycle, a braking cycle (implausible measurement, or
//! the session is stopping), a hold (an extra packet within one robot cycle), the same reply
//! again (a repeated IPOC) or a drop → one CLIK cycle toward the latest desired pose (or a
//! braking cycle when the pose stream is lost) → correction relative to the session's
//! reference → reply echoing the IPOC (with the stop flag) → log record handed to a writer
//! thread without blocking. Nothing in this path allocates; session transitions (rare) are
//! printed to stderr.

use crate::arrival::Arrivals;
use crate::latency::{Histogram, Percentiles};
use crate::pose_stream::{self, PoseInbox, SenderRule};
use crate::protocol::{self, ParseError, Parsed, ProtocolConfig, ReplyBuffer};
use crate::responder::{Packet, Responder};
use crate::session::{Dropped, PacketView, SessionConfig, SessionCounters, State, Transition};
use nalgebra::Vector6;
use regler::controller::ControllerConfig;
use regler::trajectory::Trajectory;
use regler::Model;
use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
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
    /// Session rules: robot address, sender lock, gap, IPOC step, plausibility.
    pub session: SessionConfig,
    /// Names and correction mode.
    pub protocol: ProtocolConfig,
    /// The robot.
    pub model: Model,
    /// The controller.
    pub controller: ControllerConfig,
    /// Desired poses.
    pub poses: PoseSource,
    /// Which senders the pose port accepts: the first one, locked (default), or only a named
    /// one.
    pub pose_from: SenderRule,
    /// Fraction of the joints' velocity and acceleration limits for each session's first
    /// approach to the desired pose (0.01–1; default 0.1).
    pub approach: f64,
    /// The pose stream counts as lost after this long without an accepted message.
    pub stream_timeout: Duration,
    /// Per-cycle CSV log.
    pub log: Option<PathBuf>,
    /// Stop after this long without a robot packet once the robot has started (None: never).
    pub idle_stop: Option<Duration>,
    /// Run the control thread under SCHED_FIFO with this priority and lock memory.
    pub rt_priority: Option<i32>,
    /// Print a status line once per second to stderr (for a terminal).
    pub status: bool,
    /// Busy-wait for the robot's next packet from this long before it is due (one cycle
    /// after the last accepted one) until it arrives, at most 1 ms past due; block on the
    /// socket otherwise. The thread is then running, its caches warm, when the packet comes:
    /// no wake-up on the reply's path. At most half the cycle; None: always block.
    pub spin: Option<Duration>,
    /// A link test of this long: every packet answered with the held correction (the robot
    /// does not move), the robot told to stop once the session has run this long.
    pub dry_run: Option<Duration>,
    /// Hold (no motion, the held correction) until this flag is set: the operator's go.
    /// None: follow at once.
    pub go: Option<Arc<AtomicBool>>,
}

impl DaemonConfig {
    /// A daemon on `bind` with the defaults: session rules of [`SessionConfig::new`] for the
    /// controller's cycle and `ipoc_step` IPOC units per cycle (4 on KR C4, 1 on KR C2),
    /// default protocol names, pose stream timeout 100 ms, the pose stream locked to its first
    /// sender, the first approach at 10 % of the limits, no log, no idle stop, ordinary
    /// scheduling, no status line.
    pub fn new(bind: SocketAddr, model: Model, controller: ControllerConfig, poses: PoseSource, ipoc_step: u64) -> DaemonConfig {
        DaemonConfig {
            bind,
            session: SessionConfig::new(&model, controller.ts, ipoc_step),
            protocol: ProtocolConfig::default(),
            model,
            controller,
            poses,
            pose_from: SenderRule::First,
            approach: DEFAULT_APPROACH,
            stream_timeout: Duration::from_millis(100),
            log: None,
            idle_stop: None,
            rt_priority: None,
            status: false,
            spin: None,
            dry_run: None,
            go: None,
        }
    }
}

/// Fraction of the limits for a session's first approach, by default.
pub const DEFAULT_APPROACH: f64 = 0.1;

/// How the control thread waits for the next robot packet: blocking on the socket (with the
/// 20 ms timeout that drives the session's silence rules), or, within [`DaemonConfig::spin`]
/// of the packet's due time, polling it without blocking.
struct Waiter {
    spin: Option<Duration>,
    period: Duration,
    /// When the next packet is due (one period after the last accepted one).
    due: Option<Instant>,
    polling: bool,
    timeout: Duration,
}

/// Longest block on the socket: the session's silence rules run at least this often.
const RECEIVE_TIMEOUT: Duration = Duration::from_millis(20);
/// How long past its due time the waiter polls for a packet before it blocks again.
const SPIN_PAST_DUE: Duration = Duration::from_millis(1);

impl Waiter {
    /// `period`: the robot cycle (s, finite and positive: the controller's validated Ts).
    fn new(spin: Option<Duration>, period: f64) -> Waiter {
        let period = Duration::from_secs_f64(period);
        // A window of half the cycle at most: the thread must block for some of each cycle.
        let spin = spin.filter(|s| !s.is_zero()).map(|s| s.min(period / 2));
        Waiter { spin, period, due: None, polling: false, timeout: RECEIVE_TIMEOUT }
    }
    /// Set the socket up for the next receive: polling within the spin window, else blocking
    /// until the window opens (at most [`RECEIVE_TIMEOUT`]). Changes the socket only when
    /// the mode or the timeout changes.
    fn prepare(&mut self, sock: &UdpSocket, now: Instant) -> std::io::Result<()> {
        let Some(spin) = self.spin else { return Ok(()) };
        let (poll, timeout) = match self.due {
            Some(due) if now + spin >= due && now < due + SPIN_PAST_DUE => (true, self.timeout),
            Some(due) if now + spin < due => (false, (due - spin - now).clamp(Duration::from_micros(20), RECEIVE_TIMEOUT)),
            _ => (false, RECEIVE_TIMEOUT),
        };
        if poll != self.polling {
            sock.set_nonblocking(poll)?;
            self.polling = poll;
        }
        if !poll && timeout != self.timeout {
            sock.set_read_timeout(Some(timeout))?;
            self.timeout = timeout;
        }
        Ok(())
    }
    /// No spin window any more: the socket blocks (the caller sets it so).
    fn block_from_now(&mut self) {
        *self = Waiter { spin: None, polling: false, timeout: RECEIVE_TIMEOUT, ..*self };
    }
    /// True if an empty receive is part of the spin (poll again) and not a timeout.
    fn polled_nothing(&self) -> bool {
        self.polling
    }
    /// A packet was accepted at `t`: the next is due one period later.
    fn accepted(&mut self, t: Instant) {
        self.due = Some(t + self.period);
    }
    /// True if the last block ended before its 20 ms (the spin window opening): no silence
    /// to judge yet.
    fn woke_for_spin(&self) -> bool {
        self.spin.is_some() && self.timeout < RECEIVE_TIMEOUT
    }
}

/// Counters and latency of a run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DaemonReport {
    /// Robot packets answered (cycles, holds and resends).
    pub replies: u64,
    /// Controller cycles run (normal and braking).
    pub cycles: u64,
    /// Packets answered at rest without a cycle (a session's first packets until its IPOC step
    /// is known, or a refused start).
    pub resting: u64,
    /// Sessions started (each answered with a zero correction, no cycle).
    pub starts: u64,
    /// Sessions whose start the controller refused (beyond its margin outside a range):
    /// answered at rest throughout.
    pub refused_starts: u64,
    /// Short/empty frames ignored.
    pub ignored_short: u64,
    /// Datagrams rejected by the parser, per reason.
    pub rejected_parse: Vec<(String, u64)>,
    /// Session rules: sessions, wrong address/sender, stale, repeated, extra, skipped,
    /// implausible, stops.
    pub session: SessionCounters,
    /// Cycles after which the robot's Delay counter rose (the robot held its set-point; the
    /// controller restarts from rest there).
    pub delayed: u64,
    /// Set-points held to one velocity step from every set-point the robot may hold (which
    /// reply it applied was uncertain).
    pub guarded: u64,
    /// Cycles on packets without a `Delay` element.
    pub without_delay: u64,
    /// Receive errors survived (the loop goes on).
    pub receive_errors: u64,
    /// Cycles run as braking because no fresh desired pose was there.
    pub braking_cycles: u64,
    /// Controller faults flagged (NaN/∞ input).
    pub controller_faults: u64,
    /// Cycles whose desired pose was out of reach (followed as closely as the limits allow).
    pub out_of_reach_cycles: u64,
    /// Replies that carried the stop flag (raised only with the set-point at rest).
    pub stop_replies: u64,
    /// Log records dropped because the writer fell behind.
    pub log_dropped: u64,
    /// Pose messages accepted / stale / invalid.
    pub poses_accepted: u64,
    /// Pose messages dropped as stale or out of order.
    pub poses_stale: u64,
    /// Pose messages dropped as invalid.
    pub poses_invalid: u64,
    /// Pose messages refused from another sender than the stream's.
    pub poses_wrong_sender: u64,
    /// Pose messages refused for a `seq` absurdly far ahead.
    pub poses_absurd: u64,
    /// Pose senders accepted in turn (the first, and each after a silence or a new session).
    pub pose_senders: u64,
    /// Receive-to-reply latency.
    pub latency: Percentiles,
    /// Last session's sender.
    pub robot: Option<String>,
    /// State at the end.
    pub state: State,
    /// Session transitions (the first [`crate::session::MAX_TRANSITIONS`]).
    pub transitions: Vec<Transition>,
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
    state: State,
    out_of_reach: bool,
    speed: f64,
}

/// Column header of the daemon log.
pub const LOG_HEADER: &str = "ipoc,t_s,latency_us,aipos1_deg,aipos2_deg,aipos3_deg,aipos4_deg,aipos5_deg,aipos6_deg,\
set1_deg,set2_deg,set3_deg,set4_deg,set5_deg,set6_deg,ak1_deg,ak2_deg,ak3_deg,ak4_deg,ak5_deg,ak6_deg,\
x_m,y_m,z_m,r_rad,p_rad,h_rad,braking,state,out_of_reach,speed_fraction";

fn spawn_logger(path: PathBuf) -> Result<(SyncSender<Record>, std::thread::JoinHandle<std::io::Result<()>>), DaemonError> {
    let file = std::fs::File::create(&path).map_err(io(format!("{}: cannot create log", path.display())))?;
    let (tx, rx) = sync_channel::<Record>(16384);
    let h = std::thread::Builder::new()
        .name("rsi-log".into())
        .spawn(move || {
            let mut w = std::io::BufWriter::new(file);
            writeln!(w, "{LOG_HEADER}")?;
            // Poll rather than block: a receiver blocked in `recv` makes every `try_send` of
            // the control thread a futex wake-up (a system call, often a cross-CPU interrupt)
            // inside the cycle. Polling every 20 ms keeps the control thread free of it; the
            // channel holds 16 384 records (65 s at 4 ms).
            loop {
                let r = match rx.try_recv() {
                    Ok(r) => r,
                    Err(std::sync::mpsc::TryRecvError::Empty) => {
                        std::thread::sleep(std::time::Duration::from_millis(20));
                        continue;
                    }
                    Err(std::sync::mpsc::TryRecvError::Disconnected) => break,
                };
                write!(w, "{},{:.4},{:.1}", r.ipoc, r.t, r.latency_us)?;
                for v in r.measured.iter().chain(&r.setpoint).chain(&r.correction) {
                    write!(w, ",{v:.5}")?;
                }
                for v in r.desired {
                    write!(w, ",{v:.6}")?;
                }
                writeln!(w, ",{},{},{},{:.3}", r.braking as u8, r.state.name(), r.out_of_reach as u8, r.speed)?;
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

/// Run the daemon until `stop` is set (or the robot went quiet, or never spoke, for `idle_stop`).
pub fn run(cfg: &DaemonConfig, stop: Arc<AtomicBool>) -> Result<DaemonReport, DaemonError> {
    let sock = UdpSocket::bind(cfg.bind).map_err(io(format!("cannot bind the RSI port {}", cfg.bind)))?;
    run_on(sock, cfg, stop)
}

fn log_transition(t: &Transition) {
    eprintln!("regler serve: session {} → {} at IPOC {}: {}", t.from.name(), t.to.name(), t.ipoc, t.reason);
}

/// After a shutdown request: how long the daemon keeps braking for a robot that still sends
/// before it gives up, and the silence after which it counts the robot as gone.
const SHUTDOWN_WAIT: Duration = Duration::from_secs(3);
const SHUTDOWN_SILENCE: Duration = Duration::from_millis(50);

/// Run on an already bound socket.
pub fn run_on(sock: UdpSocket, cfg: &DaemonConfig, stop: Arc<AtomicBool>) -> Result<DaemonReport, DaemonError> {
    sock.set_read_timeout(Some(RECEIVE_TIMEOUT)).map_err(io("socket timeout"))?;
    if let Some(prio) = cfg.rt_priority {
        match crate::realtime::make_realtime(prio) {
            Ok(msg) => eprintln!("regler serve: control thread {msg}"),
            Err(e) => eprintln!("regler serve: warning: {e}; running without real-time scheduling"),
        }
    }
    let mut arrivals = match Arrivals::on(&sock) {
        (a, Ok(())) => a,
        (a, Err(e)) => {
            eprintln!("regler serve: warning: {e}; packet arrival taken when read");
            a
        }
    };
    let mut rsp = Responder::new(cfg.model.clone(), cfg.controller, cfg.session.clone(), cfg.protocol.mode, cfg.approach)?;
    if cfg.dry_run.is_some() {
        rsp = rsp.hold_only();
    }
    // After the controller: its configuration, the cycle Ts among it, is valid.
    let mut waiter = Waiter::new(cfg.spin, cfg.controller.ts);
    let inbox = Arc::new(PoseInbox::new(cfg.pose_from));
    // The pose receiver and the log writer stop on their own flag: the control loop goes on
    // braking after a shutdown request until the robot is told to stop.
    let helpers_stop = Arc::new(AtomicBool::new(false));
    let receiver = match &cfg.poses {
        PoseSource::Udp(addr) => {
            let s = UdpSocket::bind(addr).map_err(io(format!("cannot bind the pose port {addr}")))?;
            Some(pose_stream::spawn_receiver(s, inbox.clone(), helpers_stop.clone()).map_err(io("cannot start the pose receiver"))?)
        }
        PoseSource::Playback(_) => None,
    };
    let (log_tx, log_thread) = match &cfg.log {
        Some(p) => {
            let (tx, h) = spawn_logger(p.clone())?;
            (Some(tx), Some(h))
        }
        None => (None, None),
    };
    let mut l = Served {
        cfg,
        rsp,
        inbox,
        log_tx,
        hist: Histogram::default(),
        status: Status::new(cfg.status),
        reply: ReplyBuffer::default(),
        tally: Tally::default(),
        dry_since: None,
        started: Instant::now(),
        shutdown: None,
    };
    let mut buf = [0u8; protocol::MAX_PACKET + 1];
    loop {
        if l.done(&stop) {
            break;
        }
        if let Err(e) = waiter.prepare(&sock, Instant::now()) {
            // Never a reason to stop serving: block on the socket from now on.
            eprintln!("regler serve: warning: cannot switch the socket's mode for the spin window ({e}); blocking from now on");
            waiter.block_from_now();
            sock.set_nonblocking(false).and_then(|_| sock.set_read_timeout(Some(RECEIVE_TIMEOUT))).map_err(io("socket timeout"))?;
        }
        let (n, from, t_recv) = match arrivals.recv_from(&sock, &mut buf) {
            Ok(x) => x,
            Err(e)
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted) =>
            {
                if waiter.polled_nothing() || waiter.woke_for_spin() {
                    std::hint::spin_loop();
                    continue;
                }
                let now = Instant::now();
                if let Some(t) = l.rsp.session_mut().on_timeout(now) {
                    log_transition(&t);
                }
                if l.idle(now) {
                    break;
                }
                continue;
            }
            Err(e) => {
                // E.g. an ICMP error surfacing on the socket: never a reason to stop serving.
                l.tally.recv_errors += 1;
                log_rejection(&cfg.bind, &format_args!("receive error: {e}"), l.tally.recv_errors);
                std::thread::sleep(Duration::from_millis(1));
                continue;
            }
        };
        // t_recv: the packet's arrival (the kernel's stamp), for the session and the clock's
        // count of robot cycles; the moment of reading for the reply latency.
        let t_read = Instant::now();
        if l.idle(t_recv) {
            break;
        }
        if l.on_datagram(&sock, &buf[..n], from, t_recv, t_read) {
            waiter.accepted(t_recv);
        }
    }
    stop.store(true, Ordering::Relaxed);
    helpers_stop.store(true, Ordering::Relaxed);
    l.status.finish();
    if let Some(h) = receiver {
        let _ = h.join();
    }
    // The writer ends when its channel closes.
    l.log_tx = None;
    if let Some(h) = log_thread {
        match h.join() {
            Ok(r) => r.map_err(io("writing the log"))?,
            Err(_) => return Err(DaemonError::Io { what: "log thread".into(), source: std::io::Error::other("panicked") }),
        }
    }
    Ok(l.report())
}

/// What the control loop counts besides the responder and the session.
#[derive(Default)]
struct Tally {
    replies: u64,
    short: u64,
    log_dropped: u64,
    recv_errors: u64,
    rejected: [u64; ParseError::COUNT],
}

/// The control loop's state between packets ([`run_on`]): the responder, the pose inbox, the
/// log's channel, the latency histograms and the counts.
struct Served<'a> {
    cfg: &'a DaemonConfig,
    rsp: Responder,
    inbox: Arc<PoseInbox>,
    log_tx: Option<SyncSender<Record>>,
    hist: Histogram,
    status: Status,
    reply: ReplyBuffer,
    tally: Tally,
    /// When the session of a dry run began (the first packet).
    dry_since: Option<Instant>,
    started: Instant,
    /// When the shutdown was asked for.
    shutdown: Option<Instant>,
}

impl Served<'_> {
    /// Silence for --idle-exit beyond its limit: since the robot's last packet, or since the
    /// start when no robot has sent one yet.
    fn idle(&self, now: Instant) -> bool {
        let silent = self.rsp.session().silence(now).unwrap_or_else(|| now.saturating_duration_since(self.started));
        self.cfg.idle_stop.is_some_and(|idle| silent > idle)
    }

    /// Before each receive: the dry run's end, a shutdown request (then braking until the
    /// robot was told to stop at rest, has gone, or never was there), the operator's go, the
    /// status line. True: leave the loop.
    fn done(&mut self, stop: &AtomicBool) -> bool {
        let cfg = self.cfg;
        if let (Some(d), Some(t0)) = (cfg.dry_run, self.dry_since) {
            if self.shutdown.is_none() && t0.elapsed() > d {
                stop.store(true, Ordering::Relaxed);
            }
        }
        if self.shutdown.is_none() && stop.load(Ordering::Relaxed) {
            self.shutdown = Some(Instant::now());
            if let Some(t) = self.rsp.shut_down() {
                log_transition(&t);
            }
        }
        if let Some(at) = self.shutdown {
            let now = Instant::now();
            let s = self.rsp.session();
            let gone = s.silence(now).is_none_or(|s| s > SHUTDOWN_SILENCE);
            if self.rsp.stop_sent() || !s.active() || gone || now.saturating_duration_since(at) > SHUTDOWN_WAIT {
                return true;
            }
        }
        if let Some(go) = &cfg.go {
            let hold = cfg.dry_run.is_some() || !go.load(Ordering::Relaxed);
            if self.rsp.holding() && !hold {
                eprintln!(
                    "regler serve: the operator's go: following the desired poses (the first approach at {:.0} % of the limits)",
                    cfg.approach * 100.0
                );
            }
            self.rsp.set_hold(hold);
        }
        self.status.tick(&self.rsp, &self.inbox, self.tally.replies, &self.tally.rejected);
        false
    }

    /// One datagram from `from`: the sender checked, parsed, answered through the responder,
    /// the reply sent and the cycle logged. True if a controller cycle ran (the waiter's clock).
    fn on_datagram(&mut self, sock: &UdpSocket, datagram: &[u8], from: SocketAddr, t_recv: Instant, t_read: Instant) -> bool {
        let cfg = self.cfg;
        let rsp = &mut self.rsp;
        match rsp.check_sender(t_recv, from) {
            Some(Dropped::Address) => {
                log_rejection(&from, &"sender is not the robot", rsp.session().counters.wrong_address);
                return false;
            }
            Some(_) => {
                log_rejection(&from, &"another sender than the session's (address and port locked)", rsp.session().counters.wrong_sender);
                return false;
            }
            None => {}
        }
        let p = match protocol::parse(datagram, &cfg.protocol) {
            Ok(Parsed::Packet(p)) => p,
            Ok(Parsed::Ignored) => {
                self.tally.short += 1;
                return false;
            }
            Err(e) => {
                let n = &mut self.tally.rejected[e.index()];
                *n += 1;
                log_rejection(&from, &e, *n);
                return false;
            }
        };
        let aipos = p.aipos.expect("parser guarantees AIPos");
        let packet = Packet { view: PacketView { ipoc: p.ipoc, aipos, aspos: p.aspos, session: p.session }, delay: p.delay };
        let inbox = &self.inbox;
        let poses = |t: f64, now: Instant| match &cfg.poses {
            PoseSource::Playback(tr) => Some(tr.sample(t)),
            PoseSource::Udp(_) => inbox.fresh(now, cfg.stream_timeout).map(|m| (Vector6::from(m.pose), Vector6::from(m.vel))),
        };
        let (answer, record) = match rsp.on_packet(t_recv, from, &packet, poses, log_transition) {
            Ok(x) => x,
            Err(Dropped::Unconfirmed) => {
                log_rejection(
                    &from,
                    &"IPOC reset or jump: not answered until the next packet shows whether the old session goes on",
                    rsp.session().counters.unconfirmed,
                );
                return false;
            }
            Err(Dropped::Refused) => {
                log_rejection(
                    &from,
                    &"the session was refused at its start: not answered until the robot goes silent",
                    rsp.session().counters.refused,
                );
                return false;
            }
            Err(_) => {
                log_rejection(&from, &"IPOC older than the last one", rsp.session().counters.stale);
                return false;
            }
        };
        if protocol::build_reply(&mut self.reply, &cfg.protocol, &answer.ak, p.ipoc, answer.stop).is_ok() {
            // A failed send is not retried: the next packet comes within one cycle.
            if sock.send_to(self.reply.as_bytes(), from).is_ok() {
                self.tally.replies += 1;
            }
        }
        let Some(r) = record else { return false };
        if cfg.dry_run.is_some() && self.dry_since.is_none() {
            self.dry_since = Some(t_recv);
        }
        let lat = t_read.elapsed();
        self.hist.record(lat.as_nanos() as u64);
        self.status.record(lat.as_nanos() as u64);
        if let Some(tx) = &self.log_tx {
            let rec = Record {
                ipoc: p.ipoc,
                t: r.t,
                latency_us: lat.as_secs_f64() * 1e6,
                measured: aipos,
                setpoint: r.setpoint,
                correction: answer.ak,
                desired: r.desired.map_or([f64::NAN; 6], |x| std::array::from_fn(|i| x[i])),
                braking: r.braking,
                state: self.rsp.state(),
                out_of_reach: r.out_of_reach,
                speed: self.rsp.speed_fraction(),
            };
            if let Err(TrySendError::Full(_)) = tx.try_send(rec) {
                self.tally.log_dropped += 1;
            }
        }
        true
    }

    /// What the run did.
    fn report(&self) -> DaemonReport {
        let c = &self.inbox.counters;
        let rc = self.rsp.counters;
        let session = self.rsp.session();
        let t = &self.tally;
        DaemonReport {
            replies: t.replies,
            cycles: rc.cycles,
            resting: rc.resting,
            starts: rc.starts,
            refused_starts: rc.refused_starts,
            ignored_short: t.short,
            rejected_parse: ParseError::NAMES.iter().zip(t.rejected).filter(|(_, n)| *n > 0).map(|(s, n)| (s.to_string(), n)).collect(),
            session: session.counters,
            delayed: rc.delayed,
            guarded: rc.guarded,
            without_delay: rc.without_delay,
            receive_errors: t.recv_errors,
            braking_cycles: rc.braking,
            controller_faults: rc.faults,
            out_of_reach_cycles: rc.out_of_reach,
            stop_replies: rc.stop_replies,
            log_dropped: t.log_dropped,
            poses_accepted: c.accepted.load(Ordering::Relaxed),
            poses_stale: c.stale.load(Ordering::Relaxed),
            poses_invalid: c.invalid.load(Ordering::Relaxed),
            poses_wrong_sender: c.wrong_sender.load(Ordering::Relaxed),
            poses_absurd: c.absurd.load(Ordering::Relaxed),
            pose_senders: c.senders.load(Ordering::Relaxed),
            latency: self.hist.percentiles(),
            robot: session.last_sender().map(|r| r.to_string()),
            state: session.state(),
            transitions: session.transitions().to_vec(),
        }
    }
}

/// The once-per-second status line on stderr.
struct Status {
    on: bool,
    last: Instant,
    second: Histogram,
    printed: bool,
}

impl Status {
    fn new(on: bool) -> Status {
        Status { on, last: Instant::now(), second: Histogram::default(), printed: false }
    }
    fn record(&mut self, ns: u64) {
        if self.on {
            self.second.record(ns);
        }
    }
    fn tick(&mut self, rsp: &Responder, inbox: &PoseInbox, replies: u64, rejected: &[u64; ParseError::COUNT]) {
        if !self.on || self.last.elapsed() < Duration::from_secs(1) {
            return;
        }
        self.last = Instant::now();
        let p = self.second.percentiles();
        let s = rsp.session();
        let c = &s.counters;
        let rejected: u64 = rejected.iter().sum::<u64>() + c.wrong_address + c.wrong_sender + c.stale;
        let pose_rejected = inbox.counters.wrong_sender.load(Ordering::Relaxed);
        eprint!(
            "\rregler serve: {:<8} replies {replies:>8}  p99 {:>5.0} µs (last s)  delayed/skipped {:>4}  rejected {rejected:>5}  implausible {:>4}  braking {:>6}  pose senders refused {pose_rejected}",
            s.state().name(),
            p.p99_us,
            c.skipped,
            c.implausible,
            rsp.counters.braking,
        );
        // Written piecewise: nothing on the control thread allocates.
        let speed = rsp.speed_fraction();
        if speed < 1.0 && s.active() {
            eprint!("  APPROACH {:.0} % of the limits", speed * 100.0);
        }
        if rsp.out_of_reach() {
            eprint!("  POSE OUT OF REACH");
        }
        if rsp.holding() {
            eprint!("  HOLDING: waiting for the operator's go (Enter)");
        }
        eprint!("   ");
        self.second = Histogram::default();
        self.printed = true;
    }
    fn finish(&self) {
        if self.printed {
            eprintln!();
        }
    }
}

/// What a dry run found wrong with the link (empty: fit to run). `cycle_s`: the configured
/// cycle.
pub fn dry_run_problems(r: &DaemonReport, cycle_s: f64) -> Vec<String> {
    use crate::session::Reason;
    let mut out = Vec::new();
    if r.replies == 0 {
        out.push("no robot packet was answered (is the robot sending to this address and port?)".to_string());
    }
    for t in &r.transitions {
        match t.reason {
            Reason::CycleMismatch { .. } | Reason::Implausible(_) => out.push(t.reason.to_string()),
            Reason::StepDetected { step, configured } if step != configured => out.push(t.reason.to_string()),
            _ => {}
        }
    }
    if r.session.sessions > 1 {
        out.push(format!("{} sessions: the robot restarted RSI or went silent during the test", r.session.sessions));
    }
    let cycles = (r.cycles + r.resting).max(1);
    let late = r.delayed as f64 / cycles as f64;
    if late > 0.001 {
        out.push(format!("the robot counted late replies in {:.2} % of the cycles (at most 0.1 %)", late * 100.0));
    }
    if r.latency.p999_us > 0.25 * cycle_s * 1e6 {
        out.push(format!("receive→reply p99.9 {:.0} µs, more than a quarter of the {:.0} ms cycle", r.latency.p999_us, cycle_s * 1e3));
    }
    if r.without_delay > 0 {
        out.push(format!(
            "{} cycles on packets without a Delay element: which replies the robot applied cannot be checked (send DEF_Delay, as regler's robot files do)",
            r.without_delay
        ));
    }
    if r.session.skipped > 0 || r.session.stale > 0 || r.session.unconfirmed > 0 {
        out.push(format!(
            "IPOC: {} skips, {} stale, {} resets or jumps: packets lost or reordered on the link",
            r.session.skipped, r.session.stale, r.session.unconfirmed
        ));
    }
    out
}

impl DaemonReport {
    /// Total parser rejections.
    pub fn total_rejected(&self) -> u64 {
        self.rejected_parse.iter().map(|(_, n)| n).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spin_window_opens_before_the_packet_is_due_and_closes_after() {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        let us = Duration::from_micros;
        let mut w = Waiter::new(Some(us(300)), 0.004);
        let t0 = Instant::now();
        // No packet yet: block with the silence rules' timeout.
        w.prepare(&sock, t0).unwrap();
        assert!(!w.polling && w.timeout == RECEIVE_TIMEOUT);
        w.accepted(t0);
        // 1 ms after a packet: block until 300 µs before the next is due (2.7 ms).
        w.prepare(&sock, t0 + us(1000)).unwrap();
        assert!(!w.polling && w.timeout == us(2700), "{:?}", w.timeout);
        assert!(w.woke_for_spin() && !w.polled_nothing());
        // Inside the window (and past due, up to 1 ms): poll.
        for at in [3800, 4000, 4900] {
            w.prepare(&sock, t0 + us(at)).unwrap();
            assert!(w.polling && w.polled_nothing(), "{at} µs");
        }
        // More than 1 ms past due: block again, silence judged as without the window.
        w.prepare(&sock, t0 + us(5100)).unwrap();
        assert!(!w.polling && w.timeout == RECEIVE_TIMEOUT && !w.woke_for_spin());
        // The window is at most half the cycle; none at all without a spin.
        assert_eq!(Waiter::new(Some(us(3000)), 0.004).spin, Some(us(2000)));
        let mut off = Waiter::new(None, 0.004);
        off.accepted(t0);
        off.prepare(&sock, t0 + us(3900)).unwrap();
        assert!(!off.polling && !off.woke_for_spin());
        w.block_from_now();
        assert!(!w.polled_nothing() && !w.woke_for_spin());
    }
}
