//! The experiments of SPEC §6 (3–5) and the sweep.

use nalgebra::Vector6;
use regler::controller::Solver;
use regler::experiments::amplitude::{self, AmplitudeOptions};
use regler::experiments::loops;
use regler::experiments::startpose::{self, SingularStart, StartPoseOptions};
use regler::experiments::sweep::{self, Grid};
use regler::kinematics::{forward, tool_pose};
use regler::sim::{simulate, SimSpec};
use regler::trajectory::Trajectory;
use regler::{ControllerConfig, Model, Objective};

/// The paper's solver (unconstrained step, then clamped): the amplitude claim is the paper's.
fn paper() -> ControllerConfig {
    ControllerConfig { solver: Solver::Paper, ..Default::default() }
}

#[test]
fn start_pose_search_ends_level_at_a_local_maximum_away_from_singularity() {
    let m = Model::kr500();
    for start in [SingularStart::Wrist, SingularStart::Elbow] {
        let q0 = start.joints(&m).unwrap();
        assert!(startpose::objective(&m, &q0).0 < 1e-3, "{start:?} start is singular");
        assert!(m.within_range(&q0), "{start:?} starts outside the ranges: {:?}°", q0.map(f64::to_degrees));
        let r = startpose::climb(&m, &q0, &StartPoseOptions::default());
        assert!(r.converged, "{start:?}");
        let q = r.q;
        // Cabin level: A2 + A3 + A5 = 0 with A4 = A6 = 0.
        assert!((q[1] + q[2] + q[4]).to_degrees().abs() < 0.1, "{start:?}: {:?}", q.map(f64::to_degrees));
        assert!(q[3].to_degrees().abs() < 0.1 && q[5].to_degrees().abs() < 0.1);
        let p = tool_pose(&forward(&m, &q));
        assert!(p[3].abs() < 1e-6 && p[4].abs() < 1e-6);
        // Objective improved from ~0 and the monotone climb never went down.
        assert!(r.history.windows(2).all(|w| w[1] >= w[0] - 1e-12));
        let w = r.value();
        assert!(w > 0.5, "{w}");
        // Local maximum: no ascent direction left along the level-keeping directions.
        let g = startpose::projected_gradient(&m, &q);
        assert!(g.norm() < 1e-4, "projected gradient {}", g.norm());
        // Small level-keeping perturbations do not improve it.
        let mut s = 12345u64;
        for _ in 0..40 {
            let d = Vector6::from_fn(|_, _| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-3
            });
            // Keep the cabin level: A5 compensates A2 + A3, A4 = A6 = 0.
            let mut qp = q + d;
            qp[3] = 0.0;
            qp[5] = 0.0;
            qp[4] = -(qp[1] + qp[2]);
            assert!(startpose::objective(&m, &qp).0 <= w + 1e-9, "perturbation improved");
        }
        // Away from every singularity: wrist bent, elbow bent, wrist centre off the A1 axis.
        assert!(q[4].to_degrees().abs() > 10.0 && (q[2].to_degrees() - 3.07).abs() > 10.0);
        assert!(forward(&m, &q).origin[4].xy().norm() > 0.5);
    }
}

#[test]
fn amplitude_found_passes_and_five_percent_more_fails() {
    let m = Model::kr500();
    let o = AmplitudeOptions::default();
    let obj = Objective::Modified { k1: 20000.0, k2: 20.0 };
    let (gain, _) = amplitude::calibrate_gain(&m, &paper(), obj, 1000.0);
    let gain = gain.expect("ω′ has a gain that keeps eq. 10 off the limits");
    let cfg = ControllerConfig { objective: obj, k_g: gain, ..paper() };
    for axis in [2usize, 4] {
        let cells = amplitude::table(&m, &paper(), &[axis], &[(obj, gain)], &o);
        let a = cells[0].amplitude;
        assert!(a > 0.0 && cells[0].first_fail.is_some());
        assert!(amplitude::judge(&m, &cfg, axis, a, &o).pass, "axis {axis} at {a}");
        assert!(!amplitude::judge(&m, &cfg, axis, a * 1.05, &o).pass, "axis {axis} at 1.05 × {a}");
    }
}

#[test]
fn calibrated_gain_is_the_smallest_clean_one() {
    let m = Model::kr500();
    let base = paper();
    let obj = Objective::Modified { k1: 20000.0, k2: 20.0 };
    let (g, _) = amplitude::calibrate_gain(&m, &base, obj, 1000.0);
    let g = g.unwrap();
    let contacts = |k_g: f64| {
        simulate(&m, &SimSpec::new(ControllerConfig { objective: obj, k_g, ..base }, Trajectory::eq10())).unwrap().summary.contact_cycles
    };
    assert_eq!(contacts(g), 0);
    assert!(contacts(g / 1.1) > 0, "a gain 10 % smaller is clean too");
}

#[test]
fn modified_objective_outreaches_the_classic_one() {
    // The paper's claim, with each objective at the smallest gain that keeps eq. 10 clean.
    let m = Model::kr500();
    let base = paper();
    let o = AmplitudeOptions::default();
    let prime = Objective::Modified { k1: 20000.0, k2: 20.0 };
    let gp = amplitude::calibrate_gain(&m, &base, prime, 1000.0).0.unwrap();
    let gc = amplitude::calibrate_gain(&m, &base, Objective::Classic, 1000.0).0.unwrap();
    let cells = amplitude::table(&m, &base, &[0, 2], &[(prime, gp), (Objective::Classic, gc)], &o);
    for axis in [0, 2] {
        let a = |name: &str| cells.iter().find(|c| c.axis == axis && c.objective == name).unwrap().amplitude;
        assert!(a("omega_prime") > 0.1, "ω′ on axis {axis}: {}", a("omega_prime"));
        assert!(a("omega_prime") > 10.0 * a("omega"), "axis {axis}: ω′ {} vs ω {}", a("omega_prime"), a("omega"));
    }
}

#[test]
fn closed_loop_beats_open_loop_on_the_disturbed_plant() {
    let m = Model::kr500();
    let cfg = ControllerConfig { k: 20.0, ..Default::default() };
    let cases = loops::standard_cases(&m);
    let disturbed = cases.into_iter().find(|c| c.name == "disturbed").unwrap();
    let c = loops::compare(&m, &cfg, &Trajectory::eq12(), 20.0, disturbed).unwrap();
    let late = |r: &regler::sim::SimResult| r.samples.iter().filter(|s| s.t >= 10.0).map(|s| s.pos_error).fold(0.0, f64::max);
    assert!(late(&c.open) > 0.01, "open {}", late(&c.open));
    assert!(late(&c.closed) < 0.05 * late(&c.open), "closed {} vs open {}", late(&c.closed), late(&c.open));
}

#[test]
fn mis_modelled_link_is_not_fixed_by_joint_feedback() {
    let m = Model::kr500();
    let cfg = ControllerConfig { k: 20.0, ..Default::default() };
    let case = loops::standard_cases(&m).into_iter().find(|c| c.name == "long_forearm").unwrap();
    let c = loops::compare(&m, &cfg, &Trajectory::eq12(), 10.0, case).unwrap();
    // About the 10 mm of extra forearm, closed or open.
    let closed = c.closed.summary.max_pos_error_after_1s;
    assert!(closed > 0.005 && closed < 0.02, "{closed}");
}

#[test]
fn sweep_cells_equal_single_runs() {
    let m = Model::kr500();
    let spec = SimSpec { duration: 5.0, ..SimSpec::new(ControllerConfig::default(), Trajectory::eq10()) };
    let grid = Grid { axes: vec![("k1".into(), vec![5000.0, 20000.0]), ("kg".into(), vec![0.05, 0.3])] };
    let count = std::sync::atomic::AtomicUsize::new(0);
    let cells = sweep::run(&m, &spec, &grid, &|| {
        count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(count.into_inner(), 4);
    assert_eq!(cells.len(), 4);
    for (i, cell) in cells.iter().enumerate() {
        let cfg = grid.config(&spec.controller, i).unwrap();
        let single = simulate(&m, &SimSpec { controller: cfg, ..spec.clone() }).unwrap().summary;
        assert_eq!(cell.values, grid.cell(i));
        assert_eq!(cell.summary.max_pos_error_after_1s, single.max_pos_error_after_1s);
        assert_eq!(cell.summary.min_omega_prime, single.min_omega_prime);
        assert_eq!(cell.summary.limit_contacts, single.limit_contacts);
    }
    // The cells differ from each other (the parameters matter).
    assert!(cells.iter().any(|c| c.summary.max_pos_error_after_1s != cells[0].summary.max_pos_error_after_1s));
}

#[test]
fn the_start_searchs_presets_and_level_rule_are_model_data() {
    // The KR 500's, from its TOML and from its URDF side file, are the same.
    let m = Model::kr500();
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/");
    let urdf = std::fs::read_to_string(format!("{dir}kr500.urdf")).unwrap();
    let side = std::fs::read_to_string(format!("{dir}kr500.regler.toml")).unwrap();
    let u = regler::urdf::from_urdf_str(&urdf, "kr500.urdf", &side, "kr500.regler.toml").unwrap();
    assert_eq!(m.start_search, u.start_search);
    let ss = m.start_search.as_ref().unwrap();
    assert_eq!((ss.elbow_joint, ss.level_joint, ss.level_sum.clone(), ss.level_zero.clone()), (2, 4, vec![1, 2], vec![3, 5]));
    // The elbow start sits on A3's barrier, level by the rule.
    let e = SingularStart::Elbow.joints(&m).unwrap();
    assert_eq!(e[2], m.joints[2].barrier.unwrap().0);
    assert!((e[1] + e[2] + e[4]).abs() < 1e-15 && e[3] == 0.0 && e[5] == 0.0);
    // A model without the table: the presets are refused by name, given angles still run.
    let toml = regler::model::KR500_TOML;
    let a = toml.find("\n[start_search]\n").unwrap();
    let b = a + toml[a..].find("\n\n").unwrap();
    let bare = Model::from_toml_str(&format!("{}{}", &toml[..a], &toml[b..]), "bare.toml").unwrap();
    let err = SingularStart::Wrist.joints(&bare).unwrap_err().to_string();
    assert!(err.contains("has no [start_search] table"), "{err}");
    assert!(startpose::global_search(&bare, 1, 1, &StartPoseOptions::default()).is_err());
    assert!(SingularStart::Given(e).joints(&bare).is_ok());
    // A wrong joint name names the file, line and field.
    let bad = toml.replace(r#"level_sum = ["A2", "A3"]"#, r#"level_sum = ["A2", "A9"]"#);
    let err = Model::from_toml_str(&bad, "bad.toml").unwrap_err().to_string();
    assert!(err.contains("bad.toml") && err.contains("start_search.level_sum") && err.contains("no joint `A9`"), "{err}");
    // The elbow joint must have a barrier.
    let bad = toml.replace(r#"elbow_joint = "A3""#, r#"elbow_joint = "A2""#);
    let err = Model::from_toml_str(&bad, "bad.toml").unwrap_err().to_string();
    assert!(err.contains("has no barrier_deg"), "{err}");
}
