use regler::*;
use regler::sim::*;
use regler::trajectory::Trajectory;
fn main() {
    let m = Model::kr500();
    let args: Vec<String> = std::env::args().collect();
    let kg: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(0.05);
    let k1: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(5000.0);
    let k2: f64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(5.0);
    for (name, tr) in [("eq10", Trajectory::eq10()), ("eq12", Trajectory::eq12())] {
        for obj in [Objective::None, Objective::Classic, Objective::Modified { k1, k2 }] {
            let mut c = ControllerConfig::default();
            c.objective = obj;
            c.k_g = kg;
            let spec = SimSpec { controller: c, trajectory: tr.clone(), plant: PlantKind::Ideal, loop_kind: LoopKind::Closed, duration: 20.0, start: None };
            let t0 = std::time::Instant::now();
            let r = simulate(&m, &spec).unwrap();
            let s = &r.summary; if name == "eq10" && obj != Objective::None && obj != Objective::Classic && std::env::var("DUMP").is_ok() { dump(&r); }
            println!("{name} {:12} max_e1s {:.5} rms {:.5} ang {:.5} minw {:.5} minw' {:.4} contacts {:?} range {:?} rate {:?} mind {:.2}deg {:?}", obj.name(), s.max_pos_error_after_1s, s.rms_pos_error_after_1s, s.max_ang_error_after_1s, s.min_omega, s.min_omega_prime, s.limit_contacts, s.range_shaping, s.rate_shaping, s.min_limit_distance.to_degrees(), t0.elapsed());
        }
    }
}
#[allow(dead_code)]
pub fn dump(r: &SimResult) {
    for s in r.samples.iter().step_by(100) {
        println!("t={:5.2} d={:?} a={:?} q={:?} e={:.4} act={:?}", s.t, s.desired.iter().take(3).map(|v| format!("{v:.3}")).collect::<Vec<_>>(), s.actual.iter().map(|v| format!("{v:.3}")).collect::<Vec<_>>(), s.q_cmd.iter().map(|v| format!("{:.1}", v.to_degrees())).collect::<Vec<_>>(), s.pos_error, s.active);
    }
}
