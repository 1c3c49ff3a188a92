use regler::*;
use regler::sim::*;
use regler::trajectory::Trajectory;
fn main() {
    let m = Model::kr500();
    let mut d = [0.0; 6];
    d[1] = 0.5f64.to_radians();
    d[2] = -0.3f64.to_radians();
    for (tau, dc) in [(0.0, 0), (0.012, 0), (0.0, 3), (0.012, 3)] {
        for k in [5.0, 10.0, 20.0, 50.0] {
            let plant = PlantKind::Lag { tau, dead_cycles: dc, disturbance: d, disturbance_start: 2.0 };
            let cfg = ControllerConfig { k, ..Default::default() };
            let mut line = format!("tau {tau} dead {dc} K {k}:");
            for lk in [LoopKind::Closed, LoopKind::Open] {
                let r = simulate(&m, &SimSpec { controller: cfg, trajectory: Trajectory::eq12(), plant, loop_kind: lk, duration: 20.0, start: None }).unwrap();
                let e = r.samples.iter().filter(|x| x.t > 5.0).map(|x| x.pos_error).fold(0.0, f64::max);
                line += &format!(" {:?} {:.4}", lk, e);
            }
            println!("{line}");
        }
    }
}
