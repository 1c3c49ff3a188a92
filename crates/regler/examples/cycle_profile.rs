//! Profiling aid (perf, callgrind): `cycle_profile N [sinp|eq12|saturated]`.
//! * `sinp` (default), `eq12`: N cycles of the 40° pitch sine (saturations) or of eq. 12;
//! * `saturated`: N repetitions of the first cycle of the pitch sine in which three joints
//!   end on a bound (the benchmark `clik_cycle_5d_sns_three_joints_saturated`), timed.
use regler::controller::CycleInput;
use regler::trajectory::Trajectory;
use regler::{Controller, ControllerConfig, Model};
fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let what = std::env::args().nth(2).unwrap_or_else(|| "sinp".into());
    let m = Model::kr500();
    let cfg = ControllerConfig::default();
    let traj = if what == "eq12" { Trajectory::eq12() } else { Trajectory::sinusoid(4, 40f64.to_radians(), 0.2) };
    let start = regler::ik::start_configuration(&m, &cfg.task, &traj.sample(0.0).0, None).unwrap();
    let mut ctl = Controller::new(m.clone(), cfg).unwrap();
    ctl.reset(start);
    let mut q = start;
    let steps = if what == "saturated" { 5000 } else { n };
    for k in 0..steps {
        let (x, xd) = traj.sample(k as f64 * 0.004);
        let input = CycleInput { q, x_desired: x, xd_desired: xd };
        let before = ctl.clone();
        let out = ctl.cycle(&input);
        q = out.q_setpoint;
        if what == "saturated" && out.active.iter().filter(|f| **f != 0).count() >= 3 {
            let t = std::time::Instant::now();
            let mut acc = 0.0;
            for _ in 0..n {
                acc += before.clone().cycle(std::hint::black_box(&input)).q_setpoint[0];
            }
            println!("cycle {k}: {:.3} µs per saturated cycle ({acc})", t.elapsed().as_secs_f64() * 1e6 / n as f64);
            return;
        }
    }
    println!("{:?}", q.as_slice());
}
