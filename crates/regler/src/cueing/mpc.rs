//! Model-predictive motion cueing: over a horizon, the cabin accelerations and tilt rates that
//! make the cabin's *perceived* specific force closest to the vehicle's, within the cabin's
//! travel, tilt, tilt rate and acceleration bounds; one convex QP per axis (x with pitch, y
//! with roll), solved by Clarabel (interior point) every MPC step, the first input applied.
//!
//! Per axis the model is: cabin position p and velocity v (p̈ = a, the first input), tilt θ
//! (θ̇ = ω, the second input), specific force f = a + g·θ (small angles; θ is −pitch for x,
//! roll for y), and the otolith model of [`super::vestibular`] on the error f − f_vehicle. The
//! vehicle's future specific force over the horizon is taken as known (an offline run of a
//! recorded or scripted motion; live, the last sample held). The rotational channel is the
//! classical one (scaled, high-passed).

// Index loops read like the prediction formulas they build.
#![allow(clippy::needless_range_loop)]

use super::vehicle::VehicleMotion;
use super::vestibular::Otoliths;
use super::washout::RotationalChannel;
use super::G;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
use nalgebra::Vector6;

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
    /// Largest travel from neutral per axis (m).
    pub max_travel: f64,
    /// Largest cabin acceleration per axis (m/s²).
    pub max_acceleration: f64,
    /// Largest tilt (deg).
    pub max_tilt_deg: f64,
    /// Largest tilt rate (deg/s), below the canals' threshold.
    pub max_tilt_rate_deg_s: f64,
    /// Scale of the vehicle's angular velocity (rotational channel).
    pub rotation_scale: f64,
    /// Break frequency of the rotational high-pass (rad/s).
    pub rotation_hp_omega: f64,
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
            max_travel: 0.3,
            max_acceleration: 2.0,
            max_tilt_deg: 20.0,
            max_tilt_rate_deg_s: 2.5,
            rotation_scale: 0.5,
            rotation_hp_omega: 1.0,
        }
    }
}

/// Discrete per-axis model over one MPC step: state [p, v, θ, o1, o2] (o: the otolith model's
/// states driven by the force error), inputs [a, ω], disturbance f_vehicle.
struct AxisModel {
    a: [[f64; 5]; 5],
    b: [[f64; 2]; 5],
    d: [f64; 5],
    /// Perceived error = c·x (the otolith model's output).
    c: [f64; 5],
}

/// The otolith model in controllable canonical form: y = (b1 s + b0)/(s² + a1 s + a0) e.
fn otolith_continuous(o: &Otoliths) -> ([f64; 2], [f64; 2]) {
    // K (τa s + 1) / (τL τS s² + (τL + τS) s + 1), normalised to a monic denominator.
    let den = o.tau_long * o.tau_short;
    ([o.gain * o.tau_lead / den, o.gain / den], [(o.tau_long + o.tau_short) / den, 1.0 / den])
}

impl AxisModel {
    /// Discretisation over one MPC step `h` by 50 midpoint sub-steps.
    fn new(h: f64, oto: &Otoliths) -> AxisModel {
        let ([b1, b0], [a1, a0]) = otolith_continuous(oto);
        // Continuous: ṗ = v, v̇ = a, θ̇ = ω, e = a + gθ − f_v;
        // ȯ1 = o2, ȯ2 = −a0 o1 − a1 o2 + e; perceived = b0 o1 + b1 o2.
        let ac = |x: &[f64; 5], u: &[f64; 2], fv: f64| -> [f64; 5] {
            let e = u[0] + G * x[2] - fv;
            [x[1], u[0], u[1], x[4], -a0 * x[3] - a1 * x[4] + e]
        };
        let step = |x: [f64; 5], u: [f64; 2], fv: f64| -> [f64; 5] {
            let n = 50;
            let dt = h / n as f64;
            let mut x = x;
            for _ in 0..n {
                // Midpoint rule.
                let k1 = ac(&x, &u, fv);
                let xm: [f64; 5] = std::array::from_fn(|i| x[i] + 0.5 * dt * k1[i]);
                let k2 = ac(&xm, &u, fv);
                x = std::array::from_fn(|i| x[i] + dt * k2[i]);
            }
            x
        };
        let mut a = [[0.0; 5]; 5];
        for j in 0..5 {
            let mut e = [0.0; 5];
            e[j] = 1.0;
            let col = step(e, [0.0; 2], 0.0);
            for i in 0..5 {
                a[i][j] = col[i];
            }
        }
        let mut b = [[0.0; 2]; 5];
        for j in 0..2 {
            let mut u = [0.0; 2];
            u[j] = 1.0;
            let col = step([0.0; 5], u, 0.0);
            for i in 0..5 {
                b[i][j] = col[i];
            }
        }
        let d = step([0.0; 5], [0.0; 2], 1.0);
        AxisModel { a, b, d, c: [0.0, 0.0, 0.0, b0, b1] }
    }
}

/// One axis's MPC: the QP built and solved for the current state and the vehicle's future.
struct AxisMpc {
    m: AxisModel,
    p: MpcParams,
    /// The current state [p, v, θ, o1, o2] (θ is −pitch for x, roll for y).
    x: [f64; 5],
}

impl AxisMpc {
    /// The inputs for the next step given the vehicle's specific force over the horizon.
    fn solve(&self, fv: &[f64]) -> [f64; 2] {
        let (h, n) = (self.p.step, self.p.horizon);
        let nu = 2 * n;
        // Predicted quantities as affine functions of U: value = base + row · U.
        // Track p, v, θ and perceived error at every step k = 1..n.
        let mut base_x = self.x;
        let mut rows_x: Vec<[Vec<f64>; 5]> = Vec::with_capacity(n);
        let mut cur: [Vec<f64>; 5] = std::array::from_fn(|_| vec![0.0; nu]);
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let f = fv[k.min(fv.len() - 1)];
            // x_{k+1} = A x_k + B u_k + d f.
            let mut next_base = [0.0; 5];
            let mut next: [Vec<f64>; 5] = std::array::from_fn(|_| vec![0.0; nu]);
            for i in 0..5 {
                next_base[i] = (0..5).map(|j| self.m.a[i][j] * base_x[j]).sum::<f64>() + self.m.d[i] * f;
                for j in 0..5 {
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
        // Cost: Σ w_f (c·x)² + w_p p² + w_v v² + w_θ θ² + Σ w_a a² + w_ω ω².
        let mut pm = vec![vec![0.0; nu]; nu];
        let mut q = vec![0.0; nu];
        let mut add = |w: f64, row: &[f64], b: f64| {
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
                    [(-self.x[1] / h).clamp(-amax, amax), (-self.x[2] / h).clamp(-rate, rate)]
                }
            }
            Err(_) => [(-self.x[1] / h).clamp(-amax, amax), (-self.x[2] / h).clamp(-rate, rate)],
        }
    }
}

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
    let oto = Otoliths::default();
    let fv = v.specific_force();
    let per_step = (p.step / v.dt).round().max(1.0) as usize;
    let mut axes = [0usize, 1].map(|_| AxisMpc { m: AxisModel::new(p.step, &oto), p: *p, x: [0.0; 5] });
    let mut rot = RotationalChannel::new(p.rotation_scale, p.rotation_hp_omega, v.dt);
    let (_, [a1, a0]) = otolith_continuous(&oto);
    let (mut pos, mut vel, mut tilt) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    let mut u = [[0.0; 2]; 2];
    let mut poses = Vec::with_capacity(v.len());
    let mut solve_times = Vec::new();
    for k in 0..v.len() {
        if k % per_step == 0 {
            let t0 = std::time::Instant::now();
            for (ax, mpc) in axes.iter_mut().enumerate() {
                // The vehicle's specific force at the MPC steps ahead (the tilt's sign: x is
                // reproduced by −pitch, which the model's +gθ stands for).
                let future: Vec<f64> = (0..p.horizon).map(|s| fv[(k + (s + 1) * per_step).min(v.len() - 1)][ax]).collect();
                mpc.x[0] = pos[ax];
                mpc.x[1] = vel[ax];
                mpc.x[2] = tilt[ax];
                u[ax] = mpc.solve(&future);
            }
            solve_times.push(t0.elapsed().as_secs_f64());
        }
        for ax in 0..2 {
            // The otolith states advance with the true error (for the next solve).
            let e = u[ax][0] + G * tilt[ax] - fv[k][ax];
            let x = &mut axes[ax].x;
            let (o1, o2) = (x[3], x[4]);
            x[3] = o1 + v.dt * o2;
            x[4] = o2 + v.dt * (-a0 * o1 - a1 * o2 + e);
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
}
