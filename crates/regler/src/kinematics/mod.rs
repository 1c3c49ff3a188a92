//! Forward kinematics, geometric Jacobian and its exact derivatives (base frame, m, rad).
//!
//! All results live in fixed-size stack values; nothing here allocates.

pub mod euler;

use crate::model::{JointKind, Model, N_JOINTS};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector6};

/// Joint vector of a six-joint arm, the default (rad; [`JointsN`] for any joint count).
pub type Joints = Vector6<f64>;

/// Joint vector of an arm with `N` joints (rad; m for a prismatic joint).
pub type JointsN<const N: usize> = SVector<f64, N>;

/// Geometric Jacobian of an arm with `N` joints: rows (v, ω), one column per joint.
pub type Jacobian<const N: usize = N_JOINTS> = SMatrix<f64, 6, N>;

/// `j` with column i scaled by `s[i]` (J·diag(s)): a weighted norm over the joints.
pub fn columns_scaled<const N: usize>(j: &Jacobian<N>, s: &JointsN<N>) -> Jacobian<N> {
    let mut out = *j;
    for (c, si) in s.iter().enumerate() {
        out.column_mut(c).scale_mut(*si);
    }
    out
}

/// Where every joint, the flange and the tool are at one configuration (base frame): forward
/// kinematics without the Euler angles (for FK and Jacobians of frames, e.g. batched calls).
#[derive(Clone, Copy, Debug)]
pub struct Placements<const N: usize = N_JOINTS> {
    /// World unit axis of each joint.
    pub axis: [Vector3<f64>; N],
    /// World position of each joint origin (m); a prismatic joint's before its own travel.
    pub origin: [Vector3<f64>; N],
    /// Which joints turn (the others slide).
    pub revolute: [bool; N],
    /// Flange position (m).
    pub flange_pos: Vector3<f64>,
    /// Flange orientation.
    pub flange_rot: Matrix3<f64>,
    /// Tool (cabin point) position (m).
    pub tool_pos: Vector3<f64>,
    /// Tool orientation.
    pub tool_rot: Matrix3<f64>,
}

/// Everything forward kinematics computes at one configuration (base frame): the
/// [`Placements`] (reached through `Deref`: `f.axis`, `f.tool_pos`, …) and the tool's Euler
/// angles.
#[derive(Clone, Copy, Debug)]
pub struct Frames<const N: usize = N_JOINTS> {
    /// Joint, flange and tool placements.
    pub at: Placements<N>,
    /// Tool orientation as ZYX Euler angles (r, p, h), rad.
    pub tool_euler: Vector3<f64>,
}

impl<const N: usize> std::ops::Deref for Frames<N> {
    type Target = Placements<N>;
    fn deref(&self) -> &Placements<N> {
        &self.at
    }
}

/// Rotation by `angle` (rad) about the unit vector `a` (Rodrigues).
#[inline]
fn axis_rotation(a: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let (x, y, z) = (a.x, a.y, a.z);
    Matrix3::new(
        c + t * x * x,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        c + t * y * y,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        c + t * z * z,
    )
}

/// Placements of all joints, the flange and the tool (forward kinematics without Euler angles).
pub fn placements<const N: usize>(model: &Model<N>, q: &JointsN<N>) -> Placements<N> {
    let mut rot = Matrix3::identity();
    let mut pos = Vector3::zeros();
    let mut axis = [Vector3::zeros(); N];
    let mut origin = [Vector3::zeros(); N];
    for (i, j) in model.joints.iter().enumerate() {
        pos += rot * j.origin;
        if j.rotation != nalgebra::UnitQuaternion::identity() {
            rot *= j.rotation.to_rotation_matrix().into_inner();
        }
        let a = rot * j.axis;
        axis[i] = a;
        origin[i] = pos;
        match j.kind {
            JointKind::Revolute => rot *= axis_rotation(&j.axis, q[i]),
            // A rail: the following links slide along the axis by q (m).
            JointKind::Prismatic => pos += a * q[i],
        }
    }
    let flange_rot = rot * model.flange.rotation.to_rotation_matrix().into_inner();
    let flange_pos = pos + rot * model.flange.translation.vector;
    let tool_rot = flange_rot * model.tool.rotation.to_rotation_matrix().into_inner();
    let tool_pos = flange_pos + flange_rot * model.tool.translation.vector;
    let revolute = std::array::from_fn(|i| model.joints[i].kind == JointKind::Revolute);
    Placements { axis, origin, revolute, flange_pos, flange_rot, tool_pos, tool_rot }
}

/// Forward kinematics of all joints, the flange and the tool, with the tool's Euler angles.
pub fn forward<const N: usize>(model: &Model<N>, q: &JointsN<N>) -> Frames<N> {
    let at = placements(model, q);
    Frames { tool_euler: crate::euler::from_matrix(&at.tool_rot), at }
}

/// Geometric Jacobian of the tool point: rows (v_x, v_y, v_z, ω_x, ω_y, ω_z) in the base
/// frame, columns joints. `v = J_v q̇` (m/s), `ω = J_ω q̇` (rad/s).
pub fn geometric_jacobian<const N: usize>(f: &Frames<N>) -> Jacobian<N> {
    point_jacobian(f, &f.tool_pos)
}

/// Geometric Jacobian of a point `p` (base frame, m) fixed to the last link, e.g. the flange
/// origin: rows (v, ω) in the base frame, as Pinocchio's `LOCAL_WORLD_ALIGNED` frame Jacobian.
pub fn point_jacobian<const N: usize>(f: &Placements<N>, p: &Vector3<f64>) -> Jacobian<N> {
    let mut j = Jacobian::<N>::zeros();
    for i in 0..N {
        if f.revolute[i] {
            let v = f.axis[i].cross(&(p - f.origin[i]));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&f.axis[i]);
        } else {
            // Sliding moves every point by the axis and turns nothing.
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&f.axis[i]);
        }
    }
    j
}

/// ∂(column i of the geometric Jacobian)/∂q_k as (∂J_v, ∂J_ω), from the world axes `z`, the
/// linear columns `jv` and which joints turn.
///
/// Revolute k turns everything after it: for k < i, ∂J_v,i = z_k × J_v,i and ∂z_i = z_k × z_i
/// (zero for a prismatic i's angular part, which is zero). For k ≥ i only the tool point moves
/// (by J_v,k): ∂J_v,i = z_i × J_v,k for a revolute i, zero for a prismatic one. Prismatic k
/// moves the links after it without turning them, so only the k ≥ i case remains.
#[inline]
pub(crate) fn column_derivative(
    z: &[Vector3<f64>],
    jv: &[Vector3<f64>],
    revolute: &[bool],
    k: usize,
    i: usize,
) -> (Vector3<f64>, Vector3<f64>) {
    if k < i {
        if !revolute[k] {
            return (Vector3::zeros(), Vector3::zeros());
        }
        let dw = if revolute[i] { z[k].cross(&z[i]) } else { Vector3::zeros() };
        (z[k].cross(&jv[i]), dw)
    } else if revolute[i] {
        (z[i].cross(&jv[k]), Vector3::zeros())
    } else {
        (Vector3::zeros(), Vector3::zeros())
    }
}

/// Exact partial derivatives of the geometric Jacobian: `d[k] = ∂J/∂q_k` (`column_derivative`).
pub fn geometric_jacobian_derivatives<const N: usize>(f: &Frames<N>, j: &Jacobian<N>) -> [Jacobian<N>; N] {
    let mut d = [Jacobian::<N>::zeros(); N];
    let jv: [Vector3<f64>; N] = std::array::from_fn(|c| j.fixed_view::<3, 1>(0, c).into_owned());
    for (k, dk) in d.iter_mut().enumerate() {
        for i in 0..N {
            let (dv, dw) = column_derivative(&f.axis, &jv, &f.revolute, k, i);
            dk.fixed_view_mut::<3, 1>(0, i).copy_from(&dv);
            dk.fixed_view_mut::<3, 1>(3, i).copy_from(&dw);
        }
    }
    d
}

/// Tool position and orientation as one 6-vector (x, y, z, r, p, h): m and ZYX Euler angles
/// (rad), R = Rz(h)·Ry(p)·Rx(r), the order of KUKA's A, B, C (h = A, p = B, r = C).
pub fn tool_pose<const N: usize>(f: &Frames<N>) -> Vector6<f64> {
    let e = f.tool_euler;
    Vector6::new(f.tool_pos.x, f.tool_pos.y, f.tool_pos.z, e.x, e.y, e.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{assert_close, random_joints};

    fn deg(v: [f64; 6]) -> Joints {
        Joints::from_iterator(v.iter().map(|d| d.to_radians()))
    }

    #[test]
    fn rodrigues_matches_nalgebra() {
        let a = Vector3::new(0.3, -0.5, 0.8).normalize();
        for angle in [-2.0, -0.1, 0.0, 0.7, 3.0] {
            let r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(a), angle);
            assert_close(&axis_rotation(&a, angle), r.matrix(), 1e-14);
        }
    }

    #[test]
    fn zero_pose_by_hand() {
        let m = Model::kr500();
        let f = forward(&m, &Joints::zeros());
        // 0.5 + 1.3 + 1.025 + 0.29 forward, 1.045 + 0.055 up.
        assert_close(&f.flange_pos, &Vector3::new(3.115, 0.0, 1.1), 1e-12);
        assert_close(&f.tool_pos, &Vector3::new(3.115, 0.0, 2.084), 1e-12);
        assert_close(&f.tool_rot, &Matrix3::identity(), 1e-12);
    }

    #[test]
    fn home_pose_by_hand() {
        // Home (0, -90, 90, 0, 0, 0): upper arm vertical, forearm horizontal at 1.045+1.3+0.055.
        let m = Model::kr500();
        let f = forward(&m, &deg([0.0, -90.0, 90.0, 0.0, 0.0, 0.0]));
        assert_close(&f.origin[2], &Vector3::new(0.5, 0.0, 2.345), 1e-12);
        assert_close(&f.origin[4], &Vector3::new(1.525, 0.0, 2.4), 1e-12);
        assert_close(&f.flange_pos, &Vector3::new(1.815, 0.0, 2.4), 1e-12);
        assert_close(&f.tool_pos, &Vector3::new(1.815, 0.0, 3.384), 1e-12);
        assert_close(&f.tool_rot, &Matrix3::identity(), 1e-12);
    }

    #[test]
    fn a1_turns_clockwise_seen_from_above() {
        // KUKA A1 axis points down: +90° moves the arm from +x to -y.
        let m = Model::kr500();
        let f = forward(&m, &deg([90.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert_close(&f.flange_pos, &Vector3::new(0.0, -3.115, 1.1), 1e-12);
    }

    #[test]
    fn level_flange_when_a2_a3_a5_sum_to_zero() {
        let m = Model::kr500();
        let f = forward(&m, &deg([30.0, -70.0, 40.0, 0.0, 30.0, 0.0]));
        // Approach axis horizontal, flange z axis vertical.
        assert!((f.flange_rot[(2, 2)] - 1.0).abs() < 1e-12);
        let p = tool_pose(&f);
        assert!(p[3].abs() < 1e-12 && p[4].abs() < 1e-12);
    }

    /// Standard DH table of SPEC §1, an independent formulation of the same arm.
    fn dh_flange(q: &Joints) -> (Vector3<f64>, Matrix3<f64>) {
        use std::f64::consts::FRAC_PI_2 as H;
        let rows = [
            (0.5, -H, 1.045, -q[0]),
            (1.3, 0.0, 0.0, q[1]),
            (0.055, -H, 0.0, q[2] - H),
            (0.0, H, 1.025, -q[3]),
            (0.0, -H, 0.0, q[4]),
            (0.0, 0.0, 0.29, -q[5]),
        ];
        let mut t = nalgebra::Matrix4::<f64>::identity();
        for (a, al, d, th) in rows {
            let (st, ct) = th.sin_cos();
            let (sa, ca) = f64::sin_cos(al);
            let a_i =
                nalgebra::Matrix4::new(ct, -st * ca, st * sa, a * ct, st, ct * ca, -ct * sa, a * st, 0.0, sa, ca, d, 0.0, 0.0, 0.0, 1.0);
            t *= a_i;
        }
        (t.fixed_view::<3, 1>(0, 3).into_owned(), t.fixed_view::<3, 3>(0, 0).into_owned())
    }

    #[test]
    fn matches_dh_table_on_random_poses() {
        let m = Model::kr500();
        let (_, r0_dh) = dh_flange(&Joints::zeros());
        let r0 = forward(&m, &Joints::zeros()).flange_rot;
        // Constant frame difference between the DH end frame and ours.
        let c = r0_dh.transpose() * r0;
        for q in random_joints(&m, 200, 7) {
            let f = forward(&m, &q);
            let (p, r) = dh_flange(&q);
            assert_close(&f.flange_pos, &p, 1e-12);
            assert_close(&f.flange_rot, &(r * c), 1e-12);
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for m in crate::testutil::models_with_rails() {
            for q in random_joints(&m, 50, 11) {
                let f = forward(&m, &q);
                let j = geometric_jacobian(&f);
                let h = 1e-6;
                for k in 0..6 {
                    let (qp, qm) = crate::testutil::nudged(&q, k, h);
                    let (fp, fm) = (forward(&m, &qp), forward(&m, &qm));
                    let dv = (fp.tool_pos - fm.tool_pos) / (2.0 * h);
                    // ω from dR·Rᵀ (skew part).
                    let dr = (fp.tool_rot - fm.tool_rot) / (2.0 * h) * f.tool_rot.transpose();
                    let w = Vector3::new(dr[(2, 1)], dr[(0, 2)], dr[(1, 0)]);
                    assert_close(&j.fixed_view::<3, 1>(0, k).into_owned(), &dv, 1e-7);
                    assert_close(&j.fixed_view::<3, 1>(3, k).into_owned(), &w, 1e-7);
                }
            }
        }
    }

    #[test]
    fn a_rail_moves_the_cabin_along_its_axis_and_turns_nothing() {
        let m = &crate::testutil::models_with_rails()[1];
        for q in random_joints(m, 20, 3) {
            let mut q2 = q;
            q2[0] += 0.75;
            let (a, b) = (forward(m, &q), forward(m, &q2));
            assert_close(&(b.tool_pos - a.tool_pos), &Vector3::new(0.0, 0.75, 0.0), 1e-12);
            assert_close(&b.tool_rot, &a.tool_rot, 1e-12);
        }
    }

    #[test]
    fn jacobian_derivatives_match_finite_differences() {
        for m in crate::testutil::models_with_rails() {
            for q in random_joints(&m, 30, 13) {
                let f = forward(&m, &q);
                let d = geometric_jacobian_derivatives(&f, &geometric_jacobian(&f));
                let h = 1e-6;
                for (k, dk) in d.iter().enumerate() {
                    let (qp, qm) = crate::testutil::nudged(&q, k, h);
                    let fd = (geometric_jacobian(&forward(&m, &qp)) - geometric_jacobian(&forward(&m, &qm))) / (2.0 * h);
                    assert_close(dk, &fd, 1e-7);
                }
            }
        }
    }

    #[test]
    fn flange_matches_exact_opw_solver() {
        // rs-opw-kinematics: an independent closed-form FK/IK for the same arm (its own
        // parameterisation of the KUKA geometry). Compare flange positions on random poses and
        // check that its IK recovers a joint vector whose FK (ours) equals the pose.
        use rs_opw_kinematics::kinematic_traits::Kinematics;
        use rs_opw_kinematics::kinematics_impl::OPWKinematics;
        use rs_opw_kinematics::parameters::opw_kinematics::Parameters;
        let m = Model::kr500();
        let params = Parameters {
            a1: 0.5,
            a2: -0.055,
            b: 0.0,
            c1: 1.045,
            c2: 1.3,
            c3: 1.025,
            c4: 0.29,
            offsets: [0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0],
            sign_corrections: [-1, 1, 1, -1, 1, -1],
            dof: 6,
        };
        let opw = OPWKinematics::new(params);
        for q in random_joints(&m, 100, 17) {
            let qa = [q[0], q[1], q[2], q[3], q[4], q[5]];
            let pose = opw.forward(&qa);
            let ours = forward(&m, &q);
            let p = pose.translation;
            assert_close(&ours.flange_pos, &Vector3::new(p.x, p.y, p.z), 1e-9);
            let sols = opw.inverse(&pose);
            assert!(!sols.is_empty());
            for s in sols {
                let qs = Joints::from_column_slice(&s);
                let fs = forward(&m, &qs);
                assert_close(&fs.flange_pos, &ours.flange_pos, 1e-7);
                assert_close(&fs.flange_rot, &ours.flange_rot, 1e-7);
            }
        }
    }
}
