//! Limit shaping: turns a wished set-point velocity into one that keeps every joint inside
//! its range, velocity limit and acceleration limit, whatever the wish (rad, rad/s, s).
//!
//! The state is the previous set-point q₀ and set-point velocity v₀ = (q₀ − q₋₁)/Ts. The
//! next set-point is q₁ = q₀ + Ts·v with v in a per-joint interval [lo, hi], the intersection of
//! * |v| ≤ v_max,
//! * |v − v₀| ≤ a_max·Ts,
//! * braking: from q₁ the joint can still stop before its range limit with deceleration
//!   a_max: Ts·v + v²/(2·a_max) ≤ q_max − q₀ (and mirrored for q_min). The discrete stopping
//!   distance never exceeds v²/(2·a_max), so this is conservative, and it is recursively
//!   feasible: if v₀ obeyed it last cycle, v = max(v₀ − a_max·Ts, 0) obeys it now.
//!
//! Within the intervals the wish is scaled uniformly (all joints by the same factor, so the
//! direction of motion is kept): first v = s·v_wish, else v = v₀ + s·(v_wish − v₀) (the
//! direction of the velocity change is kept), with the largest s ∈ [0, 1] that fits. Only if
//! neither fits (an inconsistent start state) is each joint clamped on its own.

use crate::kinematics::JointsN;
use crate::model::{Model, N_JOINTS};

/// Per-joint limits in the form the shaper uses (rad, rad/s, rad/s²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits<const N: usize = N_JOINTS> {
    /// Lower range limit (−∞ if unlimited).
    pub q_min: [f64; N],
    /// Upper range limit (+∞ if unlimited).
    pub q_max: [f64; N],
    /// Velocity limit (> 0).
    pub v_max: [f64; N],
    /// Acceleration limit (> 0).
    pub a_max: [f64; N],
    /// Angle the joint never crosses and the distance kept from it (rad), e.g. the KR 500's
    /// stretched elbow on A3: the joint stays on the side of it where it is.
    pub barrier: [Option<(f64, f64)>; N],
}

/// A joint limit of the user's, added to the model's: a narrower range, a lower velocity or
/// acceleration limit (rad, rad/s, rad/s²). Limits compose by intersection: each can only
/// narrow what the model and the limits before it allow.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Limit {
    /// Keep joint `joint` (0-based) within [min, max].
    Range {
        /// Joint index (0 = A1).
        joint: usize,
        /// Lower bound (rad).
        min: f64,
        /// Upper bound (rad).
        max: f64,
    },
    /// At most `max` rad/s on joint `joint`.
    Velocity {
        /// Joint index.
        joint: usize,
        /// Limit (rad/s).
        max: f64,
    },
    /// At most `max` rad/s² on joint `joint`.
    Acceleration {
        /// Joint index.
        joint: usize,
        /// Limit (rad/s²).
        max: f64,
    },
}

/// A [`Limit`] that cannot be added.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimitError {
    /// The joint does not exist.
    #[error("joint {joint} does not exist (the model has {joints} joints, 0-based)")]
    NoJoint {
        /// The index given.
        joint: usize,
        /// Joints of the model.
        joints: usize,
    },
    /// A bound that is NaN, or a velocity/acceleration limit ≤ 0.
    #[error("{0:?}: limits must be finite (velocity and acceleration limits > 0)")]
    Invalid(Limit),
    /// The range left by the intersection is empty.
    #[error("{limit:?} leaves no range: the joint may already use only [{min}, {max}] rad")]
    Empty {
        /// The limit added.
        limit: Limit,
        /// The range before it (rad).
        min: f64,
        /// The range before it (rad).
        max: f64,
    },
}

impl<const N: usize> JointLimits<N> {
    /// These limits with `limit` added (the intersection: never wider than before).
    pub fn with(mut self, limit: Limit) -> Result<JointLimits<N>, LimitError> {
        let joint = match limit {
            Limit::Range { joint, .. } | Limit::Velocity { joint, .. } | Limit::Acceleration { joint, .. } => joint,
        };
        if joint >= N {
            return Err(LimitError::NoJoint { joint, joints: N });
        }
        match limit {
            Limit::Range { min, max, .. } => {
                if min.is_nan() || max.is_nan() {
                    return Err(LimitError::Invalid(limit));
                }
                let (lo, hi) = (self.q_min[joint].max(min), self.q_max[joint].min(max));
                if lo >= hi {
                    return Err(LimitError::Empty { limit, min: self.q_min[joint], max: self.q_max[joint] });
                }
                self.q_min[joint] = lo;
                self.q_max[joint] = hi;
            }
            Limit::Velocity { max, .. } | Limit::Acceleration { max, .. } if !(max.is_finite() && max > 0.0) => {
                return Err(LimitError::Invalid(limit));
            }
            Limit::Velocity { max, .. } => self.v_max[joint] = self.v_max[joint].min(max),
            Limit::Acceleration { max, .. } => self.a_max[joint] = self.a_max[joint].min(max),
        }
        Ok(self)
    }

    /// The range joint `i` may use from `q0` (rad): its range, narrowed by its barrier to the
    /// side `q0` is on (at or above the barrier counts as above). A `q0` within the barrier's
    /// margin lies outside this range and is moved out like any start outside a range.
    pub fn range_at(&self, i: usize, q0: f64) -> (f64, f64) {
        let (mut lo, mut hi) = (self.q_min[i], self.q_max[i]);
        if let Some((b, margin)) = self.barrier[i] {
            if q0 >= b {
                lo = lo.max(b + margin);
            } else {
                hi = hi.min(b - margin);
            }
        }
        (lo, hi)
    }
}

impl<const N: usize> JointLimits<N> {
    /// Limits of a model.
    pub fn of(model: &Model<N>) -> JointLimits<N> {
        let (q_min, q_max) = model.range_arrays();
        JointLimits {
            q_min,
            q_max,
            v_max: std::array::from_fn(|i| model.joints[i].max_velocity),
            a_max: std::array::from_fn(|i| model.joints[i].max_acceleration),
            barrier: std::array::from_fn(|i| model.joints[i].barrier),
        }
    }
}

bitflags::bitflags! {
    /// Which limit shaped a joint this cycle (one byte per joint; the bits are what the
    /// CSVs and Python's `active` columns hold).
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
    pub struct LimitFlags: u8 {
        /// Range (position or braking distance) bound was binding.
        const RANGE = 1;
        /// Velocity bound was binding.
        const VELOCITY = 2;
        /// Acceleration bound was binding.
        const ACCELERATION = 4;
    }
}

/// Result of one shaping step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shaped<const N: usize = N_JOINTS> {
    /// Next set-point q₁ (rad).
    pub q: JointsN<N>,
    /// Set-point velocity v = (q₁ − q₀)/Ts (rad/s).
    pub v: JointsN<N>,
    /// Uniform scale applied to the wish (1 = unchanged).
    pub scale: f64,
    /// Which limit shaped each joint.
    pub active: [LimitFlags; N],
}

/// Largest v with Ts·v + v²/(2a) ≤ d (d ≥ 0), i.e. the braking bound toward a limit d away.
pub(crate) fn braking_speed(d: f64, a: f64, ts: f64) -> f64 {
    if d <= 0.0 {
        return 0.0;
    }
    if !d.is_finite() {
        return f64::INFINITY;
    }
    // v = a·(−Ts + √(Ts² + 2d/a)), written to avoid cancellation for small d.
    let root = (ts * ts + 2.0 * d / a).sqrt();
    2.0 * d / (ts + root)
}

/// Fraction of the velocity limit at which a joint outside its range is brought back.
pub const RECOVERY_FRACTION: f64 = 0.25;

/// Velocity tolerance (rad/s) for rounding in a solve: 10⁻¹⁰ rad/s moves a joint by
/// 4·10⁻¹³ rad in a 4 ms cycle; the shaper removes even that.
pub const ROUNDING_TOLERANCE: f64 = 1e-10;

/// Per-joint admissible set-point velocities of one cycle (rad/s) and which limit set each side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds<const N: usize = N_JOINTS> {
    /// Lower bound per joint.
    pub lo: [f64; N],
    /// Upper bound per joint (≥ `lo`).
    pub hi: [f64; N],
    /// Which limit sets `lo`.
    pub flo: [LimitFlags; N],
    /// Which limit sets `hi`.
    pub fhi: [LimitFlags; N],
}

impl<const N: usize> Bounds<N> {
    /// The bounds from state (q0, v0) with period `ts`.
    ///
    /// A joint outside its range (a start state outside it) is driven back: it accelerates
    /// toward the range within a_max up to [`RECOVERY_FRACTION`]·v_max and may not move
    /// further out; the bounds never ask for a jump. Where the state is inconsistent (faster
    /// than the limits allow), `lo = hi` at the value the range side asks for.
    pub fn new(l: &JointLimits<N>, q0: &JointsN<N>, v0: &JointsN<N>, ts: f64) -> Bounds<N> {
        let mut b = Bounds { lo: [0.0; N], hi: [0.0; N], flo: [LimitFlags::empty(); N], fhi: [LimitFlags::empty(); N] };
        for i in 0..N {
            (b.lo[i], b.hi[i], b.flo[i], b.fhi[i]) = interval(l, i, q0[i], v0[i], ts);
        }
        b
    }
    /// True if `v` lies inside every interval (with a rounding tolerance of
    /// [`ROUNDING_TOLERANCE`]).
    pub fn contains(&self, v: &JointsN<N>) -> bool {
        (0..N).all(|i| {
            let tol = ROUNDING_TOLERANCE * (1.0 + v[i].abs());
            v[i] >= self.lo[i] - tol && v[i] <= self.hi[i] + tol
        })
    }
    /// Largest s ∈ [0, 1] with `base + s·dir` inside (None if `base` is outside).
    pub fn max_scale(&self, base: &JointsN<N>, dir: &JointsN<N>) -> Option<(f64, Option<usize>)> {
        if !self.contains(base) {
            return None;
        }
        let mut s: f64 = 1.0;
        let mut arg = None;
        for i in 0..N {
            let si = if dir[i] > 0.0 {
                (self.hi[i] - base[i]) / dir[i]
            } else if dir[i] < 0.0 {
                (self.lo[i] - base[i]) / dir[i]
            } else {
                continue;
            };
            if si < s {
                s = si.max(0.0);
                arg = Some(i);
            }
        }
        Some((s, arg))
    }
    /// The velocity closest to zero in each interval (the hardest braking allowed).
    pub fn brake(&self) -> JointsN<N> {
        JointsN::<N>::from_fn(|i, _| 0.0f64.clamp(self.lo[i], self.hi[i]))
    }
}

/// Per-joint admissible velocity interval and which bound set each side.
fn interval<const N: usize>(l: &JointLimits<N>, i: usize, q0: f64, v0: f64, ts: f64) -> (f64, f64, LimitFlags, LimitFlags) {
    let (vm, am) = (l.v_max[i], l.a_max[i]);
    let mut lo = -vm;
    let mut hi = vm;
    let (mut flo, mut fhi) = (LimitFlags::VELOCITY, LimitFlags::VELOCITY);
    let acc_lo = v0 - am * ts;
    let acc_hi = v0 + am * ts;
    if acc_lo > lo {
        lo = acc_lo;
        flo = LimitFlags::ACCELERATION;
    }
    if acc_hi < hi {
        hi = acc_hi;
        fhi = LimitFlags::ACCELERATION;
    }
    let (q_min, q_max) = l.range_at(i, q0);
    let up = braking_speed(q_max - q0, am, ts);
    let down = -braking_speed(q0 - q_min, am, ts);
    if up < hi {
        hi = up;
        fhi = LimitFlags::RANGE;
    }
    if down > lo {
        lo = down;
        flo = LimitFlags::RANGE;
    }
    // Outside the range: move back at the recovery speed (no further out, no jump).
    let rec = RECOVERY_FRACTION * vm;
    if q0 > q_max {
        hi = hi.min(-rec).max(lo);
        fhi = LimitFlags::RANGE;
    } else if q0 < q_min {
        lo = lo.max(rec).min(hi);
        flo = LimitFlags::RANGE;
    }
    if lo > hi {
        // Inconsistent state: the range side wins.
        if flo == LimitFlags::RANGE && fhi != LimitFlags::RANGE {
            hi = lo;
        } else {
            lo = hi;
        }
    }
    (lo, hi, flo, fhi)
}

/// Fit `base + s·(w − base)` into [lo, hi] with the largest uniform s ∈ [0, 1]. A joint whose
/// binding bound is its range (braking) bound is saturated on its own at that bound and the
/// others are scaled again, so that one joint at its limit does not freeze the others.
/// None if `base` itself is outside the intervals.
fn fit<const N: usize>(base: &JointsN<N>, w: &JointsN<N>, b: &Bounds<N>) -> Option<(JointsN<N>, f64, [LimitFlags; N])> {
    let (lo, hi, flo, fhi) = (&b.lo, &b.hi, &b.flo, &b.fhi);
    for i in 0..N {
        // Small tolerance for rounding of a state exactly on its bound.
        let tol = 1e-12 * (1.0 + base[i].abs());
        if base[i] < lo[i] - tol || base[i] > hi[i] + tol {
            return None;
        }
    }
    let mut act = [LimitFlags::empty(); N];
    let mut fixed = [false; N];
    let mut v = *w;
    let dir = w - base;
    loop {
        let mut s: f64 = 1.0;
        let mut arg: Option<(usize, bool)> = None;
        for i in (0..N).filter(|&i| !fixed[i]) {
            if w[i] > hi[i] && dir[i] > 0.0 {
                let si = ((hi[i] - base[i]) / dir[i]).max(0.0);
                if si < s {
                    s = si;
                    arg = Some((i, true));
                }
            } else if w[i] < lo[i] && dir[i] < 0.0 {
                let si = ((lo[i] - base[i]) / dir[i]).max(0.0);
                if si < s {
                    s = si;
                    arg = Some((i, false));
                }
            }
        }
        match arg {
            Some((i, upper)) if (if upper { fhi[i] } else { flo[i] }) == LimitFlags::RANGE => {
                fixed[i] = true;
                v[i] = if upper { hi[i] } else { lo[i] };
                act[i] |= LimitFlags::RANGE;
            }
            _ => {
                for i in (0..N).filter(|&i| !fixed[i]) {
                    v[i] = (base[i] + s * dir[i]).clamp(lo[i], hi[i]);
                    if s < 1.0 {
                        let tol = 1e-9 * (1.0 + v[i].abs());
                        if v[i] >= hi[i] - tol && dir[i] > 0.0 {
                            act[i] |= fhi[i];
                        }
                        if v[i] <= lo[i] + tol && dir[i] < 0.0 {
                            act[i] |= flo[i];
                        }
                    }
                }
                return Some((v, s, act));
            }
        }
    }
}

/// Shape a wished set-point velocity `wish` (rad/s) from state (q0, v0) with period `ts` (s).
///
/// Non-finite entries of `wish` are treated as 0 (brake). The returned set-point satisfies
/// every bound whenever (q0, v0) came from this function or from rest inside the range.
pub fn shape<const N: usize>(l: &JointLimits<N>, q0: &JointsN<N>, v0: &JointsN<N>, wish: &JointsN<N>, ts: f64) -> Shaped<N> {
    shape_within(l, &Bounds::new(l, q0, v0, ts), q0, v0, wish, ts)
}

/// [`shape`] with bounds already computed from (q0, v0) by [`Bounds::new`].
pub fn shape_within<const N: usize>(
    l: &JointLimits<N>,
    b: &Bounds<N>,
    q0: &JointsN<N>,
    v0: &JointsN<N>,
    wish: &JointsN<N>,
    ts: f64,
) -> Shaped<N> {
    let (lo, hi, flo, fhi) = (&b.lo, &b.hi, &b.flo, &b.fhi);
    let w = wish.map(|x| if x.is_finite() { x } else { 0.0 });
    let zero = JointsN::<N>::zeros();
    let fitted = fit(&zero, &w, b).filter(|r| r.1 > 0.0 || w == zero).or_else(|| fit(v0, &w, b));
    let (v, scale, act) = fitted.unwrap_or_else(|| {
        // Inconsistent state (e.g. outside the range, or faster than allowed): per-joint clamp.
        let mut v = w;
        let mut act = [LimitFlags::empty(); N];
        for i in 0..N {
            v[i] = v[i].clamp(lo[i], hi[i]);
            act[i] = flo[i] | fhi[i];
        }
        (v, 0.0, act)
    });
    let mut q = q0 + v * ts;
    // Guard against rounding past a range bound; a joint outside its range (a start state
    // outside it) is only kept from moving further out, never pulled in by a jump.
    for i in 0..N {
        let (lo, hi) = l.range_at(i, q0[i]);
        q[i] = q[i].clamp(lo.min(q0[i]), hi.max(q0[i]));
    }
    let v = (q - q0) / ts;
    Shaped { q, v, scale, active: act }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector6;

    fn limits() -> JointLimits {
        JointLimits::of(&Model::kr500())
    }

    #[test]
    fn small_wish_passes_unchanged() {
        let l = limits();
        let q0 = Model::kr500().centres();
        let w = Vector6::new(0.01, -0.01, 0.02, 0.0, 0.01, 0.0);
        // Accelerating from rest: a_max·Ts ≥ 0.007 rad/s per cycle at 4 ms.
        let s = shape(&l, &q0, &(w * 0.9), &w, 0.004);
        assert!((s.v - w).amax() < 1e-12 && s.scale == 1.0);
    }

    #[test]
    fn large_wish_is_scaled_uniformly() {
        let l = limits();
        let q0 = Model::kr500().centres();
        let w = Vector6::new(10.0, 5.0, 0.0, 0.0, 0.0, 0.0);
        let s = shape(&l, &q0, &Vector6::zeros(), &w, 0.004);
        // Direction kept: same ratio.
        assert!((s.v[0] / s.v[1] - 2.0).abs() < 1e-9);
        // Bound by acceleration of A1 (100°/s² · 4 ms).
        assert!((s.v[0] - 100f64.to_radians() * 0.004).abs() < 1e-12);
        assert!(s.active[0].contains(LimitFlags::ACCELERATION));
    }

    #[test]
    fn brakes_before_range_limit() {
        // Drive A5 toward its upper limit at full wish; it must stop at or before 58°.
        let l = limits();
        let mut q = Model::kr500().centres();
        let mut v = Vector6::zeros();
        let ts = 0.004;
        let mut w = Vector6::zeros();
        w[4] = 10.0;
        let mut reached_range = false;
        for _ in 0..5000 {
            let s = shape(&l, &q, &v, &w, ts);
            assert!(s.q[4] <= l.q_max[4]);
            assert!(((s.v - v) / ts).abs()[4] <= l.a_max[4] * (1.0 + 1e-9));
            reached_range |= s.active[4].contains(LimitFlags::RANGE);
            q = s.q;
            v = s.v;
        }
        assert!(reached_range);
        assert!(l.q_max[4] - q[4] < 1e-6, "ends at the limit: {}", q[4]);
        assert!(v[4].abs() < 1e-6);
    }

    #[test]
    fn braking_speed_is_exact_bound() {
        let (a, ts) = (2.0, 0.004);
        for d in [1e-9, 1e-4, 0.01, 0.5, 3.0] {
            let v = braking_speed(d, a, ts);
            assert!((ts * v + v * v / (2.0 * a) - d).abs() < 1e-12 * (1.0 + d));
        }
        assert_eq!(braking_speed(-1.0, a, ts), 0.0);
    }

    #[test]
    fn outside_range_moves_back_without_a_jump() {
        // KUKA home: A3 = 90° against the paper's 78°; A5 = 90° against 58°.
        let l = limits();
        let ts = 0.004;
        let mut q = Vector6::new(0.0, -90f64.to_radians(), 90f64.to_radians(), 0.0, 90f64.to_radians(), 0.0);
        let mut v = Vector6::zeros();
        let mut inside_at = None;
        for k in 0..5000 {
            // The wish pushes further out: the bounds still bring the joints back.
            let s = shape(&l, &q, &v, &Vector6::repeat(1.0), ts);
            for i in 0..6 {
                assert!(s.v[i].abs() <= l.v_max[i] * (1.0 + 1e-9), "joint {i} speed {}", s.v[i]);
                assert!((s.v[i] - v[i]).abs() <= l.a_max[i] * ts * (1.0 + 1e-9), "joint {i} jumps: {} → {}", v[i], s.v[i]);
            }
            q = s.q;
            v = s.v;
            if inside_at.is_none() && q[2] <= l.q_max[2] && q[4] <= l.q_max[4] {
                inside_at = Some(k);
            }
        }
        let k = inside_at.expect("back inside the range");
        // 12° of A3 at 12.5°/s and 32° of A5 at 17.5°/s: about 2 s.
        assert!((k as f64) * ts < 2.5, "{} s", k as f64 * ts);
        assert!(q[2] <= l.q_max[2] && q[4] <= l.q_max[4]);
    }

    #[test]
    fn a_barrier_is_never_crossed() {
        // A3 pushed down hard from 20° toward the stretched elbow at 3.07°: it stops 2° above.
        let mut l = limits();
        let (b, margin) = (3.07f64.to_radians(), 2f64.to_radians());
        l.barrier[2] = Some((b, margin));
        let mut q = Model::kr500().centres();
        q[2] = 20f64.to_radians();
        let mut v = Vector6::zeros();
        let mut w = Vector6::zeros();
        w[2] = -10.0;
        for _ in 0..3000 {
            let s = shape(&l, &q, &v, &w, 0.004);
            assert!(s.q[2] >= b + margin - 1e-12, "A3 at {}°", s.q[2].to_degrees());
            q = s.q;
            v = s.v;
        }
        assert!((q[2] - (b + margin)).abs() < 1e-6);
        // From below the barrier it stays below.
        q[2] = -10f64.to_radians();
        v = Vector6::zeros();
        w[2] = 10.0;
        for _ in 0..3000 {
            let s = shape(&l, &q, &v, &w, 0.004);
            assert!(s.q[2] <= b - margin + 1e-12);
            q = s.q;
            v = s.v;
        }
    }

    #[test]
    fn nan_wish_brakes() {
        let l = limits();
        let q0 = Model::kr500().centres();
        let v0 = Vector6::repeat(0.1);
        let w = Vector6::repeat(f64::NAN);
        let s = shape(&l, &q0, &v0, &w, 0.004);
        assert!(s.q.iter().all(|x| x.is_finite()));
        assert!(s.v.amax() < 0.1);
    }
}
