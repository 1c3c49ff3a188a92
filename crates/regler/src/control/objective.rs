//! Manipulability objectives of the paper (SPEC §4) with exact gradients in q (rad).
//!
//! The building blocks, computed once per configuration in [`Terms`]:
//! * D = det(J·Jᵀ) of the task Jacobian and ∇D, from the exact Jacobian derivatives:
//!   ∂D/∂q_k = 2·⟨adj(J·Jᵀ)·J, ∂J/∂q_k⟩ (the adjugate keeps this exact at a singularity);
//! * P = Π (q_i − min_i)(max_i − q_i)/(max_i − min_i)² over joints with a range, and ∇P;
//! * ω1 = −1/(2n)·Σ ((q_i − q̄_i)/(max_i − min_i))², and ∇ω1.
//!
//! The objectives built from them are listed in [`Objective`].

use crate::kinematics::{Jacobian, JointsN};
use crate::linalg::Gram;
use crate::model::{Model, N_JOINTS};
use crate::task::TaskJacobian;

/// k2·D above which ω′ needs no ∇D (e^(−40) ≈ 4·10⁻¹⁸).
pub const DET_GRADIENT_CUTOFF: f64 = 40.0;

/// True if `obj` needs ∇D at determinant `det`.
pub fn needs_det_gradient(obj: &Objective, det: f64) -> bool {
    match *obj {
        Objective::None | Objective::Centre => false,
        Objective::Modified { k2, .. } => k2 * det <= DET_GRADIENT_CUTOFF,
        _ => true,
    }
}

/// Floor for √D in gradients of ω2-based objectives (∇√D = ∇D / (2√D) is unbounded at D = 0).
pub const SQRT_D_FLOOR: f64 = 1e-9;

/// Which objective the controller climbs.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Objective {
    /// No objective (gradient zero).
    None,
    /// ω1 (eq. 4): stay near the centre of the ranges.
    Centre,
    /// ω2 (eq. 5) = √D, Yoshikawa's manipulability.
    Yoshikawa,
    /// ω (eq. 11) = P·√D, the classic product.
    Classic,
    /// ω_NK (eq. 8) = (1 − e^(−k1·P))·√D (Nelson & Khosla 1995).
    NelsonKhosla {
        /// Joint-limit sharpness.
        k1: f64,
    },
    /// ω′ (eq. 9) = (1 − e^(−k1·P))·(1 − e^(−k2·D)), the paper's modified objective.
    Modified {
        /// Joint-limit sharpness.
        k1: f64,
        /// Singularity sharpness.
        k2: f64,
    },
    /// (1 + ω1)·ω2, the start-pose objective (positive form of the paper's ω1 ∗ ω2).
    StartPose,
}

impl Objective {
    /// Short name used on the command line and in output.
    pub fn name(&self) -> &'static str {
        match self {
            Objective::None => "none",
            Objective::Centre => "centre",
            Objective::Yoshikawa => "yoshikawa",
            Objective::Classic => "omega",
            Objective::NelsonKhosla { .. } => "omega_nk",
            Objective::Modified { .. } => "omega_prime",
            Objective::StartPose => "startpose",
        }
    }

    /// The first sharpness that is not a finite positive number: its name (`k1`, `k2`) and
    /// value. The controller refuses such an objective; so does the Python `Model.objective`.
    pub fn bad_parameter(&self) -> Option<(&'static str, f64)> {
        let bad = |v: f64| !(v.is_finite() && v > 0.0);
        match *self {
            Objective::NelsonKhosla { k1 } if bad(k1) => Some(("k1", k1)),
            Objective::Modified { k1, .. } if bad(k1) => Some(("k1", k1)),
            Objective::Modified { k2, .. } if bad(k2) => Some(("k2", k2)),
            _ => None,
        }
    }

    /// Whether the value depends on the joint-limit product P (meaningless outside a range,
    /// where P turns negative and the exponentials overflow).
    pub fn uses_limit_product(&self) -> bool {
        matches!(self, Objective::Classic | Objective::NelsonKhosla { .. } | Objective::Modified { .. })
    }
}

/// An objective the controller climbs: value and exact gradient (per rad) at a configuration,
/// from the task's [`Terms`] there (D = det(J·Jᵀ), P, ω1 and their gradients).
///
/// The paper's objectives are the [`Objective`] values, which implement it; an objective of
/// one's own implements it too and goes to [`crate::Controller::set_objective`].
pub trait ObjectiveFn<const N: usize = N_JOINTS>: Send + Sync + std::fmt::Debug {
    /// Short name for output.
    fn name(&self) -> &str;
    /// Value and gradient at `q` (rad). `terms.grad_d` is zero unless
    /// [`ObjectiveFn::needs_det_gradient`] asked for it at this D.
    fn evaluate(&self, model: &Model<N>, q: &JointsN<N>, terms: &Terms<N>) -> (f64, JointsN<N>);
    /// Whether `evaluate` needs ∇D at determinant `det` (the Jacobian derivatives, about 0.8 µs
    /// of a cycle). Default: always.
    fn needs_det_gradient(&self, _det: f64) -> bool {
        true
    }
    /// True for an objective with no gradient at all (the cycle then skips the terms).
    fn is_none(&self) -> bool {
        false
    }
}

impl<const N: usize> ObjectiveFn<N> for Objective {
    fn name(&self) -> &str {
        Objective::name(self)
    }
    fn evaluate(&self, _model: &Model<N>, _q: &JointsN<N>, terms: &Terms<N>) -> (f64, JointsN<N>) {
        evaluate(self, terms)
    }
    fn needs_det_gradient(&self, det: f64) -> bool {
        needs_det_gradient(self, det)
    }
    fn is_none(&self) -> bool {
        matches!(self, Objective::None)
    }
}

/// D, P, ω1 and their gradients at one configuration.
#[derive(Clone, Copy, Debug)]
pub struct Terms<const N: usize = N_JOINTS> {
    /// det(J·Jᵀ) of the task Jacobian.
    pub d: f64,
    /// ∇D.
    pub grad_d: JointsN<N>,
    /// Joint-limit product P (1 for a model without ranges).
    pub p: f64,
    /// ∇P.
    pub grad_p: JointsN<N>,
    /// ω1 (≤ 0).
    pub w1: f64,
    /// ∇ω1.
    pub grad_w1: JointsN<N>,
}

impl<const N: usize> Terms<N> {
    /// The terms from D and ∇D, adding P, ω1 and their gradients at `q`.
    fn assemble(model: &Model<N>, q: &JointsN<N>, d: f64, grad_d: JointsN<N>) -> Terms<N> {
        let (p, grad_p) = limit_product(model, q);
        let (w1, grad_w1) = centre_term(model, q);
        Terms { d, grad_d, p, grad_p, w1, grad_w1 }
    }

    /// Compute all terms for configuration `q` with task Jacobian `tj` of dimension `m`.
    pub fn new(model: &Model<N>, q: &JointsN<N>, tj: &TaskJacobian<N>, m: usize) -> Terms<N> {
        let gram = Gram::new(&tj.j, m);
        let mj = gram.adjugate_times(&tj.j);
        let mut grad_d = JointsN::<N>::zeros();
        for k in 0..N {
            grad_d[k] = 2.0 * mj.dot(&tj.d[k]);
        }
        Terms::assemble(model, q, gram.det, grad_d)
    }

    /// Terms without ∇D (set to zero), for ω′ where k2·D > [`DET_GRADIENT_CUTOFF`]: its factor
    /// k2·e^(−k2·D) is then below 4·10⁻¹⁸·k2, far under the rounding of the other term.
    pub fn without_det_gradient(model: &Model<N>, q: &JointsN<N>, det: f64) -> Terms<N> {
        Terms::assemble(model, q, det, JointsN::<N>::zeros())
    }

    /// Terms at `q` straight from the frames: ∇D from [`crate::task::Task::derivative_dots`] without
    /// storing the Jacobian derivatives (the control cycle's path). `gram` is for `task`'s
    /// Jacobian `j` at `frames`.
    pub fn from_frames(
        model: &Model<N>,
        q: &JointsN<N>,
        task: &crate::task::Task,
        frames: &crate::kinematics::Frames<N>,
        j: &Jacobian<N>,
        gram: &Gram,
    ) -> Terms<N> {
        let w = gram.adjugate_times(j) * 2.0;
        Terms::assemble(model, q, gram.det, task.derivative_dots(frames, &w))
    }
}

/// Each joint's factor of P, (q − lo)·(hi − q)/(hi − lo)² over its objective range, and its
/// derivative (1 and 0 for a joint outside the objectives).
fn limit_factors<const N: usize>(model: &Model<N>, q: &JointsN<N>) -> ([f64; N], [f64; N]) {
    let mut f = [1.0; N];
    let mut df = [0.0; N];
    for (i, j) in model.joints.iter().enumerate() {
        if let Some((lo, hi)) = j.objective_range() {
            let r2 = (hi - lo) * (hi - lo);
            f[i] = (q[i] - lo) * (hi - q[i]) / r2;
            df[i] = (hi + lo - 2.0 * q[i]) / r2;
        }
    }
    (f, df)
}

/// The joint whose factor of P is the smallest at `q`, with that factor (None if no joint is in
/// the objectives): what makes P, and ω = P·√det(J·Jᵀ), small.
pub fn smallest_limit_factor<const N: usize>(model: &Model<N>, q: &JointsN<N>) -> Option<(usize, f64)> {
    let (f, _) = limit_factors(model, q);
    (0..N).filter(|&i| model.joints[i].objective_range().is_some()).map(|i| (i, f[i])).min_by(|a, b| a.1.total_cmp(&b.1))
}

/// P and ∇P (products without division, so exact at a limit too).
pub fn limit_product<const N: usize>(model: &Model<N>, q: &JointsN<N>) -> (f64, JointsN<N>) {
    let (f, df) = limit_factors(model, q);
    let p: f64 = f.iter().product();
    let mut g = JointsN::<N>::zeros();
    for i in 0..N {
        let others: f64 = (0..N).filter(|&k| k != i).map(|k| f[k]).product();
        g[i] = df[i] * others;
    }
    (p, g)
}

/// ω1 and ∇ω1.
pub fn centre_term<const N: usize>(model: &Model<N>, q: &JointsN<N>) -> (f64, JointsN<N>) {
    let n = model.joints.iter().filter(|j| j.objective_range().is_some()).count().max(1) as f64;
    let mut w = 0.0;
    let mut g = JointsN::<N>::zeros();
    for (i, j) in model.joints.iter().enumerate() {
        if let Some((lo, hi)) = j.objective_range() {
            let r = hi - lo;
            let u = (q[i] - j.centre) / r;
            w -= u * u / (2.0 * n);
            g[i] = -u / (n * r);
        }
    }
    (w, g)
}

/// k1, k2 with which a run reports ω′ ([`monitors`]): those of the objective if it is ω′ (or
/// ω_NK's k1), else the defaults.
pub fn monitor_gains(obj: &Objective) -> (f64, f64) {
    match *obj {
        Objective::Modified { k1, k2 } => (k1, k2),
        Objective::NelsonKhosla { k1 } => (k1, crate::controller::DEFAULT_K2),
        _ => (crate::controller::DEFAULT_K1, crate::controller::DEFAULT_K2),
    }
}

/// The paper's two measures of a configuration, whatever objective the controller climbs, from
/// the limit product P and d = det(J·Jᵀ): ω = P·√d (eq. 11) and ω′ = (1 − e^(−k1·P))·(1 −
/// e^(−k2·d)) (eq. 9), the values [`evaluate`] gives for `Classic` and `Modified`.
pub fn monitors(p: f64, d: f64, k1: f64, k2: f64) -> (f64, f64) {
    (p * d.sqrt(), (1.0 - (-k1 * p).exp()) * (1.0 - (-k2 * d).exp()))
}

/// Value and gradient of an objective from precomputed terms.
pub fn evaluate<const N: usize>(obj: &Objective, t: &Terms<N>) -> (f64, JointsN<N>) {
    let sd = t.d.sqrt();
    let grad_sd = t.grad_d / (2.0 * sd.max(SQRT_D_FLOOR));
    match *obj {
        Objective::None => (0.0, JointsN::<N>::zeros()),
        Objective::Centre => (t.w1, t.grad_w1),
        Objective::Yoshikawa => (sd, grad_sd),
        Objective::Classic => (t.p * sd, t.grad_p * sd + grad_sd * t.p),
        Objective::NelsonKhosla { k1 } => {
            let e = (-k1 * t.p).exp();
            ((1.0 - e) * sd, t.grad_p * (k1 * e * sd) + grad_sd * (1.0 - e))
        }
        Objective::Modified { k1, k2 } => {
            let e1 = (-k1 * t.p).exp();
            let e2 = (-k2 * t.d).exp();
            let (g1, g2) = (1.0 - e1, 1.0 - e2);
            (g1 * g2, t.grad_p * (k1 * e1 * g2) + t.grad_d * (k2 * e2 * g1))
        }
        Objective::StartPose => ((1.0 + t.w1) * sd, t.grad_w1 * sd + grad_sd * (1.0 + t.w1)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::forward;
    use crate::linalg::gram_det;
    use crate::task::{JacobianKind, Task};
    use crate::testutil::random_joints;
    use nalgebra::Vector6;

    fn value(model: &Model, task: &Task, obj: &Objective, q: &Vector6<f64>) -> f64 {
        let tj = task.jacobian_with_derivatives(&forward(model, q));
        evaluate(obj, &Terms::new(model, q, &tj, task.dim())).0
    }

    fn all_objectives() -> Vec<Objective> {
        vec![
            Objective::Centre,
            Objective::Yoshikawa,
            Objective::Classic,
            Objective::NelsonKhosla { k1: 2000.0 },
            Objective::Modified { k1: 2000.0, k2: 0.5 },
            Objective::StartPose,
        ]
    }

    #[test]
    fn the_smallest_limit_factor_is_the_joint_nearest_its_range_end_in_range_units() {
        // By hand: each factor (q − lo)(hi − q)/(hi − lo)²; the joint's factor is the smallest,
        // and the factors of the joints in the objectives multiply to P.
        let m = Model::kr500();
        for q in random_joints(&m, 20, 11) {
            let (j, fj) = smallest_limit_factor(&m, &q).unwrap();
            let by_hand = |i: usize| m.joints[i].objective_range().map(|(lo, hi)| (q[i] - lo) * (hi - q[i]) / ((hi - lo) * (hi - lo)));
            assert_eq!(by_hand(j), Some(fj));
            assert!((0..6).filter_map(by_hand).all(|f| f >= fj));
            let p: f64 = (0..6).filter_map(by_hand).product();
            assert!((p - limit_product(&m, &q).0).abs() <= 1e-15 * p.abs().max(1e-300) * 10.0, "{p}");
        }
        assert!(m.joints[3].objective_range().is_none(), "A4 is outside the objectives");
    }

    #[test]
    fn gradients_match_finite_differences() {
        let mut checked = 0;
        for m in crate::testutil::models_with_rails() {
            let tasks =
                [Task::five_d(), Task::full(), Task::level(), Task::from_components(&[0, 1, 2, 3, 4, 5], JacobianKind::Geometric).unwrap()];
            for task in tasks {
                for q in random_joints(&m, 25, 21) {
                    let tj = task.jacobian_with_derivatives(&forward(&m, &q));
                    let terms = Terms::new(&m, &q, &tj, task.dim());
                    // The telescopic test arm is singular for the full pose everywhere (D = 0),
                    // where √D has no derivative: only the D-free objectives are checked there.
                    let singular = terms.d < 1e-9;
                    checked += usize::from(!singular);
                    for obj in all_objectives() {
                        if singular && !matches!(obj, Objective::Centre | Objective::Modified { .. }) {
                            continue;
                        }
                        let (_, g) = evaluate(&obj, &terms);
                        let h = 1e-6;
                        for k in 0..6 {
                            let (qp, qm) = crate::testutil::nudged(&q, k, h);
                            let fd = (value(&m, &task, &obj, &qp) - value(&m, &task, &obj, &qm)) / (2.0 * h);
                            let tol = 1e-6 * (1.0 + g.amax());
                            assert!(
                                (g[k] - fd).abs() < tol,
                                "{} {:?} task {} joint {k}: exact {} fd {fd}, D = {:e}",
                                m.name,
                                obj,
                                task.name(),
                                g[k],
                                terms.d
                            );
                        }
                    }
                }
            }
        }
        // 3 models × 4 tasks × 25 poses, less the telescopic arm's singular full-pose tasks.
        assert!(checked >= 200, "only {checked} poses with D > 0");
    }

    #[test]
    fn the_monitors_are_the_objectives_omega_and_omega_prime() {
        // What a run records as ω and ω′ is what the controller's ω and ω′ objectives are.
        let m = Model::kr500();
        let task = Task::five_d();
        let (k1, k2) = monitor_gains(&Objective::Modified { k1: 20000.0, k2: 20.0 });
        assert_eq!((k1, k2), (20000.0, 20.0));
        for q in random_joints(&m, 100, 5) {
            let t = Terms::new(&m, &q, &task.jacobian_with_derivatives(&forward(&m, &q)), 5);
            let (w, wp) = monitors(t.p, t.d, k1, k2);
            assert_eq!(w, evaluate(&Objective::Classic, &t).0);
            assert_eq!(wp, evaluate(&Objective::Modified { k1, k2 }, &t).0);
        }
    }

    #[test]
    fn skipping_det_gradient_is_exact_to_rounding_where_allowed() {
        let m = Model::kr500();
        let task = Task::five_d();
        let obj = Objective::Modified { k1: 20000.0, k2: 20.0 };
        let mut skipped = 0;
        for q in random_joints(&m, 200, 77) {
            let tj = task.jacobian_with_derivatives(&forward(&m, &q));
            let full = Terms::new(&m, &q, &tj, 5);
            if needs_det_gradient(&obj, full.d) {
                continue;
            }
            skipped += 1;
            let (v1, g1) = evaluate(&obj, &full);
            let (v2, g2) = evaluate(&obj, &Terms::without_det_gradient(&m, &q, full.d));
            assert_eq!(v1, v2);
            assert!((g1 - g2).amax() <= 1e-15 * (1.0 + g1.amax()) + 1e-16 * full.grad_d.amax(), "{g1:?} vs {g2:?}");
        }
        assert!(skipped > 20, "{skipped}");
    }

    #[test]
    fn cycle_path_gradient_equals_stored_derivative_path() {
        let m = Model::kr500();
        for task in [Task::five_d(), Task::level()] {
            for q in random_joints(&m, 30, 31) {
                let f = forward(&m, &q);
                let full = Terms::new(&m, &q, &task.jacobian_with_derivatives(&f), task.dim());
                let j = task.jacobian(&f);
                let fast = Terms::from_frames(&m, &q, &task, &f, &j, &Gram::new(&j, task.dim()));
                assert_eq!(fast.d, full.d);
                assert!((fast.grad_d - full.grad_d).amax() <= 1e-10 * (1.0 + full.grad_d.amax()));
            }
        }
    }

    #[test]
    fn det_gradient_exact_at_wrist_singularity() {
        // A5 = 0: D = 0 for the 6-D task, and D has a minimum there, so ∇D = 0 exactly while
        // finite differences of D agree.
        let m = Model::kr500();
        let task = Task::from_components(&[0, 1, 2, 3, 4, 5], JacobianKind::Geometric).unwrap();
        let q = Vector6::new(0.2, -1.4, 0.6, 0.3, 0.0, -0.4);
        let tj = task.jacobian_with_derivatives(&forward(&m, &q));
        let t = Terms::new(&m, &q, &tj, 6);
        assert!(t.d < 1e-12, "D = {}", t.d);
        assert!(t.grad_d.amax() < 1e-6, "{:?}", t.grad_d);
        // Half a degree away D grows quadratically (a double root of det J).
        let mut q2 = q;
        q2[4] = 0.01;
        let d2 = gram_det(&task.jacobian(&forward(&m, &q2)), 6);
        let mut q3 = q;
        q3[4] = 0.02;
        let d3 = gram_det(&task.jacobian(&forward(&m, &q3)), 6);
        assert!((d3 / d2 - 4.0).abs() < 0.05, "ratio {}", d3 / d2);
    }

    #[test]
    fn modified_objective_is_flat_away_from_singularities_and_limits() {
        let m = Model::kr500();
        let task = Task::five_d();
        let obj = Objective::Modified { k1: 5000.0, k2: 5.0 };
        // Central pose: ω′ ≈ 1 with a tiny gradient. Near the A5 range edge: smaller.
        // A pose on the eq. 12 path (heading free), far from limits and singularities.
        let qc = Vector6::new(-12.6f64, -81.8, 46.7, -0.6, 35.1, 0.5).map(f64::to_radians);
        let tj = task.jacobian_with_derivatives(&forward(&m, &qc));
        let (wc, gc) = evaluate(&obj, &Terms::new(&m, &qc, &tj, 5));
        assert!(wc > 0.9, "{wc}");
        let mut qe = qc;
        qe[4] = 58f64.to_radians() - 0.01;
        let tj = task.jacobian_with_derivatives(&forward(&m, &qe));
        let (we, ge) = evaluate(&obj, &Terms::new(&m, &qe, &tj, 5));
        assert!(we < 0.5 * wc, "{we} vs {wc}");
        assert!(ge.norm() > 10.0 * gc.norm());
        assert!(ge[4] < 0.0, "gradient points away from the upper A5 limit");
    }
}
