//! `regler serve`, `emulate`, `send-poses`, `demo`: the real-time link.

use crate::args::{load_model, parse_angles, parse_trajectory, ControlArgs};
use clap::{Args, ValueEnum};
use regler::kinematics::Joints;
use regler::sim::PlantKind;
use regler::Task;
use regler_rsi::daemon::{self, DaemonConfig, DaemonReport, PoseSource};
use regler_rsi::emulator::{self, EmulatorConfig, EmulatorReport};
use regler_rsi::pose_stream::{PoseMessage, SenderRule};
use regler_rsi::protocol::{CorrectionMode, ProtocolConfig};
use regler_rsi::session::{Lock, SessionConfig};
use std::io::IsTerminal;
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, ValueEnum)]
pub enum CycleArg {
    /// KR C4: 4 ms, IPOC in ms.
    KrC4,
    /// KR C2: 12 ms, IPOC +1 per cycle.
    KrC2,
}

impl CycleArg {
    fn ts(self) -> f64 {
        match self {
            CycleArg::KrC4 => 0.004,
            CycleArg::KrC2 => 0.012,
        }
    }
    fn ipoc_step(self) -> u64 {
        match self {
            CycleArg::KrC4 => 4,
            CycleArg::KrC2 => 1,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ModeArg {
    /// Correction relative to the set-point at RSI start.
    Absolute,
    /// Correction per cycle.
    Relative,
}

/// RSI names, shared by serve and emulate.
#[derive(Args, Clone)]
pub struct ProtocolArgs {
    /// Controller generation: cycle time and IPOC unit.
    #[arg(long, value_enum, default_value = "kr-c4")]
    cycle: CycleArg,
    /// Reply `Type` attribute (SENTYPE in the RSI configuration).
    #[arg(long, default_value = "ImFree")]
    sen_type: String,
    /// Tag of the axis correction in the reply.
    #[arg(long, default_value = "AK")]
    correction_tag: String,
    /// Tag of the measured axes in the robot's packet.
    #[arg(long, default_value = "AIPos")]
    measured_tag: String,
    /// Correction mode, as configured on the robot.
    #[arg(long, value_enum, default_value = "absolute")]
    correction: ModeArg,
    /// Tag of the stop flag in every reply (1 once the daemon tells the robot to stop);
    /// an empty value sends no flag.
    #[arg(long, default_value = "Stop")]
    stop_tag: String,
    /// Tag of a session number in the robot's packet (an integer the robot program changes
    /// before each RSI start, e.g. from $SEN_PINT[1]): a new value starts a new session.
    #[arg(long)]
    session_tag: Option<String>,
    /// Further reply elements, verbatim XML (e.g. '<DiO>0</DiO>').
    #[arg(long, default_value = "")]
    extra_reply: String,
}

impl ProtocolArgs {
    fn config(&self) -> ProtocolConfig {
        ProtocolConfig {
            sen_type: self.sen_type.clone(),
            correction_tag: self.correction_tag.clone(),
            measured_tag: self.measured_tag.clone(),
            mode: match self.correction {
                ModeArg::Absolute => CorrectionMode::Absolute,
                ModeArg::Relative => CorrectionMode::Relative,
            },
            stop_tag: Some(self.stop_tag.clone()).filter(|t| !t.is_empty()),
            session_tag: self.session_tag.clone(),
            extra_reply: self.extra_reply.clone(),
            ..ProtocolConfig::default()
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub enum LockArg {
    /// Address and port of the session's first sender.
    AddressPort,
    /// Address only.
    Address,
}

/// Session rules (serve and demo).
#[derive(Args, Clone)]
pub struct SessionArgs {
    /// Lock a session to its first sender's address and port, or to its address.
    #[arg(long, value_enum, default_value = "address-port")]
    lock: LockArg,
    /// Silence (ms) that ends a session; also the IPOC jump that starts one. Keep it above
    /// the robot's late-packet limit × cycle. Default: 125 cycles (500 ms on KR C4).
    #[arg(long)]
    session_gap_ms: Option<u64>,
    /// Measured axes beyond the model's ranges by more than this (deg) are implausible.
    #[arg(long, default_value_t = 40.0)]
    range_margin_deg: f64,
    /// Implausible cycles in a row after which the robot is told to stop.
    #[arg(long, default_value_t = 25)]
    max_implausible: u32,
}

impl SessionArgs {
    fn apply(&self, s: &mut SessionConfig) -> Result<(), String> {
        s.lock = match self.lock {
            LockArg::AddressPort => Lock::AddressAndPort,
            LockArg::Address => Lock::Address,
        };
        if let Some(ms) = self.session_gap_ms {
            if ms == 0 {
                return Err("--session-gap-ms must be positive".into());
            }
            s.gap = Duration::from_millis(ms);
            s.jump_cycles = ((ms as f64 / 1000.0) / s.cycle_s).ceil().max(1.0) as u64;
        }
        if !(self.range_margin_deg.is_finite() && self.range_margin_deg >= 0.0) {
            return Err(format!("--range-margin-deg must be ≥ 0, got {}", self.range_margin_deg));
        }
        s.range_margin_deg = self.range_margin_deg;
        if self.max_implausible == 0 {
            return Err("--max-implausible must be at least 1".into());
        }
        s.max_implausible = self.max_implausible;
        Ok(())
    }
}

#[derive(Args)]
pub struct ServeArgs {
    #[command(flatten)]
    control: ControlArgs,
    #[command(flatten)]
    protocol: ProtocolArgs,
    #[command(flatten)]
    session: SessionArgs,
    /// Address to bind the RSI port on.
    #[arg(long, default_value = "0.0.0.0")]
    bind: IpAddr,
    /// RSI port (the robot sends here).
    #[arg(long, default_value_t = 59152)]
    port: u16,
    /// The robot controller's address; other senders are ignored. Default: the first sender.
    #[arg(long)]
    robot: Option<IpAddr>,
    /// UDP port for desired poses from the experiment program (JSON messages).
    #[arg(long, default_value_t = 59153)]
    pose_port: u16,
    /// Address the pose port binds: loopback by default, so that only a program on this
    /// computer can move the robot. Open it (e.g. 0.0.0.0) only together with --pose-from.
    #[arg(long, default_value = "127.0.0.1")]
    pose_bind: IpAddr,
    /// Accept desired poses only from this sender (ADDRESS or ADDRESS:PORT). Default: the
    /// first sender, locked until it is silent for 500 ms or sends a new `session`.
    #[arg(long)]
    pose_from: Option<String>,
    /// Fraction of the joints' velocity and acceleration limits for each session's first
    /// approach to the desired pose (0.01–1), until the cabin is within 10 mm and 1° of it;
    /// then the full limits apply; after 1 s without closing in (a path faster than the
    /// approach), they ramp up to 100 % in 2 s.
    #[arg(long, default_value_t = regler_rsi::daemon::DEFAULT_APPROACH)]
    approach_speed: f64,
    /// Instead of the pose port: play back a trajectory (eq10, eq12, sin:…, or a CSV file) on
    /// the robot's clock.
    #[arg(long)]
    playback: Option<String>,
    /// The pose stream counts as lost after this long (ms): the cabin is held and braked.
    #[arg(long, default_value_t = 100)]
    stream_timeout_ms: u64,
    /// Per-cycle CSV log.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Exit when the robot has been silent this long (s), or has sent nothing this long after
    /// the start; 0: never.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
    idle_exit: f64,
    /// Run the control thread under SCHED_FIFO with this priority (1–99) and lock memory
    /// (needs root or CAP_SYS_NICE; refused otherwise with a warning).
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Busy-wait for the robot's next packet from this long before it is due (µs), at most
    /// 1 ms past due, so that the thread is awake when it comes; 0: block on the socket. Costs
    /// about spin/cycle of one core (300 µs at 4 ms: 7.5 %).
    #[arg(long, default_value_t = 300)]
    spin_us: u64,
    /// No status line (printed once per second when stderr is a terminal).
    #[arg(long)]
    no_status: bool,
    /// A link test with no motion: for this many seconds of session every packet is answered
    /// with the held correction, while the cycle, the IPOC step, ASPos against AIPos, the late
    /// replies and the reply latency are checked; then the robot is told to stop and a verdict
    /// printed (exit status 1 if the link is not fit).
    #[arg(long)]
    dry_run: Option<f64>,
    /// Hold the robot where it stands (the held correction) until the operator presses Enter
    /// on this terminal; then follow, the first approach at --approach-speed.
    #[arg(long)]
    wait_for_go: bool,
}

fn print_daemon(r: &DaemonReport) {
    println!(
        "daemon: {} replies, {} cycles, sessions {} (last sender {}, ends {}); latency receive→reply p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs",
        r.replies,
        r.cycles,
        r.session.sessions,
        r.robot.as_deref().unwrap_or("nobody"),
        r.state.name(),
        r.latency.p50_us,
        r.latency.p99_us,
        r.latency.p999_us,
        r.latency.max_us
    );
    let c = &r.session;
    println!(
        "        IPOC: repeated {} (answered again), stale {} (dropped), extra {} (no cycle), skipped {}, resets/jumps {} (strays {}); robot Delay rose {}, held to the span guard {}, without Delay {}",
        c.repeated, c.stale, c.extra, c.skipped, c.unconfirmed, c.strays, r.delayed, r.guarded, r.without_delay
    );
    println!(
        "        rejected: wrong address {}, other sender {}, parser {:?}, short frames {}; implausible measurements {}, stops sent {}",
        c.wrong_address, c.wrong_sender, r.rejected_parse, r.ignored_short, c.implausible, c.stops
    );
    println!(
        "        braking cycles {}, faults {}, receive errors {}, log records dropped {}; poses accepted {}, stale {}, invalid {}",
        r.braking_cycles, r.controller_faults, r.receive_errors, r.log_dropped, r.poses_accepted, r.poses_stale, r.poses_invalid
    );
    println!(
        "        pose senders {} (refused from others {}); desired pose out of reach {} cycles; stop flags sent {}; starts refused (far outside a range, held at rest) {}",
        r.pose_senders, r.poses_wrong_sender, r.out_of_reach_cycles, r.stop_replies, r.refused_starts
    );
}

#[allow(clippy::too_many_arguments)]
fn daemon_config(
    control: &ControlArgs,
    protocol: &ProtocolArgs,
    session: &SessionArgs,
    bind: SocketAddr,
    robot: Option<IpAddr>,
    poses: PoseSource,
    timeout_ms: u64,
    log: Option<PathBuf>,
) -> Result<DaemonConfig, String> {
    let model = load_model(&control.model)?;
    let mut cfg = control.config_with_default_k(regler::controller::DEFAULT_K_LAGGING)?;
    cfg.ts = protocol.cycle.ts();
    cfg.validate().map_err(|e| format!("controller configuration: {e}"))?;
    let proto = protocol.config();
    proto.validate().map_err(|e| format!("RSI names: {e}"))?;
    let mut d = DaemonConfig::new(bind, model, cfg, poses, protocol.cycle.ipoc_step());
    d.session.robot = robot;
    session.apply(&mut d.session)?;
    d.protocol = proto;
    d.stream_timeout = Duration::from_millis(timeout_ms);
    d.log = log;
    Ok(d)
}

pub fn cmd_serve(a: &ServeArgs) -> Result<(), String> {
    if let Some(log) = &a.log {
        crate::files::fresh_file(log, "--log")?;
    }
    let poses = match &a.playback {
        Some(t) => PoseSource::Playback(parse_trajectory(t)?),
        None => {
            if !a.pose_bind.is_loopback() && a.pose_from.is_none() {
                return Err(format!(
                    "--pose-bind {}: a pose port open to the network needs --pose-from ADDRESS[:PORT] (the experiment computer): \
                     anyone who can send to it moves the robot",
                    a.pose_bind
                ));
            }
            PoseSource::Udp(SocketAddr::new(a.pose_bind, a.pose_port))
        }
    };
    if !(a.approach_speed > 0.0 && a.approach_speed <= 1.0) {
        return Err(format!("--approach-speed {}: a fraction of the limits in (0, 1]", a.approach_speed));
    }
    let mut cfg = daemon_config(
        &a.control,
        &a.protocol,
        &a.session,
        SocketAddr::new(a.bind, a.port),
        a.robot,
        poses,
        a.stream_timeout_ms,
        a.log.clone(),
    )?;
    cfg.status = !a.no_status && std::io::stderr().is_terminal();
    cfg.approach = a.approach_speed;
    if let Some(f) = &a.pose_from {
        cfg.pose_from = SenderRule::parse(f).map_err(|e| format!("--pose-from: {e}"))?;
    }
    if a.idle_exit > 0.0 {
        cfg.idle_stop = Some(Duration::from_secs_f64(a.idle_exit));
    }
    cfg.rt_priority = a.rt_priority;
    if a.spin_us > 0 {
        if a.spin_us as f64 * 1e-6 >= cfg.controller.ts {
            return Err(format!("--spin-us {}: must be shorter than the cycle ({} µs)", a.spin_us, cfg.controller.ts * 1e6));
        }
        cfg.spin = Some(Duration::from_micros(a.spin_us));
    }
    println!(
        "regler serve: RSI on {} (robot {}, session gap {} ms), {}, Ts = {} s, K = {}/s, correction {:?}, SENTYPE {}, first approach at {:.0} % of the limits; \
         stop with Ctrl-C (brakes to rest, tells the robot to stop, flushes the log)",
        cfg.bind,
        a.robot.map_or("= first sender".into(), |r| r.to_string()),
        cfg.session.gap.as_millis(),
        match &cfg.poses {
            PoseSource::Udp(p) => format!(
                "poses on UDP {p} from {}",
                a.pose_from.as_deref().map_or("the first sender (locked)".to_string(), |f| f.to_string())
            ),
            PoseSource::Playback(t) => format!("playback of {}", t.describe()),
        },
        cfg.controller.ts,
        cfg.controller.k,
        cfg.protocol.mode,
        cfg.protocol.sen_type,
        cfg.approach * 100.0
    );
    // A cueing chain streams the cabin's heading too: under a task that leaves it free (the
    // paper's 5-D one, the default) the null space moves it instead.
    if matches!(cfg.poses, PoseSource::Udp(_)) && !cfg.controller.task.components().contains(&5) {
        println!(
            "regler serve: the task {} leaves the heading (h) of the streamed poses to the null space; where the heading is a cue (motion cueing), run with --task 6d",
            cfg.controller.task.name()
        );
    }
    if let Some(secs) = a.dry_run {
        if !(secs.is_finite() && secs > 0.0) {
            return Err(format!("--dry-run {secs}: a duration in seconds, above 0"));
        }
        cfg.dry_run = Some(Duration::from_secs_f64(secs));
        println!("regler serve: DRY RUN for {secs} s of session: the robot is answered with its held correction only and does not move");
    }
    if a.wait_for_go {
        let go = Arc::new(AtomicBool::new(false));
        let g2 = go.clone();
        std::thread::spawn(move || {
            let mut line = String::new();
            if std::io::stdin().read_line(&mut line).is_ok_and(|n| n > 0) {
                g2.store(true, Ordering::Relaxed);
            }
        });
        println!("regler serve: WAITING FOR GO: the robot is held where it stands until Enter is pressed here");
        cfg.go = Some(go);
    }
    let stop = stop_on_interrupt();
    let r = daemon::run(&cfg, stop).map_err(|e| e.to_string())?;
    print_daemon(&r);
    if cfg.dry_run.is_some() {
        let problems = daemon::dry_run_problems(&r, cfg.controller.ts);
        if !problems.is_empty() {
            return Err(format!("dry run: the link is NOT fit to move the robot:\n  - {}", problems.join("\n  - ")));
        }
        println!(
            "dry run: the link is fit: {} replies, IPOC step {} per {} ms cycle as configured, no late replies counted, receive→reply p99.9 {:.0} µs",
            r.replies,
            cfg.session.ipoc_step,
            cfg.controller.ts * 1e3,
            r.latency.p999_us
        );
    }
    Ok(())
}

/// A stop flag set by Ctrl-C or SIGTERM, so that the daemon ends its loop, flushes its log
/// and prints its counters instead of being killed mid-write.
fn stop_on_interrupt() -> Arc<AtomicBool> {
    crate::interrupt::catch();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    std::thread::spawn(move || loop {
        if crate::interrupt::requested() {
            s2.store(true, Ordering::SeqCst);
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    });
    stop
}

#[derive(Args)]
pub struct EmulateArgs {
    /// Robot model file: TOML, or URDF (with its side file: the same name ending in .regler.toml); default: the embedded KR 500.
    #[arg(long)]
    model: Option<PathBuf>,
    #[command(flatten)]
    protocol: ProtocolArgs,
    /// The daemon's RSI address.
    #[arg(long, default_value = "127.0.0.1:59152")]
    target: SocketAddr,
    /// Run time (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 60.0)]
    duration: f64,
    /// Axis angles at RSI start, degrees, comma separated; default: on eq. 12's first point.
    #[arg(long, allow_hyphen_values = true)]
    start: Option<String>,
    /// HOLDON = 0: a missed reply makes the correction fall back to zero (default HOLDON = 1).
    #[arg(long)]
    holdon0: bool,
    /// Stop after this many late replies.
    #[arg(long, default_value_t = 100)]
    max_late: u64,
    /// Servo plant: lag (12 ms, 3 cycles dead time) or ideal.
    #[arg(long, default_value = "lag")]
    plant: String,
    /// Per-cycle CSV log.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Run the emulator under SCHED_FIFO with this priority (1–99).
    #[arg(long)]
    rt_priority: Option<i32>,
}

fn print_emulator(r: &EmulatorReport) {
    println!(
        "emulator: {} cycles, {} replies on time, {} late or missing, {} bad, {} clamped to AxisCorr's limits (by at most {:.6}°); round trip p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs{}",
        r.cycles,
        r.on_time,
        r.late,
        r.bad_replies,
        r.clamped,
        r.clamped_by_deg,
        r.round_trip.p50_us,
        r.round_trip.p99_us,
        r.round_trip.p999_us,
        r.round_trip.max_us,
        r.stopped.as_ref().map_or(String::new(), |s| format!("; {s}"))
    );
}

fn start_joints(model: &regler::Model, s: &Option<String>) -> Result<Joints, String> {
    match s {
        Some(s) => parse_angles("--start", s),
        None => regler::ik::start_configuration(model, &Task::five_d(), &regler::trajectory::Trajectory::eq12().sample(0.0).0, None)
            .map_err(|e| e.to_string()),
    }
}

fn emulator_config(
    model: regler::Model,
    protocol: &ProtocolArgs,
    target: SocketAddr,
    start: Joints,
    duration: f64,
    plant: &str,
) -> Result<EmulatorConfig, String> {
    if !(duration.is_finite() && duration > 0.0) {
        return Err(format!("--duration must be positive, got {duration}"));
    }
    let cycles = (duration / protocol.cycle.ts()).round() as u64;
    let mut e = EmulatorConfig::kr_c4(target, model, start, cycles);
    e.cycle = protocol.cycle.ts();
    e.ipoc_step = protocol.cycle.ipoc_step();
    e.protocol = protocol.config();
    e.plant = match plant {
        "lag" => PlantKind::kuka_like(),
        "ideal" => PlantKind::Ideal,
        p => return Err(format!("--plant `{p}`: lag or ideal")),
    };
    Ok(e)
}

pub fn cmd_emulate(a: &EmulateArgs) -> Result<(), String> {
    if let Some(log) = &a.log {
        crate::files::fresh_file(log, "--log")?;
    }
    let model = load_model(&a.model)?;
    let start = start_joints(&model, &a.start)?;
    let mut e = emulator_config(model, &a.protocol, a.target, start, a.duration, &a.plant)?;
    e.holdon = !a.holdon0;
    e.max_late = a.max_late;
    e.log = a.log.clone();
    e.rt_priority = a.rt_priority;
    println!("regler emulate: robot stand-in sending to {} every {} s for {} s", a.target, e.cycle, a.duration);
    let r = emulator::run(&e, Arc::new(AtomicBool::new(false))).map_err(|err| err.to_string())?;
    print_emulator(&r);
    match r.stopped {
        Some(s) => Err(s),
        None => Ok(()),
    }
}

#[derive(Args)]
pub struct SendPosesArgs {
    /// The daemon's pose port.
    #[arg(long, default_value = "127.0.0.1:59153")]
    to: SocketAddr,
    /// Trajectory to stream (as for simulate).
    #[arg(long, default_value = "eq12")]
    trajectory: String,
    /// Stream time (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 20.0)]
    duration: f64,
    /// Message period (ms).
    #[arg(long, default_value_t = 4)]
    period_ms: u64,
}

pub fn cmd_send_poses(a: &SendPosesArgs) -> Result<(), String> {
    let tr = parse_trajectory(&a.trajectory)?;
    let s = UdpSocket::bind("0.0.0.0:0").map_err(|e| e.to_string())?;
    let t0 = Instant::now();
    let period = Duration::from_millis(a.period_ms.max(1));
    let mut seq = 0u64;
    let session = regler_rsi::pose_stream::new_session_id();
    println!("regler send-poses: {} to {} every {} ms for {} s", tr.describe(), a.to, a.period_ms, a.duration);
    while t0.elapsed().as_secs_f64() < a.duration {
        seq += 1;
        let t = t0.elapsed().as_secs_f64();
        let (x, v) = tr.sample(t);
        let msg = PoseMessage { seq, t, pose: x.into(), vel: v.into(), session: Some(session) };
        s.send_to(serde_json::to_string(&msg).expect("json").as_bytes(), a.to).map_err(|e| format!("sending to {}: {e}", a.to))?;
        std::thread::sleep((t0 + period * seq as u32).saturating_duration_since(Instant::now()));
    }
    println!("sent {seq} poses");
    Ok(())
}

#[derive(Args)]
pub struct DemoArgs {
    #[command(flatten)]
    control: ControlArgs,
    #[command(flatten)]
    protocol: ProtocolArgs,
    #[command(flatten)]
    session: SessionArgs,
    /// Trajectory played back through the daemon.
    #[arg(long, default_value = "eq12")]
    trajectory: String,
    /// Run time (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 10.0)]
    duration: f64,
    /// Folder for the daemon's and the emulator's logs.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
}

/// Daemon and emulator in one process over loopback; returns both reports.
pub fn run_demo(a: &DemoArgs) -> Result<(DaemonReport, EmulatorReport), String> {
    crate::files::fresh_dir(&a.out, "--out")?;
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let tr = parse_trajectory(&a.trajectory)?;
    let sock = UdpSocket::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
    let addr = sock.local_addr().map_err(|e| e.to_string())?;
    let cfg = daemon_config(
        &a.control,
        &a.protocol,
        &a.session,
        addr,
        Some("127.0.0.1".parse().expect("ip")),
        PoseSource::Playback(tr.clone()),
        100,
        Some(a.out.join("daemon.csv")),
    )?;
    let mut cfg = cfg;
    cfg.status = std::io::stderr().is_terminal();
    let model = cfg.model.clone();
    let start = regler::ik::start_configuration(&model, &cfg.controller.task, &tr.sample(0.0).0, None).map_err(|e| e.to_string())?;
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let d =
        std::thread::Builder::new().name("rsi-daemon".into()).spawn(move || daemon::run_on(sock, &cfg, s2)).map_err(|e| e.to_string())?;
    let mut e = emulator_config(model, &a.protocol, addr, start, a.duration, "lag")?;
    e.log = Some(a.out.join("emulator.csv"));
    let er = emulator::run(&e, Arc::new(AtomicBool::new(false))).map_err(|err| err.to_string());
    stop.store(true, Ordering::Relaxed);
    let dr = d.join().map_err(|_| "daemon thread panicked".to_string())?.map_err(|e| e.to_string())?;
    Ok((dr, er?))
}

pub fn cmd_demo(a: &DemoArgs) -> Result<(), String> {
    println!("regler demo: daemon and KUKA emulator over loopback, {} for {} s, logs in {}", a.trajectory, a.duration, a.out.display());
    let (dr, er) = run_demo(a)?;
    print_daemon(&dr);
    print_emulator(&er);
    let tr = parse_trajectory(&a.trajectory)?;
    let ts = a.protocol.cycle.ts();
    // The session rests until its IPOC step is known and its clock starts with the first
    // cycle: robot cycle k is trajectory time (k − rest)·Ts.
    let rest = dr.starts + dr.resting;
    let err = er
        .samples
        .iter()
        .filter(|s| s.k >= rest)
        .skip((1.0 / ts) as usize)
        .map(|s| (tr.sample((s.k - rest) as f64 * ts).0.fixed_rows::<3>(0) - s.pose.fixed_rows::<3>(0)).norm())
        .fold(0.0, f64::max);
    println!(
        "cabin: max position error after the first second of the session clock {:.2} mm (servo lag included; the first {rest} cycles at rest while the IPOC step is measured)",
        err * 1e3
    );
    match er.stopped {
        Some(s) => Err(s),
        None => Ok(()),
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ControllerArg {
    /// KR C4 with KSS 8.5 or later, RSI 4.x (an .rsix context).
    KrC4,
    /// KR C4 with KSS 8.2/8.3, RSI 3.x (.rsi.xml object file, .rsi and .rsi.diagram for RSI Visual).
    KrC4Rsi3,
    /// KR C2, RSI 2.x (12 ms).
    KrC2,
}

#[derive(Args)]
pub struct RobotConfigArgs {
    /// Robot model file: TOML, or URDF (with its side file: the same name ending in .regler.toml); default: the embedded KR 500.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Robot controller.
    #[arg(long, value_enum, default_value = "kr-c4")]
    controller: ControllerArg,
    /// The PC's address as the robot controller reaches it.
    #[arg(long, default_value = "192.168.1.100")]
    pc_address: String,
    /// The daemon's RSI port.
    #[arg(long, default_value_t = 59152)]
    port: u16,
    /// The robot's interpolation cycle on a KR C4: kr-c4 = 4 ms (RSI_ON #IPO_FAST), kr-c2 =
    /// 12 ms (#IPO); run `regler serve` with the same --cycle. A KR C2 runs 12 ms only.
    #[arg(long, value_enum)]
    cycle: Option<CycleArg>,
    /// Late packets after which the robot stops RSI (ETHERNET Timeout), 1–124: below the
    /// daemon's default session gap of 125 cycles.
    #[arg(long, default_value_t = 100)]
    max_late: u32,
    /// Folder to write into.
    #[arg(long, default_value = "out/robot")]
    out: PathBuf,
}

pub fn cmd_robot_config(a: &RobotConfigArgs) -> Result<(), String> {
    let model = load_model(&a.model)?;
    use regler_rsi::robot_config::{Controller, Cycle, RobotConfigOptions};
    let cycle = match (a.controller, a.cycle) {
        (ControllerArg::KrC2, Some(CycleArg::KrC4)) => return Err("--cycle kr-c4: a KR C2 runs RSI at 12 ms only".into()),
        (_, Some(CycleArg::KrC2)) | (ControllerArg::KrC2, None) => Cycle::Ipo,
        _ => Cycle::IpoFast,
    };
    let gap = regler_rsi::session::DEFAULT_GAP_CYCLES;
    if a.max_late == 0 || a.max_late as u64 >= gap {
        return Err(format!(
            "--max-late {}: between 1 and {} (below the daemon's session gap of {gap} cycles, so that a robot program can no \
             longer be running when the daemon takes a new reference)",
            a.max_late,
            gap - 1
        ));
    }
    let o = RobotConfigOptions { pc_address: a.pc_address.clone(), port: a.port, max_late: a.max_late, cycle, ..Default::default() };
    let c = match a.controller {
        ControllerArg::KrC4 => Controller::KrC4,
        ControllerArg::KrC4Rsi3 => Controller::KrC4Rsi3,
        ControllerArg::KrC2 => Controller::KrC2,
    };
    let files = regler_rsi::robot_config::files(&model, c, &o);
    for (name, _) in &files {
        crate::files::fresh_file(&a.out.join(name), "--out")?;
    }
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    for (name, text) in &files {
        let p = a.out.join(name);
        crate::output::write_file(&p, text).map_err(|e| format!("{}: {e}", p.display()))?;
        println!("wrote {}", p.display());
    }
    Ok(())
}
