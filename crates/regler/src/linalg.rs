//! The dense linear algebra of the core, in one place:
//! - [`Gram`]: a task Jacobian's Gram matrix J·Jᵀ padded to 6×6, its determinant and
//!   adjugate (the objectives' D and ∇D), and [`DampedInverse`], the damped least-squares
//!   inverse behind the paper solver's step, the start-configuration IK and the start-pose
//!   search;
//! - `gram_factor`: the SNS solver's Cholesky of any R×N matrix's first rows, with its rank;
//! - [`Cholesky`] on [`Rows`]: the SNS loop's kernel, touching only the n×n block that is used
//!   (n ≤ 6; nalgebra's generic factorisation works on the whole padded matrix, and the loop
//!   factors several Gram matrices per cycle, most of them 2×2 to 5×5).
//!
//! Tolerances, each with its one role (relative to the largest used diagonal entry):
//! [`CHOLESKY_PIVOT_RATIO`] (1e-6) chooses how [`Gram`] computes det and the adjugate
//! (through the factor, or exactly from cofactors near a singularity); [`RANK_TOL`] (1e-10)
//! decides that rows are dependent (in `gram_factor` and in the SNS loop's pivot tests on
//! [`Cholesky`]); [`RANK_DEFICIENT_REG`] (1e-9) regularises a rank-deficient factor into a
//! least-squares one.

// Index loops read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::kinematics::{Jacobian, JointsN};
use nalgebra::{Cholesky as NalgebraCholesky, Const, Matrix6, SMatrix, SVector, U6};

/// Rows of a matrix with N columns (the joints), the first `n` used (n ≤ N).
pub type Rows<const N: usize = 6> = [[f64; N]; N];

/// The first `n` rows of `a` (n ≤ R, N).
pub fn rows_of<const R: usize, const N: usize>(a: &SMatrix<f64, R, N>, n: usize) -> Rows<N> {
    let mut r = [[0.0; N]; N];
    for (i, row) in r.iter_mut().enumerate().take(n) {
        for (c, x) in row.iter_mut().enumerate() {
            *x = a[(i, c)];
        }
    }
    r
}

/// Gram matrix G = A·Aᵀ of the first `n` rows (lower triangle and diagonal filled).
pub fn gram<const N: usize>(a: &Rows<N>, n: usize) -> Rows<N> {
    let n = n.min(N);
    let mut g = [[0.0; N]; N];
    for r in 0..n {
        for c in 0..=r {
            g[r][c] = (0..N).map(|k| a[r][k] * a[c][k]).sum();
        }
    }
    g
}

/// Lower Cholesky factor L of the leading n×n block of a symmetric matrix (L·Lᵀ = G).
#[derive(Clone, Copy, Debug)]
pub struct Cholesky<const N: usize = 6> {
    /// Lower triangle of L (first `n` rows).
    pub l: Rows<N>,
    /// Size of the factored block.
    pub n: usize,
}

impl<const N: usize> Cholesky<N> {
    /// Factor G + diag(0, …, 0, `add`, …, `add`) (the shift on the rows from `shift_from`);
    /// None if a pivot is not positive (G is not positive definite) or not finite. Only the
    /// lower triangle of `g` is read.
    pub fn new(g: &Rows<N>, n: usize, shift_from: usize, add: f64) -> Option<Cholesky<N>> {
        let mut ch = Cholesky { l: [[0.0; N]; N], n: 0 };
        ch.factor(g, n, shift_from, add).then_some(ch)
    }

    /// [`Cholesky::new`] in place; false (and `self` unusable) if G is not positive definite.
    pub fn factor(&mut self, g: &Rows<N>, n: usize, shift_from: usize, add: f64) -> bool {
        let n = n.min(N);
        self.n = n;
        let l = &mut self.l;
        for r in 0..n {
            for c in 0..r {
                let mut s = g[r][c];
                for k in 0..c {
                    s -= l[r][k] * l[c][k];
                }
                l[r][c] = s / l[c][c];
            }
            let mut s = g[r][r] + if r >= shift_from { add } else { 0.0 };
            for k in 0..r {
                s -= l[r][k] * l[r][k];
            }
            if !(s > 0.0 && s.is_finite()) {
                return false;
            }
            l[r][r] = s.sqrt();
        }
        true
    }

    /// Squared pivot of row `r` (the Schur complement's diagonal entry there).
    pub fn pivot2(&self, r: usize) -> f64 {
        self.l[r][r] * self.l[r][r]
    }

    /// (G⁻¹·y, G⁻¹·z) in one pass.
    pub fn solve2(&self, y: &SVector<f64, N>, z: &SVector<f64, N>) -> (SVector<f64, N>, SVector<f64, N>) {
        let n = self.n.min(N);
        let l = &self.l;
        let mut x = [[0.0; 2]; N];
        for r in 0..n {
            let (mut s, mut t) = (y[r], z[r]);
            for k in 0..r {
                s -= l[r][k] * x[k][0];
                t -= l[r][k] * x[k][1];
            }
            x[r] = [s / l[r][r], t / l[r][r]];
        }
        for r in (0..n).rev() {
            let [mut s, mut t] = x[r];
            for k in r + 1..n {
                s -= l[k][r] * x[k][0];
                t -= l[k][r] * x[k][1];
            }
            x[r] = [s / l[r][r], t / l[r][r]];
        }
        (SVector::<f64, N>::from_fn(|r, _| x[r][0]), SVector::<f64, N>::from_fn(|r, _| x[r][1]))
    }

    /// x = G⁻¹·y on the first `n` entries (the others zero).
    pub fn solve(&self, y: &SVector<f64, N>) -> SVector<f64, N> {
        let n = self.n.min(N);
        let mut x = [0.0; N];
        for r in 0..n {
            let mut s = y[r];
            for (k, xk) in x.iter().enumerate().take(r) {
                s -= self.l[r][k] * xk;
            }
            x[r] = s / self.l[r][r];
        }
        for r in (0..n).rev() {
            let mut s = x[r];
            for k in r + 1..n {
                s -= self.l[k][r] * x[k];
            }
            x[r] = s / self.l[r][r];
        }
        SVector::<f64, N>::from_column_slice(&x)
    }

    /// Lower bound of the smallest eigenvalue of L_bb·L_bbᵀ for the diagonal block
    /// b = r0..r0+m: det / (tr/(m−1))^(m−1) (the eigenvalues' product over the largest the
    /// other m−1 can be), exact for m = 1; +∞ for m = 0.
    pub fn block_min_eigenvalue_bound(&self, r0: usize, m: usize) -> f64 {
        if m == 0 {
            return f64::INFINITY;
        }
        let (mut det, mut tr) = (1.0, 0.0);
        for r in r0..(r0 + m).min(N) {
            det *= self.pivot2(r);
            for c in r0..=r {
                tr += self.l[r][c] * self.l[r][c];
            }
        }
        min_eigenvalue_bound(det, tr, m)
    }

    /// Smallest eigenvalue of L_bb·L_bbᵀ for the diagonal block b = r0..r0+m of the factor:
    /// the Gram matrix of block b's rows projected into the null space of the rows before it.
    pub fn block_min_eigenvalue(&self, r0: usize, m: usize) -> f64 {
        let m = m.min(N.saturating_sub(r0));
        let mut s = [[0.0; N]; N];
        for r in 0..m {
            for c in 0..=r {
                s[r][c] = (0..=c).map(|k| self.l[r0 + r][r0 + k] * self.l[r0 + c][r0 + k]).sum();
            }
        }
        min_eigenvalue(&s, m)
    }
}

/// Lower bound of the smallest eigenvalue of a positive semi-definite m×m matrix from its
/// determinant and trace: det / (tr/(m−1))^(m−1) (the product of the eigenvalues over the
/// largest the other m−1 can be), the trace itself for m = 1, +∞ for m = 0.
pub fn min_eigenvalue_bound(det: f64, tr: f64, m: usize) -> f64 {
    match m {
        0 => f64::INFINITY,
        1 => tr,
        _ => det / (tr / (m - 1) as f64).powi(m as i32 - 1),
    }
}

/// Smallest eigenvalue of the symmetric leading m×m block of `s` (lower triangle read), by
/// cyclic Jacobi rotations until the off-diagonal part is below 10⁻¹⁴ of the matrix (at most
/// 30 sweeps; a 6×6 block needs fewer than 10). +∞ for m = 0.
pub fn min_eigenvalue<const N: usize>(s: &Rows<N>, m: usize) -> f64 {
    let m = m.min(N);
    if m == 0 {
        return f64::INFINITY;
    }
    let mut a = [[0.0; N]; N];
    for r in 0..m {
        for c in 0..=r {
            a[r][c] = s[r][c];
            a[c][r] = s[r][c];
        }
    }
    let total: f64 = (0..m).flat_map(|r| (0..m).map(move |c| (r, c))).map(|(r, c)| a[r][c] * a[r][c]).sum();
    for _ in 0..30 {
        let off: f64 = (0..m).flat_map(|r| (0..r).map(move |c| (r, c))).map(|(r, c)| a[r][c] * a[r][c]).sum();
        if off <= 1e-28 * total || !off.is_finite() {
            break;
        }
        for p in 0..m {
            for q in p + 1..m {
                if a[p][q] == 0.0 {
                    continue;
                }
                // Rotation that zeroes a[p][q] (Golub & Van Loan, Alg. 8.5.1).
                let tau = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
                let t = if tau == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let sn = t * c;
                for k in 0..m {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - sn * akq;
                    a[k][q] = sn * akp + c * akq;
                }
                for k in 0..m {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - sn * aqk;
                    a[q][k] = sn * apk + c * aqk;
                }
            }
        }
    }
    (0..m).map(|r| a[r][r]).fold(f64::INFINITY, f64::min)
}

/// Aᵀ·u for the first `n` rows of `a`.
pub fn transpose_times<const N: usize>(a: &Rows<N>, n: usize, u: &SVector<f64, N>) -> SVector<f64, N> {
    let n = n.min(N);
    let mut x = SVector::<f64, N>::zeros();
    for r in 0..n {
        for c in 0..N {
            x[c] += a[r][c] * u[r];
        }
    }
    x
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
pub const CHOLESKY_PIVOT_RATIO: f64 = 1e-6;

/// The Gram matrix A = J·Jᵀ of a task Jacobian (first m rows), padded with the identity on
/// the unused rows so that one 6×6 Cholesky serves every task size, with its factor.
#[derive(Clone, Copy, Debug)]
pub struct Gram {
    /// Padded J·Jᵀ.
    pub a: Matrix6<f64>,
    /// Cholesky factor of `a`, if it is positive definite.
    pub chol: Option<NalgebraCholesky<f64, U6>>,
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
    /// joint, [`crate::Model::inverse_step_weights`]) of the first m rows of `j`.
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
    ch: NalgebraCholesky<f64, U6>,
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

/// Relative pivot (squared) below which a Gram matrix counts as rank deficient.
pub const RANK_TOL: f64 = 1e-10;

/// Regularisation (relative to the largest diagonal entry) used where a Gram matrix is rank
/// deficient: the inverse is then a least-squares one, accurate to about 1e-8.
pub const RANK_DEFICIENT_REG: f64 = 1e-9;

/// Cholesky of the first `n` rows' Gram matrix G = A·Aᵀ (identity on the other rows) plus
/// `reg` on the used diagonal; returns the factor, whether the rows are of full rank, and
/// det(G) without `reg`. A rank-deficient G is regularised by [`RANK_DEFICIENT_REG`].
pub(crate) fn gram_factor<const R: usize, const N: usize>(
    a: &SMatrix<f64, R, N>,
    n: usize,
    reg: f64,
) -> Option<(nalgebra::Cholesky<f64, Const<R>>, bool, f64)> {
    let mut g = a * a.transpose();
    let mut scale: f64 = 0.0;
    for r in 0..R {
        if r < n {
            scale = scale.max(g[(r, r)]);
        } else {
            g[(r, r)] = 1.0;
        }
    }
    let with = |eps: f64| {
        let mut h = g;
        for r in 0..n {
            h[(r, r)] += eps;
        }
        h.cholesky()
    };
    let ch = match with(reg) {
        Some(ch) => ch,
        None => return Some((with(RANK_DEFICIENT_REG * (1.0 + scale))?, false, 0.0)),
    };
    let l = ch.l_dirty();
    let mut det = 1.0;
    let mut full = true;
    for r in 0..n {
        let p = l[(r, r)] * l[(r, r)];
        det *= p;
        if p < RANK_TOL * (1.0 + scale) + reg {
            full = false;
        }
    }
    if full || reg >= RANK_DEFICIENT_REG * (1.0 + scale) {
        return Some((ch, full, det));
    }
    Some((with(RANK_DEFICIENT_REG * (1.0 + scale))?, false, det))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::forward;
    use crate::task::Task;
    use crate::testutil::random_joints;
    use crate::Model;
    use nalgebra::{Matrix6, Vector6};

    const N: usize = 6;
    use crate::rng::XorShift;

    fn random(rng: &mut XorShift) -> Matrix6<f64> {
        Matrix6::from_fn(|_, _| 2.0 * rng.next_f64() - 1.0)
    }

    #[test]
    fn factor_and_solve_agree_with_nalgebra() {
        let mut rng = XorShift::new(5);
        for n in 1..=N {
            for _ in 0..200 {
                let a = random(&mut rng);
                let y = Vector6::from_fn(|r, _| if r < n { rng.next_f64() - 0.5 } else { 0.0 });
                let rows = rows_of(&a, n);
                let ch = Cholesky::new(&gram(&rows, n), n, 0, 0.0).expect("random rows are independent");
                let x = ch.solve(&y);
                let (x2, minus) = ch.solve2(&y, &-y);
                assert!((x2 - x).amax() == 0.0 && (minus + x).amax() == 0.0);
                // Reference: the padded Gram matrix (identity outside the block) through nalgebra.
                let mut g = a * a.transpose();
                for r in 0..N {
                    for c in 0..N {
                        if (r >= n || c >= n) && r != c {
                            g[(r, c)] = 0.0;
                        } else if r >= n {
                            g[(r, r)] = 1.0;
                        }
                    }
                }
                let reference = g.cholesky().unwrap().solve(&y);
                assert!((x - reference).amax() < 1e-8 * (1.0 + reference.amax()), "n = {n}");
                // G·x = y on the block.
                let gx = g * x;
                assert!((gx - y).amax() < 1e-9 * (1.0 + reference.amax()));
            }
        }
    }

    #[test]
    fn shift_adds_to_the_diagonal_from_its_row() {
        let mut rng = XorShift::new(9);
        let a = random(&mut rng);
        let rows = rows_of(&a, 4);
        let g = gram(&rows, 4);
        let shifted = Cholesky::new(&g, 4, 2, 0.5).unwrap();
        let mut h = g;
        h[2][2] += 0.5;
        h[3][3] += 0.5;
        let direct = Cholesky::new(&h, 4, 0, 0.0).unwrap();
        for r in 0..4 {
            for c in 0..=r {
                assert!((shifted.l[r][c] - direct.l[r][c]).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn dependent_rows_are_refused() {
        let mut a = Matrix6::zeros();
        a.set_row(0, &nalgebra::RowVector6::new(1.0, 2.0, 0.0, 0.0, 0.0, 0.0));
        a.set_row(1, &nalgebra::RowVector6::new(2.0, 4.0, 0.0, 0.0, 0.0, 0.0));
        let rows = rows_of(&a, 2);
        let g = gram(&rows, 2);
        // Exactly dependent: the second pivot is 0.
        assert!(Cholesky::new(&g, 2, 0, 0.0).is_none());
        assert!(Cholesky::new(&g, 2, 1, 1e-6).is_some());
    }

    #[test]
    fn block_eigenvalue_is_the_projected_rows_smallest_singular_value_squared() {
        // Rows 0..2 then block rows 2..5: compare with the SVD of the projected block.
        let mut rng = XorShift::new(13);
        for _ in 0..100 {
            let a = random(&mut rng);
            let rows = rows_of(&a, 5);
            let ch = Cholesky::new(&gram(&rows, 5), 5, 0, 0.0).unwrap();
            let h = a.fixed_rows::<2>(0).into_owned();
            let proj = Matrix6::identity() - h.transpose() * (h * h.transpose()).try_inverse().unwrap() * h;
            let x = a.fixed_rows::<3>(2) * proj;
            let sv = x.svd(false, false).singular_values;
            let smin = sv.iter().cloned().fold(f64::INFINITY, f64::min);
            let est = ch.block_min_eigenvalue(2, 3);
            assert!(ch.block_min_eigenvalue_bound(2, 3) <= smin * smin * (1.0 + 1e-9));
            assert!((est - smin * smin).abs() < 1e-10 * (1.0 + smin * smin), "{est} vs {}", smin * smin);
        }
    }

    #[test]
    fn jacobi_gives_the_smallest_eigenvalue_of_random_symmetric_matrices() {
        let mut rng = XorShift::new(31);
        for m in 1..=N {
            for _ in 0..200 {
                let a = random(&mut rng);
                let sym = a + a.transpose();
                let reference = sym.fixed_view::<6, 6>(0, 0).into_owned();
                let block = reference.view((0, 0), (m, m)).into_owned();
                let ev = block.symmetric_eigenvalues();
                let expected = ev.iter().cloned().fold(f64::INFINITY, f64::min);
                let got = min_eigenvalue(&rows_of(&sym, m), m);
                assert!((got - expected).abs() < 1e-10, "m = {m}: {got} vs {expected}");
            }
        }
        // Already diagonal, and a repeated eigenvalue.
        let mut d = [[0.0; N]; N];
        d[0][0] = 3.0;
        d[1][1] = 3.0;
        d[2][2] = 3.0;
        assert_eq!(min_eigenvalue(&d, 3), 3.0);
    }

    #[test]
    fn transpose_times_is_the_matrix_product() {
        let mut rng = XorShift::new(3);
        let a = random(&mut rng);
        let u = Vector6::new(1.0, -2.0, 0.5, 0.0, 0.0, 0.0);
        let x = transpose_times(&rows_of(&a, 3), 3, &u);
        assert!((x - a.transpose() * u).amax() < 1e-14);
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
}
