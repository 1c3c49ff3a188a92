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

/// The KR 500 and two arms with a prismatic joint made from it: a linear rail along y
/// (±5 m) in place of A1, and a telescopic joint along x in place of A4 (±0.4 m), so that the
/// kinematics and derivative tests cover sliding joints first and in the middle of a chain.
pub fn models_with_rails() -> Vec<Model> {
    use crate::model::JointKind;
    let kr = Model::kr500();
    let mut rail = kr.clone();
    rail.name = "KR 500 on a rail (test)".into();
    rail.joints[0] = crate::model::Joint {
        name: "rail".into(),
        kind: JointKind::Prismatic,
        axis: nalgebra::Vector3::y(),
        range: Some((-5.0, 5.0)),
        centre: 0.0,
        max_velocity: 2.0,
        max_acceleration: 2.0,
        ..kr.joints[0].clone()
    };
    let mut tele = kr.clone();
    tele.name = "KR 500 with a telescopic forearm (test)".into();
    tele.joints[3] = crate::model::Joint {
        name: "tele".into(),
        kind: JointKind::Prismatic,
        axis: nalgebra::Vector3::x(),
        range: Some((-0.4, 0.4)),
        centre: 0.0,
        in_objectives: true,
        ..kr.joints[3].clone()
    };
    vec![kr, rail, tele]
}

/// `q` with joint `k` moved by +h and by −h (for central differences).
pub fn nudged(q: &Vector6<f64>, k: usize, h: f64) -> (Vector6<f64>, Vector6<f64>) {
    let (mut qp, mut qm) = (*q, *q);
    qp[k] += h;
    qm[k] -= h;
    (qp, qm)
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
