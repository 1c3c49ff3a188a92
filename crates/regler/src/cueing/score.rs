//! How close the cabin's perceived motion comes to the vehicle's: both through the same
//! vestibular models ([`super::vestibular`]), per channel: specific force along x, y and z
//! (otoliths), angular velocity about x, y and z (canals).
//!
//! Anchored at both ends: per channel the perceived RMS error relative to a cabin that never
//! moves (whose error is the vehicle's perceived motion itself), and a combined figure that is
//! exactly 1 for a still cabin and 0 for a perfect one ([`Score::combined`]).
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

/// The vehicle's motion and the cabin's, from the cabin's path `poses` (at the vehicle's
/// step), both cut to the shorter of the two: what [`score`] compares.
pub fn along_path(v: &VehicleMotion, poses: &[Vector6<f64>]) -> (VehicleMotion, CabinMotion) {
    let n = poses.len().min(v.len());
    (VehicleMotion { dt: v.dt, acc: v.acc[..n].to_vec(), omega: v.omega[..n].to_vec() }, cabin_motion(&poses[..n], v.dt))
}

/// Perception thresholds per channel (f_x, f_y, f_z in m/s²; ω_x, ω_y, ω_z in rad/s): specific
/// force 0.17 m/s² fore-aft and sideways, 0.28 m/s² vertically; rotation 3.0°/s in roll,
/// 3.6°/s in pitch, 2.6°/s in yaw. Source: Reid & Nahon (1985), "Flight simulation motion-base
/// drive algorithms: part 1", UTIAS Report 296, as motion-cueing work tabulates them (not
/// checked against the report itself here).
pub const THRESHOLDS: [f64; 6] = [0.17, 0.17, 0.28, 0.052_359_877_559_829_9, 0.062_831_853_071_795_86, 0.045_378_560_551_852_57];

/// The channels' names, in the order of [`THRESHOLDS`].
pub const CHANNELS: [&str; 6] = ["f_x", "f_y", "f_z", "w_x", "w_y", "w_z"];

/// The longest delay (s) looked for between the vehicle's perceived motion and the cabin's.
pub const MAX_DELAY_S: f64 = 1.0;

/// The score of one channel. Perceived signals are the deviation from rest (specific force
/// less gravity's (0, 0, g), angular velocity) through the vestibular models.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Channel {
    /// "f_x", "f_y", "f_z" (m/s²), "w_x", "w_y", "w_z" (rad/s).
    pub name: &'static str,
    /// The channel's perception threshold.
    pub threshold: f64,
    /// The vehicle's perceived motion exceeds the threshold somewhere: the channel carries a
    /// cue. A silent channel is charged only for cabin motion felt above the threshold.
    pub active: bool,
    /// RMS of the vehicle's perceived signal, which is also the RMS error of a cabin that
    /// never moves.
    pub rms_vehicle: f64,
    /// RMS of the perceived difference, cabin − vehicle.
    pub rms_error: f64,
    /// `rms_error / rms_vehicle`: 1 no better than a still cabin, 0 perfect, above 1 worse than
    /// standing still (NaN where the vehicle is perceived as still).
    pub relative: f64,
    /// Largest |difference|.
    pub max_error: f64,
    /// Pearson correlation of the perceived signals (NaN if either is constant).
    pub correlation: f64,
    /// Delay (s) of the cabin's perceived signal behind the vehicle's where their
    /// cross-correlation peaks, within ±[`MAX_DELAY_S`] (negative: the cabin leads; NaN if
    /// either is constant).
    pub delay_s: f64,
    /// Time (s) of false cues: the cabin felt above threshold where the vehicle is not, or
    /// with the opposite sign.
    pub false_cue_s: f64,
    /// Time (s) of missed cues: the vehicle felt above threshold, the cabin not.
    pub missed_cue_s: f64,
    /// RMS of the cabin's perceived signal beyond the threshold (|c| − threshold where
    /// positive): what a silent channel is charged.
    pub rms_excess: f64,
}

/// The score of a run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Score {
    /// Per channel.
    pub channels: Vec<Channel>,
    /// The run's figure, anchored at both ends: 1 for a cabin that never moves, 0 for one
    /// perceived exactly as the vehicle, above 1 worse than standing still. The perceived RMS
    /// error of the active channels plus the perceived motion above threshold of the silent
    /// ones, over the active channels' perceived RMS (each channel in units of its
    /// threshold, so a channel counts by what the vehicle does there). Where no channel is
    /// active, the silent channels' excess alone (0 for a still cabin).
    pub combined: f64,
}

impl Score {
    /// The channel named `name`.
    pub fn channel(&self, name: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.name == name)
    }
}

/// The perceived signals per channel, deviation from rest: (name, vehicle, cabin), `len`
/// samples.
pub fn perceived(vehicle: &VehicleMotion, cabin: &CabinMotion, oto: &Otoliths, canals: &Canals) -> Vec<(&'static str, Vec<f64>, Vec<f64>)> {
    let fv = vehicle.specific_force();
    let n = fv.len().min(cabin.f.len());
    let rest = [0.0, 0.0, G];
    let mut out = Vec::new();
    for i in 0..3 {
        let f = || oto.filter(vehicle.dt);
        let v: Vec<f64> = fv[..n].iter().map(|x| x[i] - rest[i]).collect();
        let c: Vec<f64> = cabin.f[..n].iter().map(|x| x[i] - rest[i]).collect();
        out.push((CHANNELS[i], f().run(&v), f().run(&c)));
    }
    for i in 0..3 {
        let f = || canals.filter(vehicle.dt);
        let v: Vec<f64> = vehicle.omega[..n].iter().map(|w| w[i]).collect();
        let c: Vec<f64> = cabin.omega[..n].iter().map(|w| w[i]).collect();
        out.push((CHANNELS[3 + i], f().run(&v), f().run(&c)));
    }
    out
}

/// The score of one channel from its perceived signals (vehicle `v`, cabin `c`, step `dt`).
pub fn channel(name: &'static str, threshold: f64, v: &[f64], c: &[f64], dt: f64) -> Channel {
    Channel { delay_s: delay(v, c, dt), ..channel_without_delay(name, threshold, v, c, dt) }
}

/// [`channel`] without the delay (NaN): the tuning's many evaluations need only the figures.
fn channel_without_delay(name: &'static str, threshold: f64, v: &[f64], c: &[f64], dt: f64) -> Channel {
    let n = v.len().min(c.len());
    let (v, c) = (&v[..n], &c[..n]);
    let rms = |x: &mut dyn Iterator<Item = f64>| (x.map(|x| x * x).sum::<f64>() / n.max(1) as f64).sqrt();
    let rms_vehicle = rms(&mut v.iter().copied());
    let rms_error = rms(&mut c.iter().zip(v).map(|(c, v)| c - v));
    let felt = |x: f64| x.abs() > threshold;
    let false_cues = c.iter().zip(v).filter(|(c, v)| felt(**c) && (!felt(**v) || c.signum() != v.signum())).count();
    let missed = c.iter().zip(v).filter(|(c, v)| felt(**v) && !felt(**c)).count();
    Channel {
        name,
        threshold,
        active: v.iter().any(|x| felt(*x)),
        rms_vehicle,
        rms_error,
        relative: if rms_vehicle > 0.0 { rms_error / rms_vehicle } else { f64::NAN },
        max_error: c.iter().zip(v).fold(0.0, |m: f64, (c, v)| m.max((c - v).abs())),
        correlation: correlation(v, c),
        delay_s: f64::NAN,
        false_cue_s: false_cues as f64 * dt,
        missed_cue_s: missed as f64 * dt,
        rms_excess: rms(&mut c.iter().map(|x| (x.abs() - threshold).max(0.0))),
    }
}

/// The combined figure of channels ([`Score::combined`]).
pub fn combined(channels: &[Channel]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for c in channels {
        if c.active {
            num += c.rms_error / c.threshold;
            den += c.rms_vehicle / c.threshold;
        } else {
            num += c.rms_excess / c.threshold;
        }
    }
    if den > 0.0 {
        num / den
    } else {
        num
    }
}

/// Every channel's score, with or without the delays (the slow part).
fn channels(vehicle: &VehicleMotion, cabin: &CabinMotion, oto: &Otoliths, canals: &Canals, with_delay: bool) -> Vec<Channel> {
    let one = if with_delay { channel } else { channel_without_delay };
    perceived(vehicle, cabin, oto, canals)
        .into_iter()
        .zip(THRESHOLDS)
        .map(|((name, v, c), thr)| one(name, thr, &v, &c, vehicle.dt))
        .collect()
}

/// Score the cabin's motion against the vehicle's (both at the vehicle's step).
pub fn score(vehicle: &VehicleMotion, cabin: &CabinMotion, oto: &Otoliths, canals: &Canals) -> Score {
    let channels = channels(vehicle, cabin, oto, canals, true);
    let combined = combined(&channels);
    Score { channels, combined }
}

/// [`Score::combined`] alone (no delays computed).
pub fn combined_score(vehicle: &VehicleMotion, cabin: &CabinMotion, oto: &Otoliths, canals: &Canals) -> f64 {
    combined(&channels(vehicle, cabin, oto, canals, false))
}

/// The result of a parameter [`search`] (the tuning of `regler cue --tune`: every point scored on
/// the path the arm follows, [`super::tuning`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Tuned<P> {
    /// The best parameters found (`base` if none beat it).
    pub params: P,
    /// Their combined score by the search's evaluation (lower is better).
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

/// The lag (s) of `b` behind `a` that maximises their cross-correlation, within
/// ±[`MAX_DELAY_S`] (NaN if either is constant).
fn delay(a: &[f64], b: &[f64], dt: f64) -> f64 {
    let n = a.len().min(b.len());
    let (ma, mb) = (a[..n].iter().sum::<f64>() / n.max(1) as f64, b[..n].iter().sum::<f64>() / n.max(1) as f64);
    let max_lag = ((MAX_DELAY_S / dt).round() as usize).min(n.saturating_sub(1));
    // Every lag's sum over its overlap, at most 250 lags apart (a coarse search, then the
    // neighbourhood of its best).
    let stride = (max_lag / 125).max(1);
    let at = |lag: isize| -> f64 {
        // The overlap: a[k] against b[k + lag].
        let (from, to) = ((-lag).max(0) as usize, (n as isize - lag.max(0)) as usize);
        a[from..to].iter().zip(&b[(from as isize + lag) as usize..]).map(|(x, y)| (x - ma) * (y - mb)).sum::<f64>()
    };
    if a[..n].iter().all(|x| *x == a[0]) || b[..n].iter().all(|x| *x == b[0]) {
        return f64::NAN;
    }
    let best = |from: isize, to: isize, step: usize| {
        (from..=to).step_by(step).map(|l| (l, at(l))).fold((0isize, f64::NEG_INFINITY), |m, x| if x.1 > m.1 { x } else { m })
    };
    let (coarse, _) = best(-(max_lag as isize), max_lag as isize, stride);
    let (fine, _) = best((coarse - stride as isize).max(-(max_lag as isize)), (coarse + stride as isize).min(max_lag as isize), 1);
    fine as f64 * dt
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

    /// The cabin's motion as given specific forces and angular velocities.
    fn cabin_of(v: &VehicleMotion, f: impl Fn(usize) -> [f64; 3], w: impl Fn(usize) -> [f64; 3]) -> CabinMotion {
        CabinMotion { dt: v.dt, f: (0..v.len()).map(&f).collect(), omega: (0..v.len()).map(&w).collect() }
    }

    fn score_of(v: &VehicleMotion, c: &CabinMotion) -> Score {
        score(v, c, &Otoliths::default(), &Canals::default())
    }

    #[test]
    fn a_still_cabin_scores_exactly_one_and_a_perfect_one_zero() {
        for name in ["braking", "lane-change", "slalom", "sweep", "take-off"] {
            let v = VehicleMotion::scenario(name, 0.004).unwrap();
            let still = score_of(&v, &cabin_motion(&vec![Vector6::zeros(); v.len()], v.dt));
            assert!((still.combined - 1.0).abs() < 1e-12, "{name}: a still cabin scores {}", still.combined);
            for c in still.channels.iter().filter(|c| c.active) {
                assert!((c.relative - 1.0).abs() < 1e-12 && c.false_cue_s == 0.0, "{name}: {c:?}");
                assert!(c.missed_cue_s > 0.0, "{name}: a still cabin misses the cue in {}", c.name);
            }
            assert!(still.channels.iter().any(|c| c.active), "{name}: no active channel");
            let fv = v.specific_force();
            let same = score_of(&v, &cabin_of(&v, |k| fv[k], |k| v.omega[k]));
            assert!(same.combined.abs() < 1e-12, "{name}: a perfect cabin scores {}", same.combined);
            assert!(same.channels.iter().all(|c| c.false_cue_s == 0.0 && c.missed_cue_s == 0.0));
        }
    }

    #[test]
    fn a_sign_flipped_cue_scores_worse_than_standing_still() {
        let v = VehicleMotion::scenario("braking", 0.004).unwrap();
        let fv = v.specific_force();
        let flipped = score_of(&v, &cabin_of(&v, |k| [-fv[k][0], -fv[k][1], 2.0 * G - fv[k][2]], |k| v.omega[k].map(|w| -w)));
        assert!((flipped.combined - 2.0).abs() < 1e-9, "{}", flipped.combined);
        let fx = flipped.channel("f_x").unwrap();
        assert!(fx.relative > 1.0 && fx.false_cue_s > 1.0 && fx.correlation < -0.999, "{fx:?}");
    }

    #[test]
    fn a_rotation_below_threshold_in_a_silent_channel_costs_nothing_and_above_it_does() {
        // Braking: a perfect surge cue plus a yaw the vehicle does not make, perceived at
        // about 2°/s (below the 2.6°/s threshold), then at about 6°/s.
        let v = VehicleMotion::scenario("braking", 0.004).unwrap();
        let fv = v.specific_force();
        let yaw =
            |amp_deg: f64| move |k: usize| [0.0, 0.0, amp_deg.to_radians() * (2.0 * std::f64::consts::PI * 0.5 * k as f64 * 0.004).sin()];
        let quiet = score_of(&v, &cabin_of(&v, |k| fv[k], yaw(2.0)));
        let wz = quiet.channel("w_z").unwrap();
        assert!(!wz.active && wz.rms_excess == 0.0 && wz.rms_error > 0.01, "{wz:?}");
        assert!(quiet.combined.abs() < 1e-12, "{}", quiet.combined);
        let loud = score_of(&v, &cabin_of(&v, |k| fv[k], yaw(6.0)));
        assert!(loud.channel("w_z").unwrap().rms_excess > 0.0 && loud.combined > 0.01, "{}", loud.combined);
        assert!(loud.channel("w_z").unwrap().false_cue_s > 1.0);
    }

    #[test]
    fn the_delay_is_where_the_cross_correlation_peaks() {
        let dt = 0.004;
        let a: Vec<f64> = (0..5000).map(|k| (k as f64 * dt * 1.3).sin() + 0.5 * (k as f64 * dt * 3.1).sin()).collect();
        for lag in [0usize, 50, 120] {
            let b: Vec<f64> = (0..5000).map(|k| if k >= lag { a[k - lag] } else { 0.0 }).collect();
            let d = delay(&a, &b, dt);
            assert!((d - lag as f64 * dt).abs() < 1.5 * dt, "lag {lag}: {d}");
            let d = delay(&b, &a, dt);
            assert!((d + lag as f64 * dt).abs() < 1.5 * dt, "lead {lag}: {d}");
        }
        assert!(delay(&a, &vec![1.0; 5000], dt).is_nan());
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
