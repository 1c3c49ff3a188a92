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
    ctl.reset(q0).unwrap();
    (l, ctl, q0)
}

/// Check one set-point's velocity and acceleration against the limits; returns its velocity.
fn check_motion(
    l: &JointLimits,
    q_prev: &Vector6<f64>,
    v_prev: &Vector6<f64>,
    q: &Vector6<f64>,
    ts: f64,
) -> Result<Vector6<f64>, TestCaseError> {
    let v = (q - q_prev) / ts;
    for i in 0..6 {
        prop_assert!(q[i].is_finite(), "joint {i} set-point not finite");
        prop_assert!(v[i].abs() <= l.v_max[i] * (1.0 + 1e-9) + 1e-12, "joint {i} velocity {} > {}", v[i], l.v_max[i]);
        let a = (v[i] - v_prev[i]) / ts;
        prop_assert!(a.abs() <= l.a_max[i] * (1.0 + 1e-6) + 1e-9, "joint {i} acceleration {a} > {}", l.a_max[i]);
    }
    Ok(v)
}

/// How far `q` lies outside the ranges (rad, summed over the joints).
fn outside(l: &JointLimits, q: &Vector6<f64>) -> f64 {
    (0..6).map(|i| (l.q_min[i] - q[i]).max(q[i] - l.q_max[i]).max(0.0)).sum()
}

/// The first thing a controller hears.
#[derive(Clone, Debug)]
enum First {
    /// A reset at fractions of the ranges from −0.3 to 1.3: some joints up to 30 % of their
    /// range outside it (within the reset's 40° margin for the KR 500's narrower joints only
    /// where 30 % of the range is below 40°; beyond it the reset is refused).
    Reset([f64; 6]),
    /// A reset with NaN, ±∞ or 1e300 at one joint.
    BadReset(usize, f64),
    /// No reset: a first cycle whose fed-back q has NaN, ±∞ or 1e300 at one joint.
    BrokenCycle(usize, f64),
}

fn first() -> impl Strategy<Value = First> {
    let bad = prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY), Just(1e300)];
    prop_oneof![
        2 => prop::array::uniform6(-0.3f64..1.3).prop_map(First::Reset),
        1 => (0usize..6, bad.clone()).prop_map(|(i, v)| First::BadReset(i, v)),
        1 => (0usize..6, bad).prop_map(|(i, v)| First::BrokenCycle(i, v)),
    ]
}

/// Check one set-point against every limit (the ranges too); returns its velocity.
fn check_step(
    l: &JointLimits,
    q_prev: &Vector6<f64>,
    v_prev: &Vector6<f64>,
    q: &Vector6<f64>,
    ts: f64,
) -> Result<Vector6<f64>, TestCaseError> {
    let v = check_motion(l, q_prev, v_prev, q, ts)?;
    for i in 0..6 {
        prop_assert!(q[i] >= l.q_min[i] && q[i] <= l.q_max[i], "joint {i} at {} outside [{}, {}]", q[i], l.q_min[i], l.q_max[i]);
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
                prop_assert_eq!(out.status.fault.is_some(), broken);
                q_prev = out.q_setpoint;
            }
        }
    }

    #[test]
    fn a_first_input_or_a_reset_never_jumps(cfg in config(), f in first(), s in start(), bad_reset in (0usize..6, 0usize..40), steps in prop::collection::vec((desired(), feedback(), 1usize..20), 1..8)) {
        // Whatever comes first (a reset anywhere, a refused one, a broken first measurement),
        // and a refused reset in the middle: no set-point leaves the velocity and
        // acceleration limits from the last valid state, none is NaN once there is a state,
        // and a start outside a range is only ever eased in.
        let model = Model::kr500();
        let l = JointLimits::of(&model);
        let mut ctl = Controller::new(model.clone(), cfg).unwrap();
        let valid = start_joints(&model, &s);
        let q_start = match f {
            First::Reset(fr) => {
                let q = start_joints(&model, &fr);
                let far = (0..6).any(|i| {
                    let (lo, hi) = model.joints[i].range.unwrap();
                    q[i] < lo - 40f64.to_radians() || q[i] > hi + 40f64.to_radians()
                });
                match ctl.reset(q) {
                    Ok(out) => {
                        prop_assert!(!far);
                        for i in 0..6 {
                            prop_assert_eq!(out[i], q[i] < l.q_min[i] || q[i] > l.q_max[i]);
                        }
                        q
                    }
                    Err(_) => {
                        prop_assert!(far);
                        prop_assert!(ctl.last_setpoint().is_none());
                        valid
                    }
                }
            }
            First::BadReset(i, v) => {
                let mut q = valid;
                q[i] = v;
                prop_assert!(ctl.reset(q).is_err());
                prop_assert!(ctl.last_setpoint().is_none());
                valid
            }
            First::BrokenCycle(i, v) => {
                let mut q = valid;
                q[i] = v;
                let out = ctl.cycle(&CycleInput { q, x_desired: Vector6::new(1.74, -0.01, 3.95, 0.0, 0.0, 0.0), xd_desired: Vector6::zeros() });
                use regler::controller::Fault;
                prop_assert_eq!(out.status.fault, Some(if v.is_finite() { Fault::MeasuredFarOutside } else { Fault::MeasuredNotFinite }));
                prop_assert!(out.q_setpoint.iter().all(|x| x.is_nan()) && out.v_setpoint.iter().all(|x| *x == 0.0));
                prop_assert!(ctl.last_setpoint().is_none());
                valid
            }
        };
        // Where the cycles start: the reset's q, or the first valid measurement.
        let (mut q_prev, mut v_prev) = (q_start, Vector6::zeros());
        let mut out_by = outside(&l, &q_prev);
        let centre = Vector6::new(1.74, -0.01, 3.95, 0.0, 0.0, 0.0);
        let mut cycle = 0;
        for (d, fb, hold) in steps {
            let (x, xd) = match d {
                Desired::Near(o) => (centre + Vector6::from(o), Vector6::from(o) * 0.5),
                Desired::Far(o) => (Vector6::from(o), Vector6::zeros()),
                Desired::Broken(i, v) => {
                    let mut x = centre;
                    if i < 6 { x[i] = v }
                    (x, Vector6::zeros())
                }
            };
            for _ in 0..hold {
                if cycle == bad_reset.1 {
                    let mut q = q_prev;
                    q[bad_reset.0] = f64::NAN;
                    let before = ctl.last_setpoint();
                    prop_assert!(ctl.reset(q).is_err());
                    prop_assert_eq!(ctl.last_setpoint(), before);
                }
                let had_state = ctl.last_setpoint().is_some();
                cycle += 1;
                let q_fb = match &fb {
                    Feedback::Exact => q_prev,
                    Feedback::Jump(j) => q_prev + Vector6::from(*j) * 0.1,
                    Feedback::Broken(i) => { let mut q = q_prev; q[*i] = f64::NAN; q }
                };
                let out = ctl.cycle(&CycleInput { q: q_fb, x_desired: x, xd_desired: xd });
                if ctl.last_setpoint().is_none() {
                    // Still no state: a broken measurement before any valid one.
                    prop_assert!(out.q_setpoint.iter().all(|x| x.is_nan()));
                    continue;
                }
                if !had_state {
                    // The first valid measurement: the cycles start at rest there.
                    (q_prev, v_prev) = (q_fb, Vector6::zeros());
                    out_by = outside(&l, &q_prev);
                }
                v_prev = check_motion(&l, &q_prev, &v_prev, &out.q_setpoint, cfg.ts)?;
                let by = outside(&l, &out.q_setpoint);
                prop_assert!(by <= out_by + 1e-12, "moved further outside the ranges: {by} after {out_by}");
                out_by = by;
                q_prev = out.q_setpoint;
            }
        }
    }

    #[test]
    fn a_restored_copy_continues_bit_for_bit(cfg in config(), s in start(), before in 0usize..300, o in prop::array::uniform6(-0.3f64..0.3)) {
        let (_, mut ctl, q0) = at_rest(cfg, &s);
        ctl.set_speed_fraction(0.7);
        let x = Vector6::new(1.74, -0.01, 3.95, 0.0, 0.0, 0.0) + Vector6::from(o);
        let mut q = q0;
        for _ in 0..before {
            q = ctl.cycle(&CycleInput { q, x_desired: x, xd_desired: Vector6::zeros() }).q_setpoint;
        }
        let numbers = ctl.running_state().to_numbers();
        let mut copy = Controller::new(ctl.model().clone(), cfg).unwrap();
        copy.restore(&regler::controller::ControllerState::from_numbers(&numbers).unwrap()).unwrap();
        prop_assert_eq!(copy.speed_fraction(), 0.7);
        let mut q2 = q;
        for _ in 0..50 {
            q = ctl.cycle(&CycleInput { q, x_desired: -x, xd_desired: Vector6::zeros() }).q_setpoint;
            q2 = copy.cycle(&CycleInput { q: q2, x_desired: -x, xd_desired: Vector6::zeros() }).q_setpoint;
            prop_assert_eq!(q.as_slice(), q2.as_slice());
        }
        // A state that does not fit is refused, the copy's own left as it was.
        let mut broken = copy.running_state().to_numbers();
        broken[1] = f64::NAN;
        let at = copy.last_setpoint();
        prop_assert!(copy.restore(&regler::controller::ControllerState::from_numbers(&broken).unwrap()).is_err());
        prop_assert_eq!(copy.last_setpoint(), at);
        prop_assert!(regler::controller::ControllerState::<6>::from_numbers(&broken[..10]).is_err());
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
