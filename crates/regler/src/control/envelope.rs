//! The cabin envelope applied to the desired pose before the controller solves for it.
//!
//! Two steps, each flagged when it changes the command:
//! 1. [`clamp`]: roll and pitch into ±max, the cabin point into the box (base frame, m, rad).
//! 2. [`Reference`]: the optional speed and acceleration limits per pose component. A desired
//!    motion that stays within them passes unchanged (pose and rate); a jump becomes a motion
//!    that accelerates, cruises and brakes within them toward the (moving) desired pose.

use crate::euler::wrap;
use crate::kinematics::{self, JointsN};
use crate::limits::braking_speed;
use crate::limits::JointLimits;
use crate::model::{CabinEnvelope, Model};
use nalgebra::Vector6;

bitflags::bitflags! {
    /// What the envelope changed in one cycle's desired pose.
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
    pub struct EnvelopeFlags: u8 {
        /// Roll or pitch clamped to the envelope.
        const ORIENTATION = 1;
        /// Cabin point clamped into the box.
        const POSITION = 2;
        /// Speed or acceleration limit shaped the desired motion.
        const RATE = 4;
    }
}

/// Clamp a desired pose into the envelope; returns the pose and the flags.
pub fn clamp(env: &CabinEnvelope, x: &Vector6<f64>) -> (Vector6<f64>, EnvelopeFlags) {
    let mut out = *x;
    let mut f = EnvelopeFlags::empty();
    for (i, lim) in [(3, env.max_roll), (4, env.max_pitch)] {
        let a = wrap(x[i]);
        if a.abs() > lim {
            f |= EnvelopeFlags::ORIENTATION;
            out[i] = a.clamp(-lim, lim);
        }
    }
    if let Some((lo, hi)) = env.position_box {
        for i in 0..3 {
            if x[i] < lo[i] || x[i] > hi[i] {
                f |= EnvelopeFlags::POSITION;
                out[i] = x[i].clamp(lo[i], hi[i]);
            }
        }
    }
    (out, f)
}

/// Rate limiter state: the shaped desired pose and its rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference {
    x: Vector6<f64>,
    v: Vector6<f64>,
    /// Per component: the reference equalled the desired pose last cycle.
    synced: [bool; 6],
}

impl Reference {
    /// At rest at `x`.
    pub fn at_rest(x: Vector6<f64>) -> Reference {
        Reference { x, v: Vector6::zeros(), synced: [false; 6] }
    }

    /// The current shaped pose.
    pub fn pose(&self) -> Vector6<f64> {
        self.x
    }

    /// Its numbers (pose, rate, synced as 0/1): 18, for a controller's checkpoint.
    pub(crate) fn numbers(&self) -> impl Iterator<Item = f64> + '_ {
        self.x.iter().chain(self.v.iter()).copied().chain(self.synced.iter().map(|&b| b as u8 as f64))
    }

    /// From [`Reference::numbers`]; None unless 18 finite numbers with 0/1 flags.
    pub(crate) fn from_numbers(n: &[f64]) -> Option<Reference> {
        if n.len() != 18 || !n.iter().all(|x| x.is_finite()) || !n[12..].iter().all(|&b| b == 0.0 || b == 1.0) {
            return None;
        }
        Some(Reference {
            x: Vector6::from_column_slice(&n[..6]),
            v: Vector6::from_column_slice(&n[6..12]),
            synced: std::array::from_fn(|i| n[12 + i] == 1.0),
        })
    }

    /// One cycle toward the desired pose `xd` with rate `vd` for the components in `mask`
    /// (bit c for pose component c; the others follow `xd` unchanged). Returns the shaped pose,
    /// its rate and whether a limit shaped it.
    pub fn step(
        &mut self,
        env: &CabinEnvelope,
        xd: &Vector6<f64>,
        vd: &Vector6<f64>,
        ts: f64,
        mask: u8,
    ) -> (Vector6<f64>, Vector6<f64>, bool) {
        let mut limited = false;
        let mut x_out = *xd;
        let mut v_out = *vd;
        for i in 0..6 {
            let (vmax, amax) =
                if i < 3 { (env.max_speed, env.max_acceleration) } else { (env.max_angular_speed, env.max_angular_acceleration) };
            let (vmax, amax) = (vmax.unwrap_or(f64::INFINITY), amax.unwrap_or(f64::INFINITY));
            if mask & (1 << i) == 0 || (vmax.is_infinite() && amax.is_infinite()) {
                self.x[i] = xd[i];
                self.v[i] = vd[i];
                self.synced[i] = true;
                continue;
            }
            let d = if i < 3 { xd[i] - self.x[i] } else { wrap(xd[i] - self.x[i]) };
            let step_v = d / ts;
            let tol = 1e-9 * (1.0 + step_v.abs());
            // In step with the desired motion: pass it through unchanged.
            if step_v.abs() <= vmax + tol && (step_v - self.v[i]).abs() <= amax * ts + tol && vd[i].abs() <= vmax + tol {
                self.x[i] = xd[i];
                self.v[i] = step_v;
                if !self.synced[i] {
                    // Arriving: this cycle's rate is the step taken, the desired rate from now on.
                    v_out[i] = step_v;
                    limited = true;
                }
                self.synced[i] = true;
                continue;
            }
            limited = true;
            self.synced[i] = false;
            // Chase in the frame of the moving target: `rel` is how far the target is ahead
            // of the reference (its motion in this cycle taken out); close it no faster than
            // allows stopping on it.
            let vd_i = vd[i].clamp(-vmax, vmax);
            let rel = d - vd_i * ts;
            let chase = vd_i + rel.signum() * braking_speed(rel.abs(), amax, ts);
            let v = chase.clamp(-vmax, vmax).clamp(self.v[i] - amax * ts, self.v[i] + amax * ts);
            self.x[i] = if i < 3 { self.x[i] + v * ts } else { wrap(self.x[i] + v * ts) };
            self.v[i] = v;
            x_out[i] = self.x[i];
            v_out[i] = v;
        }
        (x_out, v_out, limited)
    }
}

/// How far (rad) the cabin would tilt beyond the envelope's roll or pitch bound if every joint
/// braked from `v` to rest at its acceleration limit, starting at `q` (≤ 0: inside). The tilt is
/// checked at `q` and at four instants of the braking motion, the last one at rest.
pub(crate) fn stop_tilt_excess<const N: usize>(model: &Model<N>, l: &JointLimits<N>, q: &JointsN<N>, v: &JointsN<N>) -> f64 {
    let t_stop = (0..N).map(|i| v[i].abs() / l.a_max[i]).fold(0.0, f64::max);
    let mut worst = f64::NEG_INFINITY;
    for k in 0..5 {
        let t = t_stop * k as f64 / 4.0;
        let qt = JointsN::<N>::from_fn(|i, _| {
            let ti = t.min(v[i].abs() / l.a_max[i]);
            (q[i] + v[i] * ti - 0.5 * v[i].signum() * l.a_max[i] * ti * ti).clamp(l.q_min[i], l.q_max[i])
        });
        worst = worst.max(tilt_excess(&model.cabin, &kinematics::tool_pose(&kinematics::forward(model, &qt))));
        if t_stop == 0.0 {
            break;
        }
    }
    worst
}

/// How far (rad) a pose's roll or pitch lies beyond the envelope's bound (≤ 0: inside).
pub(crate) fn tilt_excess(env: &CabinEnvelope, pose: &Vector6<f64>) -> f64 {
    (wrap(pose[3]).abs() - env.max_roll).max(pose[4].abs() - env.max_pitch)
}

/// K·e, with the position part and the angle part each capped in norm at what the envelope's
/// speed and acceleration limits allow: min(v_max, √(2·a_max·|e|)) — a cabin far from its
/// desired pose returns at the cabin speed limit and brakes in time, instead of being asked
/// for K·|e| (50 m/s for 1 m of error). Only components in `mask` count.
pub(crate) fn capped_feedback(env: &CabinEnvelope, e: &Vector6<f64>, k: f64, mask: u8) -> Vector6<f64> {
    let mut out = e * k;
    for (range, vmax, amax) in [(0..3, env.max_speed, env.max_acceleration), (3..6, env.max_angular_speed, env.max_angular_acceleration)] {
        let norm = range.clone().filter(|c| mask & (1 << c) != 0).map(|c| e[c] * e[c]).sum::<f64>().sqrt();
        let cap = vmax.unwrap_or(f64::INFINITY).min(amax.map_or(f64::INFINITY, |a| (2.0 * a * norm).sqrt()));
        if k * norm > cap {
            for c in range {
                out[c] *= cap / (k * norm);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env() -> CabinEnvelope {
        CabinEnvelope {
            max_speed: Some(1.0),
            max_acceleration: Some(2.0),
            max_angular_speed: Some(1.0),
            max_angular_acceleration: Some(2.0),
            position_box: Some(([0.0, -1.0, 3.0], [2.5, 1.0, 4.5])),
            ..CabinEnvelope::default()
        }
    }

    #[test]
    fn clamp_limits_angles_and_box() {
        let (x, f) = clamp(&env(), &Vector6::new(3.0, 0.0, 3.5, 1.2, -0.1, 2.0));
        assert_eq!(f, EnvelopeFlags::ORIENTATION | EnvelopeFlags::POSITION);
        assert!((x[0] - 2.5).abs() < 1e-12 && (x[3] - 40f64.to_radians()).abs() < 1e-12 && x[4] == -0.1 && x[5] == 2.0);
        let (_, f) = clamp(&env(), &Vector6::new(1.0, 0.0, 3.5, 0.1, -0.1, 2.0));
        assert_eq!(f, EnvelopeFlags::empty());
    }

    #[test]
    fn smooth_motion_passes_unchanged() {
        let e = env();
        let mut r = Reference::at_rest(Vector6::new(1.0, 0.0, 4.0, 0.0, 0.0, 0.0));
        let ts = 0.004;
        // 0.2 m/s and 0.4 m/s²: within limits, but it starts moving: the first cycles shape it.
        let mut shaped_after_start = 0;
        for k in 0..2000 {
            let t = k as f64 * ts;
            let w = 2.0;
            let xd = Vector6::new(1.0 + 0.1 * (w * t).sin(), 0.0, 4.0, 0.0, 0.0, 0.0);
            let vd = Vector6::new(0.1 * w * (w * t).cos(), 0.0, 0.0, 0.0, 0.0, 0.0);
            let (x, v, lim) = r.step(&e, &xd, &vd, ts, 0b11111);
            if t > 0.5 {
                shaped_after_start += lim as usize;
                assert!((x - xd).amax() < 1e-12 && (v - vd).amax() < 1e-12);
            }
        }
        assert_eq!(shaped_after_start, 0);
    }

    #[test]
    fn a_jump_becomes_a_limited_motion_that_arrives() {
        let e = env();
        let ts = 0.004;
        let mut r = Reference::at_rest(Vector6::new(1.0, 0.0, 4.0, 0.0, 0.0, 0.0));
        let target = Vector6::new(2.0, 0.5, 4.0, 0.3, 0.0, 0.0);
        let (mut x_prev, mut v_prev): (Vector6<f64>, Vector6<f64>) = (r.pose(), Vector6::zeros());
        for _ in 0..1000 {
            let (x, v, _) = r.step(&e, &target, &Vector6::zeros(), ts, 0b11111);
            for i in 0..5 {
                assert!(v[i].abs() <= 1.0 + 1e-9, "speed {}", v[i]);
                assert!((v[i] - v_prev[i]).abs() <= 2.0 * ts + 1e-9, "acceleration: axis {i} {} → {}", v_prev[i], v[i]);
                assert!(((x[i] - x_prev[i]) / ts - v[i]).abs() < 1e-9);
            }
            x_prev = x;
            v_prev = v;
        }
        assert!((x_prev - target).amax() < 1e-9, "{x_prev:?}");
        assert!(v_prev.amax() < 1e-9);
    }
}
