//! Helpers shared by the unit tests.

use crate::model::Model;
use nalgebra::{Matrix, Vector6};

/// Deterministic random joint vectors inside the model's ranges (unlimited joints: ±π).
pub fn random_joints(model: &Model, n: usize, seed: u64) -> Vec<Vector6<f64>> {
    let mut rng = crate::rng::XorShift::new(seed);
    let mut next = move || rng.next_f64();
    (0..n)
        .map(|_| {
            Vector6::from_fn(|i, _| {
                let (lo, hi) = model.joints[i].objective_range().unwrap_or((-std::f64::consts::PI, std::f64::consts::PI));
                lo + (hi - lo) * next()
            })
        })
        .collect()
}

/// Assert two matrices agree entry-wise within `tol`.
pub fn assert_close<R: nalgebra::Dim, C: nalgebra::Dim, S1, S2>(a: &Matrix<f64, R, C, S1>, b: &Matrix<f64, R, C, S2>, tol: f64)
where
    S1: nalgebra::RawStorage<f64, R, C>,
    S2: nalgebra::RawStorage<f64, R, C>,
{
    assert_eq!(a.shape(), b.shape());
    for r in 0..a.nrows() {
        for c in 0..a.ncols() {
            let (x, y) = (a[(r, c)], b[(r, c)]);
            assert!((x - y).abs() <= tol, "entry ({r},{c}): {x} vs {y} (tol {tol})");
        }
    }
}
