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
//! Each step of the loop is one Cholesky factorisation: with the saturated joints' columns
//! removed, the higher levels' rows and the level's rows are stacked; the damped step above
//! is the stacked minimum-norm step with λ² added on the level's block, and σ comes from the
//! factor's diagonal block (`stacked_step`). The projector form is kept for the rare step in
//! which the higher rows lose rank. The factorisations touch only the used n×n block
//! (`dense`), so a cycle with three joints saturated (nine steps) takes about 2.6 µs.
//!
//! Fast path: when no level needs damping and the stacked rows have full rank, the exact
//! hierarchy is the minimum-norm solution of all levels stacked; if that fits the bounds it is
//! taken without the loop ([`solve`]).

use crate::kinematics::JointsN;
use crate::limits::{Bounds, LimitFlags};
use crate::linalg::{self, gram_factor, RANK_DEFICIENT_REG, RANK_TOL};
use crate::model::N_JOINTS;
use nalgebra::{SMatrix, Vector6};

/// N×N: stacked rows over the joints.
type Square<const N: usize> = SMatrix<f64, N, N>;
/// Task rows (at most six, the rest zero) over the joints.
type TaskRows<const N: usize> = SMatrix<f64, 6, N>;

/// Most priority levels.
pub const MAX_LEVELS: usize = 6;

/// One priority level: the first `m` rows of `j` and of `xdot` are used.
#[derive(Clone, Copy, Debug)]
pub struct Level<const N: usize = N_JOINTS> {
    /// Level Jacobian (rows m..6 zero).
    pub j: TaskRows<N>,
    /// Rows.
    pub m: usize,
    /// Wished level velocity ẋ_k (m/s, rad/s).
    pub xdot: Vector6<f64>,
}

/// The levels for component masks `masks` (bit c = pose component c, highest priority first):
/// each level takes the rows of `full_j` (rows x, y, z, r, p, h) and the entries of `xdot`
/// of its components.
pub fn levels_of<const N: usize>(masks: &[u8], full_j: &TaskRows<N>, xdot: &Vector6<f64>) -> [Level<N>; MAX_LEVELS] {
    let mut levels = [Level { j: TaskRows::<N>::zeros(), m: 0, xdot: Vector6::zeros() }; MAX_LEVELS];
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
    pub saturated: u32,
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
/// λ_min ≥ det / (tr/(m−1))^(m−1) of the Gram matrix (determinant `det`) first, its smallest
/// eigenvalue ([`linalg::min_eigenvalue`]) only below it.
fn smallest_singular_value<const N: usize>(x: &TaskRows<N>, m: usize, det: f64, threshold: f64) -> f64 {
    if m == 0 {
        return f64::INFINITY;
    }
    let tr: f64 = (0..m).map(|r| x.row(r).norm_squared()).sum();
    let bound = linalg::min_eigenvalue_bound(det, tr, m);
    if m == 1 || bound >= threshold * threshold {
        return bound.sqrt();
    }
    linalg::min_eigenvalue(&linalg::gram(&linalg::rows_of(x, m), m), m).sqrt()
}

/// Result of one solve.
#[derive(Clone, Copy, Debug)]
pub struct Solution<const N: usize = N_JOINTS> {
    /// Joint velocities (rad/s), inside the bounds.
    pub qdot: JointsN<N>,
    /// Per level, in priority order (first `levels` entries).
    pub report: [LevelReport; MAX_LEVELS],
    /// Number of levels.
    pub levels: usize,
    /// Fraction of the objective's gradient step that fitted.
    pub gradient_scale: f64,
}

impl<const N: usize> Solution<N> {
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

/// Cholesky factor of the Gram matrix of the first `n` rows of `a`, and those rows, if they
/// have full rank and none of the row `blocks` (start, rows) needs damping; else None.
///
/// Block k's rows, projected into the null space of the rows before it, have the Gram matrix
/// L_kk·L_kkᵀ (the diagonal block of the factor), whose smallest eigenvalue is σ_min² of the
/// projected block; a lower bound of it below σ₀² sends the caller to the exact path.
fn stacked_factor<const N: usize>(
    a: &Square<N>,
    n: usize,
    damping: &LevelDamping,
    blocks: impl Iterator<Item = (usize, usize)>,
) -> Option<(linalg::Cholesky<N>, linalg::Rows<N>)> {
    let rows = linalg::rows_of(a, n);
    let g = linalg::gram(&rows, n);
    let ch = linalg::Cholesky::new(&g, n, n, 0.0)?;
    let scale = (0..n).map(|r| g[r][r]).fold(0.0, f64::max);
    if (0..n).any(|r| ch.pivot2(r) < RANK_TOL * (1.0 + scale)) {
        return None;
    }
    if damping.lambda_max > 0.0 {
        let sigma0_2 = damping.sigma_threshold * damping.sigma_threshold;
        for (r0, m) in blocks {
            if ch.block_min_eigenvalue_bound(r0, m) < sigma0_2 {
                return None;
            }
        }
    }
    Some((ch, rows))
}

/// One step of the SNS loop of a level, by one Cholesky factorisation.
///
/// With the saturated joints' columns removed (their step is fixed), stack the higher rows
/// A and the level's rows B: G = [A; B]·[A; B]ᵀ. If A has full rank, the factor's diagonal
/// block L_BB gives L_BB·L_BBᵀ = X·Xᵀ, X = B·N the level's rows projected into what A leaves,
/// and with λ² added on that block the stacked minimum-norm step [A; B]ᵀ·G⁻¹·y equals the
/// damped hierarchical step δ₀ + Xᵀ(X·Xᵀ + λ²I)⁻¹(r − B·δ₀) (δ₀ = A⁺·c, the unique solution
/// of the same equations). So no projector N is formed. Returns (base, a, full_rank): the step
/// for s = 0, the part proportional to s, and whether X has full rank; None if A does not
/// (the saturations conflict with a higher level), for the general path.
fn stacked_step<const N: usize>(
    lv: &Level<N>,
    stack: &Square<N>,
    nh: usize,
    sat: &[bool; N],
    value: &[f64; N],
    from: &LevelStart<N>,
    damping: &LevelDamping,
) -> Option<(JointsN<N>, JointsN<N>, bool)> {
    let m = lv.m;
    let n = nh + m;
    if n > N {
        return None;
    }
    // Fixed part of the step: the saturated joints move to their values; their columns leave
    // the stack.
    let d_sat = JointsN::<N>::from_fn(|i, _| if sat[i] { value[i] - from.q[i] } else { 0.0 });
    let mut rows = linalg::rows_of(stack, n);
    for row in rows.iter_mut().take(n) {
        for (i, x) in row.iter_mut().enumerate() {
            if sat[i] {
                *x = 0.0;
            }
        }
    }
    // y: higher levels keep their velocity, the level's rows get its wish (s = 0 | s = 1 part).
    let mut y0 = -(stack * d_sat);
    let target = lv.j * (from.keep - from.q);
    let mut y1 = JointsN::<N>::zeros();
    for r in 0..m {
        y0[nh + r] += target[r];
        y1[nh + r] = lv.xdot[r];
    }
    for x in y0.iter_mut().skip(n) {
        *x = 0.0;
    }
    let g = linalg::gram(&rows, n);
    let scale = (0..n).map(|r| g[r][r]).fold(0.0, f64::max);
    let tol = RANK_TOL * (1.0 + scale);
    let sigma0_2 = damping.sigma_threshold * damping.sigma_threshold;
    let mut ch = linalg::Cholesky { l: [[0.0; N]; N], n };
    // The factor's leading block is A's alone; a failure or a small pivot on B's block is B's
    // rank: X = 0 in the rank-deficient directions, σ = 0.
    let undamped = ch.factor(&g, n, nh, 0.0);
    let level_full = undamped && (nh..n).all(|r| ch.pivot2(r) >= tol);
    // σ_min² of X: 0 if rank deficient, the cheap lower bound when that suffices, else exact.
    let sigma2 = if !level_full {
        0.0
    } else {
        let bound = ch.block_min_eigenvalue_bound(nh, m);
        if bound >= sigma0_2 || damping.lambda_max <= 0.0 {
            bound
        } else {
            ch.block_min_eigenvalue(nh, m)
        }
    };
    let shift = if damping.lambda_max > 0.0 && sigma2 < sigma0_2 {
        damping.lambda_max.powi(2) * (1.0 - sigma2 / sigma0_2)
    } else if !level_full {
        RANK_DEFICIENT_REG * (1.0 + scale)
    } else {
        0.0
    };
    if shift > 0.0 && !ch.factor(&g, n, nh, shift) {
        return None;
    }
    if (0..nh).any(|r| ch.pivot2(r) < tol) {
        return None;
    }
    let (u0, u1) = ch.solve2(&y0, &y1);
    let base = from.q + d_sat + linalg::transpose_times(&rows, n, &u0);
    Some((base, linalg::transpose_times(&rows, n, &u1), level_full))
}

/// Particular solution δ₀ = C⁺·d and projector N = I − C⁺·C for the first `nc` rows of `c`;
/// the flag is false if the rows are dependent (a saturation conflicts with higher levels).
fn constrained<const N: usize>(c: &Square<N>, nc: usize, d: &JointsN<N>) -> (JointsN<N>, Square<N>, bool) {
    if nc == 0 {
        return (JointsN::<N>::zeros(), Square::<N>::identity(), true);
    }
    match gram_factor(c, nc, 0.0) {
        Some((ch, full, _)) => {
            let ct = c.transpose();
            (ct * ch.solve(d), Square::<N>::identity() - ct * ch.solve(c), full)
        }
        None => (JointsN::<N>::zeros(), Square::<N>::identity(), false),
    }
}

/// The joint whose bound limits a move from `base` along `dir` most, or (if `base` is outside)
/// the joint of `full` furthest outside; saturated joints excluded. Returns the joint and
/// whether its upper bound is the violated one.
fn critical_joint<const N: usize>(
    b: &Bounds<N>,
    base: &JointsN<N>,
    dir: &JointsN<N>,
    full: &JointsN<N>,
    sat: &[bool; N],
) -> Option<(usize, bool)> {
    let mut best: Option<(usize, bool)> = None;
    let mut key = f64::INFINITY;
    let base_ok = b.contains(base);
    for i in (0..N).filter(|&i| !sat[i]) {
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
struct LevelStart<const N: usize> {
    q: JointsN<N>,
    safe: JointsN<N>,
    keep: JointsN<N>,
}

/// One step of the SNS loop of a level in the projector form (module doc): δ₀ = C⁺·d and
/// X = J_k·(I − C⁺C) with C the higher rows and the saturated joints' unit rows. Used where
/// the higher rows lose rank under the saturations; None if the last saturation conflicts
/// with a higher level. Returns (base, a, full_rank) as [`stacked_step`].
fn projected_step<const N: usize>(
    lv: &Level<N>,
    higher: &Square<N>,
    nh: usize,
    sat: &[bool; N],
    value: &[f64; N],
    from: &LevelStart<N>,
    damping: &LevelDamping,
) -> Option<(JointsN<N>, JointsN<N>, bool)> {
    let mut c = Square::<N>::zeros();
    let mut d = JointsN::<N>::zeros();
    for r in 0..nh {
        c.set_row(r, &higher.row(r));
    }
    let mut nc = nh;
    for i in (0..N).filter(|&i| sat[i]) {
        if nc == N {
            return None;
        }
        c[(nc, i)] = 1.0;
        d[nc] = value[i] - from.q[i];
        nc += 1;
    }
    let (d0, n, c_ok) = constrained(&c, nc, &d);
    if !c_ok && nc > nh {
        return None;
    }
    // No constraint: the projector is the identity.
    let x = if nc == 0 { lv.j } else { lv.j * n };
    let (ch0, full_rank, det) = gram_factor(&x, lv.m, 0.0)?;
    // A rank-deficient X has σ = 0 (to rounding): full damping.
    let sigma = if full_rank { smallest_singular_value(&x, lv.m, det, damping.sigma_threshold) } else { 0.0 };
    let ch = if sigma < damping.sigma_threshold && damping.lambda_max > 0.0 {
        let l2 = damping.lambda_max.powi(2) * (1.0 - (sigma / damping.sigma_threshold).powi(2));
        gram_factor(&x, lv.m, l2).map_or(ch0, |(c2, _, _)| c2)
    } else {
        ch0
    };
    let xt = x.transpose();
    let base0 = from.q + d0;
    Some((base0 - xt * ch.solve(&(lv.j * base0 - lv.j * from.keep)), xt * ch.solve(&lv.xdot), full_rank))
}

/// Solve one level from the higher levels' result.
fn solve_level<const N: usize>(
    lv: &Level<N>,
    higher: &Square<N>,
    nh: usize,
    from: &LevelStart<N>,
    b: &Bounds<N>,
    damping: &LevelDamping,
) -> (JointsN<N>, LevelReport) {
    let LevelStart { q: q_prev, safe, .. } = from;
    let mut sat = [false; N];
    let mut value = [0.0; N];
    let mut any_range = false;
    let mut least_squares = false;
    let mut out_of_reach = false;
    let mut best: Option<(f64, JointsN<N>)> = None;
    let mut last_full = *q_prev;
    let sat_mask = |sat: &[bool; N]| (0..N).filter(|&i| sat[i]).fold(0u32, |m, i| m | (1 << i));
    let mut stack = *higher;
    for r in 0..lv.m.min(N.saturating_sub(nh)) {
        stack.set_row(nh + r, &lv.j.row(r));
    }
    for nsat in 0..=N {
        let nc = nh + nsat;
        if nc > N {
            break;
        }
        let (mut base, mut a, full_rank) = match stacked_step(lv, &stack, nh, &sat, &value, from, damping) {
            Some(step) => step,
            None => match projected_step(lv, higher, nh, &sat, &value, from, damping) {
                Some(step) => step,
                // The last saturation cannot be made without disturbing a higher level.
                None => break,
            },
        };
        if !full_rank && nsat > 0 && !least_squares {
            if any_range {
                least_squares = true;
                out_of_reach = true;
            } else {
                break;
            }
        }
        // Saturated joints sit on their value (to rounding; a conflict stays visible), and a
        // base off its bounds by rounding only is put back on them.
        for i in 0..N {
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
        any_range |= (if up { b.fhi[i] } else { b.flo[i] }) == LimitFlags::RANGE;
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
pub enum GradientUse<const N: usize = N_JOINTS> {
    /// No gradient.
    None,
    /// Added unprojected (the paper's mode): may disturb the tasks, never a bound.
    Unprojected(JointsN<N>),
    /// Projected into the null space of every task row.
    NullSpace(JointsN<N>),
}

/// The fast path: when no level needs damping and the stacked rows have full rank, the exact
/// hierarchical solution is the minimum-norm solution of all levels stacked (each level's
/// step lies in the row space of the stack), and each level's projected Gram matrix is the
/// diagonal block of the stacked Cholesky factor. One factorisation then gives the solution
/// and the damping test; if the result fits the bounds it is the optimum the SNS loop would
/// approach, so the loop is skipped. `q0` is the start (the fitted paper-mode gradient step,
/// `keep`, which every level but the first leaves alone). None: take the SNS loop.
fn unconstrained<const N: usize>(
    levels: &[Level<N>],
    b: &Bounds<N>,
    damping: &LevelDamping,
    q0: &JointsN<N>,
    keep: &JointsN<N>,
    gradient: GradientUse<N>,
    gradient_scale: f64,
) -> Option<Solution<N>> {
    let mut js = Square::<N>::zeros();
    let mut y = JointsN::<N>::zeros();
    let mut n = 0;
    for (k, lv) in levels.iter().enumerate() {
        let cancel = if k == 0 { lv.j * keep } else { Vector6::zeros() };
        for r in 0..lv.m {
            if n == N {
                return None;
            }
            js.set_row(n, &lv.j.row(r));
            y[n] = lv.xdot[r] - cancel[r];
            n += 1;
        }
    }
    let mut r0 = 0;
    let (ch, rows) = stacked_factor(
        &js,
        n,
        damping,
        levels.iter().map(|lv| {
            r0 += lv.m;
            (r0 - lv.m, lv.m)
        }),
    )?;
    let mut q = q0 + linalg::transpose_times(&rows, n, &ch.solve(&y));
    if !b.contains(&q) {
        return None;
    }
    let mut gs = gradient_scale;
    if let GradientUse::NullSpace(g) = gradient {
        let g = g - linalg::transpose_times(&rows, n, &ch.solve(&(js * g)));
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
pub fn solve<const N: usize>(levels: &[Level<N>], b: &Bounds<N>, damping: &LevelDamping, gradient: GradientUse<N>) -> Solution<N> {
    // The levels' minimum-norm solutions are taken from zero; `safe` is a feasible point to
    // fall back on, the hardest braking allowed. (Starting the solves from the braking
    // velocity instead would carry each fast joint's velocity into the redundant directions,
    // where no level removes it: the arm would drift along its self-motion.)
    let mut safe = b.brake();
    let mut q = JointsN::<N>::zeros();
    // Paper mode: the gradient step comes first (the part of it that fits on top of the
    // braking) and the levels add their wish on top without fighting it, as in
    // q̇ = J⁺·ẋ + k_g·∇w.
    let mut keep = JointsN::<N>::zeros();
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
fn sns_loop<const N: usize>(
    levels: &[Level<N>],
    b: &Bounds<N>,
    damping: &LevelDamping,
    (mut q, mut safe, keep): (JointsN<N>, JointsN<N>, JointsN<N>),
    gradient: GradientUse<N>,
    mut gradient_scale: f64,
) -> Solution<N> {
    let n_levels = levels.len();
    let mut report = [LevelReport::default(); MAX_LEVELS];
    let mut stack = Square::<N>::zeros();
    let mut nh = 0;
    for (k, lv) in levels.iter().enumerate() {
        // The first level (the cabin orientation by default) is not disturbed by the gradient.
        let level_keep = if k == 0 { JointsN::<N>::zeros() } else { keep };
        let (qk, rep) = solve_level(lv, &stack, nh, &LevelStart { q, safe, keep: level_keep }, b, damping);
        q = qk;
        safe = qk;
        report[k] = rep;
        for r in 0..lv.m {
            if nh < N {
                stack.set_row(nh, &lv.j.row(r));
                nh += 1;
            }
        }
    }
    if !b.contains(&q) {
        q = safe;
    }
    if let GradientUse::NullSpace(g) = gradient {
        let g = constrained(&stack, nh, &JointsN::<N>::zeros()).1 * g;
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
    use nalgebra::Matrix6;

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
        Bounds { lo: [-v; 6], hi: [v; 6], flo: [LimitFlags::VELOCITY; 6], fhi: [LimitFlags::VELOCITY; 6] }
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
        b.fhi[0] = LimitFlags::RANGE;
        b.flo[0] = LimitFlags::RANGE;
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
                b.flo[i] = if r() > 0.0 { LimitFlags::RANGE } else { LimitFlags::ACCELERATION };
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
    fn stacked_step_equals_the_projector_form() {
        // Random higher rows, level rows, saturations (values and start), damping on and off:
        // where the stacked factorisation applies it gives the projector form's step.
        let mut rng = crate::rng::XorShift::new(41);
        let mut r = || 2.0 * rng.next_f64() - 1.0;
        let mut compared = [0usize; 2];
        for case in 0..3000 {
            let nh = case % 3;
            let m = 1 + case % 3;
            let nsat = case % 4;
            let mut higher = Matrix6::zeros();
            for row in 0..nh {
                for c in 0..6 {
                    higher[(row, c)] = r();
                }
            }
            let rows: Vec<[f64; 6]> = (0..m).map(|_| std::array::from_fn(|_| r())).collect();
            let xdot: Vec<f64> = (0..m).map(|_| r() * 3.0).collect();
            let mut lv = level(&rows, &xdot);
            // Every fourth case nearly singular: the last row close to the first.
            if case % 4 == 3 && m > 1 {
                let first = lv.j.row(0).into_owned();
                let noise = nalgebra::RowVector6::from_fn(|_, _| 0.01 * r());
                lv.j.set_row(m - 1, &(first + noise));
            }
            let mut sat = [false; 6];
            let mut value = [0.0; 6];
            for i in 0..nsat {
                let j = (case + 2 * i) % 6;
                sat[j] = true;
                value[j] = r();
            }
            let from = LevelStart {
                q: Vector6::from_fn(|_, _| r()),
                safe: Vector6::zeros(),
                keep: if case % 2 == 0 { Vector6::from_fn(|_, _| r()) } else { Vector6::zeros() },
            };
            let damping = if case % 5 == 0 { NO_DAMPING } else { LevelDamping { lambda_max: 0.2, sigma_threshold: 0.3 } };
            let mut stack = higher;
            for row in 0..m.min(6 - nh) {
                stack.set_row(nh + row, &lv.j.row(row));
            }
            let Some((b1, a1, f1)) = stacked_step(&lv, &stack, nh, &sat, &value, &from, &damping) else { continue };
            let Some((b2, a2, f2)) = projected_step(&lv, &higher, nh, &sat, &value, &from, &damping) else { continue };
            assert_eq!(f1, f2, "case {case}: rank flags differ");
            if !f1 {
                // Rank deficient: the two regularise differently (to about 1e-8).
                continue;
            }
            let tol = 1e-7 * (1.0 + b2.amax() + a2.amax());
            assert!((b1 - b2).amax() < tol && (a1 - a2).amax() < tol, "case {case}: {b1:?} {a1:?} vs {b2:?} {a2:?}");
            compared[usize::from(damping.lambda_max > 0.0)] += 1;
        }
        assert!(compared[0] > 300 && compared[1] > 1500, "compared {compared:?}");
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
