//! Small dense linear algebra for the solver's hot loop: the Gram matrix of the first n rows
//! of a 6-column matrix and its Cholesky factor, touching only the n×n block that is used
//! (n ≤ 6). nalgebra's generic factorisation works on the whole padded 6×6 matrix; the SNS
//! loop factors several Gram matrices per cycle, most of them 2×2 to 5×5.

// Index loops read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use nalgebra::{SMatrix, SVector};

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

#[cfg(test)]
mod tests {
    use super::*;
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
}
