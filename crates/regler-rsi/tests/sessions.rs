//! The daemon against scripted robots on loopback: session lifecycle, IPOC rules, the
//! robot clock, plausibility, the sender lock, and a client whose packets differ from the
//! project's emulator in the ways real RSI clients do.
//!
//! The scripted robot is an ideal servo on the RSI semantics: in absolute mode its set-point
//! is its RSI start pose plus the correction (a new RSI session starts from where it
//! stands), without a reply in time it holds its set-point (HOLDON), and it leaves RSI when a
//! reply carries the stop flag.

mod common;
use common::{daemon_config, serial, start_daemon};
use regler::limits::JointLimits;
use regler::trajectory::Trajectory;
use regler::{Model, Task};
use regler_rsi::daemon::{DaemonConfig, PoseSource};
use regler_rsi::protocol::{self, ProtocolConfig, ReplyBuffer, RobotPacket};
use regler_rsi::session::{Reason, State};
use std::fmt::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

fn kr_c4_daemon(m: &Model) -> DaemonConfig {
    daemon_config(m, PoseSource::Playback(Trajectory::eq12()))
}

fn eq12_start(m: &Model) -> [f64; 6] {
    let q = regler::ik::start_configuration(m, &Task::five_d(), &Trajectory::eq12().sample(0.0).0, None).unwrap();
    std::array::from_fn(|i| q[i].to_degrees())
}

/// How the scripted robot writes its packets.
#[derive(Clone, Copy, PartialEq)]
enum Format {
    /// As the project's emulator (`protocol::build_robot_packet`).
    Ours,
    /// As other clients do: a space before `/>`, long float strings, ASPos constant at the
    /// RSI start pose, attributes in another order, a `<Delay>` with extra attributes.
    Foreign,
}

/// One robot cycle as the scripted robot saw it.
#[derive(Clone, Copy, Debug)]
struct Step {
    /// Set-point after the cycle (deg).
    set: [f64; 6],
    /// The cycle got no reply in time (the set-point was held).
    missed: bool,
    /// First cycle of a robot-side RSI session.
    session_start: bool,
    /// The reply carried the stop flag.
    stop: bool,
}

struct Robot {
    sock: UdpSocket,
    target: SocketAddr,
    cycle: Duration,
    ipoc: u64,
    ipoc_step: u64,
    base: [f64; 6],
    set: [f64; 6],
    format: Format,
    cfg: ProtocolConfig,
    t_next: Instant,
    steps: Vec<Step>,
    new_session: bool,
    stopped: bool,
    /// Resend the same packet when no reply came within this long.
    resend_after: Option<Duration>,
    resends: u64,
    /// AIPos override for the next packets (implausible values).
    aipos_override: Option<[f64; 6]>,
    /// Late replies so far (the robot's Delay counter).
    late: u64,
    /// Treat every n-th reply as late (not applied), 0: never.
    ignore_every: usize,
    /// Treat the replies of these cycles as late (a run of misses).
    ignore_run: std::ops::Range<usize>,
    /// Every n-th cycle the first reply is lost (the client resends after its timeout), 0: never.
    lose_first_every: usize,
    /// Wait for every reply (up to 1 s) instead of the cycle deadline: only the misses the
    /// test makes happen, whatever the machine's load.
    lockstep: bool,
    /// (cycle, ms): before sending that cycle's packet the robot stalls this long (a late
    /// robot thread: it misses that cycle's reply and the next ones while it catches up).
    stall: Option<(usize, u64)>,
}

impl Robot {
    fn new(target: SocketAddr, start: [f64; 6], cycle_s: f64, ipoc0: u64, ipoc_step: u64) -> Robot {
        Robot {
            sock: UdpSocket::bind("127.0.0.1:0").unwrap(),
            target,
            cycle: Duration::from_secs_f64(cycle_s),
            ipoc: ipoc0,
            ipoc_step,
            base: start,
            set: start,
            format: Format::Ours,
            cfg: ProtocolConfig::default(),
            t_next: Instant::now(),
            steps: Vec::new(),
            new_session: true,
            stopped: false,
            resend_after: None,
            resends: 0,
            aipos_override: None,
            late: 0,
            ignore_every: 0,
            ignore_run: 0..0,
            lose_first_every: 0,
            lockstep: false,
            stall: None,
        }
    }

    fn packet(&self, ipoc: u64) -> Vec<u8> {
        let aipos = self.aipos_override.unwrap_or(self.set);
        match self.format {
            Format::Ours => {
                let mut b = ReplyBuffer::default();
                let p = RobotPacket { ipoc, aipos: Some(aipos), aspos: Some(self.set), delay: Some(self.late), ..Default::default() };
                protocol::build_robot_packet(&mut b, &self.cfg, &p).unwrap();
                b.as_bytes().to_vec()
            }
            Format::Foreign => {
                let mut s = String::from("<Rob TYPE=\"KUKA\">\r\n  <RIst X=\"1815.000000000001\" Y=\"-0.000000000000\" Z=\"3384.250000000000\" A=\"0.0\" B=\"0.0\" C=\"180.0\" />\r\n");
                s.push_str("  <AIPos");
                // Attributes in reverse order, 12 decimals.
                for i in (0..6).rev() {
                    write!(s, " A{}=\"{:.12}\"", i + 1, aipos[i]).unwrap();
                }
                s.push_str(" />\r\n  <ASPos");
                for i in 0..6 {
                    // Constant: the RSI start pose.
                    write!(s, " A{}=\"{:.12}\"", i + 1, self.base[i]).unwrap();
                }
                write!(s, " />\r\n  <Delay D=\"{}\" Unit=\"cycles\" />\r\n  <IPOC>{ipoc}</IPOC>\r\n</Rob>\r\n", self.late).unwrap();
                s.into_bytes()
            }
        }
    }

    /// Send `bytes` and wait for a reply echoing `ipoc` until `deadline`.
    fn exchange(&mut self, bytes: &[u8], ipoc: u64, deadline: Instant) -> Option<protocol::Reply> {
        self.sock.send_to(bytes, self.target).unwrap();
        let mut buf = [0u8; 2048];
        let mut resend_at = self.resend_after.map(|d| Instant::now() + d);
        let mut lose = self.lose_first_every > 0 && (self.steps.len() + 1) % self.lose_first_every == 0;
        loop {
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            let until = resend_at.map_or(deadline, |r| r.min(deadline));
            self.sock.set_read_timeout(Some((until - now).max(Duration::from_micros(50)))).unwrap();
            match self.sock.recv_from(&mut buf) {
                Ok((n, _)) => {
                    if let Ok(r) = protocol::parse_reply(&buf[..n], &self.cfg) {
                        if r.ipoc == ipoc {
                            if std::mem::take(&mut lose) {
                                // Lost on the way: wait for the client's timeout, then resend.
                                continue;
                            }
                            return Some(r);
                        }
                    }
                }
                Err(_) => {
                    if resend_at.is_some_and(|r| Instant::now() >= r) {
                        self.resends += 1;
                        self.sock.send_to(bytes, self.target).unwrap();
                        resend_at = None;
                    }
                }
            }
        }
    }

    /// One robot cycle: wait for the tick, send, apply the reply (or hold).
    fn cycle(&mut self) {
        if self.stopped {
            return;
        }
        while Instant::now() < self.t_next {
            std::thread::sleep(Duration::from_micros(200));
        }
        if let Some((at, ms)) = self.stall {
            if self.steps.len() == at {
                std::thread::sleep(Duration::from_millis(ms));
            }
        }
        let deadline = if self.lockstep { Instant::now() + Duration::from_secs(1) } else { self.t_next + self.cycle };
        self.t_next += self.cycle;
        let ipoc = self.ipoc;
        self.ipoc += self.ipoc_step;
        let bytes = self.packet(ipoc);
        let mut reply = self.exchange(&bytes, ipoc, deadline);
        if (self.ignore_every > 0 && (self.steps.len() + 1) % self.ignore_every == 0) || self.ignore_run.contains(&self.steps.len()) {
            reply = None;
        }
        let session_start = std::mem::take(&mut self.new_session);
        let mut stop = false;
        match reply {
            Some(r) => {
                self.set = std::array::from_fn(|i| self.base[i] + r.ak[i]);
                stop = r.stop;
            }
            None => self.late += 1,
        }
        self.steps.push(Step { set: self.set, missed: reply.is_none(), session_start, stop });
        if stop {
            self.stopped = true;
        }
    }

    fn run(&mut self, cycles: usize) {
        for _ in 0..cycles {
            self.cycle();
        }
    }

    /// End the robot's RSI session (silence) and start a new one from where it stands.
    fn restart(&mut self, silence: Duration) {
        std::thread::sleep(silence);
        self.ipoc += (silence.as_secs_f64() / self.cycle.as_secs_f64()) as u64 * self.ipoc_step;
        self.t_next = Instant::now();
        self.base = self.set;
        self.new_session = true;
        self.stopped = false;
    }

    /// A datagram from the robot's own socket (no reply expected).
    fn send_raw(&self, bytes: &[u8]) {
        self.sock.send_to(bytes, self.target).unwrap();
    }
}

/// Every set-point step within the velocity and acceleration limits, from rest at each
/// robot-side session start; across n held cycles (the robot's own hold, HOLDON) the velocity
/// changes by at most n + 1 cycles of the acceleration limit (the daemon resumes with the
/// velocity the servo can still have); a joint outside its range never moves further out.
/// Tolerances: the 6-decimal corrections.
fn assert_within_limits(m: &Model, steps: &[Step], start: &[f64; 6], ts: f64) {
    let l = JointLimits::of(m);
    let round_v = 1e-6 / ts;
    let round_a = 2.0 * 1e-6 / (ts * ts);
    let mut prev = *start;
    let mut v_prev = [0.0; 6];
    let mut held = 0u32;
    for (k, s) in steps.iter().enumerate() {
        if s.session_start {
            v_prev = [0.0; 6];
            held = 0;
        }
        if s.missed {
            prev = s.set;
            held += 1;
            continue;
        }
        for i in 0..6 {
            let v = (s.set[i] - prev[i]) / ts;
            let a = (v - v_prev[i]) / ts / (held + 1) as f64;
            assert!(v.abs() <= l.v_max[i].to_degrees() + round_v, "cycle {k}: velocity of A{} {v:.3}°/s", i + 1);
            assert!(
                a.abs() <= l.a_max[i].to_degrees() + round_a,
                "cycle {k}: acceleration of A{} {a:.1}°/s² ({held} held before); steps around: {:?}",
                i + 1,
                &steps[k.saturating_sub(3)..(k + 2).min(steps.len())]
                    .iter()
                    .map(|s| (s.set[i], s.missed, s.session_start))
                    .collect::<Vec<_>>()
            );
            let (lo, hi) = (l.q_min[i].to_degrees(), l.q_max[i].to_degrees());
            let out = |q: f64| (lo - q).max(q - hi).max(0.0);
            assert!(out(s.set[i]) <= out(prev[i]) + 1e-4, "cycle {k}: A{} moved further outside its range", i + 1);
            v_prev[i] = v;
        }
        held = 0;
        prev = s.set;
    }
}

fn max_abs_diff(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    (0..6).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max)
}

#[test]
fn a_second_session_starts_at_rest_from_its_own_reference() {
    let _g = serial();
    let m = Model::kr500();
    let d = start_daemon(kr_c4_daemon(&m));
    let start = eq12_start(&m);
    let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
    r.run(400);
    let moved = max_abs_diff(&r.set, &start);
    assert!(moved > 1.0, "the first session moved the arm ({moved:.2}°)");
    // The RSI program ends; 0.7 s later the next one starts where the arm stands.
    let n1 = r.steps.len();
    r.restart(Duration::from_millis(700));
    let before = r.set;
    r.run(300);
    let dr = d.finish();
    let first = &r.steps[n1];
    assert!(first.session_start);
    assert!(max_abs_diff(&first.set, &before) < 1e-9, "the first reply of session 2 is a zero correction");
    assert_within_limits(&m, &r.steps, &start, 0.004);
    assert_eq!(dr.session.sessions, 2);
    assert!(dr.transitions.iter().any(|t| matches!(t.reason, Reason::Silence { .. }) && t.to == State::Idle));
    assert_eq!(dr.session.unconfirmed, 0);
}

#[test]
fn starts_outside_the_ranges_are_eased_in_or_refused() {
    let _g = serial();
    let m = Model::kr500();
    // ROS-Industrial's start pose: A3 = 90° (12° outside) and A5 = 90° (32° outside).
    let ros = [0.0, -90.0, 90.0, 0.0, 90.0, 0.0];
    let d = start_daemon(kr_c4_daemon(&m));
    let mut r = Robot::new(d.addr, ros, 0.004, 5_000, 4);
    r.run(750);
    let dr = d.finish();
    assert_within_limits(&m, &r.steps, &ros, 0.004);
    assert!(r.set[2] < 78.0 + 1e-6 && r.set[4] < 58.0 + 1e-6, "eased into the ranges in 3 s: {:?}", r.set);
    assert_eq!(dr.session.stops, 0);
    assert_eq!(dr.refused_starts, 0);
    assert!(r.steps.iter().all(|s| !s.stop));
    // A5 = 150°: beyond the 40° margin. The arm stays at rest and the robot is told to stop.
    let far = [0.0, -90.0, 60.0, 0.0, 150.0, 0.0];
    let d = start_daemon(kr_c4_daemon(&m));
    let mut r = Robot::new(d.addr, far, 0.004, 5_000, 4);
    r.run(60);
    let dr = d.finish();
    assert!(r.stopped, "the stop flag came");
    let stop_at = r.steps.iter().position(|s| s.stop).unwrap();
    assert!((24..=27).contains(&stop_at), "stop after 25 implausible cycles, got {stop_at}");
    assert!(r.steps.iter().all(|s| max_abs_diff(&s.set, &far) < 1e-9), "the arm never moved");
    assert_eq!(dr.refused_starts, 1, "the controller refused the start");
    assert!(dr.transitions.iter().any(|t| matches!(t.reason, Reason::StopSent { .. })));
    assert_eq!(dr.state, State::Ended);
    assert!(dr.transitions.iter().any(|t| matches!(t.reason, Reason::Implausible(_))));
}

#[test]
fn a_stray_ipoc_far_ahead_and_a_second_sender_do_not_disturb_the_session() {
    let _g = serial();
    let m = Model::kr500();
    let d = start_daemon(kr_c4_daemon(&m));
    let start = eq12_start(&m);
    let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
    r.run(100);
    // From the robot's own socket: one packet with an IPOC far ahead.
    r.send_raw(&r.packet(900_000_000));
    // From another port on the same address: valid packets.
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    for k in 0..5 {
        stranger.send_to(&r.packet(r.ipoc + k), d.addr).unwrap();
    }
    r.run(200);
    stranger.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
    let mut b = [0u8; 512];
    assert!(stranger.recv_from(&mut b).is_err(), "the second sender got a reply");
    let dr = d.finish();
    assert_eq!(dr.session.sessions, 1, "{:?}", dr.transitions);
    assert_eq!((dr.session.unconfirmed, dr.session.strays), (1, 1));
    assert_eq!(dr.session.wrong_sender, 5);
    // Every real packet was answered (on a loaded machine some replies may come late).
    assert_eq!(dr.replies, 300, "{dr:?}");
    assert_within_limits(&m, &r.steps, &start, 0.004);
}

#[test]
fn a_repeated_ipoc_gets_the_same_reply_and_no_new_cycle() {
    let _g = serial();
    let m = Model::kr500();
    let d = start_daemon(kr_c4_daemon(&m));
    let start = eq12_start(&m);
    let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
    r.run(50);
    let bytes = r.packet(r.ipoc);
    let mut buf = [0u8; 1024];
    r.sock.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let mut replies = Vec::new();
    for _ in 0..3 {
        r.sock.send_to(&bytes, d.addr).unwrap();
        let (n, _) = r.sock.recv_from(&mut buf).unwrap();
        replies.push(buf[..n].to_vec());
    }
    let dr = d.finish();
    assert_eq!(replies[0], replies[1]);
    assert_eq!(replies[1], replies[2]);
    assert_eq!(dr.session.repeated, 2);
    // 51 robot packets: a start, some at rest, the others one cycle each; the 2 repeats none.
    assert_eq!(dr.replies, 53);
    assert_eq!(dr.starts + dr.resting + dr.cycles, 51, "{dr:?}");
}

#[test]
fn extra_packets_within_a_robot_cycle_run_no_controller_cycle() {
    let _g = serial();
    let m = Model::kr500();
    let d = start_daemon(kr_c4_daemon(&m));
    let start = eq12_start(&m);
    let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
    let mut buf = [0u8; 1024];
    for k in 0..300 {
        r.cycle();
        if k % 3 == 0 {
            // Two extra packets with in-between IPOCs, answered but without a cycle.
            for extra in 1..=2 {
                let ipoc = r.ipoc - 4 + extra;
                r.sock.send_to(&r.packet(ipoc), d.addr).unwrap();
                r.sock.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
                // Skip a late reply of an earlier cycle still in the socket.
                loop {
                    let (n, _) = r.sock.recv_from(&mut buf).expect("the extra packet is answered");
                    if protocol::parse_reply(&buf[..n], &r.cfg).unwrap().ipoc == ipoc {
                        break;
                    }
                }
            }
        }
    }
    let dr = d.finish();
    assert_eq!(dr.session.extra, 200);
    assert_eq!(dr.starts + dr.resting + dr.cycles, 300, "one cycle per robot cycle: {dr:?}");
    assert_within_limits(&m, &r.steps, &start, 0.004);
}

#[test]
fn replies_the_robot_did_not_apply_are_caught_up_within_the_limits() {
    let _g = serial();
    let m = Model::kr500();
    let d = start_daemon(kr_c4_daemon(&m));
    let start = eq12_start(&m);
    let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
    // Every 7th reply counts as late: the robot holds its set-point and its Delay rises.
    r.ignore_every = 7;
    r.lockstep = true;
    r.format = Format::Foreign; // ASPos constant: the daemon must not trust it
    r.run(500);
    let dr = d.finish();
    assert_eq!(r.late, 71);
    assert_eq!(dr.delayed, 71, "the one after the last ignored reply is seen too");
    assert_within_limits(&m, &r.steps, &start, 0.004);
    assert_eq!(dr.session.implausible, 0, "{:?}", dr.transitions);
    // A run of 20 missed replies in a row (more than any fixed history would hold).
    let d = start_daemon(kr_c4_daemon(&m));
    let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
    r.lockstep = true;
    r.ignore_run = 300..320;
    r.run(400);
    d.finish();
    assert_eq!(r.late, 20);
    assert_within_limits(&m, &r.steps, &start, 0.004);
}

#[test]
fn a_stalled_robot_catching_up_stays_within_the_limits() {
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    for (format, ms) in [(Format::Ours, 10), (Format::Foreign, 10), (Format::Foreign, 13), (Format::Ours, 30)] {
        let d = start_daemon(kr_c4_daemon(&m));
        let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
        r.format = format;
        r.stall = Some((200, ms));
        r.run(300);
        let dr = d.finish();
        assert!(r.late >= 2, "{ms} ms stall: {} late", r.late);
        assert!(dr.delayed >= 1);
        assert_within_limits(&m, &r.steps, &start, 0.004);
    }
}

/// A UDP relay between the robot and the daemon that holds the `at`-th robot packet for `ms`
/// (as a daemon thread descheduled that long would); returns the robot-side address.
fn stalling_relay(daemon: SocketAddr, at: usize, ms: u64, stop: Arc<AtomicBool>) -> (SocketAddr, JoinHandle<()>) {
    let front = UdpSocket::bind("127.0.0.1:0").unwrap();
    let back = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = front.local_addr().unwrap();
    front.set_nonblocking(true).unwrap();
    back.set_nonblocking(true).unwrap();
    let h = std::thread::spawn(move || {
        let mut robot = None;
        let mut n = 0usize;
        let mut buf = [0u8; 4096];
        while !stop.load(Ordering::Relaxed) {
            let mut idle = true;
            if let Ok((len, from)) = front.recv_from(&mut buf) {
                robot = Some(from);
                n += 1;
                if n == at {
                    std::thread::sleep(Duration::from_millis(ms));
                }
                back.send_to(&buf[..len], daemon).unwrap();
                idle = false;
            }
            if let Ok((len, _)) = back.recv_from(&mut buf) {
                if let Some(r) = robot {
                    front.send_to(&buf[..len], r).unwrap();
                }
                idle = false;
            }
            if idle {
                std::thread::sleep(Duration::from_micros(50));
            }
        }
    });
    (addr, h)
}

#[test]
fn a_stalled_daemon_catching_up_stays_within_the_limits() {
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    for (format, ms) in [(Format::Ours, 10), (Format::Foreign, 10), (Format::Foreign, 14), (Format::Ours, 30)] {
        let d = start_daemon(kr_c4_daemon(&m));
        let stop = Arc::new(AtomicBool::new(false));
        let (relay, h) = stalling_relay(d.addr, 200, ms, stop.clone());
        let mut r = Robot::new(relay, start, 0.004, 1_000_000, 4);
        r.format = format;
        r.run(300);
        stop.store(true, Ordering::Relaxed);
        h.join().unwrap();
        let dr = d.finish();
        assert!(r.late >= 2, "{ms} ms stall: {} late", r.late);
        assert!(dr.delayed >= 1);
        assert_within_limits(&m, &r.steps, &start, 0.004);
    }
}

#[test]
fn ipoc_plus_one_under_kr_c4_is_detected_and_the_clock_stays_right() {
    let _g = serial();
    let m = Model::kr500();
    let d = start_daemon(kr_c4_daemon(&m));
    let start = eq12_start(&m);
    let mut r = Robot::new(d.addr, start, 0.004, 0, 1);
    r.run(750);
    let dr = d.finish();
    assert!(dr.transitions.iter().any(|t| t.reason == Reason::StepDetected { step: 1, configured: 4 }), "{:?}", dr.transitions);
    // After 3 s the arm is where eq. 12 is at 3 s, not at 0.75 s (a 4× slow clock).
    let q: regler::kinematics::Joints = nalgebra::Vector6::from_fn(|i, _| r.set[i].to_radians());
    let x = regler::kinematics::tool_pose(&regler::kinematics::forward(&m, &q));
    let tr = Trajectory::eq12();
    let err_right = (x.fixed_rows::<3>(0) - tr.sample(3.0).0.fixed_rows::<3>(0)).norm();
    let err_slow = (x.fixed_rows::<3>(0) - tr.sample(0.75).0.fixed_rows::<3>(0)).norm();
    assert!(err_right < 0.05 && err_right < err_slow / 4.0, "at 3 s: {err_right:.3} m from x(3 s), {err_slow:.3} m from x(0.75 s)");
    assert_within_limits(&m, &r.steps, &start, 0.004);
}

#[test]
fn implausible_measurements_brake_and_the_robot_is_told_to_stop() {
    let _g = serial();
    let m = Model::kr500();
    let d = start_daemon(kr_c4_daemon(&m));
    let start = eq12_start(&m);
    let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
    // Written with 12 decimals (1e308 has no room in a fixed-size packet buffer).
    r.format = Format::Foreign;
    r.run(300);
    // Finite nonsense: a few single glitches first (braking, then back to running) ...
    for bad in [1e308, 720.0, -3600.0] {
        let mut q = r.set;
        q[1] = bad;
        r.aipos_override = Some(q);
        r.cycle();
        r.aipos_override = None;
        r.run(20);
    }
    assert!(!r.stopped);
    // ... then nonsense for good: the robot is told to stop after 25 cycles.
    let mut q = r.set;
    q[0] = 720.0;
    r.aipos_override = Some(q);
    let n = r.steps.len();
    r.run(40);
    let dr = d.finish();
    assert!(r.stopped);
    let stop_at = r.steps[n..].iter().position(|s| s.stop).unwrap();
    // The 25th implausible cycle ends the session; the stop flag follows once the braked
    // set-point stands still (ExitMoveCorr leaves sensor-guided motion at that reply).
    let ended_at = 24;
    assert!(stop_at > ended_at && stop_at < ended_at + 100, "stop flag at {stop_at}");
    let (a, b) = (&r.steps[n + stop_at - 1], &r.steps[n + stop_at]);
    assert!(max_abs_diff(&a.set, &b.set) < 1e-9, "at rest when the stop came: {:?} → {:?}", a.set, b.set);
    assert!(max_abs_diff(&r.steps[n + ended_at].set, &r.steps[n + ended_at - 1].set) > 1e-3, "still moving when the session ended");
    assert_eq!(dr.stop_replies, 1);
    assert_eq!(dr.session.implausible, 28, "an ended session brakes without judging the measurement");
    assert_eq!(dr.session.stops, 1);
    assert_within_limits(&m, &r.steps, &start, 0.004);
}

#[test]
fn a_foreign_kr_c2_client_with_resends_is_served() {
    let _g = serial();
    let m = Model::kr500();
    let mut cfg = kr_c4_daemon(&m);
    cfg.controller.ts = 0.012;
    cfg.session = regler_rsi::session::SessionConfig::new(&m, 0.012, 1);
    cfg.session.robot = Some("127.0.0.1".parse().unwrap());
    let d = start_daemon(cfg);
    let start = eq12_start(&m);
    // IPOC from 0, +1 per 12 ms cycle; resends after 2 ms without a reply, and every 10th
    // cycle the first reply is lost on the way.
    let mut r = Robot::new(d.addr, start, 0.012, 0, 1);
    r.format = Format::Foreign;
    r.resend_after = Some(Duration::from_millis(2));
    r.lose_first_every = 10;
    r.run(250);
    let dr = d.finish();
    // Every packet and every resend answered (on a loaded machine some replies may come late).
    assert_eq!(dr.replies, 250 + dr.session.repeated, "{dr:?}");
    assert_eq!(dr.session.sessions, 1);
    assert_eq!(dr.total_rejected(), 0, "{:?}", dr.rejected_parse);
    assert!(dr.transitions.iter().any(|t| t.reason == Reason::StepDetected { step: 1, configured: 1 }));
    // The resends were answered, without a cycle.
    assert!(r.resends >= 25, "{}", r.resends);
    assert_eq!(dr.session.repeated, r.resends);
    assert_eq!(dr.starts + dr.resting + dr.cycles, 250, "{dr:?}");
    assert_within_limits(&m, &r.steps, &start, 0.012);
    // It follows eq. 12 (3 s at 12 ms).
    let q: regler::kinematics::Joints = nalgebra::Vector6::from_fn(|i, _| r.set[i].to_radians());
    let x = regler::kinematics::tool_pose(&regler::kinematics::forward(&m, &q));
    let err = (x.fixed_rows::<3>(0) - Trajectory::eq12().sample(2.988).0.fixed_rows::<3>(0)).norm();
    assert!(err < 0.05, "{err:.3} m");
}

#[test]
fn idle_exit_fires_when_no_robot_ever_connects() {
    let _g = serial();
    let m = Model::kr500();
    let mut cfg = kr_c4_daemon(&m);
    cfg.idle_stop = Some(Duration::from_millis(300));
    let sock = UdpSocket::bind(cfg.bind).unwrap();
    let t0 = std::time::Instant::now();
    let report = regler_rsi::daemon::run_on(sock, &cfg, Arc::new(AtomicBool::new(false))).unwrap();
    let took = t0.elapsed();
    assert!(took >= Duration::from_millis(300) && took < Duration::from_secs(3), "{took:?}");
    assert_eq!(report.cycles, 0);
}

#[test]
fn at_shutdown_the_daemon_brakes_to_rest_before_it_tells_the_robot_to_stop() {
    let _g = serial();
    let m = Model::kr500();
    let d = start_daemon(kr_c4_daemon(&m));
    let start = eq12_start(&m);
    let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
    r.lockstep = true;
    r.run(400);
    let moving = max_abs_diff(&r.steps[399].set, &r.steps[398].set);
    assert!(moving > 1e-3, "moving when Ctrl-C comes: {moving}");
    // Ctrl-C while the robot runs: braking cycles, then Stop = 1 with the set-point at rest.
    d.request_stop();
    r.run(400);
    let dr = d.finish();
    assert!(r.stopped, "the robot was told to stop");
    let at = r.steps.iter().position(|s| s.stop).unwrap();
    assert!(at > 400 && at < 400 + 250, "stop flag at cycle {at}");
    assert!(max_abs_diff(&r.steps[at].set, &r.steps[at - 1].set) < 1e-9, "at rest when the stop came");
    assert_eq!(dr.stop_replies, 1);
    assert!(dr.transitions.iter().any(|t| t.reason == Reason::Shutdown));
    assert_within_limits(&m, &r.steps, &start, 0.004);
}

#[test]
fn a_dry_run_never_moves_the_robot_and_judges_the_link() {
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let mut cfg = kr_c4_daemon(&m);
    cfg.dry_run = Some(Duration::from_millis(600));
    let d = start_daemon(cfg.clone());
    let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
    r.lockstep = true;
    r.run(300);
    let dr = d.finish();
    assert!(r.steps.iter().all(|s| max_abs_diff(&s.set, &start) < 1e-12), "the robot never moved");
    assert!(r.stopped, "told to stop after the test");
    let at = r.steps.iter().position(|s| s.stop).unwrap();
    assert!((140..200).contains(&at), "stop after 0.6 s of session: cycle {at}");
    assert_eq!(regler_rsi::daemon::dry_run_problems(&dr, 0.004), Vec::<String>::new());
    // A 12 ms robot (IPOC + 12) under the 4 ms daemon: not fit, and the reason names the flag.
    let d = start_daemon(cfg);
    let mut r = Robot::new(d.addr, start, 0.012, 1_000_000, 12);
    r.lockstep = true;
    r.run(60);
    let dr = d.finish();
    assert!(r.steps.iter().all(|s| max_abs_diff(&s.set, &start) < 1e-12));
    let problems = regler_rsi::daemon::dry_run_problems(&dr, 0.004);
    assert!(problems.iter().any(|p| p.contains("--cycle kr-c2")), "{problems:?}");
}

#[test]
fn with_wait_for_go_the_robot_is_held_until_the_operator_s_go() {
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let mut cfg = kr_c4_daemon(&m);
    let go = Arc::new(AtomicBool::new(false));
    cfg.go = Some(go.clone());
    let d = start_daemon(cfg);
    let mut r = Robot::new(d.addr, start, 0.004, 1_000_000, 4);
    r.lockstep = true;
    r.run(250);
    assert!(r.steps.iter().all(|s| max_abs_diff(&s.set, &start) < 1e-12), "held until the go");
    go.store(true, Ordering::Relaxed);
    r.run(250);
    d.finish();
    assert!(max_abs_diff(&r.set, &start) > 0.1, "follows after the go");
    assert_within_limits(&m, &r.steps, &start, 0.004);
}
