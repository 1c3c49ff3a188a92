//! Joint velocities for a hierarchy of tasks under per-joint velocity bounds (rad/s).
//!
//! The method is *Saturation in the Null Space* (SNS; Flacco, De Luca & Khatib, "Control of
//! redundant robots under hard joint constraints: saturation in the null space", IEEE T-RO
//! 31(3), 2015), multi-task version with task scaling. Why SNS and not a general QP: the
//! constraints are boxes on six joint velocities ([`Bounds`]), so a joint that would leave its
//! box is simply fixed at the bound and the task is solved again with the others; at most six
//! such steps per level, each a small Cholesky solve, with no iteration tolerance and a result
//! that is exact (not approximately feasible). It gives task scaling for free: when no joint
//! set can realise a level's wished velocity, the wish is scaled down along its own direction.
//!
//! Each level k (highest priority first) solves, over the joints q̇ = q̇_{k−1} + δ:
//! ```text
//! C·δ = d     C = [rows of all higher levels; unit rows of the joints saturated at this level]
//!             d = [0; saturation value − q̇_{k−1}]       (higher levels keep their velocity)
//! min ‖J_k·q̇ − s·ẋ_k‖ (damped), then the smallest ‖δ‖, with the largest s ∈ [0, 1]
//! lo ≤ q̇ ≤ hi
//! ```
//! Solution: δ = δ₀ + X⁺·(s·ẋ_k − J_k·(q̇_{k−1} + δ₀)) with δ₀ = C⁺·d, X = J_k·(I − C⁺C). If the
//! result leaves a box, the joint that limits the scale most is saturated at its bound and
//! the level is solved again (the SNS loop). If saturations leave the level without enough
//! joints (rank of X below the level's rows):
//! * when a saturation of the level is a *range* bound (the pose is out of reach), the damped
//!   least-squares solution with the saturated joints fixed is kept (reported as
//!   `out_of_reach`), and further joints are saturated as needed: the cabin moves toward the
//!   closest reachable pose instead of stopping where the first joint touched its range;
//! * otherwise (velocity or acceleration bounds: the wish is too fast) the best scaled
//!   solution found is used: the task slows down along its own path;
//! * if not even the level's zero velocity fits the bounds (joints still moving fast, under
//!   their acceleration bounds), no scale helps: the level is solved in the least-squares
//!   sense too, saturating joints until the result fits.
//!
//! The minimum-norm solves start from zero velocity, so nothing moves the arm along its
//! self-motion. A level never makes a higher level's result infeasible: if nothing fits it
//! contributes the largest feasible fraction of its step from the last feasible result (for
//! the first level, the hardest braking allowed).
//!
//! The objective's gradient, in the paper's mode, comes first (the fraction of k_g·∇w that
//! fits) and the levels below the first add their wish on top of it without cancelling its
//! task-space effect, as the paper's q̇ = J⁺·ẋ + k_g·∇w does; the first level, the cabin
//! orientation by default, does cancel it: the gradient may move the cabin off its path,
//! never tilt it. In null-space mode it comes last, projected out of every task row and scaled
//! into what the boxes leave.
//!
//! Fast path: when no level needs damping and the stacked rows have full rank, the exact
//! hierarchy is the minimum-norm solution of all levels stacked; if that fits the bounds it is
//! taken without the loop ([`solve`]).

use crate::limits::{active, Bounds};
use crate::model::N_JOINTS;
use nalgebra::{Matrix6, Vector6};

/// Most priority levels.
pub const MAX_LEVELS: usize = 6;

/// One priority level: the first `m` rows of `j` and of `xdot` are used.
#[derive(Clone, Copy, Debug)]
pub struct Level {
    /// Level Jacobian (rows m..6 zero).
    pub j: Matrix6<f64>,
    /// Rows.
    pub m: usize,
    /// Wished level velocity ẋ_k (m/s, rad/s).
    pub xdot: Vector6<f64>,
}

/// The levels for component masks `masks` (bit c = pose component c, highest priority first):
/// each level takes the rows of `full_j` (rows x, y, z, r, p, h) and the entries of `xdot`
/// of its components.
pub fn levels_of(masks: &[u8], full_j: &Matrix6<f64>, xdot: &Vector6<f64>) -> [Level; MAX_LEVELS] {
    let mut levels = [Level { j: Matrix6::zeros(), m: 0, xdot: Vector6::zeros() }; MAX_LEVELS];
    for (lv, &mask) in levels.iter_mut().zip(masks.iter().take(MAX_LEVELS)) {
        for c in (0..6).filter(|c| mask & (1 << c) != 0) {
            lv.j.set_row(lv.m, &full_j.row(c));
            lv.xdot[lv.m] = xdot[c];
            lv.m += 1;
        }
    }
    levels
}

/// How one level was met.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct LevelReport {
    /// Scale s applied to the wish (1: met; 0: the level got no motion of its own).
    pub scale: f64,
    /// The level's wish was out of reach (a range bound left the level without enough joints):
    /// the least-squares solution was kept. Least squares because of the joints' momentum
    /// (see the module doc) is not counted here.
    pub out_of_reach: bool,
    /// Joints saturated at this level (bit i = joint i).
    pub saturated: u8,
}

/// Damping of each level's least-squares inverse: λ² = λ_max²·(1 − (σ/σ₀)²) for the
/// smallest singular value σ < σ₀ of the level's Jacobian (projected into what the higher
/// levels and the saturations leave), else 0: no damping away from a singularity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelDamping {
    /// λ_max (unit of the level's rows).
    pub lambda_max: f64,
    /// σ₀.
    pub sigma_threshold: f64,
}

/// Smallest singular value of the first `m` rows of `x`, or a lower bound of it when that is
/// already at least `threshold` (all damping needs): the cheap bound
/// λ_min ≥ det / (tr/(m−1))^(m−1) first, inverse iteration with the Gram factor `ch` only
/// below it.
fn smallest_singular_value(x: &Matrix6<f64>, m: usize, ch: &nalgebra::Cholesky<f64, nalgebra::U6>, det: f64, threshold: f64) -> f64 {
    if m == 0 {
        return f64::INFINITY;
    }
    let tr: f64 = (0..m).map(|r| x.row(r).norm_squared()).sum();
    if m == 1 {
        return tr.sqrt();
    }
    let bound = det / (tr / (m - 1) as f64).powi(m as i32 - 1);
    if bound >= threshold * threshold {
        return bound.sqrt();
    }
    // Inverse iteration on G (padded rows have eigenvalue 1 and are ignored).
    let mut v = Vector6::from_fn(|r, _| if r < m { 1.0 + 0.1 * r as f64 } else { 0.0 });
    let mut lambda = tr;
    for _ in 0..8 {
        let w = ch.solve(&v);
        let n = w.norm();
        if !(n > 0.0 && n.is_finite()) {
            return 0.0;
        }
        lambda = v.dot(&w).abs().max(f64::MIN_POSITIVE).recip() * v.norm_squared();
        v = w / n;
    }
    lambda.max(0.0).sqrt()
}

/// Result of one solve.
#[derive(Clone, Copy, Debug)]
pub struct Solution {
    /// Joint velocities (rad/s), inside the bounds.
    pub qdot: Vector6<f64>,
    /// Per level, in priority order (first `levels` entries).
    pub report: [LevelReport; MAX_LEVELS],
    /// Number of levels.
    pub levels: usize,
    /// Fraction of the objective's gradient step that fitted.
    pub gradient_scale: f64,
}

impl Solution {
    /// Smallest scale over the levels.
    pub fn min_scale(&self) -> f64 {
        self.report[..self.levels].iter().map(|r| r.scale).fold(1.0, f64::min)
    }
    /// True if some level was out of reach.
    pub fn out_of_reach(&self) -> bool {
        self.report[..self.levels].iter().any(|r| r.out_of_reach)
    }
}

/// Rounding (rad/s) by which a solve may miss a saturation value or a bound.
const SNAP: f64 = 1e-7;

/// Relative pivot (squared) below which a Gram matrix counts as rank deficient.
const RANK_TOL: f64 = 1e-10;

/// Regularisation (relative to the largest diagonal entry) used where a Gram matrix is rank
/// deficient: the inverse is then a least-squares one, accurate to about 1e-8.
const RANK_DEFICIENT_REG: f64 = 1e-9;

/// Cholesky of the first `n` rows' Gram matrix G = A·Aᵀ (identity on the other rows) plus
/// `reg` on the used diagonal; returns the factor, whether the rows are of full rank, and
/// det(G) without `reg`. A rank-deficient G is regularised by [`RANK_DEFICIENT_REG`].
fn gram_factor(a: &Matrix6<f64>, n: usize, reg: f64) -> Option<(nalgebra::Cholesky<f64, nalgebra::U6>, bool, f64)> {
    let mut g = a * a.transpose();
    let mut scale: f64 = 0.0;
    for r in 0..N_JOINTS {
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

/// Particular solution δ₀ = C⁺·d and projector N = I − C⁺·C for the first `nc` rows of `c`;
/// the flag is false if the rows are dependent (a saturation conflicts with higher levels).
fn constrained(c: &Matrix6<f64>, nc: usize, d: &Vector6<f64>) -> (Vector6<f64>, Matrix6<f64>, bool) {
    if nc == 0 {
        return (Vector6::zeros(), Matrix6::identity(), true);
    }
    match gram_factor(c, nc, 0.0) {
        Some((ch, full, _)) => {
            let ct = c.transpose();
            (ct * ch.solve(d), Matrix6::identity() - ct * ch.solve(c), full)
        }
        None => (Vector6::zeros(), Matrix6::identity(), false),
    }
}

/// The joint whose bound limits a move from `base` along `dir` most, or (if `base` is outside)
/// the joint of `full` furthest outside; saturated joints excluded. Returns the joint and
/// whether its upper bound is the violated one.
fn critical_joint(
    b: &Bounds,
    base: &Vector6<f64>,
    dir: &Vector6<f64>,
    full: &Vector6<f64>,
    sat: &[bool; N_JOINTS],
) -> Option<(usize, bool)> {
    let mut best: Option<(usize, bool)> = None;
    let mut key = f64::INFINITY;
    let base_ok = b.contains(base);
    for i in (0..N_JOINTS).filter(|&i| !sat[i]) {
        let up = full[i] > b.hi[i];
        let down = full[i] < b.lo[i];
        if !(up || down) {
            continue;
        }
        // Smallest scale along dir first; else the largest violation.
        let k = if base_ok {
            if up {
                (b.hi[i] - base[i]) / dir[i]
            } else {
                (b.lo[i] - base[i]) / dir[i]
            }
        } else if up {
            b.hi[i] - full[i]
        } else {
            full[i] - b.lo[i]
        };
        if k < key {
            key = k;
            best = Some((i, up));
        }
    }
    best
}

/// Where a level starts: the higher levels' result `q`, a point `safe` inside the bounds to fall
/// back on, and the joint velocity `keep` whose task-space effect the level does not cancel
/// (the paper-mode gradient step).
struct LevelStart {
    q: Vector6<f64>,
    safe: Vector6<f64>,
    keep: Vector6<f64>,
}

/// Solve one level from the higher levels' result.
fn solve_level(
    lv: &Level,
    higher: &Matrix6<f64>,
    nh: usize,
    from: &LevelStart,
    b: &Bounds,
    damping: &LevelDamping,
) -> (Vector6<f64>, LevelReport) {
    let LevelStart { q: q_prev, safe, keep } = from;
    let mut sat = [false; N_JOINTS];
    let mut value = [0.0; N_JOINTS];
    let mut any_range = false;
    let mut least_squares = false;
    let mut out_of_reach = false;
    let mut best: Option<(f64, Vector6<f64>)> = None;
    let mut last_full = *q_prev;
    let sat_mask = |sat: &[bool; N_JOINTS]| (0..N_JOINTS).filter(|&i| sat[i]).fold(0u8, |m, i| m | (1 << i));
    for nsat in 0..=N_JOINTS {
        let nc = nh + nsat;
        if nc > N_JOINTS {
            break;
        }
        let mut c = Matrix6::zeros();
        let mut d = Vector6::zeros();
        for r in 0..nh {
            c.set_row(r, &higher.row(r));
        }
        for (r, i) in (0..N_JOINTS).filter(|&i| sat[i]).enumerate().map(|(k, i)| (nh + k, i)) {
            c[(r, i)] = 1.0;
            d[r] = value[i] - q_prev[i];
        }
        let (d0, n, c_ok) = constrained(&c, nc, &d);
        if !c_ok && nsat > 0 {
            // The last saturation cannot be made without disturbing a higher level.
            break;
        }
        // No constraint: the projector is the identity.
        let x = if nc == 0 { lv.j } else { lv.j * n };
        let Some((ch0, full_rank, det)) = gram_factor(&x, lv.m, 0.0) else { break };
        let sigma = smallest_singular_value(&x, lv.m, &ch0, det, damping.sigma_threshold);
        let ch = if sigma < damping.sigma_threshold && damping.lambda_max > 0.0 {
            let l2 = damping.lambda_max.powi(2) * (1.0 - (sigma / damping.sigma_threshold).powi(2));
            match gram_factor(&x, lv.m, l2) {
                Some((c2, _, _)) => c2,
                None => ch0,
            }
        } else {
            ch0
        };
        if !full_rank && nsat > 0 && !least_squares {
            if any_range {
                least_squares = true;
                out_of_reach = true;
            } else {
                break;
            }
        }
        let xt = x.transpose();
        let base0 = q_prev + d0;
        let mut a = xt * ch.solve(&lv.xdot);
        let mut base = base0 - xt * ch.solve(&(lv.j * base0 - lv.j * keep));
        // Saturated joints sit on their value (to rounding; a conflict stays visible), and a
        // base off its bounds by rounding only is put back on them.
        for i in 0..N_JOINTS {
            if sat[i] && (base[i] - value[i]).abs() < SNAP * (1.0 + value[i].abs()) && a[i].abs() < SNAP {
                base[i] = value[i];
                a[i] = 0.0;
            } else if !sat[i] && base[i] > b.hi[i] && base[i] < b.hi[i] + SNAP {
                base[i] = b.hi[i];
            } else if !sat[i] && base[i] < b.lo[i] && base[i] > b.lo[i] - SNAP {
                base[i] = b.lo[i];
            }
        }
        let full = base + a;
        last_full = full;
        if b.contains(&full) {
            return (full, LevelReport { scale: 1.0, out_of_reach, saturated: sat_mask(&sat) });
        }
        if !least_squares {
            match b.max_scale(&base, &a) {
                Some((s, _)) if best.is_none_or(|(bs, _)| s > bs) => best = Some((s, base + a * s)),
                Some(_) => {}
                // Not even the level's zero velocity fits (the joints' own momentum, under the
                // acceleration bounds): no scale can help; least squares within the bounds.
                None if best.is_none() => least_squares = true,
                None => {}
            }
        }
        let Some((i, up)) = critical_joint(b, &base, &a, &full, &sat) else { break };
        sat[i] = true;
        value[i] = if up { b.hi[i] } else { b.lo[i] };
        any_range |= (if up { b.fhi[i] } else { b.flo[i] }) == active::RANGE;
    }
    if let Some((s, q)) = best {
        if b.contains(&q) {
            return (q, LevelReport { scale: s, out_of_reach: false, saturated: sat_mask(&sat) });
        }
    }
    // Nothing fitted: the largest feasible part of the step from the feasible `safe`.
    let dir = last_full - safe;
    let (s, _) = b.max_scale(safe, &dir).unwrap_or((0.0, None));
    (safe + dir * s, LevelReport { scale: 0.0, out_of_reach: false, saturated: sat_mask(&sat) })
}

/// What the objective's gradient does after the task levels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GradientUse {
    /// No gradient.
    None,
    /// Added unprojected (the paper's mode): may disturb the tasks, never a bound.
    Unprojected(Vector6<f64>),
    /// Projected into the null space of every task row.
    NullSpace(Vector6<f64>),
}

/// The fast path: when no level needs damping and the stacked rows have full rank, the exact
/// hierarchical solution is the minimum-norm solution of all levels stacked (each level's
/// step lies in the row space of the stack), and each level's projected Gram matrix is the
/// diagonal block of the stacked Cholesky factor. One factorisation then gives the solution
/// and the damping test; if the result fits the bounds it is the optimum the SNS loop would
/// approach, so the loop is skipped. `q0` is the start (the fitted paper-mode gradient step,
/// `keep`, which every level but the first leaves alone). None: take the SNS loop.
fn unconstrained(
    levels: &[Level],
    b: &Bounds,
    damping: &LevelDamping,
    q0: &Vector6<f64>,
    keep: &Vector6<f64>,
    gradient: GradientUse,
    gradient_scale: f64,
) -> Option<Solution> {
    let mut js = Matrix6::zeros();
    let mut y = Vector6::zeros();
    let mut n = 0;
    for (k, lv) in levels.iter().enumerate() {
        let cancel = if k == 0 { lv.j * keep } else { Vector6::zeros() };
        for r in 0..lv.m {
            if n == N_JOINTS {
                return None;
            }
            js.set_row(n, &lv.j.row(r));
            y[n] = lv.xdot[r] - cancel[r];
            n += 1;
        }
    }
    let (ch, full_rank, _) = gram_factor(&js, n, 0.0)?;
    if !full_rank {
        return None;
    }
    // Damping test per level on the diagonal block L_kk of the factor (σ_min² = λ_min(L_kk·L_kkᵀ)).
    let l = ch.l_dirty();
    let mut r0 = 0;
    for lv in levels {
        let m = lv.m;
        let (mut det, mut tr) = (1.0, 0.0);
        for r in r0..r0 + m {
            det *= l[(r, r)] * l[(r, r)];
            for c in r0..=r {
                tr += l[(r, c)] * l[(r, c)];
            }
        }
        let bound = if m == 1 { tr } else { det / (tr / (m - 1) as f64).powi(m as i32 - 1) };
        if damping.lambda_max > 0.0 && bound < damping.sigma_threshold * damping.sigma_threshold {
            return None;
        }
        r0 += m;
    }
    let jst = js.transpose();
    let mut q = q0 + jst * ch.solve(&y);
    if !b.contains(&q) {
        return None;
    }
    let mut gs = gradient_scale;
    if let GradientUse::NullSpace(g) = gradient {
        let g = (Matrix6::identity() - jst * ch.solve(&js)) * g;
        if g.iter().all(|x| x.is_finite()) {
            let (s, _) = b.max_scale(&q, &g).unwrap_or((0.0, None));
            q += g * s;
            gs = s;
        }
    }
    let mut report = [LevelReport::default(); MAX_LEVELS];
    for r in report.iter_mut().take(levels.len()) {
        r.scale = 1.0;
    }
    Some(Solution { qdot: q, report, levels: levels.len(), gradient_scale: gs })
}

/// Solve the hierarchy `levels` (highest priority first) within `b`, then add the gradient.
pub fn solve(levels: &[Level], b: &Bounds, damping: &LevelDamping, gradient: GradientUse) -> Solution {
    // The levels' minimum-norm solutions are taken from zero; `safe` is a feasible point to
    // fall back on, the hardest braking allowed. (Starting the solves from the braking
    // velocity instead would carry each fast joint's velocity into the redundant directions,
    // where no level removes it: the arm would drift along its self-motion.)
    let mut safe = b.brake();
    let mut q = Vector6::zeros();
    // Paper mode: the gradient step comes first (the part of it that fits on top of the
    // braking) and the levels add their wish on top without fighting it, as in
    // q̇ = J⁺·ẋ + k_g·∇w.
    let mut keep = Vector6::zeros();
    let mut gradient_scale = 1.0;
    if let GradientUse::Unprojected(g) = gradient {
        if g.iter().all(|x| x.is_finite()) {
            let (s, _) = b.max_scale(&safe, &g).unwrap_or((0.0, None));
            keep = g * s;
            q += keep;
            safe += keep;
            gradient_scale = s;
        }
    }
    let n_levels = levels.len().min(MAX_LEVELS);
    if let Some(sol) = unconstrained(&levels[..n_levels], b, damping, &q, &keep, gradient, gradient_scale) {
        return sol;
    }
    sns_loop(&levels[..n_levels], b, damping, (q, safe, keep), gradient, gradient_scale)
}

/// The SNS loop over the levels from start `q` (feasible fallback `safe`, gradient step `keep`).
fn sns_loop(
    levels: &[Level],
    b: &Bounds,
    damping: &LevelDamping,
    (mut q, mut safe, keep): (Vector6<f64>, Vector6<f64>, Vector6<f64>),
    gradient: GradientUse,
    mut gradient_scale: f64,
) -> Solution {
    let n_levels = levels.len();
    let mut report = [LevelReport::default(); MAX_LEVELS];
    let mut stack = Matrix6::zeros();
    let mut nh = 0;
    for (k, lv) in levels.iter().enumerate() {
        // The first level (the cabin orientation by default) is not disturbed by the gradient.
        let level_keep = if k == 0 { Vector6::zeros() } else { keep };
        let (qk, rep) = solve_level(lv, &stack, nh, &LevelStart { q, safe, keep: level_keep }, b, damping);
        q = qk;
        safe = qk;
        report[k] = rep;
        for r in 0..lv.m {
            if nh < N_JOINTS {
                stack.set_row(nh, &lv.j.row(r));
                nh += 1;
            }
        }
    }
    if !b.contains(&q) {
        q = safe;
    }
    if let GradientUse::NullSpace(g) = gradient {
        let g = constrained(&stack, nh, &Vector6::zeros()).1 * g;
        if g.iter().all(|x| x.is_finite()) {
            let (s, _) = b.max_scale(&q, &g).unwrap_or((0.0, None));
            q += g * s;
            gradient_scale = s;
        }
    }
    Solution { qdot: q, report, levels: n_levels, gradient_scale }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limits::JointLimits;
    use crate::model::Model;

    fn level(rows: &[[f64; 6]], xdot: &[f64]) -> Level {
        let mut j = Matrix6::zeros();
        let mut x = Vector6::zeros();
        for (r, row) in rows.iter().enumerate() {
            for c in 0..6 {
                j[(r, c)] = row[c];
            }
            x[r] = xdot[r];
        }
        Level { j, m: rows.len(), xdot: x }
    }

    fn wide_bounds(v: f64) -> Bounds {
        Bounds { lo: [-v; 6], hi: [v; 6], flo: [active::VELOCITY; 6], fhi: [active::VELOCITY; 6] }
    }

    const NO_DAMPING: LevelDamping = LevelDamping { lambda_max: 0.0, sigma_threshold: 0.0 };

    #[test]
    fn unconstrained_solution_is_the_minimum_norm_one() {
        let lv = level(&[[1.0, 1.0, 0.0, 0.0, 0.0, 0.0]], &[2.0]);
        let s = solve(&[lv], &wide_bounds(10.0), &NO_DAMPING, GradientUse::None);
        assert!((s.qdot - Vector6::new(1.0, 1.0, 0.0, 0.0, 0.0, 0.0)).amax() < 1e-9);
        assert_eq!(s.report[0].scale, 1.0);
    }

    #[test]
    fn saturated_joint_is_replaced_by_the_others() {
        // x = q1 + q2 + q3 wished at 3; q1 may only reach 0.5: the others take the rest.
        let lv = level(&[[1.0, 1.0, 1.0, 0.0, 0.0, 0.0]], &[3.0]);
        let mut b = wide_bounds(10.0);
        b.hi[0] = 0.5;
        let s = solve(&[lv], &b, &NO_DAMPING, GradientUse::None);
        assert!((s.qdot[0] - 0.5).abs() < 1e-9, "{:?}", s.qdot);
        assert!((s.qdot[1] + s.qdot[2] - 2.5).abs() < 1e-9);
        assert_eq!(s.report[0].saturated, 1);
        assert_eq!(s.report[0].scale, 1.0);
    }

    #[test]
    fn too_fast_a_wish_is_scaled_along_its_direction() {
        // Two rows, two joints, both velocity bound at 1: a wish of (4, 2) is scaled to (1, 0.5).
        let lv = level(&[[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]], &[4.0, 2.0]);
        let mut b = wide_bounds(0.0);
        for i in 0..2 {
            b.lo[i] = -1.0;
            b.hi[i] = 1.0;
        }
        let s = solve(&[lv], &b, &NO_DAMPING, GradientUse::None);
        assert!((s.qdot[0] - 1.0).abs() < 1e-9 && (s.qdot[1] - 0.5).abs() < 1e-9, "{:?}", s.qdot);
        assert!((s.report[0].scale - 0.25).abs() < 1e-9);
    }

    #[test]
    fn lower_level_never_disturbs_a_higher_one() {
        // Level 1: q1 − q2 = 0. Level 2: q1 = 5 (bound 1): q1 = q2 = 1 keeps level 1 exact.
        let l1 = level(&[[1.0, -1.0, 0.0, 0.0, 0.0, 0.0]], &[0.0]);
        let l2 = level(&[[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]], &[5.0]);
        let s = solve(&[l1, l2], &wide_bounds(1.0), &NO_DAMPING, GradientUse::None);
        assert!((s.qdot[0] - s.qdot[1]).abs() < 1e-9, "{:?}", s.qdot);
        assert!((s.qdot[0] - 1.0).abs() < 1e-9, "{:?}", s.qdot);
    }

    #[test]
    fn out_of_reach_by_range_gives_least_squares() {
        // 2 rows, 2 joints; joint 0 held at 0 by its range: the first row gets what joint 1
        // gives it (least squares), not a scale of 0 for both.
        let lv = level(&[[1.0, 1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]], &[2.0, 1.0]);
        let mut b = wide_bounds(0.0);
        b.lo[1] = -5.0;
        b.hi[1] = 5.0;
        b.fhi[0] = active::RANGE;
        b.flo[0] = active::RANGE;
        let s = solve(&[lv], &b, &NO_DAMPING, GradientUse::None);
        assert!(s.report[0].out_of_reach, "{:?}", s.report[0]);
        // min (q1 − 2)² + (q1 − 1)² → q1 = 1.5.
        assert!((s.qdot[1] - 1.5).abs() < 1e-6, "{:?}", s.qdot);
        assert!(s.qdot[0].abs() < 1e-12);
    }

    #[test]
    fn results_stay_inside_random_bounds() {
        // Random Jacobians, wishes and boxes (some not containing zero).
        let mut rng = crate::rng::XorShift::new(17);
        let mut r = || 2.0 * rng.next_f64() - 1.0;
        for _ in 0..2000 {
            let mut b = wide_bounds(0.0);
            for i in 0..6 {
                let (x, y) = (r() * 2.0, r() * 2.0);
                b.lo[i] = x.min(y);
                b.hi[i] = x.max(y);
                b.flo[i] = if r() > 0.0 { active::RANGE } else { active::ACCELERATION };
                b.fhi[i] = b.flo[i];
            }
            let lv1 = level(&[[r(), r(), r(), r(), r(), r()], [r(), r(), r(), r(), r(), r()]], &[r() * 5.0, r() * 5.0]);
            let rows: [[f64; 6]; 3] = std::array::from_fn(|_| std::array::from_fn(|_| r()));
            let lv2 = level(&rows, &[r() * 5.0, r() * 5.0, r() * 5.0]);
            let g = Vector6::from_fn(|_, _| r() * 3.0);
            for grad in [GradientUse::None, GradientUse::Unprojected(g), GradientUse::NullSpace(g)] {
                let s = solve(&[lv1, lv2], &b, &LevelDamping { lambda_max: 0.2, sigma_threshold: 0.05 }, grad);
                assert!(b.contains(&s.qdot), "{:?} outside {:?}", s.qdot, b);
            }
        }
    }

    #[test]
    fn fast_path_equals_the_sns_loop_when_everything_fits() {
        // Well-conditioned random hierarchies with wide bounds: the stacked minimum-norm
        // solution (fast path) and the level-by-level SNS loop agree.
        let mut rng = crate::rng::XorShift::new(23);
        let mut r = || 2.0 * rng.next_f64() - 1.0;
        let damping = LevelDamping { lambda_max: 0.2, sigma_threshold: 0.05 };
        let mut compared = 0;
        for _ in 0..500 {
            let lv1 = level(&[[r(), r(), r(), r(), r(), r()], [r(), r(), r(), r(), r(), r()]], &[r(), r()]);
            let rows: [[f64; 6]; 3] = std::array::from_fn(|_| std::array::from_fn(|_| r()));
            let lv2 = level(&rows, &[r(), r(), r()]);
            let b = wide_bounds(100.0);
            let g = Vector6::from_fn(|_, _| r());
            for grad in [GradientUse::None, GradientUse::Unprojected(g), GradientUse::NullSpace(g)] {
                let (q0, keep, gs) = match grad {
                    GradientUse::Unprojected(g) => (g, g, 1.0),
                    _ => (Vector6::zeros(), Vector6::zeros(), 1.0),
                };
                let Some(fast) = unconstrained(&[lv1, lv2], &b, &damping, &q0, &keep, grad, gs) else { continue };
                let slow = sns_loop(&[lv1, lv2], &b, &damping, (q0, b.brake() + keep, keep), grad, gs);
                assert!((fast.qdot - slow.qdot).amax() < 1e-8 * (1.0 + slow.qdot.amax()), "{:?} vs {:?}", fast.qdot, slow.qdot);
                compared += 1;
            }
        }
        assert!(compared > 1000, "only {compared} well-conditioned cases");
    }

    #[test]
    fn kr500_bounds_from_rest_contain_the_solution() {
        let m = Model::kr500();
        let l = JointLimits::of(&m);
        let b = Bounds::new(&l, &m.centres(), &Vector6::zeros(), 0.004);
        let lv = level(&[[1.0, 2.0, 3.0, 0.0, 0.0, 0.0]], &[100.0]);
        let s = solve(&[lv], &b, &NO_DAMPING, GradientUse::None);
        assert!(b.contains(&s.qdot));
        assert!(s.report[0].scale > 0.0 && s.report[0].scale < 1.0);
    }
}
