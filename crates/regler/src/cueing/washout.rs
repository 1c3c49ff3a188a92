//! The classical washout (Reid & Nahon, 1985, "Flight simulation motion-base drive
//! algorithms: part 1", UTIAS Report 296; Nahon & Reid, 1990, J. Guidance 13(2)): the vehicle's
//! acceleration, scaled and high-passed, moves the cabin and is washed out back to the neutral
//! pose; its sustained part is rendered by tilting the cabin (tilt coordination: gravity along
//! the tilted cabin feels like the sustained acceleration), at a tilt rate below the
//! perception threshold; the angular velocity, scaled and high-passed, turns the cabin.
//!
//! Every parameter is in [`WashoutParams`] (serde: a TOML file with any subset of its fields).
//! The defaults are those of the classical algorithm's usual tuning for a serial-robot
//! simulator with about ±0.5 m of travel: scale 0.5, second-order high-pass at 2.5 rad/s
//! (ζ = 1) followed by a first-order one at 0.3 rad/s (third order: the cabin comes back),
//! tilt low-pass at 3 rad/s (ζ = 1) with the tilt rate limited to 2.5°/s, below the canals'
//! threshold of about 3°/s (Groen & Bles 2004; the score's false-cue threshold), and the tilt
//! to 20°, rotational high-pass at 1 rad/s.

use super::filters::{Filter, Section};
use super::vehicle::VehicleMotion;
use super::vestibular::{Canals, FeltRateLimit};
use super::G;
use nalgebra::Vector6;

/// Parameters of the classical washout (s, rad/s, deg).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WashoutParams {
    /// Scale of the vehicle's acceleration for the translational channel.
    pub translation_scale: f64,
    /// Natural frequency of the second-order translational high-pass (rad/s).
    pub translation_hp_omega: f64,
    /// Its damping.
    pub translation_hp_zeta: f64,
    /// Break frequency of the added first-order high-pass (rad/s; 0: second order only).
    pub translation_hp_break: f64,
    /// Scale of the acceleration rendered by tilt.
    pub tilt_scale: f64,
    /// Natural frequency of the tilt low-pass (rad/s).
    pub tilt_lp_omega: f64,
    /// Its damping.
    pub tilt_lp_zeta: f64,
    /// Largest tilt rate (deg/s).
    pub tilt_rate_max_deg_s: f64,
    /// Largest rotation the tilt makes felt (deg/s; 0: not limited): the tilt rate through the
    /// canal model's long time constant (τ_L s/(τ_L s + 1), τ_L = 5.73 s), so that a reversal
    /// of the tilt (the car stops) is not felt above threshold although each rate is below it.
    pub tilt_felt_max_deg_s: f64,
    /// Largest tilt (deg).
    pub tilt_max_deg: f64,
    /// Scale of the vehicle's angular velocity.
    pub rotation_scale: f64,
    /// Break frequency of the first-order rotational high-pass (rad/s).
    pub rotation_hp_omega: f64,
}

impl Default for WashoutParams {
    fn default() -> Self {
        WashoutParams {
            translation_scale: 0.5,
            translation_hp_omega: 2.5,
            translation_hp_zeta: 1.0,
            translation_hp_break: 0.3,
            tilt_scale: 0.5,
            tilt_lp_omega: 3.0,
            tilt_lp_zeta: 1.0,
            tilt_rate_max_deg_s: 2.5,
            tilt_felt_max_deg_s: 2.5,
            tilt_max_deg: 20.0,
            rotation_scale: 0.5,
            rotation_hp_omega: 1.0,
        }
    }
}

/// The classical rotational channel: the vehicle's angular velocity scaled, high-passed (first
/// order) and integrated into cabin angles (small angles: r, p, h about x, y, z). The washout
/// and the MPC cueing share it.
#[derive(Clone, Debug)]
pub struct RotationalChannel {
    scale: f64,
    dt: f64,
    hp: [Filter; 3],
    angles: [f64; 3],
}

impl RotationalChannel {
    /// At step `dt` (s), with the scale and the high-pass break frequency (rad/s).
    pub fn new(scale: f64, hp_omega: f64, dt: f64) -> RotationalChannel {
        let hp = Section::high_pass1(hp_omega);
        RotationalChannel { scale, dt, hp: std::array::from_fn(|_| Filter::new(&[hp], dt)), angles: [0.0; 3] }
    }
    /// The cabin angles (rad) after the vehicle's angular velocity `w` (rad/s).
    pub fn step(&mut self, w: &[f64; 3]) -> [f64; 3] {
        for ((angle, hp), w) in self.angles.iter_mut().zip(&mut self.hp).zip(w) {
            *angle += hp.step(self.scale * w) * self.dt;
        }
        self.angles
    }
}

/// The classical washout as a running filter: one vehicle sample in, one cabin pose out.
#[derive(Clone, Debug)]
pub struct Washout {
    params: WashoutParams,
    dt: f64,
    neutral: Vector6<f64>,
    hp: [Filter; 3],
    lp: [Filter; 2],
    rot: RotationalChannel,
    vel: [f64; 3],
    pos: [f64; 3],
    tilt: [f64; 2],
    /// The felt-rotation limit of the tilt rate, per tilt axis.
    felt: [FeltRateLimit; 2],
}

impl Washout {
    /// A washout at step `dt` (s) around the cabin pose `neutral` (base frame), at rest.
    pub fn new(p: &WashoutParams, dt: f64, neutral: &Vector6<f64>) -> Washout {
        let mut hp_sections = vec![Section::high_pass2(p.translation_hp_omega, p.translation_hp_zeta)];
        if p.translation_hp_break > 0.0 {
            hp_sections.push(Section::high_pass1(p.translation_hp_break));
        }
        let lp = Section::low_pass2(p.tilt_lp_omega, p.tilt_lp_zeta);
        Washout {
            params: *p,
            dt,
            neutral: *neutral,
            hp: std::array::from_fn(|_| Filter::new(&hp_sections, dt)),
            lp: std::array::from_fn(|_| Filter::new(&[lp], dt)),
            rot: RotationalChannel::new(p.rotation_scale, p.rotation_hp_omega, dt),
            vel: [0.0; 3],
            pos: [0.0; 3],
            tilt: [0.0; 2],
            felt: [FeltRateLimit::new(&Canals::default(), p.tilt_felt_max_deg_s.to_radians()); 2],
        }
    }

    /// The cabin pose (x, y, z m; r, p, h rad; base frame) for the vehicle's acceleration `a`
    /// (m/s², gravity excluded) and angular velocity `w` (rad/s), vehicle frame.
    pub fn step(&mut self, a: &[f64; 3], w: &[f64; 3]) -> Vector6<f64> {
        let (p, dt) = (&self.params, self.dt);
        // One index over the axis's filter, velocity and position.
        #[allow(clippy::needless_range_loop)]
        for i in 0..3 {
            let acc = self.hp[i].step(p.translation_scale * a[i]);
            // Semi-implicit Euler: velocity first, then position.
            self.vel[i] += acc * dt;
            self.pos[i] += self.vel[i] * dt;
        }
        let turn = self.rot.step(w);
        // Gravity along the tilted cabin: f_x = −g sin(pitch), f_y = g sin(roll) (ZYX angles).
        let (rate, max_tilt) = (p.tilt_rate_max_deg_s.to_radians() * dt, p.tilt_max_deg.to_radians());
        let fx = self.lp[0].step(p.tilt_scale * a[0]);
        let fy = self.lp[1].step(p.tilt_scale * a[1]);
        let want =
            [(fy / G).clamp(-1.0, 1.0).asin().clamp(-max_tilt, max_tilt), (-fx / G).clamp(-1.0, 1.0).asin().clamp(-max_tilt, max_tilt)];
        for ((t, w), felt) in self.tilt.iter_mut().zip(want).zip(&mut self.felt) {
            *t += felt.step((w - *t) / dt, rate / dt, dt) * dt;
        }
        let (pos, tilt) = (self.pos, self.tilt);
        self.neutral + Vector6::new(pos[0], pos[1], pos[2], tilt[0] + turn[0], tilt[1] + turn[1], turn[2])
    }
}

/// Cabin poses (x, y, z m; r, p, h rad; base frame) around `neutral`, one per vehicle sample.
pub fn classical(v: &VehicleMotion, p: &WashoutParams, neutral: &Vector6<f64>) -> Vec<Vector6<f64>> {
    let mut w = Washout::new(p, v.dt, neutral);
    v.acc.iter().zip(&v.omega).map(|(a, om)| w.step(a, om)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cueing::score::cabin_motion;

    #[test]
    fn a_sustained_acceleration_is_rendered_by_tilt_at_the_rate_limit_and_washed_out_of_position() {
        let v = VehicleMotion::scenario("take-off", 0.004).unwrap();
        let p = WashoutParams { tilt_scale: 1.0, ..Default::default() };
        let poses = classical(&v, &p, &Vector6::zeros());
        // Tilt rate never above the limit (2.5°/s).
        let max_rate = poses.windows(2).map(|w| (w[1][4] - w[0][4]).abs() / v.dt).fold(0.0, f64::max);
        assert!(max_rate <= 2.5f64.to_radians() * (1.0 + 1e-9), "{}°/s", max_rate.to_degrees());
        // After settling, the cabin's specific force along x is the vehicle's 2.5 m/s² within 1 %,
        // and the position has come back to the neutral pose.
        let c = cabin_motion(&poses, v.dt);
        let end = c.f.len() - 10;
        assert!((c.f[end][0] - 2.5).abs() < 0.025, "f_x = {}", c.f[end][0]);
        assert!(poses[end].fixed_rows::<3>(0).norm() < 0.01, "{:?}", poses[end]);
        // Nose up for a forward acceleration: negative pitch.
        assert!(poses[end][4] < 0.0);
    }

    #[test]
    fn the_tilt_is_never_felt_above_threshold_not_even_when_it_reverses() {
        // Braking: the tilt builds at 2.5°/s and reverses when the car stops. Each rate is
        // below the canals' threshold, but the reversal from +2.5 to −2.5°/s is felt, through
        // the canal model, well above it; the felt-rotation limit keeps it at 2.5°/s.
        let v = VehicleMotion::scenario("braking", 0.004).unwrap();
        let felt_peak = |p: &WashoutParams| {
            let poses = classical(&v, p, &Vector6::zeros());
            let rate: Vec<f64> = poses.windows(2).map(|w| (w[1][4] - w[0][4]) / v.dt).collect();
            let felt = crate::cueing::vestibular::Canals::default().filter(v.dt).run(&rate);
            felt.iter().fold(0.0f64, |m, x| m.max(x.abs())).to_degrees()
        };
        let unlimited = felt_peak(&WashoutParams { tilt_felt_max_deg_s: 0.0, ..Default::default() });
        let limited = felt_peak(&WashoutParams::default());
        assert!(unlimited > 3.6, "without the limit the reversal is felt at {unlimited:.2}°/s");
        // Within 5 % of the limit through the full canal model (the limit uses its long time
        // constant only), below every rotation threshold (3.0°/s roll, 3.6°/s pitch).
        assert!(limited <= 2.5 * 1.05, "felt at {limited:.2}°/s (unlimited {unlimited:.2}°/s)");
    }

    #[test]
    fn braking_moves_the_cabin_back_and_returns_it() {
        let v = VehicleMotion::scenario("braking", 0.004).unwrap();
        let poses = classical(&v, &WashoutParams::default(), &Vector6::zeros());
        let min_x = poses.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min);
        assert!(min_x < -0.05 && min_x > -1.0, "{min_x}");
        // The release of the brake swings the cabin past neutral (the classical washout's
        // overshoot); it stays within the travel and comes back.
        let last = poses.last().unwrap()[0];
        let max_x = poses.iter().map(|p| p[0]).fold(f64::NEG_INFINITY, f64::max);
        assert!(max_x < 0.5 && last.abs() < max_x, "{min_x} … {max_x} … {last}");
    }
}
