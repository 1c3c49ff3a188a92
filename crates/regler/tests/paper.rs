//! The paper's claims, checked on simulations with the documented defaults.

use regler::controller::{ControllerConfig, Mode, Solver};
use regler::sim::{simulate, LoopKind, PlantKind, SimResult, SimSpec};
use regler::trajectory::Trajectory;
use regler::{Model, Objective};

fn run(traj: Trajectory, cfg: ControllerConfig, plant: PlantKind, loop_kind: LoopKind) -> SimResult {
    let spec = SimSpec { controller: cfg, trajectory: traj, plant, loop_kind, duration: 20.0, start: None, plant_model: None };
    simulate(&Model::kr500(), &spec).unwrap()
}

/// The paper's method: unconstrained step, then the limit shaper (these tests check the
/// paper's claims as it ran them; the default SNS solver is checked in `cabin_safety.rs`).
fn paper() -> ControllerConfig {
    ControllerConfig { solver: Solver::Paper, ..Default::default() }
}

fn with(objective: Objective) -> ControllerConfig {
    ControllerConfig { objective, ..paper() }
}

fn max_error_in(r: &SimResult, t: std::ops::Range<f64>) -> f64 {
    r.samples.iter().filter(|x| t.contains(&x.t)).map(|x| x.pos_error).fold(0.0, f64::max)
}

#[test]
fn eq12_with_omega_prime_tracks_sub_millimetre() {
    let r = run(Trajectory::eq12(), paper(), PlantKind::Ideal, LoopKind::Closed);
    let s = &r.summary;
    assert!(s.max_pos_error_after_1s < 1e-3, "max error {} m", s.max_pos_error_after_1s);
    assert!(s.max_ang_error_after_1s < 0.01f64.to_radians());
    assert_eq!(s.contact_cycles, 0);
    // ω′ stays flat (≈ 1) although ω is small: the motion is untouched.
    assert!(s.min_omega_prime > 0.99, "min ω′ {}", s.min_omega_prime);
    assert!(s.min_omega < 0.01, "min ω {}", s.min_omega);
}

#[test]
fn eq10_with_omega_prime_keeps_off_the_limits_and_leaves_the_path() {
    let r = run(Trajectory::eq10(), paper(), PlantKind::Ideal, LoopKind::Closed);
    let s = &r.summary;
    assert_eq!(s.contact_cycles, 0, "contacts {:?}", s.limit_contacts);
    assert!(s.min_limit_distance > 0.5f64.to_radians(), "closest {}°", s.min_limit_distance.to_degrees());
    // It deviates where the ranges forbid the path (around t = 2.5 s, x → 1.99 m) ...
    assert!(max_error_in(&r, 2.0..3.0) > 0.01);
    // ... and follows it on the reachable half of the ellipse.
    let free = max_error_in(&r, 6.0..10.0);
    assert!(free < 0.01, "error on the reachable half {free} m");
    // It never crosses the stretched-elbow singularity at A3 = +3.07°.
    let min_a3 = r.samples.iter().map(|x| x.q_cmd[2]).fold(f64::INFINITY, f64::min);
    assert!(min_a3 > 3.07f64.to_radians(), "A3 down to {}°", min_a3.to_degrees());
}

fn m_ranges() -> ([f64; 6], [f64; 6]) {
    Model::kr500().range_arrays()
}

#[test]
fn eq10_without_objective_runs_into_the_limits() {
    let r = run(Trajectory::eq10(), with(Objective::None), PlantKind::Ideal, LoopKind::Closed);
    assert!(r.summary.contact_cycles > 100, "contacts {:?}", r.summary.limit_contacts);
    // Contact cycles count each cycle once, whatever the number of joints in contact; per joint
    // they are counted separately. Recounted here from the samples.
    let (lo, hi) = m_ranges();
    let recount =
        r.samples.iter().filter(|x| (0..6).any(|i| (x.q_cmd[i] - lo[i]).min(hi[i] - x.q_cmd[i]) < regler::sim::CONTACT_MARGIN)).count();
    assert_eq!(r.summary.contact_cycles, recount);
    let sum: usize = r.summary.limit_contacts.iter().sum();
    assert!(sum > r.summary.contact_cycles, "several joints in contact at once: {sum} > {}", r.summary.contact_cycles);
    assert!(r.summary.rate_shaped_cycles > 0);
    // The shaper still holds every range.
    let m = Model::kr500();
    assert!(r.samples.iter().all(|x| m.within_range(&x.q_cmd)));
}

#[test]
fn null_space_mode_does_not_disturb_the_task() {
    let cfg = ControllerConfig { mode: Mode::NullSpace, objective: Objective::Centre, k_n: 2.0, ..paper() };
    let r = run(Trajectory::eq12(), cfg, PlantKind::Ideal, LoopKind::Closed);
    assert!(r.summary.max_pos_error_after_1s < 1e-3, "{}", r.summary.max_pos_error_after_1s);
    // The null-space motion moved the free heading toward the centre (ω1 grew vs. no objective).
    let none = run(Trajectory::eq12(), with(Objective::None), PlantKind::Ideal, LoopKind::Closed);
    let w1 = |r: &SimResult| regler::objective::centre_term(&Model::kr500(), &r.samples.last().unwrap().q_cmd).0;
    assert!(w1(&r) > w1(&none), "{} vs {}", w1(&r), w1(&none));
}

#[test]
fn closed_loop_rejects_a_disturbance_open_loop_cannot() {
    let mut d = [0.0; 6];
    d[1] = 0.5f64.to_radians();
    d[2] = -0.3f64.to_radians();
    let plant = PlantKind::Lag { tau: 0.012, dead_cycles: 3, disturbance: d, disturbance_start: 2.0 };
    let cfg = ControllerConfig { k: 20.0, ..paper() };
    let closed = run(Trajectory::eq12(), cfg, plant, LoopKind::Closed);
    let open = run(Trajectory::eq12(), cfg, plant, LoopKind::Open);
    let (c, o) = (max_error_in(&closed, 5.0..20.0), max_error_in(&open, 5.0..20.0));
    assert!(o > 0.01, "open loop error {o}");
    assert!(c < 0.25 * o, "closed {c} vs open {o}");
}

#[test]
fn integrating_from_measured_q_ramps_a_servo_offset() {
    // The paper's literal form: a constant servo offset becomes a drift the feedback can only
    // partly hold back (documented in controller::Integration).
    let mut d = [0.0; 6];
    d[1] = 0.5f64.to_radians();
    let plant = PlantKind::Lag { tau: 0.0, dead_cycles: 0, disturbance: d, disturbance_start: 2.0 };
    let lit = ControllerConfig { integration: regler::controller::Integration::Measured, ..paper() };
    let measured = run(Trajectory::eq12(), lit, plant, LoopKind::Closed);
    let setpoint = run(Trajectory::eq12(), paper(), plant, LoopKind::Closed);
    let (m, s) = (max_error_in(&measured, 5.0..20.0), max_error_in(&setpoint, 5.0..20.0));
    assert!(s < 1e-3, "set-point integration error {s}");
    assert!(m > 10.0 * s, "measured {m} vs set-point {s}");
}

#[test]
fn twelve_ms_cycle_also_tracks_eq12() {
    let cfg = ControllerConfig { ts: 0.012, k: 30.0, ..paper() };
    let r = run(Trajectory::eq12(), cfg, PlantKind::Ideal, LoopKind::Closed);
    assert!(r.summary.max_pos_error_after_1s < 2e-3, "{}", r.summary.max_pos_error_after_1s);
}
