//! ZYX Euler angles φ = (r, p, h), R = Rz(h)·Ry(p)·Rx(r) (KUKA A = h, B = p, C = r), rad.
//!
//! The angular velocity is ω = T(φ)·φ̇; its inverse E(φ) = T(φ)⁻¹ is singular at p = ±90°
//! (gimbal lock). [`rate_map`] keeps E finite there by bounding |cos p| from below by
//! [`MIN_COS_PITCH`]; the analytic Jacobian then has large but finite entries, which the
//! damped least-squares inverse handles.

use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;

/// Smallest |cos p| used in E(φ) (p within about 0.06° of ±90° is treated as that distance).
pub const MIN_COS_PITCH: f64 = 1e-3;

/// Euler angles (r, p, h) of a rotation matrix; r, h in (−π, π], p in [−π/2, π/2].
pub fn from_matrix(r: &Matrix3<f64>) -> Vector3<f64> {
    let p = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    let head = r[(1, 0)].atan2(r[(0, 0)]);
    if r[(2, 1)].abs() < 1e-14 && r[(2, 2)].abs() < 1e-14 {
        // Gimbal lock: only h ± r is defined; put it all into h.
        let h = (-r[(0, 1)]).atan2(r[(1, 1)]);
        return Vector3::new(0.0, p, h);
    }
    Vector3::new(roll, p, head)
}

/// Rotation matrix of Euler angles (r, p, h).
pub fn to_matrix(e: &Vector3<f64>) -> Matrix3<f64> {
    nalgebra::Rotation3::from_euler_angles(e.x, e.y, e.z).into_inner()
}

/// Wrap an angle to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

fn safe_cos(p: f64) -> f64 {
    let c = p.cos();
    if c.abs() < MIN_COS_PITCH {
        MIN_COS_PITCH.copysign(c)
    } else {
        c
    }
}

/// E(φ) = T(φ)⁻¹: Euler-angle rates from angular velocity, φ̇ = E·ω, and its partial
/// derivatives ∂E/∂p and ∂E/∂h (E does not depend on r).
pub fn rate_map(e: &Vector3<f64>) -> (Matrix3<f64>, Matrix3<f64>, Matrix3<f64>) {
    let (sh, ch) = e.z.sin_cos();
    let sp = e.y.sin();
    let cp = safe_cos(e.y);
    let tp = sp / cp;
    let m = Matrix3::new(ch / cp, sh / cp, 0.0, -sh, ch, 0.0, ch * tp, sh * tp, 1.0);
    let c2 = cp * cp;
    let dp = Matrix3::new(ch * sp / c2, sh * sp / c2, 0.0, 0.0, 0.0, 0.0, ch / c2, sh / c2, 0.0);
    let dh = Matrix3::new(-sh / cp, ch / cp, 0.0, -ch, -sh, 0.0, -sh * tp, ch * tp, 0.0);
    (m, dp, dh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::assert_close;

    #[test]
    fn round_trip_and_wrap() {
        let mut s = 1u64;
        for _ in 0..500 {
            let mut r = || {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64
            };
            let e = Vector3::new((r() - 0.5) * 6.2, (r() - 0.5) * 3.1, (r() - 0.5) * 6.2);
            assert_close(&from_matrix(&to_matrix(&e)), &e, 1e-9);
        }
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap(-PI) - PI).abs() < 1e-12);
        assert!((wrap(0.1 - 2.0 * PI) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn matches_kuka_abc_by_hand() {
        // 90° about z: x -> y.
        let r = to_matrix(&Vector3::new(0.0, 0.0, PI / 2.0));
        assert_close(&(r * Vector3::x()), &Vector3::y(), 1e-12);
        // R = Rz(h) Ry(p) Rx(r): apply roll first.
        let e = Vector3::new(0.3, -0.2, 0.7);
        let by_hand = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.7)
            * nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), -0.2)
            * nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 0.3);
        assert_close(&to_matrix(&e), by_hand.matrix(), 1e-12);
    }

    #[test]
    fn rate_map_inverts_angular_velocity_map() {
        // ω = T φ̇ with T columns Rz(h)Ry(p)x, Rz(h)y, z; check E·T = I and ∂E by differences.
        let e = Vector3::new(0.4, 0.5, -1.1);
        let (m, dp, dh) = rate_map(&e);
        let (sh, ch) = e.z.sin_cos();
        let (sp, cp) = e.y.sin_cos();
        let t = Matrix3::new(ch * cp, -sh, 0.0, sh * cp, ch, 0.0, -sp, 0.0, 1.0);
        assert_close(&(m * t), &Matrix3::identity(), 1e-12);
        let h = 1e-6;
        let fd = |d: Vector3<f64>| (rate_map(&(e + d)).0 - rate_map(&(e - d)).0) / (2.0 * h);
        assert_close(&dp, &fd(Vector3::new(0.0, h, 0.0)), 1e-7);
        assert_close(&dh, &fd(Vector3::new(0.0, 0.0, h)), 1e-7);
        assert_close(&Matrix3::zeros(), &fd(Vector3::new(h, 0.0, 0.0)), 1e-7);
    }

    #[test]
    fn rate_map_stays_finite_at_gimbal_lock() {
        for p in [PI / 2.0, -PI / 2.0, PI / 2.0 - 1e-9] {
            let (m, dp, dh) = rate_map(&Vector3::new(0.1, p, 0.2));
            assert!(m.iter().chain(dp.iter()).chain(dh.iter()).all(|x| x.is_finite()));
        }
        let e = from_matrix(&to_matrix(&Vector3::new(0.3, PI / 2.0, 0.2)));
        assert!(e.iter().all(|x| x.is_finite()));
        assert!((e.y - PI / 2.0).abs() < 1e-6);
    }
}
