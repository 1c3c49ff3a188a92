use regler::sim::{simulate, SimSpec};
use regler::trajectory::Trajectory;
use regler::{ControllerConfig, Model, Objective};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let traj = match args.get(1).map(|s| s.as_str()) {
        Some("eq10") => Trajectory::eq10(),
        Some("sinx") => Trajectory::sinusoid(0, 0.8, 0.1),
        Some("sinz") => Trajectory::sinusoid(2, 0.6, 0.1),
        Some("sinp") => Trajectory::sinusoid(4, 40f64.to_radians(), 0.2),
        _ => Trajectory::eq12(),
    };
    let obj = match args.get(2).map(|s| s.as_str()) {
        Some("none") => Objective::None,
        Some("omega") => Objective::Classic,
        _ => ControllerConfig::default().objective,
    };
    let cfg = ControllerConfig { objective: obj, ..Default::default() };
    let m = Model::kr500();
    let r = simulate(&m, &SimSpec::new(cfg, traj)).unwrap();
    for (k, s) in r.samples.iter().enumerate() {
        if k % 50 == 0 {
            println!(
                "t {:5.2} err {:8.2} mm ang {:6.2} q {:?} act {:?} fault {:?}",
                s.t,
                s.pos_error * 1e3,
                s.ang_error.to_degrees(),
                s.q_cmd.iter().map(|x| (x.to_degrees() * 10.0).round() / 10.0).collect::<Vec<_>>(),
                s.active,
                s.fault
            );
        }
    }
}
