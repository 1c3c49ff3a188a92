use regler::*;
use regler::controller::CycleInput;
use regler::trajectory::Trajectory;
use nalgebra::Vector6;
fn main() {
    let m = Model::kr500();
    let q = Vector6::new(-12.6f64, -81.8, 46.7, -0.6, 35.1, 0.5).map(f64::to_radians);
    let (x, xd) = Trajectory::eq12().sample(0.3);
    let mut ctl = Controller::new(&m, ControllerConfig::default()).unwrap();
    ctl.reset(q);
    let mut qm = q;
    let mut acc = 0.0;
    for _ in 0..200000 {
        let out = ctl.cycle(&m, &CycleInput { q: qm, x_desired: x, xd_desired: xd });
        qm = out.q_setpoint;
        acc += out.objective;
    }
    println!("{acc}");
}
