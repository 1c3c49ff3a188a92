//! Vehicle motion: linear acceleration (gravity excluded) and angular velocity in the vehicle
//! frame (x forward, y left, z up), sampled at a fixed step; from a CSV file or a built-in
//! scenario.
//!
//! CSV: a header `t_s,ax_m_s2,ay_m_s2,az_m_s2,wx_rad_s,wy_rad_s,wz_rad_s` and one row per
//! sample, equally spaced in time.

use super::G;
use std::f64::consts::PI;

/// A vehicle's motion, sampled every `dt` s from t = 0.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleMotion {
    /// Sample step (s).
    pub dt: f64,
    /// Specific force less gravity's (0, 0, g) at rest (m/s², vehicle frame): for a level
    /// vehicle its linear acceleration; from an IMU's specific force, also the gravity a grade,
    /// a bank or an aircraft's attitude makes felt.
    pub acc: Vec<[f64; 3]>,
    /// Angular velocity (rad/s, vehicle frame).
    pub omega: Vec<[f64; 3]>,
}

/// A vehicle motion that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VehicleError {
    /// A line is malformed (file, 1-based line, what).
    #[error("{0}:{1}: {2}")]
    Line(String, usize, String),
    /// A scenario name nobody knows.
    #[error("scenario `{0}` is not one of braking, lane-change, slalom, sweep, take-off, emergency-stop, city, roundabout, lane-change-120, turbulence")]
    Scenario(String),
}

/// One live vehicle sample, as a UDP datagram carries it (UTF-8 JSON, at most 1024 bytes):
/// `{"seq": 17, "t": 0.068, "acc": [ax, ay, az], "omega": [wx, wy, wz]}` — `seq` strictly
/// increasing (a smaller or equal one is stale and dropped), `t` the sender's time (s, logged),
/// `acc` the linear acceleration without gravity (m/s²), `omega` the angular velocity
/// (rad/s), both in the vehicle frame.
/// A sender that has no sequence number (a FlightGear generic protocol, whose chunks are
/// properties only) may leave `seq` out: it is then the sender's time in whole milliseconds,
/// so that the samples' order is their time's.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(from = "WireSample")]
pub struct VehicleSample {
    /// Sequence number (or, where the sender gives none, `t` in whole milliseconds).
    pub seq: u64,
    /// Sender time stamp (s).
    #[serde(default)]
    pub t: f64,
    /// Linear acceleration, gravity excluded (m/s²).
    pub acc: [f64; 3],
    /// Angular velocity (rad/s).
    #[serde(default)]
    pub omega: [f64; 3],
    /// The sender's session (optional): a new value starts the stream again at once.
    #[serde(default)]
    pub session: Option<u64>,
    /// `seq` was not sent but derived from `t` (its gaps are then no lost samples).
    #[serde(skip_serializing)]
    pub seq_from_t: bool,
}

/// [`VehicleSample`] as it comes: `seq` optional.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct WireSample {
    seq: Option<u64>,
    #[serde(default)]
    t: f64,
    acc: [f64; 3],
    #[serde(default)]
    omega: [f64; 3],
    #[serde(default)]
    session: Option<u64>,
}

impl From<WireSample> for VehicleSample {
    fn from(w: WireSample) -> VehicleSample {
        // A time that is not finite or negative gives 0 (a non-finite sample is refused by
        // `is_finite` in any case).
        let from_t = if w.t.is_finite() && w.t > 0.0 { (w.t * 1e3).round().min(u64::MAX as f64) as u64 } else { 0 };
        VehicleSample { seq: w.seq.unwrap_or(from_t), t: w.t, acc: w.acc, omega: w.omega, session: w.session, seq_from_t: w.seq.is_none() }
    }
}

impl VehicleSample {
    /// True if every number is finite.
    pub fn is_finite(&self) -> bool {
        self.acc.iter().chain(&self.omega).chain([&self.t]).all(|v| v.is_finite())
    }
}

/// Names of the built-in scenarios.
pub const SCENARIOS: [&str; 10] =
    ["braking", "lane-change", "slalom", "sweep", "take-off", "emergency-stop", "city", "roundabout", "lane-change-120", "turbulence"];

impl VehicleMotion {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.acc.len()
    }
    /// True without samples.
    pub fn is_empty(&self) -> bool {
        self.acc.is_empty()
    }
    /// Duration (s).
    pub fn duration(&self) -> f64 {
        self.len().saturating_sub(1) as f64 * self.dt
    }
    /// The specific force f = a − g in the vehicle frame (m/s²; (0, 0, 9.81) at rest).
    pub fn specific_force(&self) -> Vec<[f64; 3]> {
        self.acc.iter().map(|a| [a[0], a[1], a[2] + G]).collect()
    }

    /// From a CSV file's text (`file` for messages): t_s, then either the specific force as
    /// an IMU measures it (fx_m_s2, fy_m_s2, fz_m_s2, gravity included: (0, 0, 9.81) at rest)
    /// or the linear acceleration of a level vehicle (ax_m_s2, ay_m_s2, az_m_s2, gravity
    /// excluded), and wx_rad_s, wy_rad_s, wz_rad_s; vehicle frame (x forward, y left, z up).
    pub fn from_csv_str(text: &str, file: &str) -> Result<VehicleMotion, VehicleError> {
        let err = |line: usize, m: String| VehicleError::Line(file.to_string(), line, m);
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines.next().ok_or_else(|| err(1, "empty file".into()))?;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let imu = cols.contains(&"fx_m_s2");
        if imu && cols.contains(&"ax_m_s2") {
            return Err(err(1, "both fx_m_s2 (specific force) and ax_m_s2 (acceleration) columns: give one of them".into()));
        }
        let want = if imu {
            ["t_s", "fx_m_s2", "fy_m_s2", "fz_m_s2", "wx_rad_s", "wy_rad_s", "wz_rad_s"]
        } else {
            ["t_s", "ax_m_s2", "ay_m_s2", "az_m_s2", "wx_rad_s", "wy_rad_s", "wz_rad_s"]
        };
        let at: Vec<usize> = want
            .iter()
            .map(|w| {
                cols.iter()
                    .position(|c| c == w)
                    .ok_or_else(|| err(1, format!("no column `{w}` (columns: t_s, fx/fy/fz_m_s2 or ax/ay/az_m_s2, wx/wy/wz_rad_s)")))
            })
            .collect::<Result<_, _>>()?;
        let mut t = Vec::new();
        let (mut acc, mut omega) = (Vec::new(), Vec::new());
        for (i, line) in lines {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let v: Vec<f64> = at
                .iter()
                .zip(want)
                .map(|(&c, name)| {
                    let s = f.get(c).ok_or_else(|| err(i + 1, format!("column `{name}` missing")))?;
                    s.parse::<f64>()
                        .ok()
                        .filter(|x| x.is_finite())
                        .ok_or_else(|| err(i + 1, format!("column `{name}`: `{s}` is not a finite number")))
                })
                .collect::<Result<_, _>>()?;
            t.push((i + 1, v[0]));
            // Specific force: less gravity at rest, as the acceleration columns are.
            acc.push([v[1], v[2], v[3] - if imu { G } else { 0.0 }]);
            omega.push([v[4], v[5], v[6]]);
        }
        if t.len() < 2 {
            return Err(err(1, "needs at least two samples".into()));
        }
        let dt = t[1].1 - t[0].1;
        if dt.is_nan() || dt <= 0.0 {
            return Err(err(t[1].0, "times must increase".into()));
        }
        for (k, &(line, tk)) in t.iter().enumerate() {
            if (tk - t[0].1 - k as f64 * dt).abs() > 1e-6 * dt.max(1.0) + 1e-9 {
                return Err(err(line, format!("t_s = {tk}: samples must be equally spaced ({dt} s after the first two)")));
            }
        }
        Ok(VehicleMotion { dt, acc, omega })
    }

    /// A built-in scenario at step `dt` (s).
    pub fn scenario(name: &str, dt: f64) -> Result<VehicleMotion, VehicleError> {
        let n = |secs: f64| (secs / dt).round() as usize + 1;
        let time = |k: usize| k as f64 * dt;
        // A smooth ramp 0 → 1 over [t0, t0 + T] (half cosine).
        let ramp = |t: f64, t0: f64, len: f64| {
            if t <= t0 {
                0.0
            } else if t >= t0 + len {
                1.0
            } else {
                0.5 - 0.5 * (PI * (t - t0) / len).cos()
            }
        };
        let build = |secs: f64, f: &dyn Fn(f64) -> ([f64; 3], [f64; 3])| {
            let (acc, omega) = (0..n(secs)).map(|k| f(time(k))).unzip();
            VehicleMotion { dt, acc, omega }
        };
        match name {
            // From 100 km/h at 6 m/s² to rest: the deceleration builds up in 0.5 s and ends
            // in 0.3 s when the car stops (27.8 m/s at 6 m/s²: 4.6 s), then 3 s at rest.
            "braking" => {
                let (v0, a, t0) = (100.0 / 3.6, 6.0, 1.0);
                // Ramps: half of the 0.5 s onset and of the 0.3 s release count as full braking.
                let stop = t0 + 0.1 + v0 / a;
                Ok(build(stop + 3.5, &|t| ([-a * (ramp(t, t0, 0.5) - ramp(t, stop, 0.3)), 0.0, 0.0], [0.0; 3])))
            }
            // ISO 3888-1 double lane change at 80 km/h: 3.5 m to the left and back, each a
            // full sine of lateral acceleration over 2.5 s (peak 3.5 m/s²), yaw rate a_y / v.
            "lane-change" => {
                let (v, len) = (80.0 / 3.6, 2.5);
                let peak = 3.5 * 2.0 * PI / (len * len);
                Ok(build(10.0, &|t| {
                    let pulse = |t0: f64| if t >= t0 && t <= t0 + len { (2.0 * PI * (t - t0) / len).sin() } else { 0.0 };
                    let ay = peak * (pulse(1.0) - pulse(1.0 + len + 1.5));
                    ([0.0, ay, 0.0], [0.0, 0.0, ay / v])
                }))
            }
            // Slalom at 50 km/h through cones 18 m apart: 0.39 Hz, 4 m/s² peak, 15 s.
            "slalom" => {
                let v = 50.0 / 3.6;
                let f = v / (2.0 * 18.0);
                Ok(build(15.0, &|t| {
                    let ay = 4.0 * ramp(t, 0.5, 1.0) * (2.0 * PI * f * t).sin();
                    ([0.0, ay, 0.0], [0.0, 0.0, ay / v])
                }))
            }
            // Sine sweep of f_x and f_y (1 m/s²) from 0.05 to 2 Hz, logarithmic, over 60 s.
            "sweep" => {
                let (f0, f1, len) = (0.05f64, 2.0f64, 60.0);
                let k = (f1 / f0).ln() / len;
                Ok(build(len, &|t| {
                    let phase = 2.0 * PI * f0 * ((k * t).exp() - 1.0) / k;
                    let s = ramp(t, 0.0, 2.0) * phase.sin();
                    ([s, s, 0.0], [0.0; 3])
                }))
            }
            // Take-off roll: 2.5 m/s² forward for 30 s after a 1 s start.
            "take-off" => Ok(build(32.0, &|t| ([2.5 * ramp(t, 1.0, 1.0), 0.0, 0.0], [0.0; 3]))),
            // Emergency stop from 100 km/h at 9 m/s² (onset 0.3 s) with the body's pitch: the
            // nose dives 1.5° at the onset and springs back 1.5° when the car stops (pitch
            // rate pulses of 0.3 s, +y nose down in the vehicle frame), then 2 s at rest.
            "emergency-stop" => {
                let (v0, a, t0) = (100.0 / 3.6, 9.0, 1.0);
                let stop = t0 + v0 / a;
                let dive = 1.5f64.to_radians();
                // A half-sine rate pulse of length 0.3 s turning the body by `dive`.
                let pulse = |t: f64, at: f64| if t >= at && t <= at + 0.3 { dive * PI / 0.6 * (PI * (t - at) / 0.3).sin() } else { 0.0 };
                Ok(build(stop + 2.5, &|t| {
                    ([-a * (ramp(t, t0, 0.3) - ramp(t, stop, 0.3)), 0.0, 0.0], [0.0, pulse(t, t0) - pulse(t, stop), 0.0])
                }))
            }
            // City drive: from rest to 50 km/h at 2 m/s², 5 s at 50 km/h, braking at 2.5 m/s²
            // to 20 km/h, a 90° right turn at R = 12 m (v²/R = 2.6 m/s², yaw rate −v/R), then
            // away again at 2 m/s² to 50 km/h.
            "city" => {
                let (v1, v2, r) = (50.0 / 3.6, 20.0 / 3.6, 12.0);
                let t_acc = v1 / 2.0;
                let t_cruise = 1.0 + t_acc + 5.0;
                let t_turn = t_cruise + (v1 - v2) / 2.5;
                let turn_len = (PI / 2.0) * r / v2;
                let t_away = t_turn + turn_len;
                Ok(build(t_away + (v1 - v2) / 2.0 + 3.0, &|t| {
                    let ax = 2.0 * (ramp(t, 1.0, 0.5) - ramp(t, 1.0 + t_acc, 0.5)) - 2.5 * (ramp(t, t_cruise, 0.5) - ramp(t, t_turn, 0.5))
                        + 2.0 * (ramp(t, t_away, 0.5) - ramp(t, t_away + (v1 - v2) / 2.0, 0.5));
                    let turning = ramp(t, t_turn, 0.5) - ramp(t, t_away, 0.5);
                    ([ax, -v2 * v2 / r * turning, 0.0], [0.0, 0.0, -v2 / r * turning])
                }))
            }
            // Roundabout at 30 km/h: a right flick at the entry (1.5 m/s² for 1 s), 3 m/s² to
            // the left held 8 s (R = 23 m, yaw rate a/v), a right flick at the exit.
            "roundabout" => {
                let v = 30.0 / 3.6;
                Ok(build(16.0, &|t| {
                    let ay = -1.5 * (ramp(t, 1.0, 0.4) - ramp(t, 2.0, 0.4)) + 3.0 * (ramp(t, 2.4, 0.8) - ramp(t, 11.2, 0.8))
                        - 1.5 * (ramp(t, 12.0, 0.4) - ramp(t, 13.0, 0.4));
                    ([0.0, ay, 0.0], [0.0, 0.0, ay / v])
                }))
            }
            // Double lane change at 120 km/h: 3.5 m to the left and back, each a full sine of
            // lateral acceleration over 2 s (peak 5.5 m/s²), yaw rate a_y / v.
            "lane-change-120" => {
                let (v, len) = (120.0 / 3.6, 2.0);
                let peak = 3.5 * 2.0 * PI / (len * len);
                Ok(build(9.0, &|t| {
                    let pulse = |t0: f64| if t >= t0 && t <= t0 + len { (2.0 * PI * (t - t0) / len).sin() } else { 0.0 };
                    let ay = peak * (pulse(1.0) - pulse(1.0 + len + 1.0));
                    ([0.0, ay, 0.0], [0.0, 0.0, ay / v])
                }))
            }
            // Turbulence (an aircraft in light turbulence): band-limited 0.2–2 Hz, vertical
            // 0.6 m/s² RMS and lateral 0.3 m/s² RMS, with a roll rate of 1.5°/s RMS; 24
            // sines per channel at log-spaced frequencies and fixed pseudo-random phases, 30 s.
            "turbulence" => {
                let band = |seed: u64, rms: f64| {
                    let mut rng = crate::rng::XorShift::new(seed);
                    let comps: Vec<(f64, f64)> =
                        (0..24).map(|i| (2.0 * PI * 0.2 * 10f64.powf(i as f64 / 23.0), 2.0 * PI * rng.next_f64())).collect();
                    let amp = rms * (2.0 / 24.0f64).sqrt();
                    move |t: f64| comps.iter().map(|(w, ph)| amp * (w * t + ph).sin()).sum::<f64>()
                };
                let (z, y, roll) = (band(11, 0.6), band(12, 0.3), band(13, 1.5f64.to_radians()));
                Ok(build(30.0, &|t| {
                    let on = ramp(t, 0.0, 2.0);
                    ([0.0, on * y(t), on * z(t)], [on * roll(t), 0.0, 0.0])
                }))
            }
            other => Err(VehicleError::Scenario(other.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sample_without_seq_is_numbered_by_its_time_and_unknown_fields_are_refused() {
        let s: VehicleSample = serde_json::from_str(r#"{"t": 12.3456, "acc": [1, 2, 3], "omega": [0.1, 0.2, 0.3]}"#).unwrap();
        assert_eq!((s.seq, s.seq_from_t, s.acc, s.omega), (12346, true, [1.0, 2.0, 3.0], [0.1, 0.2, 0.3]));
        let s: VehicleSample = serde_json::from_str(r#"{"seq": 7, "t": 12.3456, "acc": [1, 2, 3]}"#).unwrap();
        assert_eq!((s.seq, s.seq_from_t, s.omega), (7, false, [0.0; 3]));
        // A later time, a larger number: the gate's order is the time's.
        let later: VehicleSample = serde_json::from_str(r#"{"t": 12.3656, "acc": [0, 0, 0]}"#).unwrap();
        assert_eq!(later.seq, 12366);
        let e = serde_json::from_str::<VehicleSample>(r#"{"t": 1.0, "acc": [0, 0, 0], "speed": 3}"#).unwrap_err().to_string();
        assert!(e.contains("unknown field `speed`"), "{e}");
        assert!(serde_json::from_str::<VehicleSample>(r#"{"t": 1.0}"#).unwrap_err().to_string().contains("missing field `acc`"));
    }

    #[test]
    fn scenarios_do_what_their_names_say() {
        let dt = 0.004;
        let b = VehicleMotion::scenario("braking", dt).unwrap();
        // The speed lost is 100 km/h (within the ramps' rounding).
        let dv: f64 = b.acc.iter().map(|a| a[0] * dt).sum();
        assert!((dv + 100.0 / 3.6).abs() < 0.1, "{dv}");
        let l = VehicleMotion::scenario("lane-change", dt).unwrap();
        // Lateral displacement: 3.5 m after the first pulse, back to 0 at the end.
        let (mut v, mut y, mut y_mid) = (0.0, 0.0, 0.0);
        for (k, a) in l.acc.iter().enumerate() {
            v += a[1] * dt;
            y += v * dt;
            if (k as f64 * dt - 4.0).abs() < dt / 2.0 {
                y_mid = y;
            }
        }
        assert!((y_mid - 3.5).abs() < 0.05 && y.abs() < 0.05, "{y_mid} {y}");
        assert!(VehicleMotion::scenario("take-off", dt).unwrap().acc.last().unwrap()[0] == 2.5);
        for s in SCENARIOS {
            assert!(VehicleMotion::scenario(s, dt).unwrap().len() > 100);
        }
        assert!(matches!(VehicleMotion::scenario("drift", dt), Err(VehicleError::Scenario(_))));
    }

    #[test]
    fn the_drives_and_the_turbulence_do_what_their_names_say() {
        let dt = 0.004;
        let integral =
            |v: &VehicleMotion, f: &dyn Fn(&[f64; 3], &[f64; 3]) -> f64| v.acc.iter().zip(&v.omega).map(|(a, w)| f(a, w) * dt).sum::<f64>();
        // Emergency stop: 100 km/h lost at 9 m/s², the nose dives 1.5° and comes back.
        let e = VehicleMotion::scenario("emergency-stop", dt).unwrap();
        assert!((integral(&e, &|a, _| a[0]) + 100.0 / 3.6).abs() < 0.1);
        assert!(e.acc.iter().any(|a| (a[0] + 9.0).abs() < 1e-9));
        let mut pitch = 0.0f64;
        let mut dive = 0.0f64;
        for w in &e.omega {
            pitch += w[1] * dt;
            dive = dive.max(pitch);
        }
        assert!((dive.to_degrees() - 1.5).abs() < 0.02 && pitch.abs() < 1e-3, "{dive} {pitch}");
        // City: a 90° right turn, and 50 km/h at the end.
        let c = VehicleMotion::scenario("city", dt).unwrap();
        assert!((integral(&c, &|_, w| w[2]).to_degrees() + 90.0).abs() < 1.0);
        assert!((integral(&c, &|a, _| a[0]) - 50.0 / 3.6).abs() < 0.1);
        // Roundabout: 3 m/s² to the left held 8 s.
        let r = VehicleMotion::scenario("roundabout", dt).unwrap();
        let held = r.acc.iter().filter(|a| a[1] > 2.99).count() as f64 * dt;
        assert!((7.9..8.1).contains(&held), "{held}");
        // 120 km/h lane change: 3.5 m over and back.
        let l = VehicleMotion::scenario("lane-change-120", dt).unwrap();
        let (mut v, mut y, mut y_max) = (0.0, 0.0, 0.0f64);
        for a in &l.acc {
            v += a[1] * dt;
            y += v * dt;
            y_max = y_max.max(y);
        }
        assert!((y_max - 3.5).abs() < 0.05 && y.abs() < 0.05, "{y_max} {y}");
        // Turbulence: vertical 0.6 m/s² RMS once on (±15 %).
        let t = VehicleMotion::scenario("turbulence", dt).unwrap();
        let on = &t.acc[t.len() / 10..];
        let rms = (on.iter().map(|a| a[2] * a[2]).sum::<f64>() / on.len() as f64).sqrt();
        assert!((rms - 0.6).abs() < 0.09, "{rms}");
    }

    #[test]
    fn an_imu_s_specific_force_reads_as_the_felt_motion() {
        // At rest on a 10 % grade, nose up: the IMU measures g sin(5.7°) along −x and g cos
        // along z; that is what a person feels (pressed back), and what the cueing gets.
        let (s, c) = (0.1f64.atan().sin() * G, 0.1f64.atan().cos() * G);
        let text = format!("t_s,fx_m_s2,fy_m_s2,fz_m_s2,wx_rad_s,wy_rad_s,wz_rad_s\n0,{},0,{c},0,0,0\n0.01,{},0,{c},0,0,0\n", -s, -s);
        let v = VehicleMotion::from_csv_str(&text, "grade.csv").unwrap();
        let f = v.specific_force();
        assert!((f[0][0] + s).abs() < 1e-12 && (f[0][2] - c).abs() < 1e-12);
        // Level and still: (0, 0, g) reads as no motion.
        let still = "t_s,fx_m_s2,fy_m_s2,fz_m_s2,wx_rad_s,wy_rad_s,wz_rad_s\n0,0,0,9.81,0,0,0\n0.01,0,0,9.81,0,0,0\n";
        assert_eq!(VehicleMotion::from_csv_str(still, "s.csv").unwrap().acc[1], [0.0; 3]);
        let both = "t_s,fx_m_s2,ax_m_s2,fy_m_s2,fz_m_s2,wx_rad_s,wy_rad_s,wz_rad_s\n";
        assert!(VehicleMotion::from_csv_str(both, "b.csv").unwrap_err().to_string().starts_with("b.csv:1: both fx_m_s2"));
    }

    #[test]
    fn csv_round_trip_and_errors_name_line_and_column() {
        let text = "t_s,ax_m_s2,ay_m_s2,az_m_s2,wx_rad_s,wy_rad_s,wz_rad_s\n0,1,0,0,0,0,0\n0.01,2,0,0,0,0,0.1\n0.02,3,0,0,0,0,0\n";
        let v = VehicleMotion::from_csv_str(text, "car.csv").unwrap();
        assert_eq!((v.dt, v.len(), v.acc[2][0], v.omega[1][2]), (0.01, 3, 3.0, 0.1));
        assert_eq!(v.specific_force()[0], [1.0, 0.0, G]);
        let e = VehicleMotion::from_csv_str(&text.replace("0.01,2", "0.01,x"), "car.csv").unwrap_err().to_string();
        assert_eq!(e, "car.csv:3: column `ax_m_s2`: `x` is not a finite number");
        let e = VehicleMotion::from_csv_str(&text.replace("0.02,3", "0.05,3"), "car.csv").unwrap_err().to_string();
        assert!(e.starts_with("car.csv:4: t_s = 0.05: samples must be equally spaced"), "{e}");
        let e = VehicleMotion::from_csv_str("t,ax\n", "car.csv").unwrap_err().to_string();
        assert!(e.contains("car.csv:1: no column `t_s`"), "{e}");
    }
}
