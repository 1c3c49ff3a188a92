use regler::controller::CycleInput;
use regler::trajectory::Trajectory;
use regler::{Controller, ControllerConfig, Model};
fn main() {
    let m = Model::kr500();
    let cfg = ControllerConfig::default();
    let traj = Trajectory::eq12();
    let start = regler::ik::start_configuration(&m, &cfg.task, &traj.sample(0.0).0, None).unwrap();
    let mut c = Controller::new(&m, cfg).unwrap();
    c.reset(start);
    let mut q = start;
    for k in 0..400 {
        let (x, v) = traj.sample(k as f64 * 0.004);
        let o = c.cycle(&m, &CycleInput { q, x_desired: x, xd_desired: v });
        q = o.q_setpoint;
        if k % 20 == 0 {
            println!(
                "t {:.2} e {:?} ref-d {:?} env {} scale {:.3} v {:?}",
                k as f64 * 0.004,
                o.error.iter().take(5).map(|x| (x * 1e6).round()).collect::<Vec<_>>(),
                (o.x_followed - x).iter().map(|x| (x * 1e6).round()).collect::<Vec<_>>(),
                o.envelope,
                o.task_scale,
                o.v_setpoint.iter().map(|x| (x * 1e3).round() / 1e3).collect::<Vec<_>>()
            );
        }
    }
}
