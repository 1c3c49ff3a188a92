//! The parser and the daemon's responder fuzzed together: a KR C4 stand-in (absolute
//! correction, HOLDON = 1, ideal servo) whose datagrams are, at random, its own packet, a copy
//! with flipped bytes, a truncation, garbage, a packet with an IPOC far off, a NaN axis, a lost
//! packet or a lost reply, and sometimes a restart after silence. Every datagram goes through
//! `protocol::parse` and `Responder::on_packet` as in the daemon. Checked on every answer: the
//! correction is finite, and the robot's applied set-point moves by at most the velocity limit
//! per cycle. A panic ends the run (the harness reports it). Deterministic (a fixed seed).
//!
//! `REGLER_FUZZ_EXECS=100000000 cargo bench -p regler-rsi --bench fuzz` (default 10⁶).

use regler::controller::ControllerConfig;
use regler::limits::JointLimits;
use regler::trajectory::Trajectory;
use regler::{Model, Task};
use regler_rsi::protocol::{self, CorrectionMode, Parsed, ProtocolConfig, ReplyBuffer, RobotPacket};
use regler_rsi::responder::{Packet, Responder};
use regler_rsi::session::{PacketView, SessionConfig};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn main() {
    let execs: u64 = std::env::var("REGLER_FUZZ_EXECS").ok().and_then(|s| s.parse().ok()).unwrap_or(1_000_000);
    let m = Model::kr500();
    let l = JointLimits::of(&m);
    let tr = Trajectory::eq10();
    let q0 = regler::ik::start_configuration(&m, &Task::five_d(), &tr.sample(0.0).0, None).unwrap();
    let cfg = ProtocolConfig::default();
    let new_responder = || {
        Responder::new(
            m.clone(),
            ControllerConfig { k: 20.0, ..Default::default() },
            SessionConfig::new(&m, 0.004, 4),
            CorrectionMode::Absolute,
            0.1,
        )
        .unwrap()
    };
    let mut rsp = new_responder();
    let robot: SocketAddr = "10.0.0.2:6008".parse().unwrap();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut t, mut ipoc, mut delay) = (Instant::now(), 1_000_000u64, 0u64);
    let mut base: [f64; 6] = std::array::from_fn(|i| q0[i].to_degrees());
    let mut corr = [0.0f64; 6];
    let mut buf = ReplyBuffer::default();
    let (mut answered, mut dropped, mut rejected, mut restarts, mut worst) = (0u64, 0u64, 0u64, 0u64, 0.0f64);
    let started = Instant::now();
    let mut n = 0u64;
    let mut history: std::collections::VecDeque<String> = std::collections::VecDeque::new();
    while n < execs {
        let set: [f64; 6] = std::array::from_fn(|i| base[i] + corr[i]);
        let mut aipos = set;
        let kind = rng.below(100);
        if kind == 0 {
            // The robot stops RSI (its late-packet limit) and starts again where it stands.
            t += Duration::from_millis(600 + rng.below(1000));
            base = set;
            corr = [0.0; 6];
            ipoc = rng.next() >> 20;
            restarts += 1;
        }
        if kind == 1 {
            aipos[rng.below(6) as usize] = f64::NAN;
        }
        let mut p_ipoc = ipoc;
        if kind == 2 {
            p_ipoc = rng.next();
        }
        let pkt =
            RobotPacket { ipoc: p_ipoc, rist: None, rsol: None, aipos: Some(aipos), aspos: Some(set), delay: Some(delay), session: None };
        // Garbage, flipped bytes or a truncation now and then, each followed by the real packet.
        let mut datagrams: Vec<Vec<u8>> = Vec::with_capacity(2);
        if protocol::build_robot_packet(&mut buf, &cfg, &pkt).is_ok() {
            let good = buf.as_bytes().to_vec();
            match kind {
                3..=5 => {
                    let mut bad = good.clone();
                    for _ in 0..=rng.below(4) {
                        let i = rng.below(bad.len() as u64) as usize;
                        bad[i] = rng.next() as u8;
                    }
                    datagrams.push(bad);
                }
                6 => datagrams.push(good[..rng.below(good.len() as u64) as usize].to_vec()),
                7 => datagrams.push((0..rng.below(300)).map(|_| rng.next() as u8).collect()),
                _ => {}
            }
            if kind != 8 {
                // kind 8: the robot's packet is lost.
                datagrams.push(good);
            }
        }
        let mut reply = None;
        for d in &datagrams {
            n += 1;
            if rsp.check_sender(t, robot).is_some() {
                dropped += 1;
                continue;
            }
            let p = match protocol::parse(d, &cfg) {
                Ok(Parsed::Packet(p)) => p,
                _ => {
                    rejected += 1;
                    continue;
                }
            };
            let Some(aipos) = p.aipos else { continue };
            let view = PacketView { ipoc: p.ipoc, aipos, aspos: p.aspos, session: p.session };
            match rsp.on_packet(t, robot, &Packet { view, delay: p.delay }, |ts, _| Some(tr.sample(ts % 20.0)), |_| {}) {
                Ok((a, _)) => {
                    if std::env::var("DBG").is_ok() {
                        history.push_back(format!(
                            "kind {kind} ipoc {} (robot {ipoc}) {:?} state {:?} a3 {:.4}",
                            p.ipoc,
                            a.kind,
                            rsp.state(),
                            a.ak[2]
                        ));
                    }
                    assert!(a.ak.iter().all(|v| v.is_finite()), "a non-finite correction after {n} executions");
                    // The robot applies the reply to its own IPOC only.
                    if p.ipoc == ipoc {
                        reply = Some(a);
                    }
                    answered += 1;
                }
                Err(e) => {
                    if std::env::var("DBG").is_ok() {
                        history.push_back(format!("kind {kind} ipoc {} (robot {ipoc}) dropped {e:?} state {:?}", p.ipoc, rsp.state()));
                    }
                    dropped += 1
                }
            }
        }
        if (kind == 9 || reply.is_none()) && std::env::var("DBG").is_ok() {
            history.push_back(format!("kind {kind}: robot held"));
        }
        while history.len() > 30 {
            history.pop_front();
        }
        // kind 9: the reply is lost on the way.
        match reply.filter(|_| kind != 9) {
            Some(a) => {
                let new: [f64; 6] = std::array::from_fn(|i| base[i] + a.ak[i]);
                for i in 0..6 {
                    let v = (new[i] - set[i]).abs() / 0.004;
                    worst = worst.max(v / l.v_max[i].to_degrees());
                    if v > l.v_max[i].to_degrees() * (1.0 + 1e-9) + 1e-6 {
                        for h in &history {
                            eprintln!("{h}");
                        }
                    }
                    assert!(v <= l.v_max[i].to_degrees() * (1.0 + 1e-9) + 1e-6, "A{} at {v:.2}°/s after {n} executions", i + 1);
                }
                corr = a.ak;
                if a.stop {
                    // Stop = 1: the robot leaves RSI; it starts a new one after a silence.
                    t += Duration::from_millis(700);
                    base = new;
                    corr = [0.0; 6];
                    restarts += 1;
                }
            }
            None => delay += 1,
        }
        ipoc = ipoc.wrapping_add(4);
        t += Duration::from_millis(4);
        if n % 10_000_000 < 2 && n > 2 {
            eprintln!("{n} executions, {:.0} s", started.elapsed().as_secs_f64());
        }
    }
    let s = started.elapsed().as_secs_f64();
    println!(
        "fuzz: {n} executions in {s:.0} s ({:.2} µs each): {answered} answered, {dropped} dropped by the session rules, {rejected} refused by the parser, \
         {restarts} robot restarts, {} set-points held to the span guard; no panic, every correction finite, fastest applied step {:.3} of a velocity limit",
        s * 1e6 / n as f64,
        rsp.counters.guarded,
        worst
    );
}
