//! The daemon and the emulator on loopback: end to end, and the fault cases of SPEC §8.

mod common;
use common::{daemon_config, serial, start_daemon};
use nalgebra::Vector6;
use regler::controller::ControllerConfig;
use regler::kinematics::Joints;
use regler::sim::{simulate, PlantKind, SimSpec};
use regler::trajectory::Trajectory;
use regler::{Model, Task};
use regler_rsi::daemon::PoseSource;
use regler_rsi::emulator::{self, EmulatorConfig, EmulatorReport};
use regler_rsi::pose_stream::PoseMessage;
use regler_rsi::protocol::ProtocolConfig;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

fn eq12_start(m: &Model) -> Joints {
    regler::ik::start_configuration(m, &Task::five_d(), &Trajectory::eq12().sample(0.0).0, None).unwrap()
}

fn emulate(cfg: EmulatorConfig) -> EmulatorReport {
    emulator::run(&cfg, Arc::new(AtomicBool::new(false))).unwrap()
}

/// Every set-point step of the emulator within the model's limits, from rest at the start
/// ([`EmulatorReport::limit_check`]: AK's 6 decimals allowed for, and across n held cycles a
/// velocity change of n + 1 cycles of the acceleration limit).
fn assert_within_limits(m: &Model, start: &Joints, r: &EmulatorReport, ts: f64) {
    let c = r.limit_check(m, start, ts);
    assert!(
        c.violations.is_empty(),
        "{} set-points beyond a limit, the first: {:?}",
        c.violations.len(),
        &c.violations[..c.violations.len().min(5)]
    );
}

#[test]
fn eq12_through_the_daemon_matches_the_offline_simulation() {
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let d = start_daemon(daemon_config(&m, PoseSource::Playback(Trajectory::eq12())));
    let cycles = 1500;
    let mut ec = EmulatorConfig::kr_c4(d.addr, m.clone(), start, cycles);
    ec.lockstep = true;
    let er = emulate(ec);
    let dr = d.finish();
    assert_eq!(er.cycles, cycles);
    assert_eq!(dr.replies, cycles);
    assert!(er.stopped.is_none());
    assert_within_limits(&m, &start, &er, 0.004);
    // Offline: the same controller, plant and start.
    let spec = SimSpec {
        plant: PlantKind::kuka_like(),
        duration: cycles as f64 * 0.004,
        start: Some(start),
        ..SimSpec::new(ControllerConfig { k: 20.0, ..Default::default() }, Trajectory::eq12())
    };
    let off = simulate(&m, &spec).unwrap();
    let mut worst: f64 = 0.0;
    // The session rests until its IPOC step is known; its clock starts with the first cycle.
    let rest = (dr.starts + dr.resting) as usize;
    assert!(rest <= 10, "{rest} packets at rest");
    for (e, o) in er.samples.iter().skip(rest).zip(&off.samples) {
        worst = worst.max((e.pose.fixed_rows::<3>(0) - o.actual.fixed_rows::<3>(0)).norm());
    }
    eprintln!("daemon vs offline: cabin paths differ by at most {:.4} mm", worst * 1e3);
    assert!(worst < 1e-3, "cabin paths differ by up to {} mm", worst * 1e3);
    // And it followed the trajectory (after the start transient).
    assert!(off.summary.max_pos_error_after_1s < 2e-3);
}

#[test]
fn spinning_for_the_packet_changes_no_reply() {
    // The daemon's spin window and the emulator's polled reply in real time (not lockstep):
    // every packet answered once, and the same cabin path as the blocking daemon in lockstep
    // (both set-point streams are computed alike). A stall of this machine makes replies late
    // and the robot hold; such a run is repeated (up to five times) for an undisturbed one.
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let cycles = 500;
    let run = |spin: bool| {
        let mut cfg = daemon_config(&m, PoseSource::Playback(Trajectory::eq12()));
        cfg.spin = spin.then(|| Duration::from_micros(300));
        let d = start_daemon(cfg);
        let mut ec = EmulatorConfig::kr_c4(d.addr, m.clone(), start, cycles);
        ec.lockstep = !spin;
        ec.spin_reply = spin.then(|| Duration::from_millis(1));
        let er = emulate(ec);
        (er, d.finish())
    };
    let (blocking, _) = run(false);
    let mut disturbed = Vec::new();
    let (spun, dr) = loop {
        let (er, dr) = run(true);
        let s = &dr.session;
        let clean = er.late == 0
            && er.missed == 0
            && er.bad_replies == 0
            && dr.delayed == 0
            && (s.sessions, s.repeated, s.extra, s.skipped, s.implausible, s.stale) == (1, 0, 0, 0, 0, 0);
        if clean {
            break (er, dr);
        }
        disturbed.push(format!("late {} missed {} bad {} Delay rose {} {:?}", er.late, er.missed, er.bad_replies, dr.delayed, s));
        assert!(disturbed.len() < 5, "no undisturbed run in five: {disturbed:#?}");
    };
    assert_eq!((spun.cycles, dr.replies), (cycles, cycles));
    assert!(spun.stopped.is_none());
    assert_within_limits(&m, &start, &spun, 0.004);
    let diff: Vec<f64> =
        spun.samples.iter().zip(&blocking.samples).map(|(a, b)| (a.pose.fixed_rows::<3>(0) - b.pose.fixed_rows::<3>(0)).norm()).collect();
    let worst = diff.iter().cloned().fold(0.0, f64::max);
    let first = diff.iter().position(|&d| d > 1e-9);
    assert!(
        worst < 1e-9,
        "spinning changed the cabin path by {} mm, from cycle {first:?} on (runs disturbed before: {disturbed:?})",
        worst * 1e3
    );
}

fn stream_poses(to: SocketAddr, poses: impl Iterator<Item = (u64, Vector6<f64>)>, period: Duration) -> JoinHandle<()> {
    let poses: Vec<_> = poses.collect();
    std::thread::spawn(move || {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        for (seq, x) in poses {
            let msg = PoseMessage { seq, t: seq as f64 * period.as_secs_f64(), pose: x.into(), vel: [0.0; 6], session: None };
            s.send_to(serde_json::to_string(&msg).unwrap().as_bytes(), to).unwrap();
            std::thread::sleep(period);
        }
    })
}

fn free_port() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap()
}

#[test]
fn lost_pose_stream_holds_the_cabin_and_brakes_within_limits() {
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let pose_addr = free_port();
    let d = start_daemon(daemon_config(&m, PoseSource::Udp(pose_addr)));
    // 0.8 s of eq. 12 (moving at ~0.25 m/s), then silence.
    let tr = Trajectory::eq12();
    let streamer = stream_poses(pose_addr, (0..200).map(|k| (k + 1, tr.sample(k as f64 * 0.004).0)), Duration::from_millis(4));
    let mut ec = EmulatorConfig::kr_c4(d.addr, m.clone(), start, 500);
    ec.plant = PlantKind::Ideal;
    ec.lockstep = true;
    let er = emulate(ec);
    streamer.join().unwrap();
    let dr = d.finish();
    assert!(dr.braking_cycles > 100, "{dr:?}");
    assert!(dr.poses_accepted > 100);
    assert_within_limits(&m, &start, &er, 0.004);
    // At rest at the end: the last 100 set-points do not move.
    let tail = &er.samples[er.samples.len() - 100..];
    let spread = tail.iter().map(|s| (s.setpoint - tail[0].setpoint).amax()).fold(0.0, f64::max);
    assert!(spread < 1e-5, "still moving: {spread}");
    // It had been moving before the loss.
    let mid = (er.samples[150].setpoint - er.samples[100].setpoint).amax();
    assert!(mid > 1e-3, "{mid}");
}

#[test]
fn poses_far_outside_and_pitched_60_degrees_keep_the_cabin_in_its_envelope() {
    // The experiment program asks for the cabin 1.5 m beyond the workspace (x) and pitched
    // 60°: the daemon clamps the pitch to the envelope's 40°, the cabin goes as far as it can
    // within every joint limit and stays within the envelope (+ the stated 5° tolerance).
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let pose_addr = free_port();
    let d = start_daemon(daemon_config(&m, PoseSource::Udp(pose_addr)));
    let mut far = Trajectory::paper_centre().sample(0.0).0;
    far[0] += 1.5;
    far[4] = 60f64.to_radians();
    let streamer = stream_poses(pose_addr, (0..900).map(|k| (k + 1, far)), Duration::from_millis(4));
    let mut ec = EmulatorConfig::kr_c4(d.addr, m.clone(), start, 1000);
    ec.lockstep = true;
    let er = emulate(ec);
    streamer.join().unwrap();
    let dr = d.finish();
    assert!(er.stopped.is_none(), "{:?}", er.stopped);
    assert!(dr.poses_accepted > 500, "{dr:?}");
    assert_within_limits(&m, &start, &er, 0.004);
    let limit = m.cabin.max_pitch.max(m.cabin.max_roll) + 5f64.to_radians();
    let worst = er.samples.iter().map(|s| s.pose[3].abs().max(s.pose[4].abs())).fold(0.0, f64::max);
    eprintln!("largest cabin roll/pitch: {:.2}°", worst.to_degrees());
    assert!(worst <= limit, "cabin tilted {}°", worst.to_degrees());
    // It did pitch toward the request and moved out toward it.
    let last = er.samples.last().unwrap().pose;
    assert!(last[4].to_degrees() > 30.0, "pitch {}°", last[4].to_degrees());
    assert!(last[0] > start_x(&m, &start) + 0.1, "x {}", last[0]);
}

fn start_x(m: &Model, q: &Joints) -> f64 {
    regler::kinematics::tool_pose(&regler::kinematics::forward(m, q))[0]
}

#[test]
fn garbage_and_strangers_are_ignored_and_counted() {
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let d = start_daemon(daemon_config(&m, PoseSource::Playback(Trajectory::eq12())));
    let addr = d.addr;
    let garbage = std::thread::spawn(move || {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut seed = 7u64;
        let good = "<Rob TYPE=\"KUKA\"><AIPos A1=\"0\" A2=\"-90\" A3=\"90\" A4=\"0\" A5=\"0\" A6=\"0\"/><IPOC>1000400</IPOC></Rob>";
        for k in 0..300 {
            let pkt: Vec<u8> = match k % 4 {
                0 => (0..200)
                    .map(|_| {
                        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                        (seed >> 33) as u8
                    })
                    .collect(),
                1 => good.as_bytes()[..good.len() / 2].to_vec(),
                2 => {
                    format!("<Rob><AIPos A1=\"NaN\" A2=\"{}\" A3=\"0\" A4=\"0\" A5=\"0\" A6=\"0\"/><IPOC>1</IPOC></Rob>", "9".repeat(2000))
                        .into_bytes()
                }
                _ => vec![b'x'; 5000],
            };
            s.send_to(&pkt, addr).unwrap();
            std::thread::sleep(Duration::from_micros(500));
        }
    });
    // A stranger on another loopback address sends a valid packet and gets no reply.
    let stranger = UdpSocket::bind("127.0.0.2:0").unwrap();
    let good = "<Rob TYPE=\"KUKA\"><AIPos A1=\"0\" A2=\"-90\" A3=\"90\" A4=\"0\" A5=\"0\" A6=\"0\"/><IPOC>1</IPOC></Rob>";
    for _ in 0..5 {
        stranger.send_to(good.as_bytes(), addr).unwrap();
    }
    let mut ec = EmulatorConfig::kr_c4(addr, m.clone(), start, 400);
    ec.lockstep = true;
    let er = emulate(ec);
    garbage.join().unwrap();
    stranger.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
    let mut b = [0u8; 512];
    assert!(stranger.recv_from(&mut b).is_err(), "the stranger got a reply");
    let dr = d.finish();
    assert_eq!(dr.session.wrong_address, 5);
    // Garbage before the session is refused by the parser, during it by the sender lock.
    assert_eq!(dr.total_rejected() + dr.session.wrong_sender, 300, "{:?} {:?}", dr.rejected_parse, dr.session);
    assert_eq!(er.cycles, 400);
    assert_eq!(dr.replies, 400);
    assert!(er.stopped.is_none());
}

#[test]
fn a_one_metre_jump_of_the_desired_pose_keeps_every_limit() {
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let pose_addr = free_port();
    let d = start_daemon(daemon_config(&m, PoseSource::Udp(pose_addr)));
    let x0 = Trajectory::eq12().sample(0.0).0;
    let mut x1 = x0;
    x1[0] -= 1.0;
    let streamer = stream_poses(pose_addr, (0..250).map(|k| (k + 1, if k < 50 { x0 } else { x1 })), Duration::from_millis(4));
    let mut ec = EmulatorConfig::kr_c4(d.addr, m.clone(), start, 300);
    ec.lockstep = true;
    let er = emulate(ec);
    streamer.join().unwrap();
    d.finish();
    assert!(er.stopped.is_none(), "{:?}", er.stopped);
    assert_within_limits(&m, &start, &er, 0.004);
    // The arm did move toward the new pose.
    assert!(er.samples.last().unwrap().pose[0] < x0[0] - 0.05);
}

#[test]
fn dropped_robot_packets_do_not_upset_the_daemon() {
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let d = start_daemon(daemon_config(&m, PoseSource::Playback(Trajectory::eq12())));
    let mut ec = EmulatorConfig::kr_c4(d.addr, m.clone(), start, 500);
    ec.lockstep = true;
    ec.drop_every = 10;
    let er = emulate(ec);
    let dr = d.finish();
    assert_eq!(er.dropped, 50);
    assert_eq!(er.missed, 50, "a dropped packet counts as a missed reply");
    assert!(er.late >= 50);
    assert_eq!(dr.replies, 450);
    // The 50th drop is the last cycle: no packet follows it to reveal the gap.
    assert_eq!(dr.session.skipped, 49, "every skipped IPOC followed by a packet is seen");
    assert_eq!(dr.session.sessions, 1, "a skipped cycle is no new session");
    assert!(er.stopped.is_none());
    assert_within_limits(&m, &start, &er, 0.004);
}

/// A peer that answers every packet with A1's correction `a1(k)` (deg) for the k-th packet,
/// up to `packets` of them or until none comes for a second (RSI stopped).
fn ramping_peer(a1: fn(usize) -> f64, packets: usize) -> (SocketAddr, JoinHandle<()>) {
    let peer = UdpSocket::bind("127.0.0.1:0").unwrap();
    peer.set_read_timeout(Some(Duration::from_secs(1))).unwrap();
    let addr = peer.local_addr().unwrap();
    let h = std::thread::spawn(move || {
        let mut b = [0u8; 2048];
        let mut out = regler_rsi::protocol::ReplyBuffer::default();
        for k in 0..packets {
            let Ok((n, from)) = peer.recv_from(&mut b) else { return };
            let Ok(regler_rsi::protocol::Parsed::Packet(p)) = regler_rsi::protocol::parse(&b[..n], &ProtocolConfig::default()) else {
                panic!()
            };
            regler_rsi::protocol::build_reply(&mut out, &ProtocolConfig::default(), &[a1(k), 0.0, 0.0, 0.0, 0.0, 0.0], p.ipoc, false)
                .unwrap();
            peer.send_to(out.as_bytes(), from).unwrap();
        }
    });
    (addr, h)
}

#[test]
fn the_emulator_clamps_a_correction_at_axis_corr_s_limits_and_stops_beyond_axis_corr_mon_s() {
    // As the robot files configure a KR C4: AxisCorr's limits are each range minus the start
    // and saturate; AxisCorrMon's bound is each range's width and stops RSI.
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let (lo, hi) = m.joints[0].range.unwrap();
    let ec = |addr, cycles| {
        let mut ec = EmulatorConfig::kr_c4(addr, m.clone(), start, cycles);
        ec.lockstep = true;
        ec
    };
    let up = (hi - start[0]).to_degrees();
    let files = ec("127.0.0.1:9".parse().unwrap(), 1);
    assert_eq!(files.axis_corr_deg[0], ((lo - start[0]).to_degrees(), up));
    assert_eq!(files.monitor_deg[0], (hi - lo).to_degrees());
    // A1 asked 1.5° a cycle past its range end: held there, every such reply counted.
    let n = (up / 1.5).ceil() as usize + 20;
    let (addr, h) = ramping_peer(|k| 1.5 * (k + 1) as f64, n);
    let er = emulate(ec(addr, n as u64));
    h.join().unwrap();
    assert!(er.stopped.is_none(), "{:?}", er.stopped);
    let last = er.samples.last().unwrap().setpoint[0];
    assert!((last - hi).abs() < 1e-9, "A1's set-point {:.4}° against its range end {:.4}°", last.to_degrees(), hi.to_degrees());
    assert!(er.samples.iter().all(|s| s.setpoint[0] <= hi + 1e-12));
    assert!(er.clamped >= 19 && er.clamped <= 21, "{} clamped", er.clamped);
    // AxisCorrMon narrower than AxisCorr (a hand-edited file): RSI stops when it is passed.
    let (addr, h) = ramping_peer(|k| 1.5 * (k + 1) as f64, 10);
    let mut c = ec(addr, 10);
    c.monitor_deg[0] = 5.0;
    let er = emulate(c);
    h.join().unwrap();
    assert!(er.stopped.as_deref().unwrap().contains("AxisCorrMon"), "{:?}", er.stopped);
    assert_eq!(er.cycles, 3, "stopped at the reply asking 6.0°");
}

#[test]
fn emulator_stops_after_too_many_late_replies_and_refuses_wild_corrections() {
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    // A peer that never answers.
    let silent = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut ec = EmulatorConfig::kr_c4(silent.local_addr().unwrap(), m.clone(), start, 100);
    ec.max_late = 5;
    let er = emulate(ec);
    assert_eq!(er.cycles, 6);
    assert!(er.stopped.as_deref().unwrap().contains("6 late replies"), "{:?}", er.stopped);
    // A peer that answers with a 50° correction.
    let (addr, h) = ramping_peer(|_| 50.0, 1);
    let er = emulate(EmulatorConfig::kr_c4(addr, m.clone(), start, 10));
    h.join().unwrap();
    assert!(er.stopped.as_deref().unwrap().contains("correction refused"), "{:?}", er.stopped);
    assert_eq!(er.cycles, 0);
}

#[test]
fn a_second_pose_sender_is_refused_and_counted_and_never_followed() {
    // The first sender locks the pose stream: it asks for the start pose (the cabin stands).
    // A second sender, starting 0.2 s later, asks for a pose 1 m away with sequence numbers
    // far ahead of the first's: every message of it is refused and counted, the first keeps
    // the stream, and the cabin never moves toward the intruder's pose.
    let _g = serial();
    let m = Model::kr500();
    let start = eq12_start(&m);
    let pose_addr = free_port();
    let d = start_daemon(daemon_config(&m, PoseSource::Udp(pose_addr)));
    let x0 = Trajectory::eq12().sample(0.0).0;
    let mut far = x0;
    far[0] -= 1.0;
    let owner = stream_poses(pose_addr, (0..400).map(|k| (k + 1, x0)), Duration::from_millis(4));
    std::thread::sleep(Duration::from_millis(200));
    let intruder = stream_poses(pose_addr, (0..200).map(|k| (1_000 + k, far)), Duration::from_millis(4));
    let mut ec = EmulatorConfig::kr_c4(d.addr, m.clone(), start, 350);
    ec.lockstep = true;
    let er = emulate(ec);
    owner.join().unwrap();
    intruder.join().unwrap();
    let dr = d.finish();
    assert!(er.stopped.is_none(), "{:?}", er.stopped);
    assert_eq!(dr.pose_senders, 1, "{dr:?}");
    assert!(dr.poses_wrong_sender >= 150, "refused {} of the intruder's 200", dr.poses_wrong_sender);
    assert!(dr.poses_accepted >= 250, "{dr:?}");
    assert_within_limits(&m, &start, &er, 0.004);
    let x_start = start_x(&m, &start);
    let moved = er.samples.iter().map(|s| (s.pose[0] - x_start).abs()).fold(0.0, f64::max);
    assert!(moved < 0.005, "the cabin moved {:.1} mm in x", moved * 1e3);
}
