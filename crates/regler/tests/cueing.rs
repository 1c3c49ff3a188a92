//! The cueing algorithms in closed loop through the controller on the KR 500 (full pose,
//! 12 ms), scored on the cabin's actual path against the two anchors: a cabin that never moves
//! (1) and a perfect one (0).

use nalgebra::Vector6;
use regler::controller::ControllerConfig;
use regler::cueing::mpc::{self, MpcParams, Preview};
use regler::cueing::score::{along_path, score};
use regler::cueing::tuning;
use regler::cueing::vehicle::VehicleMotion;
use regler::cueing::washout::{self, WashoutParams};
use regler::model::Model;
use regler::sim::{simulate, SimSpec};
use regler::task::Task;
use regler::trajectory::{centre_pose, Trajectory};

const SCENARIOS: [&str; 5] = ["braking", "lane-change", "slalom", "sweep", "take-off"];

#[test]
fn every_scenario_closes_the_loop_through_both_algorithms_inside_every_limit() {
    // Cabin poses from the washout and from the MPC (defaults), followed by the controller in
    // closed loop; the actual cabin path is scored. The MPC with its perfect preview beats a
    // still cabin on every scenario; the washout with its defaults does not everywhere (the
    // README's table says where), so only its limits are asserted.
    let model = Model::kr500();
    let neutral = centre_pose();
    let dt = 0.012;
    for sc in SCENARIOS {
        let v = VehicleMotion::scenario(sc, dt).unwrap();
        let runs = [
            ("still", vec![neutral; v.len()]),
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
            let (vv, cabin) = along_path(&v, &actual);
            let combined = score(&vv, &cabin, &Default::default(), &Default::default()).combined;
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
            match name {
                "still" => assert!((combined - 1.0).abs() < 1e-4, "{sc}: a still cabin scores {combined}"),
                "mpc" => assert!(combined < 1.0, "{sc}: the MPC does no better than standing still ({combined})"),
                _ => assert!(combined.is_finite()),
            }
        }
    }
}

#[test]
fn level_tuning_gives_both_algorithms_the_same_closed_loop_budget_and_beats_standing_still() {
    // The same number of Latin-hypercube points over every parameter that matters, each
    // scored on the cabin's closed-loop path; the MPC without preview (as the washout). Each
    // tuned result is off every joint range, within 0.5 m, and better than a still cabin.
    let model = Model::kr500();
    let neutral = centre_pose();
    let cfg = ControllerConfig { task: Task::full(), ..Default::default() };
    let n = 8;
    let eval = |v: &VehicleMotion, poses: &[Vector6<f64>]| {
        let e = tuning::closed_loop(&model, &cfg, v, poses, &neutral).unwrap();
        (e.contact_cycles == 0 && e.travel <= 0.5).then_some(e.score)
    };
    for sc in ["braking", "slalom"] {
        let v = VehicleMotion::scenario(sc, 0.012).unwrap();
        let wp = tuning::sample(&WashoutParams::default(), &tuning::WASHOUT_SPACE, n, 1).unwrap();
        let base = MpcParams { preview: Preview::Constant, ..Default::default() };
        let mp = tuning::sample(&base, &tuning::MPC_SPACE, n, 1).unwrap();
        assert!(mp.iter().all(|p| p.preview == Preview::Constant));
        let w = regler::cueing::score::search(&wp, &WashoutParams::default(), |p| eval(&v, &washout::classical(&v, p, &neutral)));
        let m = regler::cueing::score::search(&mp, &base, |p| eval(&v, &mpc::cue(&v, p, &neutral).poses));
        eprintln!(
            "{sc:<8} washout tuned {:.3} (defaults {:.3})  MPC, no preview, tuned {:.3} (defaults {:.3})",
            w.score, w.default_score, m.score, m.default_score
        );
        assert_eq!((w.tried, m.tried), (n, n));
        for (what, t) in [("washout", w.score), ("MPC", m.score)] {
            assert!(t < 1.0, "{sc}: the tuned {what} does no better than standing still ({t})");
        }
        assert!(w.score <= w.default_score && m.score <= m.default_score);
    }
}
