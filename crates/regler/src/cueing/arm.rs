//! What the person in the cabin feels of the arm's joint motion: the cabin's specific force
//! and angular velocity, in the cabin frame, from the joints' positions, velocities and
//! accelerations, through the exact geometric Jacobian and its derivative. This is the output
//! model of cueing on the arm's own joints, and it agrees with what the score takes from the
//! cabin's poses ([`super::score::cabin_motion`]).
//!
//! The cabin point's acceleration is a = J_v q̈ + J̇_v q̇ with J̇ = Σ_k (∂J/∂q_k) q̇_k
//! ([`crate::kinematics::geometric_jacobian_derivatives`]); the specific force is
//! f = Rᵀ (a + g ẑ) (the base's z up, (0, 0, g) at rest), the angular velocity ω = Rᵀ J_ω q̇,
//! R the cabin's orientation. Allocation-free.

use super::G;
use crate::kinematics::{forward, geometric_jacobian, geometric_jacobian_derivatives, Jacobian, JointsN};
use crate::model::Model;
use nalgebra::Vector3;

/// The cabin's specific force (m/s²) and angular velocity (rad/s), both in the cabin frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Felt {
    /// Specific force (m/s²; (0, 0, g) for a level cabin at rest).
    pub f: Vector3<f64>,
    /// Angular velocity (rad/s).
    pub omega: Vector3<f64>,
}

/// What the cabin does at joints `q` moving at `qd` and accelerating at `qdd`.
pub fn felt<const N: usize>(model: &Model<N>, q: &JointsN<N>, qd: &JointsN<N>, qdd: &JointsN<N>) -> Felt {
    let fr = forward(model, q);
    let j = geometric_jacobian(&fr);
    let d = geometric_jacobian_derivatives(&fr, &j);
    let mut jdot = Jacobian::<N>::zeros();
    for (k, dk) in d.iter().enumerate() {
        jdot += dk * qd[k];
    }
    let v_rows = |m: &Jacobian<N>, x: &JointsN<N>| -> Vector3<f64> { m.fixed_rows::<3>(0) * x };
    let a = v_rows(&j, qdd) + v_rows(&jdot, qd);
    let w = j.fixed_rows::<3>(3) * qd;
    let rt = fr.tool_rot.transpose();
    Felt { f: rt * (a + Vector3::new(0.0, 0.0, G)), omega: rt * w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cueing::score::cabin_motion;
    use crate::kinematics::tool_pose;
    use crate::testutil::{models_with_rails, random_joints};
    use nalgebra::{Matrix3, Vector6};

    /// q(t) = q0 + q̇ t + q̈ t²/2: joints, velocities and accelerations at random (fixed seed),
    /// the velocities within ±1 and the accelerations within ±2 (rad or m per s, s²).
    fn motions(model: &Model, n: usize, seed: u64) -> Vec<(Vector6<f64>, Vector6<f64>, Vector6<f64>)> {
        let qs = random_joints(model, n, seed);
        let mut rng = crate::rng::XorShift::new(seed ^ 0x9e37);
        let mut r = move |s: f64| s * (2.0 * rng.next_f64() - 1.0);
        qs.into_iter().map(|q| (q, Vector6::from_fn(|_, _| r(1.0)), Vector6::from_fn(|_, _| r(2.0)))).collect()
    }

    #[test]
    fn the_felt_motion_is_the_finite_difference_of_the_cabins_path() {
        // Independent of the Jacobian: second differences of the cabin point, and Rᵀ Ṙ from the
        // orientation at ±h, along the joint path.
        let h = 1e-4;
        for m in models_with_rails() {
            for (q, qd, qdd) in motions(&m, 40, 7) {
                let at = |t: f64| forward(&m, &(q + qd * t + qdd * (0.5 * t * t)));
                let (fm, f0, fp) = (at(-h), at(0.0), at(h));
                let a = (fp.tool_pos - 2.0 * f0.tool_pos + fm.tool_pos) / (h * h);
                let rt = f0.tool_rot.transpose();
                let s: Matrix3<f64> = rt * (fp.tool_rot - fm.tool_rot) / (2.0 * h);
                let w = Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)]);
                let got = felt(&m, &q, &qd, &qdd);
                let want_f = rt * (a + Vector3::new(0.0, 0.0, G));
                assert!((got.f - want_f).norm() < 1e-3 * (1.0 + want_f.norm()), "{}: f {} vs {}", m.name, got.f, want_f);
                assert!((got.omega - w).norm() < 1e-6 * (1.0 + w.norm()), "{}: ω {} vs {}", m.name, got.omega, w);
            }
        }
    }

    #[test]
    fn the_felt_motion_is_what_the_score_takes_from_the_cabins_poses() {
        // The score reads the cabin's poses (x, y, z, r, p, h) every dt; along a joint path the
        // two must agree, frame and sign.
        let (m, dt) = (Model::kr500(), 1e-3);
        for (q, qd, qdd) in motions(&m, 20, 11) {
            let poses: Vec<Vector6<f64>> =
                (-1..=1).map(|k| tool_pose(&forward(&m, &(q + qd * (k as f64 * dt) + qdd * (0.5 * (k as f64 * dt).powi(2)))))).collect();
            let c = cabin_motion(&poses, dt);
            let got = felt(&m, &q, &qd, &qdd);
            for i in 0..3 {
                assert!((c.f[1][i] - got.f[i]).abs() < 1e-3 * (1.0 + got.f.norm()), "f[{i}]: score {} vs {}", c.f[1][i], got.f[i]);
                assert!(
                    (c.omega[1][i] - got.omega[i]).abs() < 1e-5 * (1.0 + got.omega.norm()),
                    "ω[{i}]: score {} vs {}",
                    c.omega[1][i],
                    got.omega[i]
                );
            }
        }
    }

    #[test]
    fn a_cabin_at_rest_feels_gravity_in_its_own_frame() {
        let m = Model::kr500();
        let z = Vector6::zeros();
        for q in random_joints(&m, 10, 3) {
            let got = felt(&m, &q, &z, &z);
            let want = forward(&m, &q).tool_rot.transpose() * Vector3::new(0.0, 0.0, G);
            assert!((got.f - want).norm() < 1e-12 && got.omega.norm() < 1e-15);
            assert!((got.f.norm() - G).abs() < 1e-12);
        }
    }
}
