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
use crate::model::{Model, N_JOINTS};
use crate::task::TaskJacobian;
use nalgebra::{Cholesky, Matrix6, U6};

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

/// Determinant of the leading n×n block of `a` (Gaussian elimination, partial pivoting).
fn det_block(mut a: [[f64; 6]; 6], n: usize) -> f64 {
    let mut det = 1.0;
    for c in 0..n {
        let mut piv = c;
        for r in c + 1..n {
            if a[r][c].abs() > a[piv][c].abs() {
                piv = r;
            }
        }
        if a[piv][c] == 0.0 {
            return 0.0;
        }
        if piv != c {
            a.swap(piv, c);
            det = -det;
        }
        let d = a[c][c];
        det *= d;
        for r in c + 1..n {
            let f = a[r][c] / d;
            if f != 0.0 {
                let pivot_row = a[c];
                for (x, p) in a[r][c + 1..n].iter_mut().zip(&pivot_row[c + 1..n]) {
                    *x -= f * p;
                }
            }
        }
    }
    det
}

/// Adjugate of a symmetric matrix's leading m×m block (cofactors, exact also when singular).
fn adjugate_sym(a: &Matrix6<f64>, m: usize) -> Matrix6<f64> {
    let mut adj = Matrix6::zeros();
    if m == 1 {
        adj[(0, 0)] = 1.0;
        return adj;
    }
    for i in 0..m {
        for j in i..m {
            let mut minor = [[0.0; 6]; 6];
            let mut rr = 0;
            for r in 0..m {
                if r == i {
                    continue;
                }
                let mut cc = 0;
                for c in 0..m {
                    if c == j {
                        continue;
                    }
                    minor[rr][cc] = a[(r, c)];
                    cc += 1;
                }
                rr += 1;
            }
            let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
            let v = sign * det_block(minor, m - 1);
            adj[(j, i)] = v;
            adj[(i, j)] = v;
        }
    }
    adj
}

/// det(J·Jᵀ) of the first m rows of `j`.
pub fn gram_det<const N: usize>(j: &Jacobian<N>, m: usize) -> f64 {
    Gram::new(j, m).det
}

/// Relative size of the smallest Cholesky pivot below which the adjugate is computed from
/// cofactors instead of det(A)·A⁻¹.
const CHOLESKY_PIVOT_RATIO: f64 = 1e-6;

/// The Gram matrix A = J·Jᵀ of a task Jacobian (first m rows), padded with the identity on
/// the unused rows so that one 6×6 Cholesky serves every task size, with its factor.
#[derive(Clone, Copy, Debug)]
pub struct Gram {
    /// Padded J·Jᵀ.
    pub a: Matrix6<f64>,
    /// Cholesky factor of `a`, if it is positive definite.
    pub chol: Option<Cholesky<f64, U6>>,
    /// Task dimension m.
    pub m: usize,
    /// det of the m×m block (≥ 0).
    pub det: f64,
    /// True if the factor is well conditioned (smallest pivot above
    /// [`CHOLESKY_PIVOT_RATIO`] of the largest diagonal entry).
    pub well_conditioned: bool,
}

impl Gram {
    /// Gram matrix of the first m rows of `j` (rows ≥ m must be zero).
    pub fn new<const N: usize>(j: &Jacobian<N>, m: usize) -> Gram {
        Gram::of_product(j * j.transpose(), m)
    }

    /// The Gram matrix J·W⁻¹·Jᵀ of the weighted minimum norm Σ wᵢ·q̇ᵢ² (`w_inv`: 1/wᵢ per
    /// joint, [`Model::inverse_step_weights`]) of the first m rows of `j`.
    pub fn weighted<const N: usize>(j: &Jacobian<N>, m: usize, w_inv: &JointsN<N>) -> Gram {
        Gram::of_product(crate::kinematics::columns_scaled(j, w_inv) * j.transpose(), m)
    }

    fn of_product(mut a: Matrix6<f64>, m: usize) -> Gram {
        let mut scale: f64 = 0.0;
        for r in 0..6 {
            if r < m {
                scale = scale.max(a[(r, r)]);
            } else {
                a[(r, r)] = 1.0;
            }
        }
        let chol = a.cholesky();
        let (det, well_conditioned) = match &chol {
            Some(ch) => {
                let l = ch.l_dirty();
                let mut det = 1.0;
                let mut min_pivot = f64::INFINITY;
                for r in 0..m {
                    let p = l[(r, r)] * l[(r, r)];
                    det *= p;
                    min_pivot = min_pivot.min(p);
                }
                (det, min_pivot > CHOLESKY_PIVOT_RATIO * scale)
            }
            None => (0.0, false),
        };
        let det = if well_conditioned { det } else { det_block(to_array(&a, m), m).max(0.0) };
        Gram { a, chol, m, det, well_conditioned }
    }

    /// adj(A)·J for the task block: det·A⁻¹·J when well conditioned, cofactors otherwise
    /// (exact at det = 0 as well).
    pub fn adjugate_times<const N: usize>(&self, j: &Jacobian<N>) -> Jacobian<N> {
        match (&self.chol, self.well_conditioned) {
            (Some(ch), true) => ch.solve(j) * self.det,
            _ => adjugate_sym(&self.a, self.m) * j,
        }
    }
}

/// The damped least-squares inverse J⁺_λ = Jᵀ(J·Jᵀ + λ²I)⁻¹ of a task Jacobian (first m rows):
/// the one implementation behind the paper solver's step, the start-configuration IK and the
/// start-pose search's level-keeping step.
#[derive(Clone, Copy, Debug)]
pub struct DampedInverse<'a, const N: usize> {
    j: &'a Jacobian<N>,
    ch: Cholesky<f64, U6>,
    /// 1/wᵢ of a weighted minimum norm: W⁻¹·Jᵀ(J·W⁻¹·Jᵀ + λ²I)⁻¹ ([`DampedInverse::weighted_by`]).
    w_inv: Option<JointsN<N>>,
}

impl Gram {
    /// J⁺_λ for the Jacobian `j` this Gram matrix was made of, with λ² added on the task block
    /// (the Gram matrix's own factor when λ² = 0); None if J·Jᵀ + λ²I has no Cholesky factor.
    pub fn damped<'a, const N: usize>(&self, j: &'a Jacobian<N>, lambda2: f64) -> Option<DampedInverse<'a, N>> {
        let chol = if lambda2 > 0.0 || self.chol.is_none() {
            let mut a = self.a;
            for r in 0..self.m {
                a[(r, r)] += lambda2;
            }
            a.cholesky()
        } else {
            self.chol
        };
        Some(DampedInverse { j, ch: chol?, w_inv: None })
    }
}

impl<const N: usize> DampedInverse<'_, N> {
    /// J⁺_λ·y (y: the task rows first, the others zero).
    pub fn apply(&self, y: &nalgebra::Vector6<f64>) -> JointsN<N> {
        self.weigh(self.j.transpose() * self.ch.solve(y))
    }
    /// The null-space projector I − J⁺_λ·J.
    pub fn null_space(&self) -> nalgebra::SMatrix<f64, N, N> {
        nalgebra::SMatrix::<f64, N, N>::identity() - self.weigh(self.j.transpose() * self.ch.solve(self.j))
    }
    /// The inverse of the weighted minimum norm, W⁻¹·Jᵀ(J·W⁻¹·Jᵀ + λ²I)⁻¹: `self` must come
    /// from [`Gram::weighted`] with the same `w_inv` (1/wᵢ per joint); `None` keeps the plain one.
    pub fn weighted_by(self, w_inv: Option<JointsN<N>>) -> Self {
        DampedInverse { w_inv, ..self }
    }
    /// W⁻¹·x (rows are joints).
    fn weigh<const C: usize>(&self, mut x: nalgebra::SMatrix<f64, N, C>) -> nalgebra::SMatrix<f64, N, C> {
        if let Some(w) = &self.w_inv {
            for (r, wi) in w.iter().enumerate() {
                x.row_mut(r).scale_mut(*wi);
            }
        }
        x
    }
}

fn to_array(a: &Matrix6<f64>, m: usize) -> [[f64; 6]; 6] {
    let mut arr = [[0.0; 6]; 6];
    for r in 0..m {
        for c in 0..m {
            arr[r][c] = a[(r, c)];
        }
    }
    arr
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

    /// Terms at `q` straight from the frames: ∇D from [`Task::derivative_dots`] without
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

/// P and ∇P (products without division, so exact at a limit too).
pub fn limit_product<const N: usize>(model: &Model<N>, q: &JointsN<N>) -> (f64, JointsN<N>) {
    let mut f = [1.0; N];
    let mut df = [0.0; N];
    for (i, j) in model.joints.iter().enumerate() {
        if let Some((lo, hi)) = j.objective_range() {
            let r2 = (hi - lo) * (hi - lo);
            f[i] = (q[i] - lo) * (hi - q[i]) / r2;
            df[i] = (hi + lo - 2.0 * q[i]) / r2;
        }
    }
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
    fn det_and_adjugate_by_hand() {
        let mut a = Matrix6::zeros();
        a[(0, 0)] = 2.0;
        a[(0, 1)] = 1.0;
        a[(1, 0)] = 1.0;
        a[(1, 1)] = 3.0;
        a[(2, 2)] = 4.0;
        let mut arr = [[0.0; 6]; 6];
        for r in 0..3 {
            for c in 0..3 {
                arr[r][c] = a[(r, c)];
            }
        }
        assert!((det_block(arr, 3) - 20.0).abs() < 1e-12);
        let adj = adjugate_sym(&a, 3);
        // adj(A)·A = det(A)·I on the block.
        let prod = adj * a;
        for r in 0..3 {
            for c in 0..3 {
                let want = if r == c { 20.0 } else { 0.0 };
                assert!((prod[(r, c)] - want).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn both_adjugate_paths_agree() {
        // A well-conditioned Gram matrix goes through Cholesky; compare with cofactors.
        let m = Model::kr500();
        let mut fast_paths = 0;
        for q in random_joints(&m, 20, 3) {
            let j = Task::five_d().jacobian(&forward(&m, &q));
            let g = Gram::new(&j, 5);
            if !g.well_conditioned {
                continue;
            }
            fast_paths += 1;
            let fast = g.adjugate_times(&j);
            let slow = adjugate_sym(&g.a, 5) * j;
            let dref = det_block(to_array(&g.a, 5), 5);
            assert!((g.det - dref).abs() <= 1e-9 * (1.0 + dref.abs()));
            for r in 0..6 {
                for c in 0..6 {
                    assert!((fast[(r, c)] - slow[(r, c)]).abs() <= 1e-8 * (1.0 + slow.amax()), "({r},{c})");
                }
            }
        }
        assert!(fast_paths >= 15, "only {fast_paths} of 20 random poses well conditioned");
    }

    #[test]
    fn weighted_inverse_is_the_smallest_weighted_step() {
        // 5-D task of the KR 500 (one free direction), weights far from 1: J·x = y, and x has
        // the smallest Σ wᵢ·xᵢ² of all solutions x + t·n; the same as the closed form
        // W⁻¹Jᵀ(J·W⁻¹·Jᵀ)⁻¹·y computed with a general inverse; I − J⁺_W·J is a projector onto
        // the null space.
        let m = Model::kr500();
        let task = Task::five_d();
        let w = Vector6::new(0.01, 1.0, 4.0, 0.5, 2.0, 1.0);
        let w_inv = w.map(|x| 1.0 / x);
        let y = Vector6::new(0.3, -0.2, 0.1, 0.05, -0.04, 0.0);
        for q in random_joints(&m, 20, 5) {
            let j = task.jacobian(&forward(&m, &q));
            let gram = Gram::weighted(&j, 5, &w_inv);
            let inv = gram.damped(&j, 0.0).unwrap().weighted_by(Some(w_inv));
            let x = inv.apply(&y);
            assert!((j * x - y).amax() < 1e-9, "task not met: {}", (j * x - y).amax());
            let jd = nalgebra::DMatrix::from_fn(5, 6, |r, c| j[(r, c)]);
            let wd = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_fn(6, |i, _| w_inv[i]));
            let yd = nalgebra::DVector::from_fn(5, |r, _| y[r]);
            let closed = &wd * jd.transpose() * (&jd * &wd * jd.transpose()).try_inverse().unwrap() * yd;
            assert!((0..6).all(|i| (closed[i] - x[i]).abs() < 1e-9 * (1.0 + x.amax())), "{closed} vs {x}");
            let n = inv.null_space();
            assert!((j * n).amax() < 1e-9 && (n * n - n).amax() < 1e-9);
            let free = n * Vector6::new(1.0, 2.0, -1.0, 0.5, 0.3, -2.0);
            let cost = |v: &Vector6<f64>| v.component_mul(v).dot(&w);
            for t in [-1e-3, 1e-3, 0.1, -0.1] {
                assert!(cost(&(x + free * t)) > cost(&x), "t = {t}");
            }
            // Unit weights give the plain inverse.
            let plain = Gram::new(&j, 5).damped(&j, 0.0).unwrap().apply(&y);
            let ones = Gram::weighted(&j, 5, &Vector6::repeat(1.0)).damped(&j, 0.0).unwrap().weighted_by(Some(Vector6::repeat(1.0)));
            assert!((ones.apply(&y) - plain).amax() < 1e-12);
        }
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
