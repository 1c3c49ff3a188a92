//! Motion cueing: one washout step (criterion); the linear MPC's QP solves over the built-in
//! scenarios per horizon; the joint-space MPC's step (linearisation, QP build and solve) over
//! every built-in scenario on the 6-axis KR 500 and the 8-axis rail model (median, p99, max of
//! the wall time, one thread).
//!
//! `cargo bench -p regler --bench cueing` (`-- --joint-only` for the joint-space MPC alone)

use criterion::{black_box, Criterion};
use nalgebra::Vector6;
use regler::cueing::mpc::{cue, MpcParams};
use regler::cueing::vehicle::VehicleMotion;
use regler::cueing::washout::{Washout, WashoutParams};

fn main() {
    if std::env::args().any(|a| a == "--joint-only") {
        joint_mpc_steps();
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    let mut w = Washout::new(&WashoutParams::default(), 0.004, &Vector6::zeros());
    let mut k = 0u64;
    c.bench_function("washout_step", |b| {
        b.iter(|| {
            k += 1;
            let t = k as f64 * 0.004;
            black_box(w.step(black_box(&[2.0 * t.sin(), (0.7 * t).cos(), 0.0]), black_box(&[0.0, 0.0, 0.1 * t.sin()])))
        })
    });
    c.final_summary();

    println!("\nMPC, one QP solve of both axes (step 50 ms), wall time per scenario:");
    println!("| horizon | scenario | solves | median | p99 | max |\n|---|---|---|---|---|---|");
    for horizon in [10usize, 20, 30] {
        let p = MpcParams { horizon, ..MpcParams::default() };
        for sc in ["braking", "lane-change", "slalom", "sweep", "take-off"] {
            let v = VehicleMotion::scenario(sc, 0.004).expect("scenario");
            let mut t = cue(&v, &p, &Vector6::zeros()).solve_times;
            t.sort_by(f64::total_cmp);
            let at = |q: f64| t[((t.len() - 1) as f64 * q).round() as usize] * 1e3;
            println!(
                "| {horizon} × 50 ms = {:.1} s | {sc} | {} | {:.2} ms | {:.2} ms | {:.2} ms |",
                horizon as f64 * p.step,
                t.len(),
                at(0.5),
                at(0.99),
                at(1.0)
            );
        }
    }
    joint_mpc_steps();
}

/// The joint-space MPC on both arms, every scenario at the 4 ms cycle: one step is the
/// linearisation along the last plan, the QP's build and its solve.
fn joint_mpc_steps() {
    use regler::cueing::joint_mpc::{self, JointMpcParams};
    let p = JointMpcParams::default();
    let nodes = joint_mpc::schedule(&p, 0.004);
    println!(
        "\nJoint-space MPC, one step (linearise, build, solve; Clarabel), horizon {:.2} s in {} nodes, wall time per scenario:",
        nodes.iter().sum::<f64>(),
        nodes.len()
    );
    println!(
        "| arm | scenario | steps | median | p99 | max | failed | interior-point iterations per step |\n|---|---|---|---|---|---|---|---|"
    );
    // The peer in the same run: the linear MPC (two per-axis QPs of 30 steps, 1.5 s).
    for sc in ["braking", "lane-change", "slalom"] {
        let v = VehicleMotion::scenario(sc, 0.004).expect("scenario");
        row("linear MPC (peer)", sc, &cue(&v, &MpcParams::default(), &Vector6::zeros()).solve_times, 0, None);
    }
    let rail = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/kr500_rail.urdf");
    let rail = regler::Model::<8>::load(&rail).expect("models/kr500_rail.urdf");
    let kr = regler::Model::kr500();
    for sc in
        ["braking", "lane-change", "slalom", "sweep", "take-off", "emergency-stop", "city", "roundabout", "lane-change-120", "turbulence"]
    {
        let v = VehicleMotion::scenario(sc, 0.004).expect("scenario");
        let q0 = joint_mpc::neutral_joints(&kr).expect("neutral");
        let r = joint_mpc::cue(&kr, &v, &p, &q0);
        row("KR 500 (6)", sc, &r.solve_times, r.failures, mean_iterations(&r.iterations));
        let q0 = joint_mpc::neutral_joints(&rail).expect("neutral");
        let r = joint_mpc::cue(&rail, &v, &p, &q0);
        row("KR 500 on a rail (8)", sc, &r.solve_times, r.failures, mean_iterations(&r.iterations));
    }
}

/// Mean interior-point iterations per step, the re-solves after a screened-out output broke its
/// limit included.
fn mean_iterations(it: &[u32]) -> Option<f64> {
    (!it.is_empty()).then(|| it.iter().map(|&i| f64::from(i)).sum::<f64>() / it.len() as f64)
}

fn row(arm: &str, sc: &str, times: &[f64], failures: usize, iterations: Option<f64>) {
    let mut t = times.to_vec();
    t.sort_by(f64::total_cmp);
    let at = |q: f64| t[((t.len() - 1) as f64 * q).round() as usize] * 1e3;
    let it = iterations.map_or("–".to_string(), |i| format!("{i:.1}"));
    println!("| {arm} | {sc} | {} | {:.2} ms | {:.2} ms | {:.2} ms | {failures} | {it} |", t.len(), at(0.5), at(0.99), at(1.0));
}
