//! Configurations round-trip through serde (TOML and JSON), tasks and priorities included,
//! and a broken field is refused by name.

use proptest::prelude::*;
use regler::controller::{ControllerConfig, Damping, Integration, Mode, Solver};
use regler::options::{ControlOptions, SimOptions};
use regler::task::{JacobianKind, Priorities, Task};
use regler::Objective;

fn config_strategy() -> impl Strategy<Value = ControllerConfig> {
    let task = (1u8..64, any::<bool>()).prop_map(|(mask, geo)| {
        let c: Vec<usize> = (0..6).filter(|i| mask & (1 << i) != 0).collect();
        Task::from_components(&c, if geo { JacobianKind::Geometric } else { JacobianKind::Analytic }).unwrap()
    });
    let objective = prop_oneof![
        Just(Objective::None),
        Just(Objective::Centre),
        Just(Objective::Yoshikawa),
        Just(Objective::Classic),
        (1.0..1e5f64).prop_map(|k1| Objective::NelsonKhosla { k1 }),
        (1.0..1e5f64, 0.1..100.0f64).prop_map(|(k1, k2)| Objective::Modified { k1, k2 }),
    ];
    let priorities = prop_oneof![Just("r,p;x,y,z;h"), Just("x,y,z;r,p,h"), Just("h;r;p;x;y;z"), Just("x,y,z,r,p,h")]
        .prop_map(|s| Priorities::parse(s).unwrap());
    (task, objective, priorities, 1.0..400.0f64, 0.0..2.0f64, 0.0..1.0f64, any::<bool>(), any::<bool>(), any::<bool>()).prop_map(
        |(task, objective, priorities, k, k_g, lambda_max, null, measured, paper)| ControllerConfig {
            task,
            objective,
            priorities,
            k,
            k_g,
            damping: Damping { lambda_max, ..ControllerConfig::default().damping },
            mode: if null { Mode::NullSpace } else { Mode::Paper },
            integration: if measured { Integration::Measured } else { Integration::Setpoint },
            solver: if paper { Solver::Paper } else { Solver::Sns },
            ..ControllerConfig::default()
        },
    )
}

proptest! {
    #[test]
    fn controller_configs_round_trip_through_json_and_toml(cfg in config_strategy()) {
        let json = serde_json::to_string(&cfg).unwrap();
        prop_assert_eq!(serde_json::from_str::<ControllerConfig>(&json).unwrap(), cfg);
        let toml_text = toml::to_string(&cfg).unwrap();
        prop_assert_eq!(toml::from_str::<ControllerConfig>(&toml_text).unwrap(), cfg);
    }
}

#[test]
fn a_geometric_task_keeps_its_jacobian_and_an_analytic_one_is_its_name() {
    let geo = Task::from_components(&[0, 1, 2], JacobianKind::Geometric).unwrap();
    assert_eq!(serde_json::to_string(&geo).unwrap(), r#"{"components":"x,y,z","jacobian":"geometric"}"#);
    assert_eq!(serde_json::to_string(&Task::five_d()).unwrap(), r#""x,y,z,r,p""#);
    assert_eq!(serde_json::from_str::<Task>(r#""5d""#).unwrap(), Task::five_d());
}

#[test]
fn broken_fields_are_refused_by_name() {
    let mut v = serde_json::to_value(ControllerConfig::default()).unwrap();
    v["task"] = serde_json::json!("x,w");
    let e = serde_json::from_value::<ControllerConfig>(v).unwrap_err().to_string();
    assert!(e.contains("task `x,w` is not 5d, 6d, position, level"), "{e}");
    let e = toml::from_str::<ControllerConfig>(&toml::to_string(&ControllerConfig::default()).unwrap().replace("r,p;x,y,z;h", "r,p;p"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("priorities `r,p;p`") && e.contains("line"), "{e}");
}

#[test]
fn run_options_round_trip() {
    let c = ControlOptions { objective: "omega-nk".into(), k: Some(20.0), task: "x,y,z".into(), ..Default::default() };
    let s = SimOptions { trajectory: "sin:z:0.1:0.5".into(), loop_kind: "open".into(), ..Default::default() };
    assert_eq!(toml::from_str::<ControlOptions>(&toml::to_string(&c).unwrap()).unwrap(), c);
    assert_eq!(serde_json::from_str::<SimOptions>(&serde_json::to_string(&s).unwrap()).unwrap(), s);
    assert_eq!(c.config(50.0).unwrap().task, Task::position());
}
