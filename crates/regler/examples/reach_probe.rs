use regler::experiments::reach::{bound, max_after, ReachOptions};
use regler::sim::{simulate, SimSpec};
use regler::trajectory::Trajectory;
use regler::{ControllerConfig, Model, Objective};
fn main() {
    let m = Model::kr500();
    let cases = [
        ("eq10", Trajectory::eq10(), 20.0),
        ("sinx", Trajectory::sinusoid(0, 0.8, 0.1), 20.0),
        ("sinz", Trajectory::sinusoid(2, 0.6, 0.1), 20.0),
        ("sinp", Trajectory::sinusoid(4, 40f64.to_radians(), 0.2), 20.0),
    ];
    for (name, traj, d) in cases {
        let t0 = std::time::Instant::now();
        let b = bound(&m, &ControllerConfig::default(), &traj, d, &ReachOptions::default());
        let (bp, ba) = max_after(&b, 1.0);
        print!("{name}: bound {:.1} mm {:.3}° ({:.2} s)", bp * 1e3, ba.to_degrees(), t0.elapsed().as_secs_f64());
        for obj in [Objective::None, Objective::Classic, ControllerConfig::default().objective] {
            let r = simulate(&m, &SimSpec::new(ControllerConfig { objective: obj, ..Default::default() }, traj.clone())).unwrap();
            print!(
                " | {} {:.1} mm {:.2}°",
                obj.name(),
                r.summary.max_pos_error_after_1s * 1e3,
                r.summary.max_ang_error_after_1s.to_degrees()
            );
        }
        println!();
    }
}
