//! Model-predictive motion cueing: over a horizon, the cabin accelerations and tilt rates that
//! make the cabin's *perceived* specific force closest to the vehicle's, within the cabin's
//! travel, tilt, tilt rate and acceleration bounds; one convex QP per axis (x with pitch, y
//! with roll), solved by Clarabel (interior point) every MPC step, the first input applied.
//!
//! Per axis the model is: cabin position p and velocity v (p̈ = a, the first input), tilt θ
//! (θ̇ = ω, the second input), specific force f = a + g·θ (small angles; θ is −pitch for x,
//! roll for y), and the otolith model of [`super::vestibular`] on the error f − f_vehicle. The
//! vehicle's future specific force over the horizon is taken as known (an offline run of a
//! recorded or scripted motion). The tilt rate is also felt by the canals as a rotation the
//! vehicle does not make: a sixth state per axis carries the canal model of it (τ_L s/(τ_L s+1))
//! and its error is weighted by `w_rotation`. The rotational channel is the classical one
//! (scaled, high-passed). The QP is built in sparse form (states and inputs as variables, the
//! dynamics as equality constraints); Clarabel (interior point) solves it cold each step.

// Index loops read like the prediction formulas they build.
#![allow(clippy::needless_range_loop)]

use super::vehicle::VehicleMotion;
use super::vestibular::{Canals, Otoliths};
use super::washout::RotationalChannel;
use super::G;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
use nalgebra::Vector6;

/// What the MPC knows of the vehicle's future over its horizon.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preview {
    /// The recorded future, exactly (a scripted run: the "oracle" of Grottoli et al. 2019).
    #[default]
    Perfect,
    /// None: the vehicle's present motion held over the horizon (the "constant" prediction
    /// of Grottoli et al. 2019), what a live stream allows.
    Constant,
    /// None: the vehicle's present motion decaying over the horizon, with the time constant
    /// [`DECAY_S`], to its trend (its own low-pass over [`TREND_S`]: what it has kept doing
    /// lately) — a quick change seldom lasts, a sustained one does (after the "decaying"
    /// prediction of Grottoli et al. 2019, which decays to rest); what a live stream allows.
    Decaying,
}

/// Time constant (s) of [`Preview::Decaying`]'s decay.
pub const DECAY_S: f64 = 0.5;

/// Time constant (s) of the vehicle's trend, to which [`Preview::Decaying`] decays.
pub const TREND_S: f64 = 5.0;

impl Preview {
    /// What is predicted of the vehicle `t` s ahead of sample `k`, given its value at `k`
    /// (`now`), at `k + t/dt` (`recorded`, for a perfect preview), and its trend ([`Trend`]).
    pub fn predict(&self, now: f64, recorded: f64, trend: f64, t: f64) -> f64 {
        match self {
            Preview::Perfect => recorded,
            Preview::Constant => now,
            Preview::Decaying => trend + (now - trend) * (-t / DECAY_S).exp(),
        }
    }
}

/// The vehicle's trend: a first-order low-pass of its motion over [`TREND_S`], from rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trend<const K: usize> {
    /// The trend now.
    pub value: [f64; K],
}

impl<const K: usize> Trend<K> {
    /// At `rest`.
    pub fn new(rest: [f64; K]) -> Trend<K> {
        Trend { value: rest }
    }
    /// One sample `x`, `dt` s after the last.
    pub fn step(&mut self, x: &[f64; K], dt: f64) {
        let a = 1.0 - (-dt / TREND_S).exp();
        for (v, x) in self.value.iter_mut().zip(x) {
            *v += a * (x - *v);
        }
    }
}

impl Preview {
    /// For tables: what the algorithm sees of the future.
    pub fn describe(&self, horizon_s: f64) -> String {
        match self {
            Preview::Perfect => format!("perfect, {horizon_s:.1} s"),
            Preview::Constant => "none (present held)".into(),
            Preview::Decaying => format!("none (present decaying, {DECAY_S} s)"),
        }
    }
}

/// MPC parameters (s, m, rad, weights).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MpcParams {
    /// MPC step (s): inputs are held this long; the QP is solved once per step.
    pub step: f64,
    /// Horizon (steps).
    pub horizon: usize,
    /// Weight of the perceived specific-force error.
    pub w_force: f64,
    /// Weight of the cabin's distance from neutral (washes it back).
    pub w_position: f64,
    /// Weight of the cabin velocity.
    pub w_velocity: f64,
    /// Weight of the tilt.
    pub w_tilt: f64,
    /// Weight of the input cabin acceleration.
    pub w_acceleration: f64,
    /// Weight of the input tilt rate.
    pub w_tilt_rate: f64,
    /// Weight of the perceived angular-velocity error of the tilt (canal model): the tilt rate
    /// is felt as a rotation the vehicle does not make.
    pub w_rotation: f64,
    /// Largest travel from neutral per axis (m).
    pub max_travel: f64,
    /// Largest cabin acceleration per axis (m/s²).
    pub max_acceleration: f64,
    /// Largest tilt (deg).
    pub max_tilt_deg: f64,
    /// Largest tilt rate (deg/s), below the canals' threshold.
    pub max_tilt_rate_deg_s: f64,
    /// Largest rotation the tilt makes felt (deg/s; 0: not limited): the planned tilt rate is
    /// held, causally, to within this of its own low-pass through the canals' long time
    /// constant, as the washout's ([`super::washout::WashoutParams::tilt_felt_max_deg_s`]).
    pub max_felt_tilt_deg_s: f64,
    /// Scale of the vehicle's angular velocity (rotational channel).
    pub rotation_scale: f64,
    /// Break frequency of the rotational high-pass (rad/s).
    pub rotation_hp_omega: f64,
    /// What the MPC knows of the vehicle's future.
    pub preview: Preview,
}

impl Default for MpcParams {
    fn default() -> Self {
        MpcParams {
            step: 0.05,
            horizon: 30,
            w_force: 1.0,
            w_position: 2.0,
            w_velocity: 0.5,
            w_tilt: 0.1,
            w_acceleration: 0.01,
            w_tilt_rate: 0.1,
            w_rotation: 500.0,
            max_travel: 0.3,
            max_acceleration: 2.0,
            max_tilt_deg: 20.0,
            max_tilt_rate_deg_s: 2.5,
            max_felt_tilt_deg_s: 2.5,
            rotation_scale: 1.0,
            rotation_hp_omega: 1.0,
            preview: Preview::Perfect,
        }
    }
}

/// Number of states of the per-axis model.
const NX: usize = 6;

/// Discrete per-axis model over one MPC step: state [p, v, θ, o1, o2, z] (o: the otolith
/// model's states driven by the force error; z: the canal model's adaptation state driven by
/// the tilt-rate error), inputs [a, ω], disturbances f_vehicle and the vehicle's angular
/// velocity about the tilt axis, r.
struct AxisModel {
    a: [[f64; NX]; NX],
    b: [[f64; 2]; NX],
    /// Response to f_vehicle.
    d: [f64; NX],
    /// Response to r.
    d_rot: [f64; NX],
    /// Perceived force error = c·x (the otolith model's output).
    c: [f64; NX],
}

/// The canal model over the band of cueing (0.1–10 rad/s) as one time constant: perceived
/// ω̂ = τ_L s/(τ_L s + 1)·ω, i.e. ω̂ = ω − z with ż = (ω − z)/τ_L (τ_S = 5 ms and the 80 s
/// adaptation are left out).
fn canal_tau(c: &Canals) -> f64 {
    c.tau_long
}

/// The otolith model in controllable canonical form: y = (b1 s + b0)/(s² + a1 s + a0) e.
fn otolith_continuous(o: &Otoliths) -> ([f64; 2], [f64; 2]) {
    // K (τa s + 1) / (τL τS s² + (τL + τS) s + 1), normalised to a monic denominator.
    let den = o.tau_long * o.tau_short;
    ([o.gain * o.tau_lead / den, o.gain / den], [(o.tau_long + o.tau_short) / den, 1.0 / den])
}

impl AxisModel {
    /// Discretisation over one MPC step `h` by 50 midpoint sub-steps.
    fn new(h: f64, oto: &Otoliths, canals: &Canals) -> AxisModel {
        let ([b1, b0], [a1, a0]) = otolith_continuous(oto);
        let tau_c = canal_tau(canals);
        // Continuous: ṗ = v, v̇ = a, θ̇ = ω, e = a + gθ − f_v;
        // ȯ1 = o2, ȯ2 = −a0 o1 − a1 o2 + e; perceived = b0 o1 + b1 o2; ż = (ω − r − z)/τ_c.
        let ac = |x: &[f64; NX], u: &[f64; 2], fv: f64, r: f64| -> [f64; NX] {
            let e = u[0] + G * x[2] - fv;
            [x[1], u[0], u[1], x[4], -a0 * x[3] - a1 * x[4] + e, (u[1] - r - x[5]) / tau_c]
        };
        let step = |x: [f64; NX], u: [f64; 2], fv: f64, r: f64| -> [f64; NX] {
            let n = 50;
            let dt = h / n as f64;
            let mut x = x;
            for _ in 0..n {
                // Midpoint rule.
                let k1 = ac(&x, &u, fv, r);
                let xm: [f64; NX] = std::array::from_fn(|i| x[i] + 0.5 * dt * k1[i]);
                let k2 = ac(&xm, &u, fv, r);
                x = std::array::from_fn(|i| x[i] + dt * k2[i]);
            }
            x
        };
        let mut a = [[0.0; NX]; NX];
        for j in 0..NX {
            let mut e = [0.0; NX];
            e[j] = 1.0;
            let col = step(e, [0.0; 2], 0.0, 0.0);
            for i in 0..NX {
                a[i][j] = col[i];
            }
        }
        let mut b = [[0.0; 2]; NX];
        for j in 0..2 {
            let mut u = [0.0; 2];
            u[j] = 1.0;
            let col = step([0.0; NX], u, 0.0, 0.0);
            for i in 0..NX {
                b[i][j] = col[i];
            }
        }
        let d = step([0.0; NX], [0.0; 2], 1.0, 0.0);
        let d_rot = step([0.0; NX], [0.0; 2], 0.0, 1.0);
        AxisModel { a, b, d, d_rot, c: [0.0, 0.0, 0.0, b0, b1, 0.0] }
    }
}

/// One axis's MPC: the QP built and solved for the current state and the vehicle's future.
struct AxisMpc {
    m: AxisModel,
    p: MpcParams,
    /// The current state [p, v, θ, o1, o2, z] (θ is −pitch for x, roll for y).
    x: [f64; NX],
}

impl AxisMpc {
    /// The inputs for the next step given the vehicle's specific force `fv` and angular
    /// velocity about the tilt axis `rv` over the horizon.
    ///
    /// The QP in its sparse form: the states x_1…x_n and the inputs u_0…u_{n−1} are the
    /// variables, the dynamics equality constraints; every constraint row and the cost couple
    /// neighbouring steps only, so the KKT system is banded and its factorisation cheap.
    fn solve(&self, fv: &[f64], rv: &[f64]) -> [f64; 2] {
        let n = self.p.horizon;
        let (xi, ui) = (|k: usize, i: usize| (k - 1) * NX + i, |k: usize, j: usize| NX * n + 2 * k + j);
        let nz = (NX + 2) * n;
        let m = &self.m;
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        let mut q = vec![0.0; nz];
        let mut pp = |a: usize, b: usize, v: f64| {
            if v != 0.0 {
                pi.push(a.min(b));
                pj.push(a.max(b));
                pv.push(v);
            }
        };
        // Cost /2: Σ_k w_f (c·x_k)² + w_p p_k² + w_v v_k² + w_θ θ_k² (k = 1…n)
        //        + Σ_k w_rot (ω_k − r_k − z_k)² + w_a a_k² + w_ω ω_k² (k = 0…n−1).
        let (c3, c4, w) = (m.c[3], m.c[4], &self.p);
        for k in 1..=n {
            pp(xi(k, 3), xi(k, 3), w.w_force * c3 * c3);
            pp(xi(k, 3), xi(k, 4), w.w_force * c3 * c4);
            pp(xi(k, 4), xi(k, 4), w.w_force * c4 * c4);
            pp(xi(k, 0), xi(k, 0), w.w_position);
            pp(xi(k, 1), xi(k, 1), w.w_velocity);
            pp(xi(k, 2), xi(k, 2), w.w_tilt);
        }
        for k in 0..n {
            let r = rv[k.min(rv.len() - 1)];
            pp(ui(k, 0), ui(k, 0), w.w_acceleration);
            pp(ui(k, 1), ui(k, 1), w.w_tilt_rate + w.w_rotation);
            if k == 0 {
                q[ui(0, 1)] -= w.w_rotation * (r + self.x[5]);
            } else {
                pp(xi(k, 5), xi(k, 5), w.w_rotation);
                pp(xi(k, 5), ui(k, 1), -w.w_rotation);
                q[ui(k, 1)] -= w.w_rotation * r;
                q[xi(k, 5)] += w.w_rotation * r;
            }
        }
        // Constraints A z + s = b: s = 0 for the dynamics, s ≥ 0 for the bounds.
        let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::with_capacity(NX * n + 8 * n);
        let mut row = 0;
        for k in 0..n {
            let f = fv[k.min(fv.len() - 1)];
            let r = rv[k.min(rv.len() - 1)];
            for i in 0..NX {
                // x_{k+1} − A x_k − B u_k = d f_k + d_rot r_k (+ A x_0 for k = 0).
                ai.push(row);
                aj.push(xi(k + 1, i));
                av.push(1.0);
                let mut rhs = m.d[i] * f + m.d_rot[i] * r;
                for j in 0..NX {
                    if m.a[i][j] != 0.0 {
                        if k == 0 {
                            rhs += m.a[i][j] * self.x[j];
                        } else {
                            ai.push(row);
                            aj.push(xi(k, j));
                            av.push(-m.a[i][j]);
                        }
                    }
                }
                for j in 0..2 {
                    if m.b[i][j] != 0.0 {
                        ai.push(row);
                        aj.push(ui(k, j));
                        av.push(-m.b[i][j]);
                    }
                }
                b.push(rhs);
                row += 1;
            }
        }
        let (travel, tilt, amax, rate) =
            (w.max_travel, w.max_tilt_deg.to_radians(), w.max_acceleration, w.max_tilt_rate_deg_s.to_radians());
        let mut bound = |col: usize, lim: f64| {
            for sign in [1.0, -1.0] {
                ai.push(row);
                aj.push(col);
                av.push(sign);
                b.push(lim);
                row += 1;
            }
        };
        for k in 1..=n {
            bound(xi(k, 0), travel);
            bound(xi(k, 2), tilt);
        }
        for k in 0..n {
            bound(ui(k, 0), amax);
            bound(ui(k, 1), rate);
        }
        let pcsc = CscMatrix::new_from_triplets(nz, nz, pi, pj, pv);
        let acsc = CscMatrix::new_from_triplets(row, nz, ai, aj, av);
        let cones = [SupportedConeT::ZeroConeT(NX * n), SupportedConeT::NonnegativeConeT(row - NX * n)];
        let brake = [(-self.x[1] / w.step).clamp(-amax, amax), (-self.x[2] / w.step).clamp(-rate, rate)];
        // Tolerances 1e-6 (Clarabel's defaults are 1e-8): the inputs are needed to about 1e-5 m/s²
        // and rad/s, and each solve takes about a third fewer iterations.
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(50)
            .tol_gap_abs(1e-6)
            .tol_gap_rel(1e-6)
            .tol_feas(1e-6)
            .build()
            .expect("settings");
        match DefaultSolver::new(&pcsc, &q, &acsc, &b, &cones, settings) {
            Ok(mut s) => {
                s.solve();
                let z = &s.solution.x;
                if z.len() == nz && z.iter().all(|v| v.is_finite()) {
                    [z[ui(0, 0)].clamp(-amax, amax), z[ui(0, 1)].clamp(-rate, rate)]
                } else {
                    // No usable solution: brake the cabin and level it.
                    brake
                }
            }
            Err(_) => brake,
        }
    }

    /// The same QP condensed (the inputs the only variables, states as affine functions of
    /// them): an independent build of it, to check the sparse one against.
    #[cfg(test)]
    fn solve_condensed(&self, fv: &[f64], rv: &[f64]) -> [f64; 2] {
        let (n, nu) = (self.p.horizon, 2 * self.p.horizon);
        // Predicted quantities as affine functions of U: value = base + row · U.
        // Track p, v, θ and perceived error at every step k = 1..n.
        let mut base_x = self.x;
        let mut rows_x: Vec<[Vec<f64>; NX]> = Vec::with_capacity(n);
        let mut cur: [Vec<f64>; NX] = std::array::from_fn(|_| vec![0.0; nu]);
        let mut out = Vec::with_capacity(n);
        // The perceived tilt-rate error during step k, ω_k − r_k − z_k (z before the step).
        let mut rot_rows: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n);
        for k in 0..n {
            let f = fv[k.min(fv.len() - 1)];
            let r = rv[k.min(rv.len() - 1)];
            let mut rot: Vec<f64> = cur[5].iter().map(|v| -v).collect();
            rot[2 * k + 1] += 1.0;
            rot_rows.push((rot, -r - base_x[5]));
            // x_{k+1} = A x_k + B u_k + d f + d_rot r.
            let mut next_base = [0.0; NX];
            let mut next: [Vec<f64>; NX] = std::array::from_fn(|_| vec![0.0; nu]);
            for i in 0..NX {
                next_base[i] = (0..NX).map(|j| self.m.a[i][j] * base_x[j]).sum::<f64>() + self.m.d[i] * f + self.m.d_rot[i] * r;
                for j in 0..NX {
                    if self.m.a[i][j] != 0.0 {
                        for c in 0..nu {
                            next[i][c] += self.m.a[i][j] * cur[j][c];
                        }
                    }
                }
                next[i][2 * k] += self.m.b[i][0];
                next[i][2 * k + 1] += self.m.b[i][1];
            }
            base_x = next_base;
            cur = next;
            rows_x.push(cur.clone());
            out.push(base_x);
        }
        // Cost: Σ w_f (c·x)² + w_p p² + w_v v² + w_θ θ² + w_rot (ω − r − z)² + Σ w_a a² + w_ω ω².
        let mut pm = vec![vec![0.0; nu]; nu];
        let mut q = vec![0.0; nu];
        let mut add = |w: f64, row: &[f64], b: f64| {
            if w == 0.0 {
                return;
            }
            for i in 0..nu {
                if row[i] == 0.0 {
                    continue;
                }
                q[i] += w * row[i] * b;
                for j in i..nu {
                    pm[i][j] += w * row[i] * row[j];
                }
            }
        };
        for (k, rx) in rows_x.iter().enumerate() {
            let bx = out[k];
            let perceived_row: Vec<f64> = (0..nu).map(|c| self.m.c[3] * rx[3][c] + self.m.c[4] * rx[4][c]).collect();
            add(self.p.w_force, &perceived_row, self.m.c[3] * bx[3] + self.m.c[4] * bx[4]);
            add(self.p.w_position, &rx[0], bx[0]);
            add(self.p.w_velocity, &rx[1], bx[1]);
            add(self.p.w_tilt, &rx[2], bx[2]);
            add(self.p.w_rotation, &rot_rows[k].0, rot_rows[k].1);
        }
        for k in 0..n {
            pm[2 * k][2 * k] += self.p.w_acceleration;
            pm[2 * k + 1][2 * k + 1] += self.p.w_tilt_rate;
        }
        // Constraints A U + s = b, s ≥ 0: |p_k| ≤ travel, |θ_k| ≤ tilt, |a_k| ≤ a_max, |ω_k| ≤ rate.
        let (travel, tilt, amax, rate) =
            (self.p.max_travel, self.p.max_tilt_deg.to_radians(), self.p.max_acceleration, self.p.max_tilt_rate_deg_s.to_radians());
        let mut arows: Vec<Vec<f64>> = Vec::new();
        let mut b = Vec::new();
        for (k, rx) in rows_x.iter().enumerate() {
            for (idx, lim) in [(0usize, travel), (2, tilt)] {
                arows.push(rx[idx].clone());
                b.push(lim - out[k][idx]);
                arows.push(rx[idx].iter().map(|v| -v).collect());
                b.push(lim + out[k][idx]);
            }
        }
        for c in 0..nu {
            let lim = if c % 2 == 0 { amax } else { rate };
            let mut r = vec![0.0; nu];
            r[c] = 1.0;
            arows.push(r.clone());
            b.push(lim);
            r[c] = -1.0;
            arows.push(r);
            b.push(lim);
        }
        let pcsc = csc(&pm, true);
        let acsc = csc(&arows, false);
        let cones = [SupportedConeT::NonnegativeConeT(b.len())];
        let settings = DefaultSettingsBuilder::default().verbose(false).max_iter(50).build().expect("settings");
        match DefaultSolver::new(&pcsc, &q, &acsc, &b, &cones, settings) {
            Ok(mut s) => {
                s.solve();
                let x = &s.solution.x;
                if x.len() == nu && x.iter().all(|v| v.is_finite()) {
                    [x[0].clamp(-amax, amax), x[1].clamp(-rate, rate)]
                } else {
                    // No usable solution: brake the cabin and level it.
                    [(-self.x[1] / self.p.step).clamp(-amax, amax), (-self.x[2] / self.p.step).clamp(-rate, rate)]
                }
            }
            Err(_) => [(-self.x[1] / self.p.step).clamp(-amax, amax), (-self.x[2] / self.p.step).clamp(-rate, rate)],
        }
    }
}

#[cfg(test)]
/// A dense matrix (rows) as CSC; `upper`: only the upper triangle (for P).
fn csc(rows: &[Vec<f64>], upper: bool) -> CscMatrix<f64> {
    let m = rows.len();
    let n = rows.first().map_or(0, |r| r.len());
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..n {
        for (i, r) in rows.iter().enumerate() {
            if upper && i > j {
                break;
            }
            if r[j] != 0.0 {
                rowval.push(i);
                nzval.push(r[j]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// The vehicle's angular velocity about axis `ax`'s tilt axis (x: −pitch rate, y: roll rate)
/// left after the rotational channel's share (scale `s`; its high-pass is left out).
fn tilt_axis_rate(ax: usize, w: &[f64; 3], s: f64) -> f64 {
    (1.0 - s) * if ax == 0 { -w[1] } else { w[0] }
}

/// What an MPC run gives: the cabin poses, and the QP solve times (s).
pub struct MpcRun {
    /// Cabin poses around `neutral`, one per vehicle sample.
    pub poses: Vec<Vector6<f64>>,
    /// Wall time of each QP solve (both axes), s.
    pub solve_times: Vec<f64>,
}

/// Cabin poses (x, y, z m; r, p, h rad; base frame) around `neutral` for the vehicle motion,
/// by model-predictive cueing; the QPs are solved every `p.step` s.
pub fn cue(v: &VehicleMotion, p: &MpcParams, neutral: &Vector6<f64>) -> MpcRun {
    let (oto, canals) = (Otoliths::default(), Canals::default());
    let fv = v.specific_force();
    let per_step = (p.step / v.dt).round().max(1.0) as usize;
    let mut axes = [0usize, 1].map(|_| AxisMpc { m: AxisModel::new(p.step, &oto, &canals), p: *p, x: [0.0; NX] });
    let tau_c = canal_tau(&canals);
    let mut rot = RotationalChannel::new(p.rotation_scale, p.rotation_hp_omega, v.dt);
    let (_, [a1, a0]) = otolith_continuous(&oto);
    let (mut pos, mut vel, mut tilt) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    let (mut u, mut planned) = ([[0.0; 2]; 2], [[0.0; 2]; 2]);
    // The felt-rotation limit of the tilt rate, per axis.
    let mut felt = [super::vestibular::FeltRateLimit::new(&canals, p.max_felt_tilt_deg_s.to_radians()); 2];
    let rate_max = p.max_tilt_rate_deg_s.to_radians();
    let mut poses = Vec::with_capacity(v.len());
    let mut solve_times = Vec::new();
    let mut trend = Trend::new([0.0; 4]);
    for k in 0..v.len() {
        let r = |ax: usize| tilt_axis_rate(ax, &v.omega[k], p.rotation_scale);
        trend.step(&[fv[k][0], fv[k][1], r(0), r(1)], v.dt);
        if k % per_step == 0 {
            let t0 = std::time::Instant::now();
            for (ax, mpc) in axes.iter_mut().enumerate() {
                // The vehicle's specific force at the MPC steps ahead (the tilt's sign: x is
                // reproduced by −pitch, which the model's +gθ stands for).
                let at = |s: usize| (k + (s + 1) * per_step).min(v.len() - 1);
                let t = |s: usize| (s + 1) as f64 * p.step;
                let future: Vec<f64> = (0..p.horizon).map(|s| p.preview.predict(fv[k][ax], fv[at(s)][ax], trend.value[ax], t(s))).collect();
                // The vehicle's rotation about the tilt axis that the rotational channel leaves
                // to the tilt, in the axis's θ (x: −pitch rate, y: roll rate).
                let r = |i: usize| tilt_axis_rate(ax, &v.omega[i], p.rotation_scale);
                let rot: Vec<f64> = (0..p.horizon).map(|s| p.preview.predict(r(k), r(at(s)), trend.value[2 + ax], t(s))).collect();
                mpc.x[0] = pos[ax];
                mpc.x[1] = vel[ax];
                mpc.x[2] = tilt[ax];
                planned[ax] = mpc.solve(&future, &rot);
            }

            solve_times.push(t0.elapsed().as_secs_f64());
        }
        for ax in 0..2 {
            // The planned input, its tilt rate held to the felt-rotation limit each step (the
            // limit's state moves while an input is held).
            u[ax] = [planned[ax][0], felt[ax].step(planned[ax][1], rate_max, v.dt)];
            // The otolith states advance with the true error (for the next solve).
            let e = u[ax][0] + G * tilt[ax] - fv[k][ax];
            let x = &mut axes[ax].x;
            let (o1, o2) = (x[3], x[4]);
            x[3] = o1 + v.dt * o2;
            x[4] = o2 + v.dt * (-a0 * o1 - a1 * o2 + e);
            x[5] += v.dt * (u[ax][1] - tilt_axis_rate(ax, &v.omega[k], p.rotation_scale) - x[5]) / tau_c;
            vel[ax] += u[ax][0] * v.dt;
            pos[ax] += vel[ax] * v.dt;
            tilt[ax] += u[ax][1] * v.dt;
        }
        let turn = rot.step(&v.omega[k]);
        // θ_x stands for −pitch (f_x = −g sin pitch), θ_y for roll (f_y = g sin roll).
        poses.push(neutral + Vector6::new(pos[0], pos[1], 0.0, tilt[1] + turn[0], -tilt[0] + turn[1], turn[2]));
    }
    MpcRun { poses, solve_times }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cueing::score::{cabin_motion, score};
    use crate::cueing::washout::{classical, WashoutParams};

    #[test]
    fn mpc_keeps_its_bounds_and_cues_braking_better_than_the_washout() {
        let v = VehicleMotion::scenario("braking", 0.004).unwrap();
        let p = MpcParams::default();
        let run = cue(&v, &p, &Vector6::zeros());
        let travel = run.poses.iter().map(|x| x[0].abs().max(x[1].abs())).fold(0.0, f64::max);
        let tilt_rate = run.poses.windows(2).map(|w| (w[1][4] - w[0][4]).abs() / v.dt).fold(0.0, f64::max);
        assert!(travel <= p.max_travel + 0.02, "travel {travel}");
        assert!(tilt_rate <= p.max_tilt_rate_deg_s.to_radians() * (1.0 + 1e-6), "tilt rate {}°/s", tilt_rate.to_degrees());
        let s_mpc = score(&v, &cabin_motion(&run.poses, v.dt), &Default::default(), &Default::default());
        let wash = classical(&v, &WashoutParams::default(), &Vector6::zeros());
        let s_wash = score(&v, &cabin_motion(&wash, v.dt), &Default::default(), &Default::default());
        assert!(s_mpc.combined < s_wash.combined, "mpc {} vs washout {}", s_mpc.combined, s_wash.combined);
    }

    #[test]
    fn a_prediction_is_the_recording_the_present_or_the_present_decaying_to_rest() {
        assert_eq!(Preview::Perfect.predict(1.0, 3.0, 0.0, 0.7), 3.0);
        assert_eq!(Preview::Constant.predict(1.0, 3.0, 0.0, 0.7), 1.0);
        // Halfway to the trend after τ ln 2.
        let half = DECAY_S * std::f64::consts::LN_2;
        assert!((Preview::Decaying.predict(G + 2.0, 0.0, G, half) - (G + 1.0)).abs() < 1e-12);
        assert_eq!(Preview::Decaying.predict(5.0, 0.0, 1.0, 0.0), 5.0);
        // The trend of a step is its low-pass: 1 − 1/e of the way after TREND_S.
        let mut t = Trend::new([0.0]);
        for _ in 0..2000 {
            t.step(&[1.0], TREND_S / 2000.0);
        }
        assert!((t.value[0] - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{:?}", t.value);
    }

    #[test]
    fn the_qps_canal_model_is_the_full_one_over_the_cueing_band() {
        // τ_L s/(τ_L s + 1) against Telban & Cardullo's canals with τ_S and adaptation.
        let c = Canals::default();
        let full = c.filter(0.004);
        let tau = canal_tau(&c);
        for w in [0.2, 0.5, 1.0, 2.0, 5.0, 10.0] {
            let one = tau * w / (1.0 + (tau * w).powi(2)).sqrt();
            let g = full.response(w).0;
            assert!((one - g).abs() < 0.02 * g, "at {w} rad/s: {one} against {g}");
        }
    }

    #[test]
    fn the_rotation_weight_takes_the_felt_rotation_out_of_the_tilt() {
        // Braking: the tilt that renders the sustained deceleration is felt by the canals as a
        // pitch rotation the car does not make. Weighting it lowers that error and its false
        // cues. (Not the combined score: that charges the silent pitch channel only above its
        // threshold, and the weight also costs rendered force.)
        let v = VehicleMotion::scenario("braking", 0.012).unwrap();
        let run = |w_rotation| {
            // The weight alone (the felt-rotation limit off).
            let p = MpcParams { w_rotation, max_felt_tilt_deg_s: 0.0, ..MpcParams::default() };
            let poses = cue(&v, &p, &Vector6::zeros()).poses;
            score(&v, &cabin_motion(&poses, v.dt), &Default::default(), &Default::default())
        };
        let (without, with) = (run(0.0), run(MpcParams::default().w_rotation));
        let w_y = |s: &crate::cueing::score::Score| s.channels.iter().find(|c| c.name == "w_y").unwrap().rms_error;
        assert!(w_y(&with) < 0.8 * w_y(&without), "w_y error {} against {}", w_y(&with), w_y(&without));
        let false_w_y = |s: &crate::cueing::score::Score| s.channel("w_y").unwrap().false_cue_s;
        assert!(false_w_y(&with) < false_w_y(&without), "false w_y cues {} s against {} s", false_w_y(&with), false_w_y(&without));
    }

    #[test]
    fn the_tilt_is_never_felt_above_its_limit_even_with_aggressive_weights() {
        // Braking with a fast tilt allowed and its felt rotation hardly weighted: without the
        // felt-rotation limit the tilt is felt well above threshold; with it, at its 2.5°/s
        // (within 5 %: the limit uses the canals' long time constant only).
        let v = VehicleMotion::scenario("braking", 0.004).unwrap();
        let felt_peak = |max_felt: f64| {
            let p = MpcParams { max_tilt_rate_deg_s: 6.0, w_rotation: 50.0, max_felt_tilt_deg_s: max_felt, ..Default::default() };
            let poses = cue(&v, &p, &Vector6::zeros()).poses;
            let rate: Vec<f64> = poses.windows(2).map(|w| (w[1][4] - w[0][4]) / v.dt).collect();
            let felt = Canals::default().filter(v.dt).run(&rate);
            felt.iter().fold(0.0f64, |m, x| m.max(x.abs())).to_degrees()
        };
        let (free, held) = (felt_peak(0.0), felt_peak(2.5));
        assert!(free > 3.6, "unlimited: felt at {free:.2}°/s");
        assert!(held <= 2.5 * 1.05, "felt at {held:.2}°/s (unlimited {free:.2}°/s)");
    }

    #[test]
    fn the_sparse_qp_gives_the_condensed_qps_inputs() {
        // Two builds of the same QP (states as variables with the dynamics as constraints, or
        // eliminated): the same first inputs, from states at rest and in motion, with bounds
        // active (a 6 m/s² braking asks for more than the travel and the tilt rate allow).
        let p = MpcParams::default();
        let mut mpc = AxisMpc { m: AxisModel::new(p.step, &Otoliths::default(), &Canals::default()), p, x: [0.0; NX] };
        let fv: Vec<f64> = (0..p.horizon).map(|k| if k > 3 { -6.0 } else { 0.0 }).collect();
        let rv: Vec<f64> = (0..p.horizon).map(|k| 0.02 * (k as f64 * 0.3).sin()).collect();
        for x in [[0.0; NX], [0.1, -0.2, 0.05, 0.3, -0.1, 0.01], [-0.28, 0.4, -0.3, -1.0, 0.5, -0.02]] {
            mpc.x = x;
            let (a, b) = (mpc.solve(&fv, &rv), mpc.solve_condensed(&fv, &rv));
            assert!((a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-6, "from {x:?}: {a:?} against {b:?}");
        }
    }
}
