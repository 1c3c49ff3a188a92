//! The MPC cueing against the classical washout, each tuned for each built-in scenario: the
//! MPC's perceived-motion score must be the lower one on every scenario.
//!
//! Scored on the desired cabin motion at the KR C2's 12 ms (the controller follows these poses
//! to within 10 mm in closed loop; the README's table is the closed-loop run of `regler cue`).

use nalgebra::Vector6;
use regler::cueing::mpc::{self, MpcParams};
use regler::cueing::vehicle::VehicleMotion;
use regler::cueing::washout::{self, WashoutParams};

#[test]
fn tuned_mpc_beats_the_tuned_washout_on_every_scenario() {
    // A smaller MPC grid than `regler cue --tune`'s, to keep the test short: the travel and the
    // rotation weights the full grid picks at its ends.
    let grid = mpc::TuneGrid { w_rotation: vec![200.0, 2000.0], w_position: vec![1.0, 2.0], w_tilt_rate: vec![0.1] };
    for sc in ["braking", "lane-change", "slalom", "sweep", "take-off"] {
        let v = VehicleMotion::scenario(sc, 0.012).unwrap();
        let w = washout::tune(&v, &WashoutParams::default(), &washout::TuneGrid::default(), 0.5);
        let m = mpc::tune(&v, &MpcParams::default(), &grid, 0.5);
        eprintln!(
            "{sc:<12} washout tuned {:.3} (defaults {:.3})  MPC tuned {:.3} (defaults {:.3})",
            w.score, w.default_score, m.score, m.default_score
        );
        assert!(m.score < w.score, "{sc}: MPC {} against the washout's {}", m.score, w.score);
        // Both inside the travel bound.
        let poses = mpc::cue(&v, &m.params, &Vector6::zeros()).poses;
        assert!(poses.iter().all(|p| p.fixed_rows::<3>(0).norm() <= 0.5), "{sc}");
        assert!(poses.iter().all(|p| p[3].abs().max(p[4].abs()) <= MpcParams::default().max_tilt_deg.to_radians() + 1e-6), "{sc}");
    }
}

#[test]
fn every_scenario_closes_the_loop_through_both_algorithms_inside_every_limit() {
    // Cabin poses from the washout and from the MPC (defaults), followed by the controller in
    // closed loop on the KR 500 (full pose, 12 ms); the actual cabin path is scored.
    use regler::controller::ControllerConfig;
    use regler::cueing::score::{cabin_motion, score};
    use regler::model::Model;
    use regler::sim::{simulate, SimSpec};
    use regler::task::Task;
    use regler::trajectory::{centre_pose, Trajectory};
    let model = Model::kr500();
    let neutral = centre_pose();
    let dt = 0.012;
    for sc in ["braking", "lane-change", "slalom", "sweep", "take-off"] {
        let v = VehicleMotion::scenario(sc, dt).unwrap();
        let runs = [
            ("washout", washout::classical(&v, &WashoutParams::default(), &neutral)),
            ("mpc", mpc::cue(&v, &MpcParams::default(), &neutral).poses),
        ];
        for (name, poses) in runs {
            let t: Vec<f64> = (0..poses.len()).map(|k| k as f64 * dt).collect();
            let cfg = ControllerConfig { task: Task::full(), ts: dt, ..Default::default() };
            let spec = SimSpec { duration: v.duration(), ..SimSpec::new(cfg, Trajectory::Table { t, x: poses.clone() }) };
            let r = simulate(&model, &spec).unwrap();
            let s = &r.summary;
            let actual: Vec<Vector6<f64>> = r.samples.iter().map(|s| s.actual).collect();
            let n = actual.len().min(v.len());
            let vv = VehicleMotion { dt, acc: v.acc[..n].to_vec(), omega: v.omega[..n].to_vec() };
            let combined = score(&vv, &cabin_motion(&actual[..n], dt), &Default::default(), &Default::default()).combined;
            eprintln!(
                "{sc:<12} {name:<8} contacts {} tilt {:.1}° error after 1 s {:.1} mm score {combined:.3}",
                s.contact_cycles,
                s.max_abs_roll_pitch.to_degrees(),
                s.max_pos_error_after_1s * 1e3
            );
            assert_eq!(s.contact_cycles, 0, "{sc} {name}: in contact with a joint range");
            assert_eq!(s.last_line_interventions, 0, "{sc} {name}");
            assert!(s.max_abs_roll_pitch <= model.cabin.max_roll, "{sc} {name}: tilt {}°", s.max_abs_roll_pitch.to_degrees());
            assert!(s.max_pos_error_after_1s < 0.02, "{sc} {name}: {} m off the cueing's pose", s.max_pos_error_after_1s);
            assert!(combined.is_finite() && combined < 1.0, "{sc} {name}: score {combined}");
        }
    }
}
