//! The controller on more joints than the task needs: the KR 500 on a rail with a cabin axis
//! (8 axes, models/kr500_rail.urdf) and the same without the cabin axis (7), against the 6-axis
//! KR 500, on eq. 12 (reachable) and eq. 10 (through poses the 6-axis ranges forbid).

mod common;

use regler::controller::ControllerConfig;
use regler::experiments::reach::{self, ReachOptions};
use regler::model::Model;
use regler::objective::Objective;
use regler::sim::{simulate, SimSpec};
use regler::trajectory::Trajectory;

fn rail_model() -> Model<8> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/");
    let urdf = std::fs::read_to_string(format!("{dir}kr500_rail.urdf")).unwrap();
    let side = std::fs::read_to_string(format!("{dir}kr500_rail.regler.toml")).unwrap();
    regler::urdf::parse::<8>(&urdf, "kr500_rail.urdf", &side, "kr500_rail.regler.toml").unwrap()
}

/// The same model without its cabin axis C (fixed): 7 axes.
fn seven_axis_model() -> Model<7> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/");
    let urdf = std::fs::read_to_string(format!("{dir}kr500_rail.urdf"))
        .unwrap()
        .replace(r#"<joint name="C" type="revolute">"#, r#"<joint name="C" type="fixed">"#);
    let side = std::fs::read_to_string(format!("{dir}kr500_rail.regler.toml"))
        .unwrap()
        .replace("home_deg = [0, 0, -90, 90, 0, 0, 0, 0]", "home_deg = [0, 0, -90, 90, 0, 0, 0]")
        .replace("[[joint]]\nname = \"C\"\nmax_acceleration_deg_s2 = 100\nin_objectives = false\n", "");
    regler::urdf::parse::<7>(&urdf, "kr500_rail_7.urdf", &side, "kr500_rail_7.regler.toml").unwrap()
}

#[test]
fn seven_and_eight_axes_track_eq12_like_six() {
    // eq. 12 is reachable: with no objective and with ω′ every model follows it to a hundredth
    // of a millimetre, inside every limit of every axis, the cabin level. (ω′ stays at 1: the
    // rail's range is not in P, which keeps the arm's four range factors k1 was set for.)
    let m7 = seven_axis_model();
    let m8 = rail_model();
    for objective in [Objective::None, ControllerConfig::default().objective] {
        let cfg = ControllerConfig { objective, ..Default::default() };
        let six = simulate(&Model::kr500(), &SimSpec::new(cfg, Trajectory::eq12())).unwrap();
        let seven = simulate(&m7, &SimSpec::new(cfg, Trajectory::eq12())).unwrap();
        let eight = simulate(&m8, &SimSpec::new(cfg, Trajectory::eq12())).unwrap();
        macro_rules! numbers {
            ($r:expr) => {
                (
                    $r.summary.max_pos_error_after_1s,
                    $r.summary.max_ang_error_after_1s,
                    $r.summary.contact_cycles,
                    $r.summary.last_line_interventions,
                )
            };
        }
        for (n, (pos, ang, contacts, last_line)) in [(6, numbers!(six)), (7, numbers!(seven)), (8, numbers!(eight))] {
            eprintln!("eq. 12, {}, {n} axes: {:.4} mm, {:.5}°", objective.name(), pos * 1e3, ang.to_degrees());
            assert!(pos < 1e-5, "{n} axes, {}: {pos} m", objective.name());
            assert!(ang < 1e-5, "{n} axes: {ang} rad");
            assert_eq!((contacts, last_line), (0, 0), "{n} axes");
        }
        common::assert_limits(&m7, &seven, 0.004);
        common::assert_limits(&m8, &eight, 0.004);
    }
}

#[test]
fn eight_axes_follow_eq10_inside_every_limit() {
    let cfg = ControllerConfig { objective: Objective::None, ..Default::default() };
    let six = simulate(&Model::kr500(), &SimSpec::new(cfg, Trajectory::eq10())).unwrap();
    let bound = reach::bound(&Model::kr500(), &cfg, &Trajectory::eq10(), 20.0, &ReachOptions::default());
    let (bound6, _) = reach::max_after(&bound, 1.0);
    let m8 = rail_model();
    let eight = simulate(&m8, &SimSpec::new(cfg, Trajectory::eq10())).unwrap();
    let (e6, e8) = (six.summary.max_pos_error_after_1s, eight.summary.max_pos_error_after_1s);
    // eq. 10 leaves the arm's reach in its own plane (x, z), not along the rail (y): the
    // 8-axis model's bound is the 6-axis one.
    let (bound8, _) = reach::max_after(&reach::bound(&m8, &cfg, &Trajectory::eq10(), 20.0, &ReachOptions::default()), 1.0);
    assert!((bound8 - bound6).abs() < 0.002, "bounds {bound8} and {bound6} m");
    eprintln!(
        "eq. 10, no objective: 6 axes {:.2} mm (reach bound {:.2} mm), 8 axes {:.3} mm (bound {:.2} mm), angle {:.4}°, rail {:.3}…{:.3} m",
        e6 * 1e3,
        bound6 * 1e3,
        e8 * 1e3,
        bound8 * 1e3,
        eight.summary.max_ang_error_after_1s.to_degrees(),
        eight.samples.iter().map(|s| s.q_cmd[0]).fold(f64::INFINITY, f64::min),
        eight.samples.iter().map(|s| s.q_cmd[0]).fold(f64::NEG_INFINITY, f64::max)
    );
    // Every limit of the eight axes holds, the cabin stays level, and the 8-axis run is closer
    // to the path than the 6-axis one: the rail's step weight (0.01) lets it carry the
    // sideways motion, the arm stays in its plane and spends no reach on it. (With weight 1
    // the step splits it between the rail and A1: 28.2 mm.)
    let rail = eight.samples.iter().map(|s| s.q_cmd[0]).fold(f64::NEG_INFINITY, f64::max)
        - eight.samples.iter().map(|s| s.q_cmd[0]).fold(f64::INFINITY, f64::min);
    assert!(rail > 0.9, "the rail travelled {rail} m (the path: 1 m along y)");
    assert!(e6 >= bound6 * (1.0 - 1e-6), "the 6-axis run cannot beat its bound");
    assert!(e8 >= bound8 * (1.0 - 1e-6), "nor the 8-axis run its own");
    assert!(e8 < e6, "8 axes {} mm, 6 axes {} mm", e8 * 1e3, e6 * 1e3);
    assert!(e8 < 1.02 * bound8, "8 axes {} mm against its bound {} mm", e8 * 1e3, bound8 * 1e3);
    assert!(eight.summary.max_ang_error_after_1s.to_degrees() < 0.01);
    assert_eq!(eight.summary.last_line_interventions, 0);
    assert_eq!(eight.summary.contact_cycles, 0);
    common::assert_limits(&m8, &eight, 0.004);
}

#[test]
fn the_rail_follows_a_sideways_sine_no_six_axis_controller_can() {
    // 1.6 m left and right of the paper's centre at 0.05 Hz, no objective: beyond the 6-axis
    // KR 500's reach (its bound, the closest any controller inside the ranges gets, is 161 mm),
    // within the 8-axis model's (bound 0). The 8-axis controller uses the rail and follows.
    let cfg = ControllerConfig { objective: Objective::None, ..Default::default() };
    let traj = Trajectory::sinusoid(1, 1.6, 0.05);
    let m8 = rail_model();
    let (b6, _) = reach::max_after(&reach::bound(&Model::kr500(), &cfg, &traj, 20.0, &ReachOptions::default()), 1.0);
    let (b8, _) = reach::max_after(&reach::bound(&m8, &cfg, &traj, 20.0, &ReachOptions::default()), 1.0);
    let six = simulate(&Model::kr500(), &SimSpec::new(cfg, traj.clone())).unwrap();
    let eight = simulate(&m8, &SimSpec::new(cfg, traj.clone())).unwrap();
    let (e6, e8) = (six.summary.max_pos_error_after_1s, eight.summary.max_pos_error_after_1s);
    eprintln!(
        "sin:y:1.6:0.05, no objective: 6 axes {:.1} mm (bound {:.1} mm), 8 axes {:.4} mm (bound {:.4} mm)",
        e6 * 1e3,
        b6 * 1e3,
        e8 * 1e3,
        b8 * 1e3
    );
    assert!(b6 > 0.1, "the sine must be out of the 6-axis reach: bound {b6} m");
    assert!(e6 >= b6 * (1.0 - 1e-6));
    assert!(b8 < 1e-4, "and inside the 8-axis reach: bound {b8} m");
    assert!(e8 < 1e-3 && e8 < 0.01 * b6, "8 axes {} mm", e8 * 1e3);
    let rail = eight.samples.iter().map(|s| s.q_cmd[0].abs()).fold(0.0, f64::max);
    assert!(rail > 0.3, "the rail moved {rail} m");
    assert_eq!((eight.summary.contact_cycles, eight.summary.last_line_interventions), (0, 0));
    common::assert_limits(&m8, &eight, 0.004);
}
