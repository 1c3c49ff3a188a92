//! Linear filters for motion cueing: continuous transfer functions as cascades of first- and
//! second-order sections, run at a fixed step by the bilinear (Tustin) transform, and their
//! exact frequency response for tests and pictures.

/// One section b(s)/a(s) with b, a of degree ≤ 2: `(b2 s² + b1 s + b0) / (a2 s² + a1 s + a0)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Section {
    /// Numerator b2, b1, b0.
    pub b: [f64; 3],
    /// Denominator a2, a1, a0 (not all zero).
    pub a: [f64; 3],
}

impl Section {
    /// Second-order high-pass s² / (s² + 2ζω s + ω²) (ω rad/s).
    pub fn high_pass2(omega: f64, zeta: f64) -> Section {
        Section { b: [1.0, 0.0, 0.0], a: [1.0, 2.0 * zeta * omega, omega * omega] }
    }
    /// First-order high-pass s / (s + ω).
    pub fn high_pass1(omega: f64) -> Section {
        Section { b: [0.0, 1.0, 0.0], a: [0.0, 1.0, omega] }
    }
    /// Second-order low-pass ω² / (s² + 2ζω s + ω²).
    pub fn low_pass2(omega: f64, zeta: f64) -> Section {
        Section { b: [0.0, 0.0, omega * omega], a: [1.0, 2.0 * zeta * omega, omega * omega] }
    }
    /// (τ_n s + 1) / ((τ_1 s + 1)(τ_2 s + 1)), the lead–lag form of the vestibular models.
    pub fn lead_lag(tau_n: f64, tau_1: f64, tau_2: f64) -> Section {
        Section { b: [0.0, tau_n, 1.0], a: [tau_1 * tau_2, tau_1 + tau_2, 1.0] }
    }
    /// Gain k.
    pub fn gain(k: f64) -> Section {
        Section { b: [0.0, 0.0, k], a: [0.0, 0.0, 1.0] }
    }

    /// The response at angular frequency `w` (rad/s): (re, im).
    pub fn response(&self, w: f64) -> (f64, f64) {
        // (b0 − b2 w²) + j b1 w over (a0 − a2 w²) + j a1 w.
        let (nr, ni) = (self.b[2] - self.b[0] * w * w, self.b[1] * w);
        let (dr, di) = (self.a[2] - self.a[0] * w * w, self.a[1] * w);
        let d = dr * dr + di * di;
        ((nr * dr + ni * di) / d, (ni * dr - nr * di) / d)
    }
}

/// A cascade of sections run at step `dt` (s): one input, one output per call.
#[derive(Clone, Debug)]
pub struct Filter {
    sections: Vec<Section>,
    /// Discrete coefficients per section: (b0, b1, b2, a1, a2) of
    /// y[n] = b0 x[n] + b1 x[n−1] + b2 x[n−2] − a1 y[n−1] − a2 y[n−2].
    coef: Vec<[f64; 5]>,
    /// Per section: x[n−1], x[n−2], y[n−1], y[n−2].
    state: Vec<[f64; 4]>,
}

impl Filter {
    /// The cascade `sections` discretised by Tustin at step `dt` (s).
    pub fn new(sections: &[Section], dt: f64) -> Filter {
        let k = 2.0 / dt;
        let coef = sections
            .iter()
            .map(|s| {
                // s = k (1 − z⁻¹)/(1 + z⁻¹); multiply through by (1 + z⁻¹)².
                let poly = |c: &[f64; 3]| {
                    let (c2, c1, c0) = (c[0] * k * k, c[1] * k, c[2]);
                    [c2 + c1 + c0, 2.0 * (c0 - c2), c2 - c1 + c0]
                };
                let (bn, an) = (poly(&s.b), poly(&s.a));
                [bn[0] / an[0], bn[1] / an[0], bn[2] / an[0], an[1] / an[0], an[2] / an[0]]
            })
            .collect();
        Filter { sections: sections.to_vec(), coef, state: vec![[0.0; 4]; sections.len()] }
    }

    /// One step: the output for input `x`.
    pub fn step(&mut self, x: f64) -> f64 {
        let mut v = x;
        for (c, st) in self.coef.iter().zip(self.state.iter_mut()) {
            let y = c[0] * v + c[1] * st[0] + c[2] * st[1] - c[3] * st[2] - c[4] * st[3];
            *st = [v, st[0], y, st[2]];
            v = y;
        }
        v
    }

    /// The whole input signal filtered (from rest).
    pub fn run(mut self, xs: &[f64]) -> Vec<f64> {
        xs.iter().map(|&x| self.step(x)).collect()
    }

    /// The continuous response at `w` (rad/s): (gain, phase rad).
    pub fn response(&self, w: f64) -> (f64, f64) {
        let (mut re, mut im) = (1.0, 0.0);
        for s in &self.sections {
            let (a, b) = s.response(w);
            (re, im) = (re * a - im * b, re * b + im * a);
        }
        ((re * re + im * im).sqrt(), im.atan2(re))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Gain and phase of the filter's steady response to a sine, measured by correlation over
    /// whole periods after the transient.
    fn measured(f: Filter, w: f64, dt: f64) -> (f64, f64) {
        let period = 2.0 * PI / w;
        let n = ((20.0 * period + 60.0) / dt) as usize;
        let xs: Vec<f64> = (0..n).map(|i| (w * i as f64 * dt).sin()).collect();
        let ys = f.run(&xs);
        let m = (10.0 * period / dt) as usize;
        let (mut s, mut c) = (0.0, 0.0);
        for (i, y) in ys.iter().enumerate().skip(n - m) {
            let t = i as f64 * dt;
            s += y * (w * t).sin();
            c += y * (w * t).cos();
        }
        let (s, c) = (2.0 * s / m as f64, 2.0 * c / m as f64);
        ((s * s + c * c).sqrt(), c.atan2(s))
    }

    #[test]
    fn discrete_filters_follow_their_analytic_gain_and_phase() {
        let dt = 0.004;
        let cases = [
            vec![Section::high_pass2(2.0, 1.0), Section::high_pass1(0.5)],
            vec![Section::low_pass2(3.0, 0.7)],
            vec![Section::lead_lag(13.2, 5.33, 0.66), Section::gain(0.4)],
        ];
        for sections in cases {
            for w in [0.3, 1.0, 3.0, 10.0] {
                let f = Filter::new(&sections, dt);
                let (g, p) = f.response(w);
                let (gm, pm) = measured(f, w, dt);
                assert!((gm - g).abs() < 2e-3 * g.max(1e-3) + 1e-5, "{sections:?} at {w} rad/s: gain {gm} vs {g}");
                let dp = (pm - p + PI).rem_euclid(2.0 * PI) - PI;
                assert!(dp.abs() < 3e-3 + 2.0 * w * dt, "{sections:?} at {w} rad/s: phase {pm} vs {p}");
            }
        }
    }

    #[test]
    fn analytic_responses_match_hand_values() {
        // s²/(s² + 2s + 1) at ω = 1: 1/(2j) → gain 0.5, phase +90°.
        let (g, p) = Filter::new(&[Section::high_pass2(1.0, 1.0)], 0.01).response(1.0);
        assert!((g - 0.5).abs() < 1e-12 && (p - PI / 2.0).abs() < 1e-12);
        // A step through a second-order high-pass dies out; through a low-pass it settles at 1.
        let hp = Filter::new(&[Section::high_pass2(2.0, 1.0)], 0.004).run(&vec![1.0; 5000]);
        let lp = Filter::new(&[Section::low_pass2(2.0, 1.0)], 0.004).run(&vec![1.0; 5000]);
        assert!(hp[4999].abs() < 1e-6 && (lp[4999] - 1.0).abs() < 1e-6);
    }
}
