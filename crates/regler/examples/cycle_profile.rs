//! Profiling aid: N cycles of the 40° pitch sine (saturations) under the SNS solver.
use regler::controller::CycleInput;
use regler::trajectory::Trajectory;
use regler::{Controller, ControllerConfig, Model};
fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let m = Model::kr500();
    let cfg = ControllerConfig::default();
    let traj = if std::env::args().nth(2).as_deref() == Some("eq12") {
        Trajectory::eq12()
    } else {
        Trajectory::sinusoid(4, 40f64.to_radians(), 0.2)
    };
    let start = regler::ik::start_configuration(&m, &cfg.task, &traj.sample(0.0).0, None).unwrap();
    let mut ctl = Controller::new(&m, cfg).unwrap();
    ctl.reset(start);
    let mut q = start;
    for k in 0..n {
        let (x, xd) = traj.sample(k as f64 * 0.004);
        q = ctl.cycle(&m, &CycleInput { q, x_desired: x, xd_desired: xd }).q_setpoint;
    }
    println!("{:?}", q.as_slice());
}
