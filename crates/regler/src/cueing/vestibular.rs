//! The vestibular system as linear models: what a person perceives of a specific force
//! (otoliths) and of an angular velocity (semicircular canals). Each constant's source:
//!
//! * semicircular canals, with adaptation:
//!   ω̂/ω = τ_L τ_a s² / ((τ_L s + 1)(τ_S s + 1)(τ_a s + 1)). τ_L = 5.73 s (the long time
//!   constant of the torsion-pendulum model) and τ_a = 80 s (adaptation): Telban & Cardullo
//!   (2005), "Motion Cueing Algorithm Development: Human-Centered Linear and Nonlinear
//!   Approaches", NASA CR-2005-213747, sect. 2, after Zacharias (1978). τ_S = 0.005 s: the
//!   pendulum's short time constant (Fernandez & Goldberg 1971, 0.003–0.005 s), which only
//!   matters above 50 rad/s;
//! * otoliths: f̂/f = K (τ_a s + 1) / ((τ_L s + 1)(τ_S s + 1)), τ_a = 13.2 s, τ_L = 5.33 s,
//!   τ_S = 0.66 s, K = 0.4: Young & Meiry (1968), "A revised dynamic otolith model",
//!   Aerospace Medicine 39, 606–608 (Telban & Cardullo use the same form with their own
//!   constants). A gain of 0.8–0.9 over the band of vehicle manoeuvres (0.3–1 rad/s, where the
//!   lead–lag alone gives about τ_a/τ_L ≈ 2.5), a sustained specific force perceived at 0.4 of
//!   its size once adapted. The same model is applied to the vehicle and to the cabin, so K
//!   scales both alike.
//!
//! The references are named as the literature of motion cueing cites them; the constants were
//! not checked against the original papers here. Both models act per axis of the head frame
//! (here the cabin frame, x forward, y left, z up).

use super::filters::{Filter, Section};

/// Constants of the canal model (s).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Canals {
    /// Long time constant τ_L.
    pub tau_long: f64,
    /// Short time constant τ_S.
    pub tau_short: f64,
    /// Adaptation τ_a.
    pub tau_adapt: f64,
}

impl Default for Canals {
    fn default() -> Self {
        Canals { tau_long: 5.73, tau_short: 0.005, tau_adapt: 80.0 }
    }
}

/// Constants of the otolith model.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Otoliths {
    /// Lead τ_a (s).
    pub tau_lead: f64,
    /// Long lag τ_L (s).
    pub tau_long: f64,
    /// Short lag τ_S (s).
    pub tau_short: f64,
    /// Static gain K.
    pub gain: f64,
}

impl Default for Otoliths {
    fn default() -> Self {
        Otoliths { tau_lead: 13.2, tau_long: 5.33, tau_short: 0.66, gain: 0.4 }
    }
}

impl Canals {
    /// The model's sections.
    pub fn sections(&self) -> Vec<Section> {
        let (l, s, a) = (self.tau_long, self.tau_short, self.tau_adapt);
        vec![Section { b: [l * a, 0.0, 0.0], a: [l * a, l + a, 1.0] }, Section { b: [0.0, 0.0, 1.0], a: [0.0, s, 1.0] }]
    }
    /// A filter at step `dt` (s).
    pub fn filter(&self, dt: f64) -> Filter {
        Filter::new(&self.sections(), dt)
    }
}

impl Otoliths {
    /// The model's sections.
    pub fn sections(&self) -> Vec<Section> {
        vec![Section::lead_lag(self.tau_lead, self.tau_long, self.tau_short), Section::gain(self.gain)]
    }
    /// A filter at step `dt` (s).
    pub fn filter(&self, dt: f64) -> Filter {
        Filter::new(&self.sections(), dt)
    }
}

/// Holds an angular rate so that the canals never feel it above a limit: the rate through the
/// canal model's adaptation and long time constant (two first-order high-passes, τ_a and τ_L;
/// τ_S, which only matters above 50 rad/s, left out) stays within ±`max`. Causal, one step at
/// a time: the tilt rate of a cueing algorithm goes through it.
#[derive(Clone, Copy, Debug)]
pub struct FeltRateLimit {
    tau_long: f64,
    tau_adapt: f64,
    /// Limit (rad/s); 0: none.
    max: f64,
    /// The adaptation's low-pass of the rate, and the long time constant's low-pass of the
    /// adapted rate: the felt rate is the rate less both.
    z_adapt: f64,
    z_long: f64,
}

impl FeltRateLimit {
    /// A limit of `max` rad/s (0: none) for the canals `c`.
    pub fn new(c: &Canals, max: f64) -> FeltRateLimit {
        FeltRateLimit { tau_long: c.tau_long, tau_adapt: c.tau_adapt, max, z_adapt: 0.0, z_long: 0.0 }
    }

    /// The rate `w` (rad/s) held to the limit, then within ±`w_max`; the state advanced by
    /// `dt` s with the rate returned.
    pub fn step(&mut self, w: f64, w_max: f64, dt: f64) -> f64 {
        let mut w = w;
        if self.max > 0.0 {
            let centre = self.z_adapt + self.z_long;
            w = w.clamp(centre - self.max, centre + self.max);
        }
        let w = w.clamp(-w_max, w_max);
        let adapted = w - self.z_adapt;
        self.z_adapt += adapted * dt / self.tau_adapt;
        self.z_long += (adapted - self.z_long) * dt / self.tau_long;
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// |G(jω)| of the canal model by hand.
    fn canal_gain(w: f64) -> f64 {
        let (l, s, a) = (5.73, 0.005, 80.0);
        l * a * w * w / ((1.0 + (l * w).powi(2)) * (1.0 + (s * w).powi(2)) * (1.0 + (a * w).powi(2))).sqrt()
    }

    #[test]
    fn canal_and_otolith_responses_are_the_published_transfer_functions() {
        let c = Canals::default().filter(0.004);
        for w in [0.01, 0.1, 1.0, 10.0, 100.0] {
            assert!((c.response(w).0 - canal_gain(w)).abs() < 1e-12, "canals at {w} rad/s");
        }
        // Flat (within 3 %) from 1 to 20 rad/s; below, the long time constant takes over
        // (0.75 at 0.2 rad/s).
        assert!((c.response(0.2).0 - 0.752).abs() < 1e-3);
        for w in [1.0, 5.0, 20.0] {
            assert!((c.response(w).0 - 1.0).abs() < 0.03, "canal gain {} at {w} rad/s", c.response(w).0);
        }
        // Adaptation: a constant rotation is not felt after a while (gain 0 at ω → 0).
        assert!(c.response(1e-4).0 < 0.01);
        let o = Otoliths::default().filter(0.004);
        // Static gain 0.4; at 1 rad/s, |G| = 0.4 √(1 + 13.2²) / √((1 + 5.33²)(1 + 0.66²)) ≈ 0.815;
        // 0.8–0.9 over 0.3–1 rad/s.
        let hand = 0.4 * (1.0f64 + 13.2 * 13.2).sqrt() / ((1.0f64 + 5.33 * 5.33) * (1.0 + 0.66 * 0.66)).sqrt();
        assert!((o.response(1e-6).0 - 0.4).abs() < 1e-6 && (o.response(1.0).0 - hand).abs() < 1e-12);
        for w in [0.3, 0.5, 1.0] {
            assert!((0.8..0.91).contains(&o.response(w).0), "otolith gain {} at {w} rad/s", o.response(w).0);
        }
        // A step of specific force is perceived at about its size first, then adapts to 0.4.
        let step = Otoliths::default().filter(0.004).run(&vec![1.0; 40000]);
        let peak = step.iter().fold(0.0f64, |m, v| m.max(*v));
        assert!((0.8..1.1).contains(&peak) && (step[39999] - 0.4).abs() < 0.02, "peak {peak}, end {}", step[39999]);
    }
}
