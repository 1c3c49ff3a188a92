//! Hot-path benchmarks: FK + Jacobian, ω′ with gradient, one CLIK cycle, a 20 s simulation.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::Vector6;
use regler::controller::CycleInput;
use regler::kinematics::{forward, geometric_jacobian};
use regler::linalg::Gram;
use regler::objective::{evaluate, Terms};
use regler::sim::{simulate, LoopKind, PlantKind, SimSpec};
use regler::trajectory::Trajectory;
use regler::{Controller, ControllerConfig, Model, Objective, Task};

fn q0() -> Vector6<f64> {
    Vector6::new(-12.6f64, -81.8, 46.7, -0.6, 35.1, 0.5).map(f64::to_radians)
}

fn bench(c: &mut Criterion) {
    let m = Model::kr500();
    let q = q0();
    let task = Task::five_d();
    c.bench_function("fk_plus_geometric_jacobian", |b| b.iter(|| geometric_jacobian(&forward(&m, black_box(&q)))));
    c.bench_function("task_jacobian_5d_with_derivatives", |b| b.iter(|| task.jacobian_with_derivatives(&forward(&m, black_box(&q)))));
    let obj = Objective::Modified { k1: 20000.0, k2: 20.0 };
    c.bench_function("omega_prime_with_gradient_5d", |b| {
        b.iter(|| {
            let f = forward(&m, black_box(&q));
            let j = task.jacobian(&f);
            evaluate(&obj, &Terms::from_frames(&m, &q, &task, &f, &j, &Gram::new(&j, 5)))
        })
    });
    let cfg = ControllerConfig::default();
    let (x, xd) = Trajectory::eq12().sample(0.3);
    c.bench_function("clik_cycle_5d_omega_prime_shaped", |b| {
        let mut ctl = Controller::new(m.clone(), cfg).unwrap();
        ctl.reset(q).unwrap();
        let mut qm = q;
        b.iter(|| {
            let out = ctl.cycle(black_box(&CycleInput { q: qm, x_desired: x, xd_desired: xd }));
            qm = out.q_setpoint;
            out
        })
    });
    // Close to the stretched elbow (A3 = 6°): ω′ needs the full ∇D path here.
    let q_near = Vector6::new(-4.2f64, -56.0, 6.0, 0.1, 57.0, 0.0).map(f64::to_radians);
    let (x10, xd10) = Trajectory::eq10().sample(2.0);
    c.bench_function("clik_cycle_5d_omega_prime_near_singularity", |b| {
        let mut ctl = Controller::new(m.clone(), cfg).unwrap();
        b.iter(|| {
            ctl.reset(q_near).unwrap();
            ctl.cycle(black_box(&CycleInput { q: q_near, x_desired: x10, xd_desired: xd10 }))
        })
    });
    // A cycle of the 40° pitch sine at 0.2 Hz in which at least three joints end on a bound
    // (found by running it; the controller is cloned just before that cycle).
    let (ctl_sat, input_sat) = {
        let traj = Trajectory::sinusoid(4, 40f64.to_radians(), 0.2);
        let start = regler::ik::start_configuration(&m, &cfg.task, &traj.sample(0.0).0, None).unwrap();
        let mut ctl = Controller::new(m.clone(), cfg).unwrap();
        ctl.reset(start).unwrap();
        let mut q = start;
        let mut found = None;
        for k in 0..5000 {
            let (x, xd) = traj.sample(k as f64 * 0.004);
            let input = CycleInput { q, x_desired: x, xd_desired: xd };
            let before = ctl.clone();
            let out = ctl.cycle(&input);
            q = out.q_setpoint;
            if out.status.limits.iter().filter(|f| !f.is_empty()).count() >= 3 {
                found = Some((before, input));
                break;
            }
        }
        found.expect("a cycle with three joints on a bound")
    };
    c.bench_function("clik_cycle_5d_sns_three_joints_saturated", |b| {
        b.iter(|| {
            let mut ctl = ctl_sat.clone();
            ctl.cycle(black_box(&input_sat))
        })
    });
    let spec = SimSpec {
        controller: cfg,
        trajectory: Trajectory::eq12(),
        plant: PlantKind::Ideal,
        loop_kind: LoopKind::Closed,
        duration: 20.0,
        start: None,
        plant_model: None,
    };
    let mut g = c.benchmark_group("simulation");
    g.sample_size(20);
    g.bench_function("eq12_20s_at_4ms_omega_prime", |b| b.iter(|| simulate(&m, black_box(&spec)).unwrap().summary.cycles));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
