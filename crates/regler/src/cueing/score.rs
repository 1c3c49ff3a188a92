//! How close the cabin's perceived motion comes to the vehicle's: both through the same
//! vestibular models ([`super::vestibular`]), per channel: specific force along x and y
//! (otoliths), angular velocity about x, y and z (canals).
//!
//! The cabin's motion comes from its poses over time (the controller's actual path, not the
//! desired one): specific force f = Rᵀ (p̈ − g) in the cabin frame, angular velocity ω from
//! the change of R, both by central differences.

use super::vehicle::VehicleMotion;
use super::vestibular::{Canals, Otoliths};
use super::G;
use nalgebra::{Matrix3, Vector3, Vector6};

/// Specific force (m/s²) and angular velocity (rad/s) of the cabin in its own frame, per sample.
#[derive(Clone, Debug)]
pub struct CabinMotion {
    /// Sample step (s).
    pub dt: f64,
    /// Specific force.
    pub f: Vec<[f64; 3]>,
    /// Angular velocity.
    pub omega: Vec<[f64; 3]>,
}

/// The cabin's motion from its poses (x, y, z, r, p, h; base frame, z up), every `dt` s.
pub fn cabin_motion(poses: &[Vector6<f64>], dt: f64) -> CabinMotion {
    let n = poses.len();
    let rot = |k: usize| -> Matrix3<f64> { crate::euler::to_matrix(&Vector3::new(poses[k][3], poses[k][4], poses[k][5])) };
    let pos = |k: usize| -> Vector3<f64> { poses[k].fixed_rows::<3>(0).into_owned() };
    let (mut f, mut omega) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        let acc = if n >= 3 {
            let c = k.clamp(1, n - 2);
            (pos(c + 1) - 2.0 * pos(c) + pos(c - 1)) / (dt * dt)
        } else {
            Vector3::zeros()
        };
        let r = rot(k);
        let fs = r.transpose() * (acc + Vector3::new(0.0, 0.0, G));
        // ω in the cabin frame from Rᵀ Ṙ (skew part).
        let w = if b > a {
            let d = r.transpose() * (rot(b) - rot(a)) / ((b - a) as f64 * dt);
            Vector3::new(0.5 * (d[(2, 1)] - d[(1, 2)]), 0.5 * (d[(0, 2)] - d[(2, 0)]), 0.5 * (d[(1, 0)] - d[(0, 1)]))
        } else {
            Vector3::zeros()
        };
        f.push([fs.x, fs.y, fs.z]);
        omega.push([w.x, w.y, w.z]);
    }
    CabinMotion { dt, f, omega }
}

/// Perception thresholds used for false cues: specific force 0.17 m/s², angular velocity
/// 3°/s (Reid & Nahon, 1985; Benson, 1986).
pub const THRESHOLDS: (f64, f64) = (0.17, 0.052_359_877_559_829_9);

/// The false-cue threshold of a channel by its name (f_…: specific force, w_…: angular velocity).
fn threshold(name: &str) -> f64 {
    if name.starts_with('f') {
        THRESHOLDS.0
    } else {
        THRESHOLDS.1
    }
}

/// The score of one channel.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Channel {
    /// "f_x", "f_y" (m/s²), "w_x", "w_y", "w_z" (rad/s).
    pub name: &'static str,
    /// RMS of the vehicle's perceived signal.
    pub rms_vehicle: f64,
    /// RMS of the perceived difference, cabin − vehicle.
    pub rms_error: f64,
    /// Largest |difference|.
    pub max_error: f64,
    /// Pearson correlation of the perceived signals (NaN if either is constant).
    pub correlation: f64,
    /// Time (s) the cabin gave a false cue: perceived above threshold with the opposite sign.
    pub false_cue_s: f64,
}

/// The score of a run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Score {
    /// Per channel.
    pub channels: Vec<Channel>,
    /// Mean over channels of the RMS error relative to the vehicle's RMS (the threshold for a
    /// channel the vehicle does not use): 0 is perfect; lower is better.
    pub combined: f64,
}

/// The perceived signals per channel: (name, vehicle, cabin), `len` samples.
pub fn perceived(vehicle: &VehicleMotion, cabin: &CabinMotion, oto: &Otoliths, canals: &Canals) -> Vec<(&'static str, Vec<f64>, Vec<f64>)> {
    let fv = vehicle.specific_force();
    let n = fv.len().min(cabin.f.len());
    let chan = |model: &dyn Fn() -> super::filters::Filter, v: Vec<f64>, c: Vec<f64>| (model().run(&v), model().run(&c));
    let mut out = Vec::new();
    for (i, name) in [(0, "f_x"), (1, "f_y")] {
        let (v, c) = chan(&|| oto.filter(vehicle.dt), fv[..n].iter().map(|f| f[i]).collect(), cabin.f[..n].iter().map(|f| f[i]).collect());
        out.push((name, v, c));
    }
    for (i, name) in [(0, "w_x"), (1, "w_y"), (2, "w_z")] {
        let (v, c) = chan(
            &|| canals.filter(vehicle.dt),
            vehicle.omega[..n].iter().map(|w| w[i]).collect(),
            cabin.omega[..n].iter().map(|w| w[i]).collect(),
        );
        out.push((name, v, c));
    }
    out
}

/// Score the cabin's motion against the vehicle's (both at the vehicle's step).
pub fn score(vehicle: &VehicleMotion, cabin: &CabinMotion, oto: &Otoliths, canals: &Canals) -> Score {
    let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt();
    let channels: Vec<Channel> = perceived(vehicle, cabin, oto, canals)
        .into_iter()
        .map(|(name, v, c)| {
            let thr = threshold(name);
            let err: Vec<f64> = c.iter().zip(&v).map(|(c, v)| c - v).collect();
            // Above threshold against a still vehicle, or with the opposite sign.
            let false_cues = c.iter().zip(&v).filter(|(c, v)| c.abs() > thr && (v.abs() <= 1e-9 || c.signum() != v.signum())).count();
            Channel {
                name,
                rms_vehicle: rms(&v),
                rms_error: rms(&err),
                max_error: err.iter().fold(0.0, |m: f64, e| m.max(e.abs())),
                correlation: correlation(&v, &c),
                false_cue_s: false_cues as f64 * vehicle.dt,
            }
        })
        .collect();
    let combined = channels.iter().map(|c| c.rms_error / c.rms_vehicle.max(threshold(c.name))).sum::<f64>() / channels.len() as f64;
    Score { channels, combined }
}

/// The combined score of cabin poses taken as the cabin's motion (the desired poses: the
/// controller follows them to within millimetres when they stay in the envelope).
pub fn desired_score(v: &VehicleMotion, poses: &[Vector6<f64>]) -> f64 {
    score(v, &cabin_motion(poses, v.dt), &Otoliths::default(), &Canals::default()).combined
}

/// The result of a parameter [`search`] (the washout's and the MPC's tuning).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Tuned<P> {
    /// The best parameters found (`base` if none beat it).
    pub params: P,
    /// Their combined score on the desired cabin motion (lower is better).
    pub score: f64,
    /// The score of `base` (∞ if it is out of bounds).
    pub default_score: f64,
    /// Points tried.
    pub tried: usize,
    /// Points within the bounds.
    pub feasible: usize,
}

/// The point of `points` with the lowest score, `eval` giving None for a point out of bounds;
/// parallel over the points. `base` is the point to beat.
pub fn search<P: Copy + Send + Sync>(points: &[P], base: &P, eval: impl Fn(&P) -> Option<f64> + Sync) -> Tuned<P> {
    use rayon::prelude::*;
    let results: Vec<Option<f64>> = points.par_iter().map(&eval).collect();
    let default_score = eval(base).unwrap_or(f64::INFINITY);
    let feasible = results.iter().filter(|r| r.is_some()).count();
    let (params, score) = points.iter().zip(&results).filter_map(|(p, s)| s.map(|s| (*p, s))).fold((*base, default_score), |best, cand| {
        if cand.1 < best.1 {
            cand
        } else {
            best
        }
    });
    Tuned { params, score, default_score, tried: points.len(), feasible }
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        f64::NAN
    } else {
        sab / (saa * sbb).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cabin_moving_like_the_vehicle_scores_perfectly_and_a_still_one_does_not() {
        // A cabin that accelerates exactly like the vehicle along x (no tilt): same perception.
        let v = VehicleMotion::scenario("braking", 0.004).unwrap();
        let (mut vel, mut x) = (0.0, 0.0);
        let poses: Vec<Vector6<f64>> = v
            .acc
            .iter()
            .map(|a| {
                let p = Vector6::new(x, 0.0, 0.0, 0.0, 0.0, 0.0);
                vel += a[0] * v.dt;
                x += vel * v.dt;
                p
            })
            .collect();
        let s = score(&v, &cabin_motion(&poses, v.dt), &Otoliths::default(), &Canals::default());
        let fx = &s.channels[0];
        assert!(fx.rms_error < 0.02 * fx.rms_vehicle && fx.correlation > 0.999, "{fx:?}");
        let still = vec![Vector6::zeros(); v.len()];
        let s2 = score(&v, &cabin_motion(&still, v.dt), &Otoliths::default(), &Canals::default());
        assert!((s2.channels[0].rms_error - s2.channels[0].rms_vehicle).abs() < 1e-9 && s2.combined > s.combined);
    }

    #[test]
    fn tilt_gives_specific_force_and_turning_gives_angular_velocity() {
        // Pitched 10° nose up and turning at 0.2 rad/s about z.
        let dt = 0.01;
        let poses: Vec<Vector6<f64>> = (0..100).map(|k| Vector6::new(0.0, 0.0, 0.0, 0.0, -0.1745, 0.2 * k as f64 * dt)).collect();
        let c = cabin_motion(&poses, dt);
        assert!((c.f[50][0] - G * 0.1745f64.sin()).abs() < 1e-9, "{:?}", c.f[50]);
        // ω in the cabin frame: the z rotation seen from a pitched cabin.
        let w = Vector3::from(c.omega[50]);
        assert!((w.norm() - 0.2).abs() < 1e-6, "{w:?}");
    }
}
