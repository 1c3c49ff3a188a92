//! What the per-packet rules cost: the session state machine judging one packet, the
//! responder answering one (session, controller cycle on eq. 12, correction), against the
//! bare controller cycle it wraps, and the parser plus reply builder around it.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use regler::controller::{ControllerConfig, CycleInput};
use regler::trajectory::Trajectory;
use regler::{Controller, Model, Task};
use regler_rsi::protocol::{self, CorrectionMode, ProtocolConfig, ReplyBuffer, RobotPacket};
use regler_rsi::responder::{Packet, Responder};
use regler_rsi::session::{PacketView, Session, SessionConfig};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

fn bench(c: &mut Criterion) {
    let m = Model::kr500();
    let q = [0.0, -90.0, 60.0, 0.0, 30.0, 0.0];
    let from: SocketAddr = "10.0.0.2:6008".parse().unwrap();
    let t0 = Instant::now();
    // A running session: start, then 20 packets 4 ms apart (the step is known).
    let mut s = Session::new(SessionConfig::new(&m, 0.004, 4));
    let mut ipoc = 1000u64;
    for k in 0..=20u64 {
        s.on_packet(t0 + Duration::from_millis(4 * k), from, &PacketView { ipoc, aipos: q, aspos: Some(q), session: None }, |_| {});
        ipoc += 4;
    }
    let mut now = t0 + Duration::from_millis(84);
    c.bench_function("session_check_sender_and_judge_one_packet", |b| {
        b.iter(|| {
            now += Duration::from_millis(4);
            ipoc += 4;
            let p = PacketView { ipoc, aipos: q, aspos: Some(q), session: None };
            let ok = s.check_sender(now, from).is_none();
            (ok, s.on_packet(now, black_box(from), black_box(&p), |_| {}))
        })
    });
    // The responder: a running session on eq. 12, an ideal servo (AIPos = the set-point).
    let tr = Trajectory::eq12();
    let q0 = regler::ik::start_configuration(&m, &Task::five_d(), &tr.sample(0.0).0, None).unwrap();
    let ctl_cfg = ControllerConfig { k: 20.0, ..Default::default() };
    let mut rsp = Responder::new(m.clone(), ctl_cfg, SessionConfig::new(&m, 0.004, 4), CorrectionMode::Absolute, 1.0).unwrap();
    let base: [f64; 6] = std::array::from_fn(|i| q0[i].to_degrees());
    let mut set = base;
    let (mut now, mut ipoc) = (t0, 5000u64);
    let mut answer = |now: Instant, ipoc: u64, set: &mut [f64; 6]| {
        let p = Packet { view: PacketView { ipoc, aipos: *set, aspos: Some(*set), session: None }, delay: Some(0) };
        if let Ok((a, _)) = rsp.on_packet(now, from, &p, |t, _| Some(tr.sample(t % 20.0)), |_| {}) {
            *set = std::array::from_fn(|i| base[i] + a.ak[i]);
        }
    };
    for _ in 0..50 {
        now += Duration::from_millis(4);
        ipoc += 4;
        answer(now, ipoc, &mut set);
    }
    c.bench_function("responder_answer_one_packet_eq12", |b| {
        b.iter(|| {
            now += Duration::from_millis(4);
            ipoc += 4;
            answer(now, ipoc, &mut set);
        })
    });
    let mut ctl = Controller::new(m.clone(), ctl_cfg).unwrap();
    let mut qc = q0;
    let mut t = 0.0;
    c.bench_function("controller_cycle_eq12_alone", |b| {
        b.iter(|| {
            t = (t + 0.004) % 20.0;
            let (x, v) = tr.sample(t);
            qc = ctl.cycle(&CycleInput { q: qc, x_desired: x, xd_desired: v }).q_setpoint;
        })
    });
    let cfg = ProtocolConfig::default();
    let mut buf = ReplyBuffer::default();
    let pkt = RobotPacket {
        ipoc: 4208836,
        rist: Some([1815.0, 0.0, 3384.0, 0.0, 0.0, 180.0]),
        rsol: Some([1815.0, 0.0, 3384.0, 0.0, 0.0, 180.0]),
        aipos: Some(q),
        aspos: Some(q),
        delay: Some(0),
        session: None,
    };
    protocol::build_robot_packet(&mut buf, &cfg, &pkt).unwrap();
    let bytes = buf.as_bytes().to_vec();
    let mut reply = ReplyBuffer::default();
    c.bench_function("parse_packet_and_build_reply", |b| {
        b.iter(|| {
            let p = protocol::parse(black_box(&bytes), &cfg).unwrap();
            protocol::build_reply(&mut reply, &cfg, &[0.1, -0.2, 0.3, 0.0, 0.0, 0.0], 4208836, false).unwrap();
            (p, reply.as_bytes().len())
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
