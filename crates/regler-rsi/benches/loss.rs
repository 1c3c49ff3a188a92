//! Cabin tracking error against lost replies: the daemon's responder and a KR C4 stand-in
//! (absolute correction, HOLDON = 1, an ideal servo: the set-point is the cabin) on eq. 12
//! for 60 s, each reply lost with probability 0, 1 % and 5 % (a fixed pseudo-random
//! sequence, each loss seen by the responder in the robot's Delay). Prints the cabin's
//! position error from the desired pose after the first second: mean, p99 and max.
//!
//! `cargo bench -p regler-rsi --bench loss`

use regler::controller::ControllerConfig;
use regler::kinematics::{forward, tool_pose, Joints};
use regler::trajectory::Trajectory;
use regler::{Model, Task};
use regler_rsi::protocol::CorrectionMode;
use regler_rsi::responder::{Packet, Responder};
use regler_rsi::session::{PacketView, SessionConfig};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

fn main() {
    let m = Model::kr500();
    let tr = Trajectory::eq12();
    let q0 = regler::ik::start_configuration(&m, &Task::five_d(), &tr.sample(0.0).0, None).unwrap();
    let base: [f64; 6] = std::array::from_fn(|i| q0[i].to_degrees());
    let robot: SocketAddr = "10.0.0.2:6008".parse().unwrap();
    println!("lost replies | cabin error after 1 s: mean / p99 / max (mm) | replies lost");
    for loss in [0.0, 0.01, 0.05] {
        let cfg = ControllerConfig { k: 20.0, ..Default::default() };
        let mut rsp = Responder::new(m.clone(), cfg, SessionConfig::new(&m, 0.004, 4), CorrectionMode::Absolute, 1.0).unwrap();
        let (mut t, mut ipoc, mut delay, mut corr) = (Instant::now(), 1000u64, 0u64, [0.0f64; 6]);
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut errors = Vec::new();
        let mut lost = 0;
        let mut session_t = None;
        for _ in 0..15_000 {
            let set: [f64; 6] = std::array::from_fn(|i| base[i] + corr[i]);
            let p = Packet { view: PacketView { ipoc, aipos: set, aspos: Some(set), session: None }, delay: Some(delay) };
            let answer = rsp.on_packet(t, robot, &p, |ts, _| Some(tr.sample(ts)), |_| {});
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            let lose = (rng % 1_000_000) as f64 / 1e6 < loss;
            // The session clock of the cycle (the daemon ran it whether or not its reply arrives).
            if let Ok((_, Some(r))) = &answer {
                if r.t.is_finite() {
                    session_t = Some(r.t);
                }
            }
            match answer {
                Ok((a, _)) if !lose => corr = a.ak,
                _ => {
                    delay += 1;
                    lost += lose as u64;
                }
            }
            if let Some(st) = session_t.filter(|&s| s > 1.0) {
                let set: Joints = nalgebra::Vector6::from_fn(|i, _| (base[i] + corr[i]).to_radians());
                let x = tool_pose(&forward(&m, &set));
                // The set-point of the cycle at session time t is for t + Ts.
                errors.push((x.fixed_rows::<3>(0) - tr.sample(st + 0.004).0.fixed_rows::<3>(0)).norm() * 1e3);
            }
            ipoc += 4;
            t += Duration::from_millis(4);
        }
        errors.sort_by(f64::total_cmp);
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let p99 = errors[(errors.len() as f64 * 0.99) as usize];
        println!("{:>5.0} % | {mean:.2} / {p99:.2} / {:.2} | {lost}", loss * 100.0, errors.last().unwrap());
    }
}
