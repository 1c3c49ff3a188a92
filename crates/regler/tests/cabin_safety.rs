//! The default SNS solver keeps the cabin upright and every set-point inside the limits when a
//! command cannot be followed (issue: cabin-safe control).

mod common;

use nalgebra::Vector6;
use regler::controller::{CycleInput, Fault};
use regler::experiments::reach::{self, ReachOptions};
use regler::kinematics::{forward, tool_pose};
use regler::limits::JointLimits;
use regler::sim::{simulate, SimResult, SimSpec};
use regler::trajectory::Trajectory;
use regler::{Controller, ControllerConfig, Model, Objective};

fn run(traj: Trajectory, objective: Objective) -> SimResult {
    let cfg = ControllerConfig { objective, ..Default::default() };
    simulate(&Model::kr500(), &SimSpec::new(cfg, traj)).unwrap()
}

fn objectives() -> [Objective; 4] {
    [Objective::None, Objective::Classic, Objective::NelsonKhosla { k1: 20000.0 }, Objective::Modified { k1: 20000.0, k2: 20.0 }]
}

/// Max position and angle error from `t0` on (m, rad).
fn max_after(r: &SimResult, t0: f64) -> (f64, f64) {
    r.samples.iter().filter(|s| s.t >= t0).fold((0.0, 0.0), |(p, a), s| (p.max(s.pos_error), a.max(s.ang_error)))
}

/// A 1 m step in x at t = 0 from the paper's centre.
fn step() -> Trajectory {
    let c = Trajectory::paper_centre().sample(0.0).0;
    let mut far = c;
    far[0] += 1.0;
    Trajectory::Table { t: vec![0.0, 0.004, 20.0], x: vec![c, far, far] }
}

/// Where the paths leave the reachable set the paper's solver leaves them by metres.
/// The SNS solver keeps, for every objective, the cabin within 3° of the desired orientation
/// and within 3 × the reach bound + 50 mm of the desired position from `t0` on (1.25 × + 20 mm
/// on the slow paths with no objective, `slow`), and never hands the shaper a step it must
/// change.
fn check_against_the_bound(name: &str, traj: Trajectory, t0: f64, slow: bool) {
    let m = Model::kr500();
    let cfg = ControllerConfig::default();
    let bound = reach::bound(&m, &cfg, &traj, 20.0, &ReachOptions::default());
    let (bp, _) = reach::max_after(&bound, t0);
    for obj in objectives() {
        let r = run(traj.clone(), obj);
        let (p, a) = max_after(&r, t0);
        let limit = if slow && obj == Objective::None { 1.25 * bp + 0.02 } else { 3.0 * bp + 0.05 };
        eprintln!(
            "{name:<14} {:<12} pos {:7.1} mm  bound {:7.1} mm  ratio {:.2}  angle {:.2}°  last-line {}",
            obj.name(),
            p * 1e3,
            bp * 1e3,
            p / bp.max(1e-9),
            a.to_degrees(),
            r.summary.last_line_interventions
        );
        assert!(p <= limit, "{name} {}: {} mm against a limit of {} mm", obj.name(), p * 1e3, limit * 1e3);
        assert!(a.to_degrees() <= 3.0, "{name} {}: angle error {}°", obj.name(), a.to_degrees());
        assert_eq!(r.summary.last_line_interventions, 0, "{name} {}", obj.name());
        common::assert_limits(&Model::kr500(), &r, 0.004);
    }
}

#[test]
fn eq10_stays_near_the_reach_bound() {
    check_against_the_bound("eq10", Trajectory::eq10(), 1.0, true);
}

#[test]
fn sin_x_0_8_stays_near_the_reach_bound() {
    check_against_the_bound("sin:x:0.8:0.1", Trajectory::sinusoid(0, 0.8, 0.1), 1.0, true);
}

#[test]
fn sin_z_0_6_stays_near_the_reach_bound() {
    check_against_the_bound("sin:z:0.6:0.1", Trajectory::sinusoid(2, 0.6, 0.1), 1.0, true);
}

#[test]
fn sin_p_40_stays_near_the_reach_bound() {
    check_against_the_bound("sin:p:40:0.2", Trajectory::sinusoid(4, 40f64.to_radians(), 0.2), 1.0, false);
}

#[test]
fn one_metre_step_stays_near_the_reach_bound() {
    // Judged from 1 s after the 1.41 s the envelope's 1 m/s and 2 m/s² need for 1 m.
    check_against_the_bound("step 1 m in x", step(), 2.41, false);
}

#[test]
fn the_paper_solver_leaves_the_path_but_not_the_envelope() {
    // Without the tilt guard its step turned the cabin by 80–180° on these paths.
    let cases = [
        ("eq10", Trajectory::eq10()),
        ("sin:x:0.8:0.1", Trajectory::sinusoid(0, 0.8, 0.1)),
        ("sin:z:0.6:0.1", Trajectory::sinusoid(2, 0.6, 0.1)),
        ("sin:p:40:0.2", Trajectory::sinusoid(4, 40f64.to_radians(), 0.2)),
    ];
    let env = Model::kr500().cabin;
    for (name, traj) in cases {
        for obj in objectives() {
            let cfg = ControllerConfig { objective: obj, solver: regler::controller::Solver::Paper, ..Default::default() };
            let r = simulate(&Model::kr500(), &SimSpec::new(cfg, traj.clone())).unwrap();
            let beyond = r.summary.max_abs_roll_pitch - env.max_roll.max(env.max_pitch);
            eprintln!(
                "{name:<14} {:<12} tilt {:6.2}°  guard {:5} cycles",
                obj.name(),
                r.summary.max_abs_roll_pitch.to_degrees(),
                r.summary.tilt_guard_cycles
            );
            assert!(
                beyond <= PAPER_TILT_TOLERANCE,
                "{name} {}: the cabin tilted {}°",
                obj.name(),
                r.summary.max_abs_roll_pitch.to_degrees()
            );
            common::assert_limits(&Model::kr500(), &r, 0.004);
        }
    }
}

#[test]
fn paper_solver_stays_selectable_and_differs() {
    // The paper's own solve on eq. 10 without objective: it runs into the ranges and leaves the
    // path by metres (the tilt guard keeps the cabin inside the envelope); SNS holds the path.
    let paper = ControllerConfig { objective: Objective::None, solver: regler::controller::Solver::Paper, ..Default::default() };
    let p = simulate(&Model::kr500(), &SimSpec::new(paper, Trajectory::eq10())).unwrap();
    let s = run(Trajectory::eq10(), Objective::None);
    assert!(p.summary.max_ang_error_after_1s.to_degrees() > 30.0, "{}", p.summary.max_ang_error_after_1s.to_degrees());
    assert!(s.summary.max_ang_error_after_1s.to_degrees() < 1.0);
    assert!(s.summary.max_pos_error_after_1s < 0.5 * p.summary.max_pos_error_after_1s);
}

#[test]
fn eq12_is_still_tracked_to_a_hundredth_of_a_millimetre() {
    let r = run(Trajectory::eq12(), ControllerConfig::default().objective);
    assert!(r.summary.max_pos_error_after_1s < 1e-5, "{} m", r.summary.max_pos_error_after_1s);
    assert!(r.summary.min_omega_prime > 0.999);
    assert_eq!(r.summary.contact_cycles, 0);
    assert_eq!(r.summary.last_line_interventions, 0);
}

#[test]
fn start_at_kuka_home_outside_the_ranges_eases_in() {
    // KUKA home has A3 = 90° (range −30…78°); ROS-Industrial's start has A5 = 90° too.
    let m = Model::kr500();
    let l = JointLimits::of(&m);
    for start in [[0.0, -90.0, 90.0, 0.0, 0.0, 0.0], [0.0, -90.0, 90.0, 0.0, 90.0, 0.0]] {
        let q0 = Vector6::from_iterator(start.iter().map(|d: &f64| d.to_radians()));
        let mut ctl = Controller::new(m.clone(), ControllerConfig::default()).unwrap();
        ctl.reset(q0).unwrap();
        let (mut q, mut v): (Vector6<f64>, Vector6<f64>) = (q0, Vector6::zeros());
        // Asked to level the cabin where it is.
        let mut x = tool_pose(&forward(&m, &q0));
        x[3] = 0.0;
        x[4] = 0.0;
        let mut inside_after = None;
        for k in 0..1500 {
            let out = ctl.cycle(&CycleInput { q, x_desired: x, xd_desired: Vector6::zeros() });
            let vn = (out.q_setpoint - q) / 0.004;
            for i in 0..6 {
                assert!(vn[i].abs() <= l.v_max[i] * (1.0 + 1e-9), "{start:?}: joint {i} at {} rad/s", vn[i]);
                assert!(((vn[i] - v[i]) / 0.004).abs() <= l.a_max[i] * (1.0 + 1e-6), "{start:?}: joint {i} jumps");
            }
            q = out.q_setpoint;
            v = vn;
            if inside_after.is_none() && m.within_range(&q) {
                inside_after = Some(k as f64 * 0.004);
            }
        }
        let t = inside_after.expect("back inside the ranges");
        assert!(t < 4.0, "{start:?}: inside after {t} s");
        let p = tool_pose(&forward(&m, &q));
        assert!(p[3].abs().to_degrees() < 3.0 && p[4].abs().to_degrees() < 3.0, "{start:?}: cabin tilted {:?}", p);
    }
}

/// How far the actual roll or pitch may exceed the envelope (rad): the stated 5° (docs/choices.md, “Cabin envelope”).
const ENVELOPE_TOLERANCE: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// The same for the paper's solver under its tilt guard, which brakes where even the SNS step
/// would leave the envelope (rad).
const PAPER_TILT_TOLERANCE: f64 = 1.0 * std::f64::consts::PI / 180.0;

/// Deterministic random numbers in [0, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn random_infeasible_streams_keep_every_limit_and_the_envelope() {
    random_infeasible_streams(regler::controller::Solver::Sns);
}

#[test]
fn the_paper_solver_keeps_every_limit_and_the_envelope_on_random_streams() {
    // Its step knows nothing of the tilt; the tilt guard hands the cycle to the SNS step.
    random_infeasible_streams(regler::controller::Solver::Paper);
}

/// Poses anywhere in a 6 m cube, roll and pitch up to ±90°, 1 m jumps, NaN bursts; every
/// objective in paper and null-space mode.
fn random_infeasible_streams(solver: regler::controller::Solver) {
    let sns = solver == regler::controller::Solver::Sns;
    let m = Model::kr500();
    let l = JointLimits::of(&m);
    let env = m.cabin;
    let mut rng = Rng(7);
    let mut worst_tilt: f64 = 0.0;
    for case in 0..40 {
        // Every objective, in both modes.
        let mode = if (case / 4) % 2 == 0 { regler::controller::Mode::Paper } else { regler::controller::Mode::NullSpace };
        let cfg = ControllerConfig { objective: objectives()[case % 4], mode, solver, ..Default::default() };
        let start = regler::ik::start_configuration(&m, &cfg.task, &Trajectory::paper_centre().sample(0.0).0, None).unwrap();
        let mut ctl = Controller::new(m.clone(), cfg).unwrap();
        ctl.reset(start).unwrap();
        let (mut q, mut v): (Vector6<f64>, Vector6<f64>) = (start, Vector6::zeros());
        let mut x = Trajectory::paper_centre().sample(0.0).0;
        for k in 0..2500 {
            if k % 250 == 0 {
                let r = rng.next();
                if r < 0.4 {
                    x = Vector6::new(
                        rng.next() * 6.0 - 3.0,
                        rng.next() * 6.0 - 3.0,
                        rng.next() * 6.0,
                        (rng.next() - 0.5) * std::f64::consts::PI,
                        (rng.next() - 0.5) * std::f64::consts::PI,
                        0.0,
                    );
                } else {
                    let mut d = Vector6::zeros();
                    d[(rng.next() * 3.0) as usize] = if rng.next() < 0.5 { 1.0 } else { -1.0 };
                    x += d;
                }
            }
            let nan = k % 250 > 100 && k % 250 < 110 && case % 3 == 0;
            let xd = if nan { Vector6::repeat(f64::NAN) } else { x };
            let out = ctl.cycle(&CycleInput { q, x_desired: xd, xd_desired: Vector6::zeros() });
            assert_eq!(out.status.fault == Some(Fault::DesiredNotFinite), nan);
            assert!(!(sns && out.status.last_line), "case {case} cycle {k}: the last-line shaper had to change the step");
            let vn = (out.q_setpoint - q) / 0.004;
            for i in 0..6 {
                assert!(out.q_setpoint[i] >= l.q_min[i] && out.q_setpoint[i] <= l.q_max[i]);
                assert!(vn[i].abs() <= l.v_max[i] * (1.0 + 1e-9));
                assert!(((vn[i] - v[i]) / 0.004).abs() <= l.a_max[i] * (1.0 + 1e-6) + 1e-9);
            }
            q = out.q_setpoint;
            v = vn;
            let p = tool_pose(&forward(&m, &q));
            let tilt = (p[3].abs() - env.max_roll).max(p[4].abs() - env.max_pitch);
            worst_tilt = worst_tilt.max(tilt);
        }
    }
    // The desired orientation is clamped to ±40°; the actual cabin leaves that only where the
    // joint ranges forbid the clamped orientation at the pose the cabin is in, by at most the
    // stated tolerance.
    eprintln!("{}: largest excursion beyond the ±40° envelope: {:.3}°", solver.name(), worst_tilt.to_degrees());
    let tolerance = if sns { ENVELOPE_TOLERANCE } else { PAPER_TILT_TOLERANCE };
    assert!(worst_tilt <= tolerance, "cabin left the envelope by {}°", worst_tilt.to_degrees());
}

#[test]
fn redundancy_is_resolved_without_self_motion_drift() {
    // A 38° roll sine at 0.1 Hz is reachable. With no objective nothing should move the arm
    // along its self-motion, so after the start the joint path repeats with the 10 s period.
    // (Starting the solves from the braking velocity once carried each fast joint's momentum
    // into the free heading: A4/A6 drifted period after period into A5's range, 200 contact
    // cycles, 18 mm.)
    let r = run(Trajectory::sinusoid(3, 38f64.to_radians(), 0.1), Objective::None);
    assert!(r.summary.max_pos_error_after_1s < 1e-4, "{} m", r.summary.max_pos_error_after_1s);
    assert_eq!(r.summary.contact_cycles, 0);
    let period = 2500; // cycles of 4 ms
    let drift = (1250..5000 - period).map(|k| (r.samples[k + period].q_cmd - r.samples[k].q_cmd).amax()).fold(0.0, f64::max);
    eprintln!("joint path change over one period: {:.4}°", drift.to_degrees());
    assert!(drift < 0.01f64.to_radians(), "the joint path moved by {}° in one period", drift.to_degrees());
}
