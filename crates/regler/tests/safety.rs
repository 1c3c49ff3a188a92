//! Property tests: whatever the controller is fed, no set-point breaks a range, velocity or
//! acceleration limit, and none is NaN.

use nalgebra::Vector6;
use proptest::prelude::*;
use regler::controller::{ControllerConfig, CycleInput, Mode};
use regler::limits::JointLimits;
use regler::{Controller, Model, Objective};

/// What one cycle feeds the controller as desired pose.
#[derive(Clone, Debug)]
enum Desired {
    /// Near the paper's centre.
    Near([f64; 6]),
    /// Anywhere, including far out of reach.
    Far([f64; 6]),
    /// NaN or infinity in the pose (index < 6) or its rate (index ≥ 6).
    Broken(usize, f64),
}

fn desired() -> impl Strategy<Value = Desired> {
    prop_oneof![
        4 => prop::array::uniform6(-0.3f64..0.3).prop_map(Desired::Near),
        2 => prop::array::uniform6(-20.0f64..20.0).prop_map(Desired::Far),
        1 => (0usize..12, prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)]).prop_map(|(i, v)| Desired::Broken(i, v)),
    ]
}

/// What the controller is told the robot measured.
#[derive(Clone, Debug)]
enum Feedback {
    /// The last set-point (ideal plant).
    Exact,
    /// Last set-point plus a jump (rad).
    Jump([f64; 6]),
    /// NaN in the measured joints.
    Broken(usize),
}

fn feedback() -> impl Strategy<Value = Feedback> {
    prop_oneof![
        6 => Just(Feedback::Exact),
        2 => prop::array::uniform6(-1.0f64..1.0).prop_map(Feedback::Jump),
        1 => (0usize..6).prop_map(Feedback::Broken),
    ]
}

fn config() -> impl Strategy<Value = ControllerConfig> {
    (0usize..5, prop::bool::ANY, prop_oneof![Just(0.004), Just(0.012)], 1.0f64..100.0, 0.0f64..5.0).prop_map(|(o, paper, ts, k, kg)| {
        let objective = [
            Objective::None,
            Objective::Classic,
            Objective::NelsonKhosla { k1: 20000.0 },
            Objective::Modified { k1: 20000.0, k2: 20.0 },
            Objective::Centre,
        ][o];
        ControllerConfig {
            objective,
            mode: if paper { Mode::Paper } else { Mode::NullSpace },
            k,
            k_g: kg,
            k_n: kg,
            ts,
            ..Default::default()
        }
    })
}

/// Start state as fractions of each range (unlimited joints: ±π).
fn start() -> impl Strategy<Value = [f64; 6]> {
    prop::array::uniform6(0.0f64..=1.0)
}

fn start_joints(model: &Model, s: &[f64; 6]) -> Vector6<f64> {
    Vector6::from_fn(|i, _| {
        let (lo, hi) = model.joints[i].range.unwrap_or((-std::f64::consts::PI, std::f64::consts::PI));
        lo + (hi - lo) * s[i]
    })
}

/// Limits and a controller on the KR 500 at rest at the start state `s`.
fn at_rest(cfg: ControllerConfig, s: &[f64; 6]) -> (JointLimits, Controller, Vector6<f64>) {
    let model = Model::kr500();
    let l = JointLimits::of(&model);
    let q0 = start_joints(&model, s);
    let mut ctl = Controller::new(model, cfg).unwrap();
    ctl.reset(q0);
    (l, ctl, q0)
}

/// Check one set-point against every limit; returns its velocity.
fn check_step(
    l: &JointLimits,
    q_prev: &Vector6<f64>,
    v_prev: &Vector6<f64>,
    q: &Vector6<f64>,
    ts: f64,
) -> Result<Vector6<f64>, TestCaseError> {
    let v = (q - q_prev) / ts;
    for i in 0..6 {
        prop_assert!(q[i].is_finite(), "joint {i} set-point not finite");
        prop_assert!(q[i] >= l.q_min[i] && q[i] <= l.q_max[i], "joint {i} at {} outside [{}, {}]", q[i], l.q_min[i], l.q_max[i]);
        prop_assert!(v[i].abs() <= l.v_max[i] * (1.0 + 1e-9) + 1e-12, "joint {i} velocity {} > {}", v[i], l.v_max[i]);
        let a = (v[i] - v_prev[i]) / ts;
        prop_assert!(a.abs() <= l.a_max[i] * (1.0 + 1e-6) + 1e-9, "joint {i} acceleration {a} > {}", l.a_max[i]);
    }
    Ok(v)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn no_setpoint_breaks_a_limit(cfg in config(), s in start(), steps in prop::collection::vec((desired(), feedback(), 1usize..40), 1..12)) {
        let (l, mut ctl, q0) = at_rest(cfg, &s);
        let (mut q_prev, mut v_prev) = (q0, Vector6::zeros());
        let centre = Vector6::new(1.74, -0.01, 3.95, 0.0, 0.0, 0.0);
        for (d, fb, hold) in steps {
            // Each desired value is held for `hold` cycles: a jump, then a plateau.
            let (x, xd) = match d {
                Desired::Near(o) => (centre + Vector6::from(o), Vector6::from(o) * 0.5),
                Desired::Far(o) => (Vector6::from(o), Vector6::zeros()),
                Desired::Broken(i, v) => {
                    let mut x = centre;
                    let mut xd = Vector6::zeros();
                    if i < 6 { x[i] = v } else { xd[i - 6] = v }
                    (x, xd)
                }
            };
            for _ in 0..hold {
                let q_fb = match &fb {
                    Feedback::Exact => q_prev,
                    Feedback::Jump(j) => q_prev + Vector6::from(*j),
                    Feedback::Broken(i) => { let mut q = q_prev; q[*i] = f64::NAN; q }
                };
                let out = ctl.cycle(&CycleInput { q: q_fb, x_desired: x, xd_desired: xd });
                v_prev = check_step(&l, &q_prev, &v_prev, &out.q_setpoint, cfg.ts)?;
                let broken = matches!(d, Desired::Broken(..)) || matches!(fb, Feedback::Broken(_));
                prop_assert_eq!(out.fault.is_some(), broken);
                q_prev = out.q_setpoint;
            }
        }
    }

    #[test]
    fn braking_after_loss_stays_within_limits(cfg in config(), s in start(), n in 1usize..200) {
        // Drive toward a far pose, then brake every cycle: velocity decays to zero within limits.
        let (l, mut ctl, q0) = at_rest(cfg, &s);
        let (mut q_prev, mut v_prev) = (q0, Vector6::zeros());
        let far = Vector6::new(3.0, 2.0, 1.0, 0.5, 0.5, 0.5);
        for _ in 0..n {
            let out = ctl.cycle(&CycleInput { q: q_prev, x_desired: far, xd_desired: Vector6::zeros() });
            v_prev = check_step(&l, &q_prev, &v_prev, &out.q_setpoint, cfg.ts)?;
            q_prev = out.q_setpoint;
        }
        // Longest stop: v_max / a_max over the joints, in cycles.
        let stop_cycles = (0..6).map(|i| l.v_max[i] / l.a_max[i] / cfg.ts).fold(0.0, f64::max).ceil() as usize + 2;
        for _ in 0..stop_cycles {
            let s = ctl.brake(&q_prev);
            v_prev = check_step(&l, &q_prev, &v_prev, &s.q, cfg.ts)?;
            q_prev = s.q;
        }
        prop_assert!(v_prev.amax() < 1e-9, "still moving after braking: {:?}", v_prev);
    }
}
