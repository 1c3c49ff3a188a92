//! Motion cueing: one washout step (criterion), and the MPC's QP solves over every built-in
//! scenario per horizon (median, p99, max of the wall time of one solve of both axes).
//!
//! `cargo bench -p regler --bench cueing`

use criterion::{black_box, Criterion};
use nalgebra::Vector6;
use regler::cueing::mpc::{cue, MpcParams};
use regler::cueing::vehicle::VehicleMotion;
use regler::cueing::washout::{Washout, WashoutParams};

fn main() {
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
}
