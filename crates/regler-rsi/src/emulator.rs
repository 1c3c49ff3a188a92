//! A KUKA robot stand-in speaking RSI: a cycle timer, IPOC, a joint servo plant applying
//! the corrections, HOLDON behaviour, a stop after too many late replies and refusal of
//! corrections beyond its own limits.

use crate::latency::{Histogram, Percentiles};
use crate::protocol::{self, CorrectionMode, ProtocolConfig, ReplyBuffer, RobotPacket};
use regler::kinematics::{forward, tool_pose, Joints};
use regler::sim::{Plant, PlantKind};
use regler::Model;
use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Emulator configuration.
#[derive(Clone, Debug)]
pub struct EmulatorConfig {
    /// The daemon's RSI address.
    pub target: SocketAddr,
    /// Local address to send from.
    pub bind: SocketAddr,
    /// Cycle time (s): 0.004 (KR C4) or 0.012 (KR C2).
    pub cycle: f64,
    /// IPOC increment per cycle: 4 on KR C4 (ms), 1 on KR C2.
    pub ipoc_step: u64,
    /// First IPOC.
    pub ipoc_start: u64,
    /// Robot model (for RIst).
    pub model: Model,
    /// Axis angles at RSI start (rad).
    pub start: Joints,
    /// Servo plant.
    pub plant: PlantKind,
    /// HOLDON = 1: a missed reply keeps the last correction; HOLDON = 0: it falls back to 0.
    pub holdon: bool,
    /// Stop RSI after this many late replies.
    pub max_late: u64,
    /// AxisCorr's limits per axis (deg, lower and upper, relative to the start): a correction
    /// beyond them is clamped to them, as KUKA's AxisCorr saturates (the robot files set them
    /// to each range minus the start; [`crate::robot_config`]). Source: ros-industrial
    /// kuka_experimental, `kuka_rsi_hw_interface/krl/README.md` ("these limits are in reference
    /// to the start position"), and a KSS hardware interface's RSI guide ("AxisCorr Limits …
    /// If this limit is exceeded, further adjustments are ignored (saturation behavior)").
    pub axis_corr_deg: [(f64, f64); 6],
    /// AxisCorrMon's bound per axis (deg, ±, on the overall correction): beyond it RSI stops
    /// (kuka_experimental's README: "If this limit is exceeded in either of the joint
    /// directions, RSI is stopped"). The robot files give each range's width.
    pub monitor_deg: [f64; 6],
    /// Largest change of the correction in one cycle per axis (deg); beyond it RSI stops.
    pub max_step_deg: f64,
    /// Names and correction mode (must match the daemon).
    pub protocol: ProtocolConfig,
    /// Number of cycles to run.
    pub cycles: u64,
    /// Wait for each reply before the next cycle (deterministic tests); late replies are
    /// still counted against the cycle time.
    pub lockstep: bool,
    /// Skip sending every n-th packet (a lossy link), 0 = never.
    pub drop_every: u64,
    /// Per-cycle CSV log.
    pub log: Option<PathBuf>,
    /// Run the emulator thread under SCHED_FIFO with this priority (a real controller is a
    /// real-time system; without it the emulator's own wake-ups dominate the round trip).
    pub rt_priority: Option<i32>,
    /// Poll for the reply without blocking for this long after each send, then block: a
    /// robot controller's real-time receive takes no thread wake-up. None: always block.
    pub spin_reply: Option<Duration>,
}

impl EmulatorConfig {
    /// KR C4 defaults toward `target`: 4 ms, IPOC in ms, lag plant, HOLDON = 1, 100 late
    /// replies, the robot files' correction limits (AxisCorr: each range minus `start`,
    /// clamped; AxisCorrMon: each range's width, stops) and 2° per cycle.
    pub fn kr_c4(target: SocketAddr, model: Model, start: Joints, cycles: u64) -> EmulatorConfig {
        let monitor_deg = crate::robot_config::correction_limits(&model);
        let axis_corr_deg = std::array::from_fn(|i| match model.joints[i].range {
            Some((lo, hi)) => ((lo - start[i]).to_degrees(), (hi - start[i]).to_degrees()),
            None => (-monitor_deg[i], monitor_deg[i]),
        });
        EmulatorConfig {
            target,
            bind: "127.0.0.1:0".parse().expect("address"),
            cycle: 0.004,
            ipoc_step: 4,
            ipoc_start: 1_000_000,
            model,
            start,
            plant: PlantKind::kuka_like(),
            holdon: true,
            max_late: 100,
            axis_corr_deg,
            monitor_deg,
            max_step_deg: 2.0,
            protocol: ProtocolConfig::default(),
            cycles,
            lockstep: false,
            drop_every: 0,
            log: None,
            rt_priority: None,
            spin_reply: None,
        }
    }
}

/// One emulator cycle.
#[derive(Clone, Copy, Debug)]
pub struct EmuSample {
    /// Cycle index.
    pub k: u64,
    /// Actual joints (rad).
    pub q: Joints,
    /// Axis set-point applied (rad).
    pub setpoint: Joints,
    /// Cabin pose (m, rad).
    pub pose: nalgebra::Vector6<f64>,
    /// The reply of this cycle was late or missing.
    pub late: bool,
    /// No correction was applied this cycle (the robot held its set-point).
    pub missed: bool,
}

/// What the emulator saw.
#[derive(Clone, Debug)]
pub struct EmulatorReport {
    /// Cycles run.
    pub cycles: u64,
    /// Replies on time.
    pub on_time: u64,
    /// Late or missing replies.
    pub late: u64,
    /// Of the late replies, those that came within one cycle of the packet actually being
    /// sent: the emulator itself woke up late for its tick (a real robot controller sends on
    /// its real-time clock), not the daemon answering late.
    pub late_sent_late: u64,
    /// Cycles whose correction was not applied (no reply in time; in lockstep mode a late
    /// reply is still applied). This is what the `Delay` tag reports to the daemon.
    pub missed: u64,
    /// Packets deliberately not sent (drop_every).
    pub dropped: u64,
    /// Replies that could not be parsed or echoed a wrong IPOC.
    pub bad_replies: u64,
    /// Why RSI stopped early, if it did.
    pub stopped: Option<String>,
    /// Replies whose correction AxisCorr clamped to its limits (a daemon that keeps the ranges
    /// never asks for one).
    pub clamped: u64,
    /// The most any of them asked beyond a limit (deg).
    pub clamped_by_deg: f64,
    /// Send-to-reply round trip.
    pub round_trip: Percentiles,
    /// How long after its tick the emulator sent each packet (its own wake-up delay).
    pub send_delay: Percentiles,
    /// Every cycle.
    pub samples: Vec<EmuSample>,
}

/// Which limit an applied set-point broke ([`EmulatorReport::limit_check`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Broken {
    /// Outside the joint's range.
    Range,
    /// Faster than its velocity limit.
    Velocity,
    /// A velocity change beyond its acceleration limit.
    Acceleration,
}

/// One applied set-point beyond a limit.
#[derive(Clone, Copy, Debug)]
pub struct Violation {
    /// The cycle.
    pub k: u64,
    /// The joint (0-based).
    pub joint: usize,
    /// The limit it broke (the range first, then the velocity).
    pub broken: Broken,
    /// Its set-point (rad).
    pub setpoint: f64,
    /// Its velocity over the cycle, and the one before (rad/s).
    pub v: f64,
    pub v_before: f64,
    /// Cycles held (no correction applied) just before.
    pub held: u32,
}

/// The applied set-points against the model's limits ([`EmulatorReport::limit_check`]).
#[derive(Clone, Debug, Default)]
pub struct LimitCheck {
    /// Every set-point beyond a limit.
    pub violations: Vec<Violation>,
    /// The largest |velocity| / velocity limit, and |velocity change| / its allowance.
    pub worst_velocity: f64,
    pub worst_acceleration: f64,
}

impl EmulatorReport {
    /// Nothing seen yet, with `samples` to fill.
    fn empty(samples: Vec<EmuSample>) -> EmulatorReport {
        let none = Histogram::default().percentiles();
        EmulatorReport {
            cycles: 0,
            on_time: 0,
            late: 0,
            late_sent_late: 0,
            missed: 0,
            dropped: 0,
            bad_replies: 0,
            stopped: None,
            clamped: 0,
            clamped_by_deg: 0.0,
            round_trip: none,
            send_delay: none,
            samples,
        }
    }

    /// Every applied set-point against the model's limits, from rest at `start`: the range,
    /// the velocity limit and the acceleration limit, with the 6 decimals of AK in degrees
    /// allowed for (up to 2·0.5·10⁻⁶°/Ts² of apparent acceleration). A cycle without a
    /// correction is the robot's own hold (HOLDON): across n held cycles the velocity may change
    /// by at most n + 1 cycles of the acceleration limit (the daemon resumes with the velocity
    /// the servo can still have).
    pub fn limit_check(&self, m: &Model, start: &Joints, ts: f64) -> LimitCheck {
        let l = regler::limits::JointLimits::of(m);
        let round_v = 1e-6f64.to_radians() / ts;
        let round_a = 2.0 * 1e-6f64.to_radians() / (ts * ts);
        let mut out = LimitCheck::default();
        let mut v_prev = Joints::zeros();
        let mut prev = *start;
        let mut held = 0u32;
        for s in &self.samples {
            if s.missed {
                prev = s.setpoint;
                held += 1;
                continue;
            }
            let v = (s.setpoint - prev) / ts;
            prev = s.setpoint;
            for i in 0..6 {
                let a = (v[i] - v_prev[i]) / ts / (held + 1) as f64;
                out.worst_velocity = out.worst_velocity.max(v[i].abs() / l.v_max[i]);
                out.worst_acceleration = out.worst_acceleration.max(a.abs() / l.a_max[i]);
                let broken = if s.setpoint[i] < l.q_min[i] - 1e-6 || s.setpoint[i] > l.q_max[i] + 1e-6 {
                    Some(Broken::Range)
                } else if v[i].abs() > l.v_max[i] + round_v {
                    Some(Broken::Velocity)
                } else if a.abs() > l.a_max[i] + round_a {
                    Some(Broken::Acceleration)
                } else {
                    None
                };
                if let Some(broken) = broken {
                    out.violations.push(Violation {
                        k: s.k,
                        joint: i,
                        broken,
                        setpoint: s.setpoint[i],
                        v: v[i],
                        v_before: v_prev[i],
                        held,
                    });
                }
            }
            held = 0;
            v_prev = v;
        }
        out
    }
}

fn deg(q: &Joints) -> [f64; 6] {
    std::array::from_fn(|i| q[i].to_degrees())
}

/// KUKA Cartesian (mm; A = h, B = p, C = r in deg) of a pose (m, rad).
fn kuka_frame(x: &nalgebra::Vector6<f64>) -> [f64; 6] {
    [x[0] * 1e3, x[1] * 1e3, x[2] * 1e3, x[5].to_degrees(), x[4].to_degrees(), x[3].to_degrees()]
}

/// Run the emulator (until its cycles are done, RSI stops, or `stop` is set).
pub fn run(cfg: &EmulatorConfig, stop: Arc<AtomicBool>) -> std::io::Result<EmulatorReport> {
    if let Some(p) = cfg.rt_priority {
        if let Err(e) = crate::realtime::make_realtime(p) {
            eprintln!("regler emulate: warning: {e}");
        }
    }
    let sock = UdpSocket::bind(cfg.bind)?;
    let mut plant = Plant::new(cfg.plant, cfg.start);
    let mut correction = [0.0f64; 6]; // deg, absolute
                                      // The daemon's stop flag: the robot program leaves RSI (as the shipped KRL does).
    let mut stop_flag = false;
    let mut setpoint = cfg.start;
    let mut out = ReplyBuffer::default();
    let mut buf = [0u8; protocol::MAX_PACKET + 1];
    let mut rt = Histogram::default();
    let mut sd = Histogram::default();
    let mut rep = EmulatorReport::empty(Vec::with_capacity(cfg.cycles as usize));
    let period = Duration::from_secs_f64(cfg.cycle);
    let mut log = match &cfg.log {
        Some(p) => {
            let mut w = std::io::BufWriter::new(std::fs::File::create(p)?);
            writeln!(w, "k,ipoc,late,missed,q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,set1_deg,set2_deg,set3_deg,set4_deg,set5_deg,set6_deg,x_m,y_m,z_m,r_rad,p_rad,h_rad")?;
            Some(w)
        }
        None => None,
    };
    let t0 = Instant::now();
    let mut polling = false;
    for k in 0..cfg.cycles {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let tick = t0 + period * k as u32;
        let deadline = tick + period;
        // Sleep to the tick, then spin the last 200 µs for accuracy.
        loop {
            let now = Instant::now();
            if now >= tick {
                break;
            }
            let left = tick - now;
            if left > Duration::from_micros(300) {
                std::thread::sleep(left - Duration::from_micros(200));
            } else {
                std::hint::spin_loop();
            }
        }
        let ipoc = cfg.ipoc_start + k * cfg.ipoc_step;
        let q = plant.measured();
        let pose = tool_pose(&forward(&cfg.model, &q));
        let pkt = RobotPacket {
            ipoc,
            rist: Some(kuka_frame(&pose)),
            rsol: Some(kuka_frame(&tool_pose(&forward(&cfg.model, &setpoint)))),
            aipos: Some(deg(&q)),
            aspos: Some(deg(&setpoint)),
            delay: Some(rep.missed),
            session: None,
        };
        let mut got = None;
        if cfg.drop_every > 0 && (k + 1) % cfg.drop_every == 0 {
            rep.dropped += 1;
        } else {
            protocol::build_robot_packet(&mut out, &cfg.protocol, &pkt).map_err(|_| std::io::Error::other("packet too long"))?;
            let sent = Instant::now();
            sd.record((sent - tick).as_nanos() as u64);
            sock.send_to(out.as_bytes(), cfg.target)?;
            let wait_until = if cfg.lockstep { sent + Duration::from_secs(2) } else { deadline };
            loop {
                let now = Instant::now();
                if now >= wait_until {
                    break;
                }
                let poll = cfg.spin_reply.is_some_and(|s| now < sent + s);
                if poll != polling {
                    sock.set_nonblocking(poll)?;
                    polling = poll;
                }
                if !poll {
                    sock.set_read_timeout(Some((wait_until - now).max(Duration::from_micros(50))))?;
                }
                match sock.recv_from(&mut buf) {
                    Ok((n, from)) if from == cfg.target => match protocol::parse_reply(&buf[..n], &cfg.protocol) {
                        Ok(reply) if reply.ipoc == ipoc => {
                            let arrived = Instant::now();
                            rt.record((arrived - sent).as_nanos() as u64);
                            got = Some((reply.ak, arrived <= deadline));
                            if arrived > deadline && arrived - sent <= period {
                                rep.late_sent_late += 1;
                            }
                            stop_flag |= reply.stop;
                            break;
                        }
                        _ => rep.bad_replies += 1,
                    },
                    Ok(_) => {}
                    Err(e)
                        if matches!(
                            e.kind(),
                            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                        ) => {}
                    // Nobody listening yet: the same as no reply.
                    Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => std::thread::sleep(Duration::from_micros(200)),
                    Err(e) => return Err(e),
                }
            }
        }
        let late = !matches!(got, Some((_, true)));
        let missed = got.is_none();
        match got {
            Some((ak, _)) => {
                let new = match cfg.protocol.mode {
                    CorrectionMode::Absolute => ak,
                    CorrectionMode::Relative => std::array::from_fn(|i| correction[i] + ak[i]),
                };
                // AxisCorr saturates; the step the axis is then asked to make is checked, and
                // AxisCorrMon stops on the overall correction beyond its bound.
                let clamped: [f64; 6] = std::array::from_fn(|i| new[i].clamp(cfg.axis_corr_deg[i].0, cfg.axis_corr_deg[i].1));
                if let Some(i) = (0..6).find(|&i| (clamped[i] - correction[i]).abs() > cfg.max_step_deg) {
                    rep.stopped =
                        Some(format!("correction refused at IPOC {ipoc}: A{} {:.4}° (previous {:.4}°)", i + 1, new[i], correction[i]));
                    break;
                }
                let excess = (0..6).map(|i| (new[i] - clamped[i]).abs()).fold(0.0, f64::max);
                if excess > 0.0 {
                    rep.clamped += 1;
                    rep.clamped_by_deg = rep.clamped_by_deg.max(excess);
                }
                if let Some(i) = (0..6).find(|&i| clamped[i].abs() > cfg.monitor_deg[i]) {
                    rep.stopped = Some(format!(
                        "overall correction beyond AxisCorrMon's ±{:.4}° at IPOC {ipoc}: A{} {:.4}°",
                        cfg.monitor_deg[i],
                        i + 1,
                        clamped[i]
                    ));
                    break;
                }
                correction = clamped;
            }
            None if !cfg.holdon => {
                rep.missed += 1;
                correction = [0.0; 6];
            }
            None => rep.missed += 1,
        }
        if late {
            rep.late += 1;
        } else {
            rep.on_time += 1;
        }
        setpoint = cfg.start + Joints::from_fn(|i, _| correction[i].to_radians());
        plant.step(&setpoint, cfg.cycle);
        rep.cycles += 1;
        rep.samples.push(EmuSample { k, q, setpoint, pose, late, missed });
        if let Some(w) = log.as_mut() {
            write!(w, "{k},{ipoc},{},{}", late as u8, missed as u8)?;
            for v in deg(&q).iter().chain(&deg(&setpoint)) {
                write!(w, ",{v:.5}")?;
            }
            for v in pose.iter() {
                write!(w, ",{v:.6}")?;
            }
            writeln!(w)?;
        }
        if stop_flag {
            rep.stopped = Some(format!("RSI stopped by the daemon's stop flag at IPOC {ipoc}"));
            break;
        }
        if rep.late > cfg.max_late {
            rep.stopped = Some(format!("RSI stopped: {} late replies (limit {})", rep.late, cfg.max_late));
            break;
        }
    }
    if let Some(mut w) = log {
        w.flush()?;
    }
    rep.round_trip = rt.percentiles();
    rep.send_delay = sd.percentiles();
    Ok(rep)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(setpoints: &[(Joints, bool)]) -> EmulatorReport {
        let samples = setpoints
            .iter()
            .enumerate()
            .map(|(k, &(setpoint, missed))| EmuSample {
                k: k as u64,
                q: setpoint,
                setpoint,
                pose: nalgebra::Vector6::zeros(),
                late: missed,
                missed,
            })
            .collect();
        EmulatorReport { cycles: setpoints.len() as u64, ..EmulatorReport::empty(samples) }
    }

    #[test]
    fn the_limit_check_finds_each_limit_broken_and_allows_for_held_cycles() {
        // A1: 60°/s and 100°/s² on the KR 500; a step of a at Ts = 4 ms is a·Ts² in position.
        let m = Model::kr500();
        let ts = 0.004;
        let start = Joints::from_row_slice(&[0.0, -90f64.to_radians(), 60f64.to_radians(), 0.0, 0.0, 0.0]);
        let at = |dq: f64| start + Joints::from_row_slice(&[dq, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let a_max = 100f64.to_radians();
        // Accelerating at 90 % of the limit for two cycles: nothing broken.
        let ok = report(&[(at(0.9 * a_max * ts * ts), false), (at(3.0 * 0.9 * a_max * ts * ts), false)]);
        let c = ok.limit_check(&m, &start, ts);
        assert!(c.violations.is_empty(), "{:?}", c.violations);
        assert!((c.worst_acceleration - 0.9).abs() < 1e-6, "{}", c.worst_acceleration);
        // 110 %: the acceleration limit, on A1 at cycle 0.
        let c = report(&[(at(1.1 * a_max * ts * ts), false)]).limit_check(&m, &start, ts);
        assert_eq!(c.violations.len(), 1);
        assert_eq!((c.violations[0].joint, c.violations[0].broken, c.violations[0].k), (0, Broken::Acceleration, 0));
        // The same velocity change after one held cycle spans two cycles: 55 %, allowed.
        let c = report(&[(start, true), (at(1.1 * a_max * ts * ts), false)]).limit_check(&m, &start, ts);
        assert!(c.violations.is_empty(), "{:?}", c.violations);
        // 70°/s after a run-up: the velocity limit (checked before the acceleration).
        let c = report(&[(at(70f64.to_radians() * ts), false)]).limit_check(&m, &at(0.0), ts);
        assert_eq!(c.violations[0].broken, Broken::Velocity);
        // A2 beyond its range (−128°): the range first.
        let mut out = start;
        out[1] = -128.1f64.to_radians();
        let c = report(&[(out, false)]).limit_check(&m, &out, ts);
        assert_eq!((c.violations[0].joint, c.violations[0].broken), (1, Broken::Range));
    }
}
