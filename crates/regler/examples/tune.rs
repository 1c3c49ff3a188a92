use regler::*;
use regler::sim::*;
use regler::controller::Damping;
use regler::trajectory::Trajectory;
fn run(m: &Model, tr: Trajectory, c: ControllerConfig) -> SimResult {
    let spec = SimSpec { controller: c, trajectory: tr, plant: PlantKind::Ideal, loop_kind: LoopKind::Closed, duration: 20.0, start: None };
    simulate(m, &spec).unwrap()
}
fn main() {
    let m = Model::kr500();
    let mut cfgs = vec![];
    for k in [20.0, 50.0] { for kg in [0.1, 0.3, 1.0] { for k1 in [2000.0, 5000.0, 20000.0] { for k2 in [2.0, 5.0, 20.0] { for lm in [0.05, 0.2] { for w0 in [0.05, 0.5] {
        let mut c = ControllerConfig::default();
        c.k = k; c.k_g = kg; c.objective = Objective::Modified { k1, k2 }; c.damping = Damping { lambda_max: lm, w_threshold: w0 };
        cfgs.push(c);
    }}}}}}
    let chunks: Vec<Vec<ControllerConfig>> = cfgs.chunks(cfgs.len() / 2 + 1).map(|c| c.to_vec()).collect();
    let hs: Vec<_> = chunks.into_iter().map(|ch| { let m = m.clone(); std::thread::spawn(move || {
        ch.into_iter().map(|c| {
            let a = run(&m, Trajectory::eq10(), c);
            let b = run(&m, Trajectory::eq12(), c);
            let mina3 = a.samples.iter().map(|s| s.q_cmd[2]).fold(f64::INFINITY, f64::min).to_degrees();
            format!("K {:4} kg {:4} {:?} lm {} w0 {} | eq10 contacts {:5} maxe {:.3} rms {:.3} minA3 {:6.2} mind {:.2} | eq12 maxe {:.5} minw' {:.3}",
                c.k, c.k_g, c.objective, c.damping.lambda_max, c.damping.w_threshold, a.summary.total_contacts(), a.summary.max_pos_error_after_1s, a.summary.rms_pos_error_after_1s, mina3, a.summary.min_limit_distance.to_degrees(), b.summary.max_pos_error_after_1s, b.summary.min_omega_prime)
        }).collect::<Vec<_>>()
    })}).collect();
    for h in hs { for l in h.join().unwrap() { println!("{l}"); } }
}
