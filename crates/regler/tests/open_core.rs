//! The open core: an objective and joint limits of the user's, written outside the crate.

use nalgebra::Vector6;
use regler::controller::{CycleInput, Mode};
use regler::kinematics::{forward, tool_pose, Joints};
use regler::limits::{JointLimits, Limit, LimitError};
use regler::objective::{ObjectiveFn, Terms};
use regler::{Controller, ControllerConfig, Model, Objective};
use std::sync::Arc;

/// −(q6 − target)²: turn A6 to `target` (rad).
#[derive(Debug)]
struct TurnA6 {
    target: f64,
}

impl ObjectiveFn for TurnA6 {
    fn name(&self) -> &str {
        "turn_a6"
    }
    fn evaluate(&self, _model: &Model, q: &Vector6<f64>, _terms: &Terms) -> (f64, Vector6<f64>) {
        let d = q[5] - self.target;
        let mut g = Vector6::zeros();
        g[5] = -2.0 * d;
        (-d * d, g)
    }
    fn needs_det_gradient(&self, _det: f64) -> bool {
        false
    }
}

/// The KR 500 at the start of eq. 12 (inside every range), and the cabin pose there.
fn start() -> (Model, Joints, Vector6<f64>) {
    let m = Model::kr500();
    let x = regler::trajectory::Trajectory::eq12().sample(0.0).0;
    let q = regler::ik::start_configuration(&m, &regler::Task::five_d(), &x, None).unwrap();
    (m, q, x)
}

/// Hold the cabin at `x` for `cycles` on an ideal plant; (final q, largest pose error on the
/// 5-D task's components, m or rad).
fn hold(ctl: &mut Controller, mut q: Joints, x: &Vector6<f64>, cycles: usize) -> (Joints, f64) {
    let mut worst: f64 = 0.0;
    for _ in 0..cycles {
        let out = ctl.cycle(&CycleInput { q, x_desired: *x, xd_desired: Vector6::zeros() });
        q = out.q_setpoint;
        let e = tool_pose(&forward(ctl.model(), &q)) - x;
        worst = worst.max(e.fixed_rows::<5>(0).amax());
    }
    (q, worst)
}

#[test]
fn a_user_objective_is_climbed_in_the_null_space_without_disturbing_the_task() {
    let (m, q0, x) = start();
    let cfg = ControllerConfig { mode: Mode::NullSpace, k_n: 2.0, ..Default::default() };
    let mut ctl = Controller::new(m.clone(), cfg).unwrap();
    let target = q0[5] + 0.5;
    ctl.set_objective(Arc::new(TurnA6 { target }));
    let (q, worst) = hold(&mut ctl, q0, &x, 3000);
    assert!((q[5] - target).abs() < 0.01, "A6 at {:.4} rad, wanted {target:.4}", q[5]);
    // First-order integration of the null-space motion leaves a drift the feedback holds small.
    assert!(worst < 1e-4, "the task moved by {worst:.2e}");
    // The paper's objective alone leaves A6 where it was: it was the user's objective.
    let mut plain = Controller::new(m, cfg).unwrap();
    let (q, _) = hold(&mut plain, q0, &x, 3000);
    assert!((q[5] - target).abs() > 0.4, "A6 at {:.4} rad without the user objective", q[5]);
}

#[test]
fn the_paper_objectives_are_objective_fns() {
    let o: &dyn ObjectiveFn = &Objective::Modified { k1: 20000.0, k2: 20.0 };
    assert_eq!(o.name(), "omega_prime");
    assert!(o.needs_det_gradient(1.0) && !o.needs_det_gradient(3.0));
    assert!((&Objective::None as &dyn ObjectiveFn).is_none());
}

#[test]
fn user_limits_only_narrow_and_hold() {
    let (m, q0, _) = start();
    let base = JointLimits::of(&m);
    // Wider than the model: the model's range stays.
    let wide = base.with(Limit::Range { joint: 0, min: -10.0, max: 10.0 }).unwrap();
    assert_eq!((wide.q_min[0], wide.q_max[0]), (base.q_min[0], base.q_max[0]));
    assert!(matches!(base.with(Limit::Velocity { joint: 6, max: 1.0 }), Err(LimitError::NoJoint { joint: 6, joints: 6 })));
    assert!(matches!(base.with(Limit::Velocity { joint: 1, max: 0.0 }), Err(LimitError::Invalid(_))));
    assert!(matches!(base.with(Limit::Range { joint: 0, min: 5.0, max: 6.0 }), Err(LimitError::Empty { .. })));

    let mut ctl = Controller::new(m.clone(), ControllerConfig::default()).unwrap();
    let (lo, hi) = (q0[0] - 0.1, q0[0] + 0.1);
    ctl.add_limit(Limit::Range { joint: 0, min: lo, max: hi }).unwrap();
    ctl.add_limit(Limit::Velocity { joint: 0, max: 0.05 }).unwrap();
    // Ask the cabin to swing far to the side and back: A1 would need to leave q0 ± 0.1 rad.
    let mut q = q0;
    let mut last = q0;
    for k in 0..3000 {
        let mut x = tool_pose(&forward(&m, &q0));
        x[1] += if (k / 500) % 2 == 0 { 1.5 } else { -1.5 };
        let out = ctl.cycle(&CycleInput { q, x_desired: x, xd_desired: Vector6::zeros() });
        q = out.q_setpoint;
        assert!((lo..=hi).contains(&q[0]), "cycle {k}: A1 at {:.4}", q[0]);
        assert!((q[0] - last[0]).abs() / 0.004 <= 0.05 * (1.0 + 1e-9), "cycle {k}: A1 too fast");
        last = q;
    }
}
