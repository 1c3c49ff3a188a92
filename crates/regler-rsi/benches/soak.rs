//! A long loopback soak: the daemon, the KR C4 emulator in real time (not lockstep) and a
//! pose sender with random faults, for `REGLER_SOAK_S` seconds (default 120; the figure in
//! BENCHMARKS.md is an hour).
//!
//! * The robot runs RSI sessions of `REGLER_SOAK_SEGMENT_S` (default 60 s) each, starting
//!   where the last one left the arm, with a silence of 0.7 s between them (a robot program
//!   restarted) and every 101st packet lost on the way (its late-packet limit off: a stop of
//!   RSI is a failure here; `REGLER_SOAK_MAX_LATE=100` turns it on, and a session it ends is
//!   then allowed). The robot stand-in runs under SCHED_FIFO where it may, as a KR C4's
//!   controller sends on a real-time clock (`REGLER_SOAK_EMULATOR_RT=0`: not); the daemon
//!   runs without.
//! * The pose sender streams eq. 12 at 250 Hz from one port. Per message, at random (fixed
//!   seed): lost (2 %), sent twice (1 %), NaN in the pose (0.5 %), garbage (0.5 %), a `seq`
//!   2·10⁶ ahead (0.3 %), a pose 1 m away from a second port (0.5 %); about every 4 s a
//!   restart, alternately after 0.6 s of silence and by a new `session` field, `seq` from 1.
//!
//! Checked at the end, and the run fails otherwise: every applied set-point of the robot
//! within the ranges, its steps within the velocity limit and its velocity changes within the
//! acceleration limit (across n held cycles n + 1 cycles of it); RSI never stopped by the
//! emulator's own checks; and the counters exact: the daemon's replies equal the packets the
//! robot sent, its sessions the robot's, and the pose stream's accepted, stale, invalid,
//! absurd, refused-sender and sender counts those the sender made.
//!
//! `REGLER_SOAK_S=3600 cargo bench -p regler-rsi --bench soak`

use regler::controller::ControllerConfig;
use regler::kinematics::Joints;
use regler::trajectory::Trajectory;
use regler::{Model, Task};
use regler_rsi::daemon::{self, DaemonConfig, PoseSource};
use regler_rsi::emulator::{self, Broken, EmulatorConfig, EmulatorReport};
use regler_rsi::pose_stream::PoseMessage;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

struct Rng(u64);
impl Rng {
    fn below(&mut self, n: u64) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0 % n
    }
}

/// What the pose sender did, by the verdict each datagram must get.
#[derive(Debug, Default, Clone, Copy)]
struct Sent {
    accepted: u64,
    stale: u64,
    invalid: u64,
    absurd: u64,
    wrong_sender: u64,
    restarts: u64,
    lost: u64,
}

fn pose_sender(to: SocketAddr, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Sent> {
    std::thread::spawn(move || {
        let owner = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let intruder = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let tr = Trajectory::eq12();
        let mut rng = Rng(0x5eed_50a4_2026_1218);
        let mut n = Sent::default();
        let (mut seq, mut session) = (0u64, 0u64);
        let t0 = Instant::now();
        let period = Duration::from_millis(4);
        let mut next = t0;
        let json = |m: &PoseMessage| serde_json::to_string(m).expect("json");
        while !stop.load(Ordering::Relaxed) {
            next += period;
            if let Some(d) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
            let t = t0.elapsed().as_secs_f64();
            let (x, v) = tr.sample(t);
            seq += 1;
            let msg = PoseMessage { seq, t, pose: x.into(), vel: v.into(), session: Some(session) };
            let send = |s: &UdpSocket, b: &[u8]| {
                s.send_to(b, to).expect("send");
            };
            match rng.below(1000) {
                0..20 => n.lost += 1,
                20..30 => {
                    send(&owner, json(&msg).as_bytes());
                    send(&owner, json(&msg).as_bytes());
                    n.accepted += 1;
                    n.stale += 1;
                }
                30..35 => {
                    // Not finite: refused whole (its seq is never taken).
                    send(&owner, json(&msg).replacen("\"pose\":[", "\"pose\":[NaN,", 1).as_bytes());
                    n.invalid += 1;
                }
                35..40 => {
                    let junk: Vec<u8> = (0..rng.below(200) + 1).map(|_| rng.below(256) as u8).collect();
                    send(&owner, &junk);
                    n.invalid += 1;
                }
                40..43 => {
                    send(&owner, json(&PoseMessage { seq: seq + 2_000_000, ..msg }).as_bytes());
                    n.absurd += 1;
                    seq -= 1;
                }
                43..48 => {
                    let mut far = msg;
                    far.pose[0] -= 1.0;
                    far.seq += 1_000;
                    send(&owner, json(&msg).as_bytes());
                    n.accepted += 1;
                    send(&intruder, json(&far).as_bytes());
                    n.wrong_sender += 1;
                }
                48 => {
                    // A restart: after a silence, or at once under a new session; seq from 1.
                    n.restarts += 1;
                    if n.restarts % 2 == 1 {
                        std::thread::sleep(Duration::from_millis(600));
                        next = Instant::now();
                    } else {
                        session += 1;
                    }
                    seq = 1;
                    let (x, v) = tr.sample(t0.elapsed().as_secs_f64());
                    let first = PoseMessage { seq, t: t0.elapsed().as_secs_f64(), pose: x.into(), vel: v.into(), session: Some(session) };
                    send(&owner, json(&first).as_bytes());
                    n.accepted += 1;
                }
                _ => {
                    send(&owner, json(&msg).as_bytes());
                    n.accepted += 1;
                }
            }
        }
        n
    })
}

/// The robot's applied set-points against the model's limits
/// ([`EmulatorReport::limit_check`]): (violations of the ranges, of the velocity limit, of the
/// acceleration limit; largest step / velocity limit, largest velocity change / its allowance).
/// The first 20 violations are printed.
fn check(m: &Model, start: &Joints, r: &EmulatorReport, ts: f64) -> ([u64; 3], f64, f64) {
    let c = r.limit_check(m, start, ts);
    let mut kinds = [0u64; 3];
    for (n, x) in c.violations.iter().enumerate() {
        let (kind, what) = match x.broken {
            Broken::Range => (0, "the range"),
            Broken::Velocity => (1, "the velocity limit"),
            Broken::Acceleration => (2, "the acceleration limit"),
        };
        kinds[kind] += 1;
        if n < 20 {
            eprintln!(
                "beyond {what}: A{} at cycle {} (set-point {:.4}°, {:.3}°/s, before {:.3}°/s, {} held before)",
                x.joint + 1,
                x.k,
                x.setpoint.to_degrees(),
                x.v.to_degrees(),
                x.v_before.to_degrees(),
                x.held
            );
        }
    }
    (kinds, c.worst_velocity, c.worst_acceleration)
}

fn main() {
    let env = |k: &str, d: f64| std::env::var(k).ok().and_then(|s| s.parse().ok()).unwrap_or(d);
    let total = env("REGLER_SOAK_S", 120.0);
    let segment = env("REGLER_SOAK_SEGMENT_S", 60.0).min(total);
    // REGLER_SOAK_MAX_LATE: the robot's late-packet limit (default off).
    let max_late = std::env::var("REGLER_SOAK_MAX_LATE").ok().and_then(|s| s.parse().ok()).unwrap_or(u64::MAX);
    let emulator_rt = (env("REGLER_SOAK_EMULATOR_RT", 1.0) != 0.0).then_some(50);
    let m = Model::kr500();
    let mut start = regler::ik::start_configuration(&m, &Task::five_d(), &Trajectory::eq12().sample(0.0).0, None).expect("start");
    let sock = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let addr = sock.local_addr().expect("addr");
    let pose_addr = UdpSocket::bind("127.0.0.1:0").expect("bind").local_addr().expect("addr");
    let mut cfg = DaemonConfig::new(addr, m.clone(), ControllerConfig { k: 20.0, ..Default::default() }, PoseSource::Udp(pose_addr), 4);
    cfg.session.robot = Some("127.0.0.1".parse().expect("ip"));
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let d = std::thread::spawn(move || daemon::run_on(sock, &cfg, s2).expect("daemon"));
    std::thread::sleep(Duration::from_millis(200));
    let sender_stop = Arc::new(AtomicBool::new(false));
    let sender = pose_sender(pose_addr, sender_stop.clone());
    let started = Instant::now();
    let (mut sessions, mut sent_packets, mut cycles, mut missed, mut late, mut bad) = (0u64, 0u64, 0u64, 0u64, 0u64, [0u64; 3]);
    let (mut worst_v, mut worst_a) = (0.0f64, 0.0f64);
    let mut stopped = Vec::new();
    let mut late_stops = 0u64;
    while started.elapsed().as_secs_f64() + 1.0 < total {
        let s = segment.min(total - started.elapsed().as_secs_f64());
        let mut e = EmulatorConfig::kr_c4(addr, m.clone(), start, (s / 0.004).round() as u64);
        e.drop_every = 101;
        // The robot's late-packet limit is not what this soak tests by default (every 101st
        // packet lost would end each session after 10 100 cycles): off, any stop is a failure.
        e.max_late = max_late;
        // A KR C4 sends on its real-time clock: the stand-in runs under SCHED_FIFO where it
        // may (REGLER_SOAK_EMULATOR_RT=0: not), so that its own wake-ups on a loaded machine
        // do not pass for the robot's timing. The daemon runs without.
        e.rt_priority = emulator_rt;
        let r = emulator::run(&e, Arc::new(AtomicBool::new(false))).expect("emulator");
        sessions += 1;
        sent_packets += r.cycles - r.dropped;
        cycles += r.cycles;
        missed += r.missed;
        late += r.late;
        let (b, v, a) = check(&m, &start, &r, 0.004);
        for (t, b) in bad.iter_mut().zip(b) {
            *t += b;
        }
        worst_v = worst_v.max(v);
        worst_a = worst_a.max(a);
        match &r.stopped {
            // With REGLER_SOAK_MAX_LATE the robot's own late-packet check may end a session.
            Some(why) if max_late != u64::MAX && why.contains("late replies") => late_stops += 1,
            Some(why) => stopped.push(why.clone()),
            None => {}
        }
        if let Some(last) = r.samples.last() {
            start = last.setpoint;
        }
        eprintln!(
            "{:>6.0} s: session {sessions}, {} cycles, {} held; beyond the ranges / velocity / acceleration limits so far {:?}",
            started.elapsed().as_secs_f64(),
            r.cycles,
            r.missed,
            bad
        );
        // The robot program restarts: a silence longer than the daemon's session gap.
        std::thread::sleep(Duration::from_millis(700));
    }
    sender_stop.store(true, Ordering::Relaxed);
    let sent = sender.join().expect("sender");
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    let dr = d.join().expect("daemon thread");
    let pairs = [
        ("daemon replies / robot packets", dr.replies, sent_packets),
        ("daemon sessions / robot sessions", dr.session.sessions, sessions),
        ("poses accepted", dr.poses_accepted, sent.accepted),
        ("poses stale", dr.poses_stale, sent.stale),
        ("poses invalid", dr.poses_invalid, sent.invalid),
        ("poses absurd", dr.poses_absurd, sent.absurd),
        ("poses from another sender", dr.poses_wrong_sender, sent.wrong_sender),
        ("pose senders (1 + restarts)", dr.pose_senders, 1 + sent.restarts),
    ];
    println!(
        "soak {:.0} s: {sessions} RSI sessions, {cycles} robot cycles ({} packets lost on the way, {missed} held, {late} late), \
         {} pose messages sent ({} lost, {} restarts); daemon braking cycles {}, held to the span guard {}",
        started.elapsed().as_secs_f64(),
        cycles - sent_packets,
        sent.accepted + sent.stale + sent.invalid + sent.absurd + sent.wrong_sender,
        sent.lost,
        sent.restarts,
        dr.braking_cycles,
        dr.guarded
    );
    println!(
        "applied set-points beyond the ranges / the velocity limit / the acceleration limit: {} / {} / {}; fastest step {:.3} of a velocity limit, largest velocity change {:.3} of its allowance; RSI stopped by the robot's checks: {} (by its late-packet limit, allowed: {late_stops})",
        bad[0],
        bad[1],
        bad[2],
        worst_v,
        worst_a,
        stopped.len()
    );
    let mut exact = true;
    for (what, got, want) in pairs {
        println!("  {what}: {got} (expected {want}){}", if got == want { "" } else { "  MISMATCH" });
        exact &= got == want;
    }
    println!("daemon receive→reply: p50 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs", dr.latency.p50_us, dr.latency.p999_us, dr.latency.max_us);
    assert!(bad == [0; 3] && stopped.is_empty(), "limits: {bad:?} beyond, RSI stopped: {stopped:?}");
    assert!(exact, "the counters are not exact");
}
