//! Desired cabin trajectories x_d(t), ẋ_d(t): (x, y, z) in m, (r, p, h) in rad, t in s.

use nalgebra::Vector6;
use std::f64::consts::PI;
use std::path::Path;

/// Centre of the paper's trajectories (m).
pub const PAPER_CENTRE: [f64; 3] = [1.74, -0.01, 3.95];

/// A desired trajectory.
#[derive(Clone, Debug, PartialEq)]
pub enum Trajectory {
    /// x_i = amplitude_i·sin(ωt + phase_i) + centre_i on x, y, z; level cabin (the paper's
    /// eq. 10 and eq. 12 are of this form).
    Ellipse {
        /// Amplitudes on x, y, z (m).
        amplitude: [f64; 3],
        /// Phases on x, y, z (rad).
        phase: [f64; 3],
        /// Angular frequency ω (rad/s).
        omega: f64,
        /// Centre pose.
        centre: Vector6<f64>,
    },
    /// One task axis oscillates: x_axis = centre + amplitude·sin(2π·f·t).
    Sinusoid {
        /// Pose component 0..6 (x, y, z, r, p, h).
        axis: usize,
        /// Amplitude (m or rad).
        amplitude: f64,
        /// Frequency f (Hz).
        frequency: f64,
        /// Centre pose.
        centre: Vector6<f64>,
    },
    /// Constant pose.
    Constant(Vector6<f64>),
    /// Piecewise linear samples (from a CSV file).
    Table {
        /// Strictly increasing times (s).
        t: Vec<f64>,
        /// Poses at those times.
        x: Vec<Vector6<f64>>,
    },
}

/// A trajectory file could not be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TrajectoryError {
    /// File unreadable.
    #[error("{file}: cannot read trajectory: {message}")]
    Io {
        /// File name.
        file: String,
        /// OS message.
        message: String,
    },
    /// A line is malformed.
    #[error("{file}:{line}: {message}")]
    Line {
        /// File name.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A trajectory named on the command line (or in options) that is none of the known forms.
    #[error("trajectory `{spec}`: {message}")]
    Spec {
        /// What was given.
        spec: String,
        /// What is expected.
        message: String,
    },
}

/// The paper's centre as a level pose (x, y, z m; r = p = h = 0): the neutral pose of the
/// paper's paths and of motion cueing.
pub fn centre_pose() -> Vector6<f64> {
    Vector6::new(PAPER_CENTRE[0], PAPER_CENTRE[1], PAPER_CENTRE[2], 0.0, 0.0, 0.0)
}

impl Trajectory {
    /// A trajectory by name: eq10, eq12, centre, sin:AXIS:AMPLITUDE:FREQ_HZ (AXIS x, y, z in
    /// m; r, p, h in deg), or the path of an existing CSV file.
    pub fn parse(s: &str) -> Result<Trajectory, TrajectoryError> {
        match s {
            "eq10" => return Ok(Trajectory::eq10()),
            "eq12" => return Ok(Trajectory::eq12()),
            "centre" | "center" | "const" => return Ok(Trajectory::paper_centre()),
            _ => {}
        }
        let err = |message: &str| TrajectoryError::Spec { spec: s.to_string(), message: message.to_string() };
        if let Some(rest) = s.strip_prefix("sin:") {
            let usage = || err("expected sin:AXIS:AMPLITUDE:FREQ_HZ, e.g. sin:z:0.1:0.5 or sin:r:5:0.2");
            let parts: Vec<&str> = rest.split(':').collect();
            if parts.len() != 3 {
                return Err(usage());
            }
            let axis = crate::task::AXIS_NAMES.iter().position(|a| *a == parts[0]).ok_or_else(usage)?;
            let amp: f64 = parts[1].parse().map_err(|_| usage())?;
            let f: f64 = parts[2].parse().map_err(|_| usage())?;
            if !(amp.is_finite() && f.is_finite() && f >= 0.0) {
                return Err(usage());
            }
            let amp = if axis >= 3 { amp.to_radians() } else { amp };
            return Ok(Trajectory::sinusoid(axis, amp, f));
        }
        let p = Path::new(s);
        if p.exists() {
            return Trajectory::from_csv_file(p);
        }
        Err(err("not eq10, eq12, centre, sin:AXIS:AMP:FREQ, nor an existing CSV file"))
    }

    /// Paper eq. 10: x = 0.25 sin(0.2πt) + 1.74, y = 0.5 cos(0.2πt) − 0.01, z = 0.1 sin(0.2πt) + 3.95.
    pub fn eq10() -> Trajectory {
        Trajectory::Ellipse { amplitude: [0.25, 0.5, 0.1], phase: [0.0, PI / 2.0, 0.0], omega: 0.2 * PI, centre: centre_pose() }
    }
    /// Paper eq. 12: amplitudes 0.15, 0.4, 0.1 m, same centre and frequency as eq. 10.
    pub fn eq12() -> Trajectory {
        Trajectory::Ellipse { amplitude: [0.15, 0.4, 0.1], phase: [0.0, PI / 2.0, 0.0], omega: 0.2 * PI, centre: centre_pose() }
    }
    /// Sinusoid along `axis` about the paper's centre.
    pub fn sinusoid(axis: usize, amplitude: f64, frequency: f64) -> Trajectory {
        Trajectory::Sinusoid { axis, amplitude, frequency, centre: centre_pose() }
    }
    /// The paper's centre pose, held.
    pub fn paper_centre() -> Trajectory {
        Trajectory::Constant(centre_pose())
    }

    /// Desired pose and pose rate at time t (s).
    pub fn sample(&self, t: f64) -> (Vector6<f64>, Vector6<f64>) {
        match self {
            Trajectory::Ellipse { amplitude, phase, omega, centre } => {
                let mut x = *centre;
                let mut v = Vector6::zeros();
                for i in 0..3 {
                    let (s, c) = (omega * t + phase[i]).sin_cos();
                    x[i] += amplitude[i] * s;
                    v[i] = amplitude[i] * omega * c;
                }
                (x, v)
            }
            Trajectory::Sinusoid { axis, amplitude, frequency, centre } => {
                let w = 2.0 * PI * frequency;
                let (s, c) = (w * t).sin_cos();
                let mut x = *centre;
                let mut v = Vector6::zeros();
                x[*axis] += amplitude * s;
                v[*axis] = amplitude * w * c;
                (x, v)
            }
            Trajectory::Constant(x) => (*x, Vector6::zeros()),
            Trajectory::Table { t: ts, x } => {
                if t <= ts[0] || ts.len() == 1 {
                    return (x[0], Vector6::zeros());
                }
                let last = ts.len() - 1;
                if t >= ts[last] {
                    return (x[last], Vector6::zeros());
                }
                let k = ts.partition_point(|&s| s <= t) - 1;
                let dt = ts[k + 1] - ts[k];
                let mut dx = x[k + 1] - x[k];
                for a in 3..6 {
                    dx[a] = crate::euler::wrap(dx[a]);
                }
                let u = (t - ts[k]) / dt;
                (x[k] + dx * u, dx / dt)
            }
        }
    }

    /// Read a CSV file: a header naming the columns `t,x,y,z,r,p` and optionally `h`
    /// (any order), then one sample per line; `#` starts a comment line. Times must increase
    /// strictly. Units: s, m and rad by default. A column may declare its unit with a suffix:
    /// `t_s`, `x_m`, and for the angles `r_rad` or `r_deg` (likewise `p`, `h`). An angle
    /// column without a suffix holding a value beyond ±2π is refused as looking like degrees.
    pub fn from_csv_file(path: &Path) -> Result<Trajectory, TrajectoryError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| TrajectoryError::Io { file: file.clone(), message: e.to_string() })?;
        Trajectory::from_csv_str(&text, &file)
    }

    /// Parse CSV text (see [`Trajectory::from_csv_file`]); `file` names it in errors.
    pub fn from_csv_str(text: &str, file: &str) -> Result<Trajectory, TrajectoryError> {
        let err = |line: usize, message: String| TrajectoryError::Line { file: file.to_string(), line, message };
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (hline, header) = lines.next().ok_or_else(|| err(1, "empty file: expected a header `t,x,y,z,r,p[,h]`".into()))?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        // A column by name, with an optional unit suffix; the unit's factor to s, m or rad and
        // whether a unit was declared.
        let col = |n: &str, units: &[(&str, f64)]| -> Option<(usize, f64, bool)> {
            names.iter().enumerate().find_map(|(c, name)| {
                if *name == n {
                    return Some((c, 1.0, false));
                }
                let suffix = name.strip_prefix(n)?.strip_prefix('_')?;
                units.iter().find(|(u, _)| *u == suffix).map(|&(_, f)| (c, f, true))
            })
        };
        const LENGTH: [(&str, f64); 1] = [("m", 1.0)];
        const ANGLE: [(&str, f64); 2] = [("rad", 1.0), ("deg", std::f64::consts::PI / 180.0)];
        let tcol = col("t", &[("s", 1.0)]).ok_or_else(|| err(hline + 1, format!("header has no column `t` (found: {header})")))?.0;
        let mut cols = [None; 6];
        for (i, n) in ["x", "y", "z", "r", "p", "h"].iter().enumerate() {
            cols[i] = col(n, if i < 3 { &LENGTH } else { &ANGLE });
            if cols[i].is_none() && i < 5 {
                let hint = if i < 3 { "" } else { " (angles: `r`, `r_rad` or `r_deg`)" };
                return Err(err(hline + 1, format!("header has no column `{n}` (need t,x,y,z,r,p and optionally h){hint}")));
            }
        }
        let mut ts = Vec::new();
        let mut xs = Vec::new();
        for (ln, line) in lines {
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != names.len() {
                return Err(err(ln + 1, format!("expected {} fields, found {}", names.len(), fields.len())));
            }
            let num = |c: usize| -> Result<f64, TrajectoryError> {
                let v: f64 =
                    fields[c].parse().map_err(|_| err(ln + 1, format!("column `{}`: `{}` is not a number", names[c], fields[c])))?;
                if !v.is_finite() {
                    return Err(err(ln + 1, format!("column `{}`: value is not finite", names[c])));
                }
                Ok(v)
            };
            let t = num(tcol)?;
            if let Some(&prev) = ts.last() {
                if t <= prev {
                    return Err(err(ln + 1, format!("time {t} does not increase (previous {prev})")));
                }
            }
            let mut x = Vector6::zeros();
            for i in 0..6 {
                if let Some((c, factor, declared)) = cols[i] {
                    let v = num(c)?;
                    if i >= 3 && !declared && v.abs() > 2.0 * PI {
                        return Err(err(
                            ln + 1,
                            format!(
                                "column `{}`: {v} looks like degrees; angles are in rad unless the column says otherwise: name it `{}_deg` (or `{}_rad` to keep rad)",
                                names[c], names[c], names[c]
                            ),
                        ));
                    }
                    x[i] = v * factor;
                }
            }
            ts.push(t);
            xs.push(x);
        }
        if ts.is_empty() {
            return Err(err(hline + 1, "no samples after the header".into()));
        }
        Ok(Trajectory::Table { t: ts, x: xs })
    }

    /// A short description for output.
    pub fn describe(&self) -> String {
        match self {
            Trajectory::Ellipse { amplitude, omega, .. } => {
                format!("ellipse: amplitudes x {} y {} z {} m, {:.3} Hz", amplitude[0], amplitude[1], amplitude[2], omega / (2.0 * PI))
            }
            Trajectory::Sinusoid { axis, amplitude, frequency, .. } => {
                format!("sinusoid on {}: amplitude {amplitude}, {frequency} Hz", crate::task::AXIS_NAMES[*axis])
            }
            Trajectory::Constant(_) => "constant pose".into(),
            Trajectory::Table { t, .. } => format!("table of {} samples over {:.3} s", t.len(), t[t.len() - 1] - t[0]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq10_by_hand() {
        let (x, v) = Trajectory::eq10().sample(2.5);
        // 0.2π·2.5 = π/2: sin = 1, cos = 0.
        assert!((x[0] - 1.99).abs() < 1e-12 && (x[1] + 0.01).abs() < 1e-12 && (x[2] - 4.05).abs() < 1e-12);
        assert!((v[1] + 0.5 * 0.2 * PI).abs() < 1e-12 && v[0].abs() < 1e-12);
    }

    #[test]
    fn rates_match_differences() {
        for tr in [Trajectory::eq10(), Trajectory::eq12(), Trajectory::sinusoid(3, 0.1, 0.3)] {
            for k in 0..20 {
                let t = 0.37 * k as f64;
                let h = 1e-6;
                let fd = (tr.sample(t + h).0 - tr.sample(t - h).0) / (2.0 * h);
                assert!((fd - tr.sample(t).1).amax() < 1e-7);
            }
        }
    }

    #[test]
    fn csv_round_trip_and_interpolation() {
        let text = "# test\nt,x,y,z,r,p,h\n0,1,2,3,0,0,0\n1,2,2,3,0.1,0,0\n";
        let tr = Trajectory::from_csv_str(text, "a.csv").unwrap();
        let (x, v) = tr.sample(0.5);
        assert!((x[0] - 1.5).abs() < 1e-12 && (x[3] - 0.05).abs() < 1e-12);
        assert!((v[0] - 1.0).abs() < 1e-12);
        assert_eq!(tr.sample(5.0).0[0], 2.0);
    }

    #[test]
    fn csv_angle_units_are_declared_or_checked() {
        let rad = Trajectory::from_csv_str("t,x,y,z,r,p\n0,1,2,3,0.1,-0.2\n1,1,2,3,0.1,-0.2\n", "a.csv").unwrap();
        let deg = Trajectory::from_csv_str(
            "t_s,x_m,y_m,z_m,r_deg,p_deg\n0,1,2,3,5.729577951308232,-11.459155902616464\n1,1,2,3,5.729577951308232,-11.459155902616464\n",
            "b.csv",
        )
        .unwrap();
        assert!((rad.sample(0.5).0 - deg.sample(0.5).0).amax() < 1e-15);
        let e = Trajectory::from_csv_str("t,x,y,z,r,p\n0,1,2,3,0,30\n", "a.csv").unwrap_err().to_string();
        assert!(e.starts_with("a.csv:2: column `p`: 30 looks like degrees") && e.contains("`p_deg`"), "{e}");
        // Declared rad: wound-up heading allowed.
        assert!(Trajectory::from_csv_str("t,x,y,z,r,p,h_rad\n0,1,2,3,0,0,20\n", "a.csv").is_ok());
        let e = Trajectory::from_csv_str("t,x,y,z,r_grad,p\n0,1,2,3,0,0\n", "a.csv").unwrap_err().to_string();
        assert!(e.contains("no column `r`") && e.contains("r_deg"), "{e}");
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let e = Trajectory::from_csv_str("t,x,y,z,r,p\n0,1,2,3,0,0\n1,abc,2,3,0,0\n", "a.csv").unwrap_err();
        assert_eq!(e.to_string(), "a.csv:3: column `x`: `abc` is not a number");
        let e = Trajectory::from_csv_str("t,x,y,z,r,p\n0,1,2,3,0,0\n0,1,2,3,0,0\n", "a.csv").unwrap_err();
        assert!(e.to_string().starts_with("a.csv:3: time 0 does not increase"));
        let e = Trajectory::from_csv_str("t,x,y,z,r\n", "a.csv").unwrap_err();
        assert!(e.to_string().contains("no column `p`"));
        let e = Trajectory::from_csv_str("t,x,y,z,r,p\n0,1,2,3,0\n", "a.csv").unwrap_err();
        assert!(e.to_string().contains("a.csv:2: expected 6 fields, found 5"));
        let e = Trajectory::from_csv_str("t,x,y,z,r,p\n0,1,2,inf,0,0\n", "a.csv").unwrap_err();
        assert!(e.to_string().contains("not finite"));
    }
}
