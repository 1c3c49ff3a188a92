//! The safety property of the real-time link, over random packet sequences: whatever the robot
//! side does (IPOC jumps and resets while RSI runs, garbled IPOCs, strays, lost packets and
//! replies, duplicates, packets up to 3 ms late, restarts after silence, glitched
//! measurements, a second sender), the set-point
//! a KUKA robot applies from regler's replies (absolute correction, HOLDON = 1) moves by at most
//! v_max·Ts per axis and cycle, always, and its velocity changes by at most a_max·Ts per cycle
//! (its second difference stays within a_max·Ts²) except where the robot itself held (a
//! missing reply: the second difference across a held cycle). Where the robot only lost
//! replies or packets (no IPOC trouble), the velocity after n held cycles is also within
//! (n + 1)·a_max·Ts of the one before them: the daemon resumes with the velocity the servo can
//! still have (`the_velocity_resumes_after_lost_replies`).
//!
//! The robot stand-in here is written from the RSI semantics, not from regler's emulator: its
//! set-point is its RSI start pose plus the last correction it received for the IPOC it sent;
//! without one it holds (HOLDON = 1) and counts a late packet in `Delay`; it leaves RSI at a
//! reply with the stop flag. ASPos is either its set-point (a KR C4) or constant at the RSI
//! start pose (as ROS-Industrial's simulator sends it).

use proptest::prelude::*;
use regler::controller::ControllerConfig;
use regler::limits::JointLimits;
use regler::trajectory::Trajectory;
use regler::{Model, Task};
use regler_rsi::protocol::CorrectionMode;
use regler_rsi::responder::{Packet, Responder};
use regler_rsi::session::{PacketView, SessionConfig};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// What the robot side does in one cycle.
#[derive(Clone, Copy, Debug)]
enum Event {
    Normal,
    /// The reply is lost on the way (the robot holds).
    LoseReply,
    /// The robot's packet is lost on the way (the robot holds).
    LosePacket,
    /// The packet arrives twice.
    Duplicate,
    /// A datagram from the robot's own port with another IPOC, before the real one.
    Stray(u64),
    /// The robot's IPOC counter steps by this much (ahead or back) and counts on; RSI runs on.
    IpocStep(i64),
    /// The robot stops RSI, is silent this long (ms, beyond the gap) and starts again where
    /// it stands, at this IPOC.
    Restart(u64, u64),
    /// A packet from another port first.
    OtherSender,
    /// AIPos of one axis is garbage for this cycle.
    Glitch(usize, f64),
    /// The robot's packet arrives with its IPOC garbled to this one (a packet that parses,
    /// with the wrong cycle number): no reply to the robot's own IPOC, the robot holds.
    GarbledIpoc(u64),
    /// The robot's packet reaches us this many µs late (network and scheduling jitter; the
    /// robot's clock runs on).
    Late(u64),
    /// The daemon is busy this many µs from this packet's arrival (descheduled): the packets
    /// arriving meanwhile are answered at its end, in order, and a reply after its cycle's
    /// deadline (4 ms) comes too late for the robot, which holds.
    Stall(u64),
    /// The reply is lost on the way and the robot sends its packet again this many µs after
    /// the first (a client that resends when no reply came); a reply to the resend before the
    /// cycle's deadline (4 ms) is applied, a later one is too late and the robot holds.
    Resend(u64),
}

fn event() -> impl Strategy<Value = Event> {
    prop_oneof![
        60 => event_in_sequence(),
        2 => prop_oneof![-2_000_000i64..2_000_000, -3000i64..3000].prop_map(Event::IpocStep),
        2 => prop_oneof![any::<u64>(), 0u64..2_000_000].prop_map(Event::GarbledIpoc),
    ]
}

/// Every event but an IPOC discontinuity while RSI runs (a step of the robot's counter, a
/// garbled IPOC).
fn event_in_sequence() -> impl Strategy<Value = Event> {
    prop_oneof![
        40 => Just(Event::Normal),
        4 => Just(Event::LoseReply),
        4 => Just(Event::LosePacket),
        3 => Just(Event::Duplicate),
        2 => any::<u64>().prop_map(Event::Stray),
        1 => (550u64..1500, any::<u32>()).prop_map(|(ms, ip)| Event::Restart(ms, ip as u64)),
        2 => Just(Event::OtherSender),
        2 => (0usize..6, prop_oneof![Just(f64::NAN), Just(1e308), -720.0..720.0f64]).prop_map(|(i, v)| Event::Glitch(i, v)),
        3 => (0u64..3000).prop_map(Event::Late),
        2 => (2000u64..20_000).prop_map(Event::Stall),
        2 => (500u64..5000).prop_map(Event::Resend),
    ]
}

/// The robot's own troubles only (lost replies and packets, duplicates, resends, packets late
/// by less than half a cycle, a descheduled daemon): no IPOC trouble, no restart, no second
/// sender.
fn event_of_timing() -> impl Strategy<Value = Event> {
    prop_oneof![
        40 => Just(Event::Normal),
        4 => Just(Event::LoseReply),
        4 => Just(Event::LosePacket),
        3 => Just(Event::Duplicate),
        3 => (0u64..1900).prop_map(Event::Late),
        2 => (2000u64..20_000).prop_map(Event::Stall),
        4 => (500u64..5000).prop_map(Event::Resend),
    ]
}

struct Robot {
    t: Instant,
    ipoc: u64,
    base: [f64; 6],
    corr: [f64; 6],
    delay: u64,
    /// ASPos constant at the RSI start pose (else the set-point).
    aspos_is_base: bool,
    running: bool,
}

const ROBOT: &str = "10.0.0.2:6008";
const OTHER: &str = "10.0.0.2:7000";

impl Robot {
    fn set(&self) -> [f64; 6] {
        std::array::from_fn(|i| self.base[i] + self.corr[i])
    }
    fn packet(&self, ipoc: u64, aipos: [f64; 6]) -> Packet {
        let aspos = if self.aspos_is_base { self.base } else { self.set() };
        Packet { view: PacketView { ipoc, aipos, aspos: Some(aspos), session: None }, delay: Some(self.delay) }
    }
}

/// Runs the events; returns per robot cycle (set-point deg, held, first cycle after a restart).
/// The responder sees each packet when the daemon reads it (after a stall: at its end), as
/// without the kernel's receive stamps.
fn run(events: &[Event], aspos_is_base: bool) -> Vec<([f64; 6], bool, bool)> {
    run_with(events, aspos_is_base, false)
}

/// As [`run`]; `stamped`: the responder sees each packet at its arrival (the kernel's receive
/// stamp, as the daemon reads them on Linux), whenever a stall lets the daemon read it.
fn run_with(events: &[Event], aspos_is_base: bool, stamped: bool) -> Vec<([f64; 6], bool, bool)> {
    let m = Model::kr500();
    let tr = Trajectory::eq12();
    let q0 = regler::ik::start_configuration(&m, &Task::five_d(), &tr.sample(0.0).0, None).unwrap();
    let ts = 0.004;
    let cfg = ControllerConfig { k: 20.0, ..Default::default() };
    let mut rsp = Responder::new(m.clone(), cfg, SessionConfig::new(&m, ts, 4), CorrectionMode::Absolute, 0.1).unwrap();
    let robot: SocketAddr = ROBOT.parse().unwrap();
    let other: SocketAddr = OTHER.parse().unwrap();
    let mut r = Robot {
        t: Instant::now(),
        ipoc: 1_000_000,
        base: std::array::from_fn(|i| q0[i].to_degrees()),
        corr: [0.0; 6],
        delay: 0,
        aspos_is_base,
        running: true,
    };
    let mut out = Vec::new();
    let mut restarted = true;
    let mut busy_until = r.t;
    let cycle = Duration::from_millis(4);
    let poses = |t: f64, _: Instant| Some(tr.sample(t));
    for &e in events.iter().chain(std::iter::repeat_n(&Event::Normal, 50)) {
        if !r.running {
            // The robot left RSI at a stop flag: the next event restarts it after a silence.
            r.t += Duration::from_millis(700);
            r.base = r.set();
            r.corr = [0.0; 6];
            r.running = true;
            restarted = true;
            continue;
        }
        let mut aipos = r.set();
        let mut deliver = true;
        let mut keep_reply = true;
        let mut copies = 1;
        let mut garbled = None;
        let mut late = Duration::ZERO;
        let mut resend = None;
        match e {
            Event::Normal => {}
            Event::LoseReply => keep_reply = false,
            Event::LosePacket => deliver = false,
            Event::Duplicate => copies = 2,
            Event::Stray(ipoc) => {
                if rsp.check_sender(r.t, robot).is_none() {
                    let _ = rsp.on_packet(r.t, robot, &r.packet(ipoc, aipos), poses, |_| {});
                }
            }
            Event::IpocStep(d) => r.ipoc = r.ipoc.saturating_add_signed(d).max(1),
            Event::Restart(ms, ipoc) => {
                r.t += Duration::from_millis(ms);
                r.base = r.set();
                r.corr = [0.0; 6];
                r.ipoc = ipoc;
                restarted = true;
            }
            Event::OtherSender => {
                if rsp.check_sender(r.t, other).is_none() {
                    // Answered only if no session holds the lock; the robot never sees it.
                    let _ = rsp.on_packet(r.t, other, &r.packet(r.ipoc, aipos), poses, |_| {});
                }
            }
            Event::Glitch(i, v) => aipos[i] = v,
            Event::GarbledIpoc(wrong) => garbled = Some(wrong),
            Event::Late(us) => late = Duration::from_micros(us),
            Event::Stall(us) => busy_until = busy_until.max(r.t + Duration::from_micros(us)),
            Event::Resend(us) => resend = Some(Duration::from_micros(us)),
        }
        let ipoc = garbled.unwrap_or(r.ipoc);
        let mut got = None;
        if deliver {
            for _ in 0..copies {
                let at = (r.t + late).max(busy_until);
                // Answered after the robot's deadline: too late, it holds.
                if at >= r.t + cycle {
                    keep_reply = false;
                }
                let seen = if stamped { r.t + late } else { at };
                if rsp.check_sender(seen, robot).is_some() {
                    continue;
                }
                if let Ok((a, _)) = rsp.on_packet(seen, robot, &r.packet(ipoc, aipos), poses, |_| {}) {
                    // The robot applies the first reply to its IPOC.
                    if ipoc == r.ipoc {
                        got = got.or(Some(a));
                    }
                }
            }
            if let Some(after) = resend {
                // The first reply never came; the robot takes the one to its resend.
                got = None;
                let at = (r.t + after).max(busy_until);
                if at >= r.t + cycle {
                    keep_reply = false;
                }
                let seen = if stamped { r.t + after } else { at };
                if rsp.check_sender(seen, robot).is_none() {
                    if let Ok((a, _)) = rsp.on_packet(seen, robot, &r.packet(ipoc, aipos), poses, |_| {}) {
                        got = Some(a);
                    }
                }
            }
        }
        let held = match got.filter(|_| keep_reply) {
            Some(a) => {
                r.corr = a.ak;
                if a.stop {
                    r.running = false;
                }
                false
            }
            None => {
                r.delay += 1;
                true
            }
        };
        out.push((r.set(), held, std::mem::take(&mut restarted)));
        r.ipoc += 4;
        r.t += cycle;
    }
    out
}

/// The property: per cycle |Δset| ≤ v_max·Ts; with `acceleration`, the velocity change ≤
/// a_max·Ts except right after held cycles (`resume`: then ≤ (held + 1)·a_max·Ts, else not
/// checked there); rest at each restart. Tolerance: the replies' 6 decimals.
fn check_with(steps: &[([f64; 6], bool, bool)], start: [f64; 6], acceleration: bool, resume: bool) -> Result<(), String> {
    let l = JointLimits::of(&Model::kr500());
    let ts = 0.004;
    let tol_v = 2e-6 / ts;
    let mut prev = start;
    let mut v_prev = [0.0; 6];
    let mut held = 0u32;
    for (k, &(set, was_held, restart)) in steps.iter().enumerate() {
        if restart {
            v_prev = [0.0; 6];
            held = 0;
        }
        for i in 0..6 {
            let v = (set[i] - prev[i]) / ts;
            if v.abs() > l.v_max[i].to_degrees() + tol_v {
                return Err(format!("cycle {k}: A{} moved {:.4}° in one cycle ({v:.1}°/s)", i + 1, set[i] - prev[i]));
            }
            if acceleration && !was_held && (held == 0 || resume) {
                let dv = (v - v_prev[i]).abs();
                let allowed = (held + 1) as f64 * l.a_max[i].to_degrees() * ts + 2.0 * tol_v;
                if dv > allowed {
                    let around: Vec<String> = (k.saturating_sub(6)..=k)
                        .map(|j| {
                            format!("{:.3}{}", (steps[j].0[i] - steps[j.saturating_sub(1)].0[i]) / ts, if steps[j].1 { "h" } else { "" })
                        })
                        .collect();
                    return Err(format!(
                        "cycle {k}: A{} velocity changed by {dv:.3}°/s ({held} held before), at most {allowed:.3}; velocities {around:?}",
                        i + 1
                    ));
                }
            }
        }
        if was_held {
            held += 1;
        } else {
            v_prev = std::array::from_fn(|i| (set[i] - prev[i]) / ts);
            held = 0;
        }
        prev = set;
    }
    Ok(())
}

fn check(steps: &[([f64; 6], bool, bool)], start: [f64; 6]) -> Result<(), String> {
    check_with(steps, start, true, false)
}

fn start() -> [f64; 6] {
    let m = Model::kr500();
    let q0 = regler::ik::start_configuration(&m, &Task::five_d(), &Trajectory::eq12().sample(0.0).0, None).unwrap();
    std::array::from_fn(|i| q0[i].to_degrees())
}

/// Cases per property: 96 in the suite; `REGLER_PROP_CASES=30000` for a long run.
fn cases() -> u32 {
    std::env::var("REGLER_PROP_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(96)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]
    /// Every event, IPOC jumps and resets while RSI runs among them: the set-point never moves
    /// more than the velocity limit allows in one cycle (no jump to the RSI start pose).
    #[test]
    fn the_applied_set_point_never_jumps_whatever_the_packets(
        events in proptest::collection::vec(event(), 100..700),
        aspos_is_base in any::<bool>(),
    ) {
        let steps = run(&events, aspos_is_base);
        if let Err(e) = check_with(&steps, start(), false, false) {
            return Err(TestCaseError::fail(e));
        }
    }

    /// Every event but IPOC discontinuities: the velocity limit, and the acceleration limit
    /// except across the robot's own holds.
    #[test]
    fn the_applied_set_point_stays_within_the_acceleration_limit(
        events in proptest::collection::vec(event_in_sequence(), 100..700),
        aspos_is_base in any::<bool>(),
    ) {
        let steps = run(&events, aspos_is_base);
        if let Err(e) = check(&steps, start()) {
            return Err(TestCaseError::fail(e));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]
    /// The robot's own timing troubles (lost replies and packets, duplicates, resends, packets
    /// late by less than half a cycle, a descheduled daemon), with the kernel's receive stamps:
    /// after n held cycles the velocity is within (n + 1)·a_max·Ts of the one before them,
    /// whichever replies came too late. (A resend read half a cycle after its first packet was
    /// once taken for a robot cycle of its own: in 400 random runs of this mix every one broke
    /// the rule, by up to 125 times, with a double step after the hold.)
    #[test]
    fn the_velocity_resumes_after_every_hold(
        events in proptest::collection::vec(event_of_timing(), 100..700),
        aspos_is_base in any::<bool>(),
    ) {
        let steps = run_with(&events, aspos_is_base, true);
        if let Err(e) = check_with(&steps, start(), true, true) {
            return Err(TestCaseError::fail(e));
        }
    }
}

#[test]
fn a_resend_answered_too_late_is_a_hold_not_a_double_step() {
    // As a loaded daemon met a KR C2 client that resends after 2 ms of its 12 ms cycle: the
    // first reply lost, the resend read more than half a cycle later and answered after the
    // cycle's deadline. The robot held; the next reply resumes from where it stands (it was
    // sent from the unapplied set-point: 4.0°/s, held, 8.1°/s on A1).
    let mut events = vec![Event::Normal; 300];
    events[200] = Event::Resend(4500);
    let steps = run(&events, false);
    assert!(steps[200].1, "the resend's reply came too late: the robot held");
    assert!(!steps[199].1 && !steps[201].1);
    check_with(&steps, start(), true, true).unwrap();
}

#[test]
fn the_velocity_resumes_after_lost_replies() {
    // Lost replies and lost packets only: after n held cycles the velocity is within
    // (n + 1)·a_max·Ts of the one before (before, the controller restarted from rest).
    let mut events = vec![Event::Normal; 400];
    for (k, e) in events.iter_mut().enumerate().skip(300) {
        *e = match k % 20 {
            0 => Event::LoseReply,
            7 => Event::LosePacket,
            13 | 14 => Event::LoseReply,
            _ => Event::Normal,
        };
    }
    let steps = run(&events, false);
    check_with(&steps, start(), true, true).unwrap();
}

#[test]
fn a_garbled_ipoc_after_a_lost_reply_is_no_double_step() {
    // The fuzz bench's case: a reply is lost, then the robot's next packet comes with a
    // garbled IPOC (dropped unanswered; the robot holds again), then its packets are fine.
    // Delay rose by 2; counted both as an IPOC skip and as an unanswered packet, the two held
    // cycles "explained" the rise, the lost reply was taken as applied and the next step
    // continued from it: two steps at once for the robot (63 °/s on A3 against 50 in the
    // fuzz; here 9.8 °/s on A1 after 5.4). Now the step after the holds is no larger than
    // the one before them (the servo's velocity, braked over the held cycles), at many
    // points of the path.
    let ts = 0.004;
    let l = JointLimits::of(&Model::kr500());
    for at in (300..1500).step_by(37) {
        let mut events = vec![Event::Normal; at];
        events.push(Event::LoseReply);
        events.push(Event::GarbledIpoc(7));
        events.extend(vec![Event::Normal; 20]);
        let steps = run(&events, false);
        check(&steps, start()).unwrap();
        assert!(steps[at].1 && steps[at + 1].1, "the robot held twice");
        for i in 0..6 {
            let before = (steps[at - 1].0[i] - steps[at - 2].0[i]).abs() / ts;
            let after = (steps[at + 2].0[i] - steps[at - 1].0[i]).abs() / ts;
            // Over the three cycles the velocity may also have grown within the acceleration limit.
            let grow = 3.0 * l.a_max[i].to_degrees() * ts;
            assert!(after <= before + grow + 1e-3, "at {at}: A{} {after:.3}°/s after the holds, {before:.3}°/s before", i + 1);
        }
    }
}

#[test]
fn an_ipoc_stepping_back_while_rsi_runs_keeps_the_reference() {
    // The case of a robot whose IPOC counter steps back 1 s at t = 3 s and counts on (same
    // RSI program, same reference): before, the daemon took a new reference and replied a zero
    // correction, a 41° one-cycle jump of A3 back to the RSI start pose.
    for aspos_is_base in [true, false] {
        let mut events = vec![Event::Normal; 750];
        events.push(Event::IpocStep(-1000 - 4));
        events.extend(vec![Event::Normal; 500]);
        let steps = run(&events, aspos_is_base);
        check(&steps, start()).unwrap();
        // It went on following eq. 12 after the step: the set-point kept moving.
        let moved = (0..6).map(|i| (steps[1100].0[i] - steps[800].0[i]).abs()).fold(0.0, f64::max);
        assert!(moved > 1.0, "{moved}");
    }
}

#[test]
fn an_ipoc_stepping_back_within_the_jump_bound_gets_no_new_reference() {
    // Back by 502 IPOC units (just inside the 500-unit jump bound): every packet is stale for
    // 125 cycles, longer than the session gap. The robot still sends, so it still runs its RSI
    // program: before, this stale-only stream counted as silence and the next packet took a
    // new reference, its zero correction throwing the robot to its RSI start pose (the
    // proptest found it, a 50 °/s step of A3; in general any size). Now the session goes on
    // once the IPOC catches up.
    let mut events = vec![Event::Normal; 500];
    events.push(Event::IpocStep(-502));
    events.extend(vec![Event::Normal; 300]);
    for aspos_is_base in [true, false] {
        let steps = run(&events, aspos_is_base);
        check(&steps, start()).unwrap();
    }
}

#[test]
fn the_stand_in_catches_a_jump() {
    // The check itself: a set-point that jumps back to the start pose fails it.
    let mut steps: Vec<([f64; 6], bool, bool)> =
        (0..10).map(|k| ([0.0, -90.0 + 0.0005 * (k * k) as f64, 60.0, 0.0, 30.0, 0.0], false, k == 0)).collect();
    steps.push(([0.0, -90.0, 60.0, 0.0, 30.0, 0.0], false, false));
    assert!(check(&steps, [0.0, -90.0, 60.0, 0.0, 30.0, 0.0]).is_err());
    assert!(check(&steps[..10], [0.0, -90.0, 60.0, 0.0, 30.0, 0.0]).is_ok());
}

/// A robot with an ideal servo answering every packet, for `cycles` cycles from `start`
/// (deg); returns the set-points (deg).
fn follow(start: [f64; 6], approach: f64, cycles: usize) -> Vec<[f64; 6]> {
    let m = Model::kr500();
    let tr = Trajectory::eq12();
    let cfg = ControllerConfig { k: 20.0, ..Default::default() };
    let mut rsp = Responder::new(m.clone(), cfg, SessionConfig::new(&m, 0.004, 4), CorrectionMode::Absolute, approach).unwrap();
    let robot: SocketAddr = ROBOT.parse().unwrap();
    let mut r = Robot { t: Instant::now(), ipoc: 1000, base: start, corr: [0.0; 6], delay: 0, aspos_is_base: false, running: true };
    let mut out = Vec::new();
    for _ in 0..cycles {
        let p = r.packet(r.ipoc, r.set());
        if let Ok((a, _)) = rsp.on_packet(r.t, robot, &p, |t, _| Some(tr.sample(t)), |_| {}) {
            r.corr = a.ak;
        }
        out.push(r.set());
        r.ipoc += 4;
        r.t += Duration::from_millis(4);
    }
    out
}

#[test]
fn the_first_approach_runs_at_a_fraction_of_the_limits_then_at_full_speed() {
    // ROS-Industrial's start: the cabin pitched 90°; eq. 12 wants it level.
    let start = [0.0, -90.0, 90.0, 0.0, 90.0, 0.0];
    let l = JointLimits::of(&Model::kr500());
    let peak = |steps: &[[f64; 6]], from: usize, to: usize| {
        (from.max(1)..to)
            .map(|k| (0..6).map(|i| ((steps[k][i] - steps[k - 1][i]) / 0.004 / l.v_max[i].to_degrees()).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max)
    };
    let slow = follow(start, 0.1, 7500);
    let fast = follow(start, 1.0, 7500);
    // The first 1.7 s: at most 10 % of any joint's velocity limit (before: the full limits).
    assert!(peak(&slow, 0, 425) <= 0.1 + 1e-6, "{}", peak(&slow, 0, 425));
    assert!(peak(&fast, 0, 425) > 0.5, "at full speed the same approach uses {:.2} of a limit", peak(&fast, 0, 425));
    // It arrives (at 10 % the swing to level and the chase of the moving path take about
    // 20 s), and then follows eq. 12 at full speed.
    let m = Model::kr500();
    let pos = |q: &[f64; 6]| {
        let q: regler::kinematics::Joints = nalgebra::Vector6::from_fn(|i, _| q[i].to_radians());
        regler::kinematics::tool_pose(&regler::kinematics::forward(&m, &q))
    };
    let tr = Trajectory::eq12();
    let err = |steps: &[[f64; 6]], k: usize, rest: usize| {
        (pos(&steps[k]).fixed_rows::<3>(0) - tr.sample((k - rest) as f64 * 0.004).0.fixed_rows::<3>(0)).norm()
    };
    // 8 packets at rest before the step is known.
    let worst = (6500..7500).map(|k| err(&slow, k, 8)).fold(0.0, f64::max);
    assert!(worst < 0.005, "after the approach the cabin follows eq. 12: {:.1} mm", worst * 1e3);
    assert!(peak(&slow, 6500, 7500) > 0.15, "full speed after the arrival");
    assert!((6500..7500).map(|k| err(&fast, k, 8)).fold(0.0, f64::max) < 0.005);
}

#[test]
fn a_robot_already_on_the_path_is_at_full_speed_at_once() {
    // The robot stands at the desired pose when the session starts: the approach has arrived,
    // and eq. 12 is followed as at full speed (before the arrival rule looked at the desired
    // pose itself, the slow approach let the moving path run 0.2 m away).
    let m = Model::kr500();
    let tr = Trajectory::eq12();
    let q0 = regler::ik::start_configuration(&m, &Task::five_d(), &tr.sample(0.0).0, None).unwrap();
    let start: [f64; 6] = std::array::from_fn(|i| q0[i].to_degrees());
    let steps = follow(start, 0.1, 1500);
    let pos = |q: &[f64; 6]| {
        let q: regler::kinematics::Joints = nalgebra::Vector6::from_fn(|i, _| q[i].to_radians());
        regler::kinematics::tool_pose(&regler::kinematics::forward(&m, &q))
    };
    // 8 packets at rest before the step is known; the set-point of cycle k is for t + Ts.
    let worst = (258..1500)
        .map(|k| (pos(&steps[k]).fixed_rows::<3>(0) - tr.sample((k - 7) as f64 * 0.004).0.fixed_rows::<3>(0)).norm())
        .fold(0.0, f64::max);
    assert!(worst < 0.002, "{:.2} mm", worst * 1e3);
}
