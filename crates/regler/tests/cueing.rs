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
