//! Robot model: the data that describes a serial arm of `N` joints, 6 by default (no per-call
//! state).
//!
//! A model is a chain of `N` joints (6 to 8), revolute or prismatic (a rail). Joint `i` sits at
//! `origin` (m) in the frame of link `i-1` (the base frame for the first joint) and turns
//! about (or, prismatic, slides along) `axis` (unit vector in that frame, positive angle by
//! the right-hand rule). At all-zero angles every link frame has the
//! base orientation, so `origin` and `axis` can be read off a drawing of the zero pose.
//! After the last joint come the flange (a fixed offset from the wrist centre) and the tool
//! (the cabin reference point, a fixed frame on the flange).
//!
//! Angles inside the library are radians; the TOML file uses degrees (see [`Model::from_toml_str`]).
//! The KUKA KR 500 of the specification is embedded ([`Model::kr500`]) and also ships as
//! `models/kr500.toml`.
//!
//! This file holds the data only. Reading it: `file.rs` (the TOML model file and a URDF's
//! side file), [`urdf`] (URDF, depending on `file` for the side file), `load.rs` (a file from
//! disk in either format), `any.rs` ([`AnyModel`]: 6, 7 or 8 joints as the file declares).

mod any;
mod file;
mod load;
pub mod urdf;
mod urdf_scan;

pub use any::{AnyModel, JOINT_COUNTS};
pub use file::toml_joint_count;

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// The default joint count (the KR 500's six); every model, its kinematics, the controller
/// and the simulation take any `N` of 6 to 8 (`Model<N>`, [`AnyModel`]).
pub const N_JOINTS: usize = 6;

/// How a joint moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Turns about its axis (angle in rad).
    #[default]
    Revolute,
    /// Slides along its axis (distance in m): a linear rail. Its range, velocity and
    /// acceleration are in m, m/s, m/s².
    Prismatic,
}

impl JointKind {
    /// A value in the model files' unit for this kind of joint (deg, or m for a prismatic
    /// one) in SI (rad, or m).
    pub fn to_si(self, v: f64) -> f64 {
        match self {
            JointKind::Revolute => v.to_radians(),
            JointKind::Prismatic => v,
        }
    }

    /// The inverse of [`JointKind::to_si`]: SI to the files' unit.
    pub fn from_si(self, v: f64) -> f64 {
        match self {
            JointKind::Revolute => v.to_degrees(),
            JointKind::Prismatic => v,
        }
    }
}

/// One joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Name shown in output (e.g. "A1").
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Unit axis (of rotation, or of sliding) in the frame of the previous link (zero pose).
    pub axis: Vector3<f64>,
    /// Position of this joint relative to the previous joint, in the previous link frame (m).
    pub origin: Vector3<f64>,
    /// Orientation of this joint's frame relative to the previous link frame (applied after
    /// `origin`; the axis is in the rotated frame). Identity for base-aligned link frames.
    pub rotation: UnitQuaternion<f64>,
    /// Operating range `(min, max)` in rad; `None` for an unlimited joint.
    pub range: Option<(f64, f64)>,
    /// Preferred (centre) angle in rad, used by ω1 and as the IK seed.
    pub centre: f64,
    /// Velocity limit, rad/s (> 0).
    pub max_velocity: f64,
    /// Acceleration limit, rad/s² (> 0).
    pub max_acceleration: f64,
    /// True if the range enters the objectives (P, ω1); false for a range that only the limits
    /// enforce (the KR 500's A4 and A6 cable limits of ±350°, outside the paper's n joints).
    pub in_objectives: bool,
    /// An angle the controller never lets the joint cross, with the distance it keeps from it
    /// (rad): a singularity such as the KR 500's stretched elbow on A3. `None`: no barrier.
    pub barrier: Option<(f64, f64)>,
    /// An angle at which the arm is singular, with a distance (rad): the controller may cross
    /// it (ω′ steers it away), the joint-space MPC plans on the side the joint starts on, at
    /// least that far from it ([`crate::cueing::joint_mpc::Setup::new`]): the KR 500's wrist,
    /// A5 = 0, where its pose fixes only A4 + A6. `None`: none.
    pub singular: Option<(f64, f64)>,
    /// Weight wᵢ of this joint's velocity in the controller's minimum-norm step (> 0, default
    /// 1): of the joint velocities that make the task's motion, the controller takes the one
    /// with the smallest Σ wᵢ·q̇ᵢ² (q̇ in rad/s, or m/s for a prismatic joint). A joint with a
    /// smaller weight takes a larger share of the motion (a rail that carries the cabin along
    /// it). The objective's gradient term is not weighted.
    pub step_weight: f64,
}

impl Joint {
    /// True if the joint has a finite range.
    pub fn is_limited(&self) -> bool {
        self.range.is_some()
    }
    /// The range as the objectives see it (`None` if unlimited or not in the objectives).
    pub fn objective_range(&self) -> Option<(f64, f64)> {
        self.range.filter(|_| self.in_objectives)
    }
}

/// Distance kept from a joint barrier when the model file gives none (deg).
pub const DEFAULT_BARRIER_MARGIN_DEG: f64 = 2.0;

/// Distance the joint-space MPC keeps from a singular angle when the model file gives none
/// (deg; [`Joint::singular`]).
pub const DEFAULT_SINGULAR_MARGIN_DEG: f64 = 5.0;

/// Where the cabin may be asked to go (base frame; m, rad, m/s, rad/s).
///
/// Desired poses outside it are clamped before the controller solves for them (and the
/// clamping is flagged); the optional rate limits shape the desired motion so that a jump in
/// the desired pose becomes a motion within them.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CabinEnvelope {
    /// Largest |roll| (rad).
    pub max_roll: f64,
    /// Largest |pitch| (rad).
    pub max_pitch: f64,
    /// Box for the cabin point: (min, max) corners (m).
    pub position_box: Option<([f64; 3], [f64; 3])>,
    /// Largest cabin-point speed per axis x, y, z (m/s).
    pub max_speed: Option<f64>,
    /// Largest cabin-point acceleration per axis (m/s²).
    pub max_acceleration: Option<f64>,
    /// Largest Euler-angle rate per angle r, p, h (rad/s).
    pub max_angular_speed: Option<f64>,
    /// Largest Euler-angle acceleration per angle (rad/s²).
    pub max_angular_acceleration: Option<f64>,
}

impl Default for CabinEnvelope {
    /// ±40° roll and pitch, no box, no rate limits.
    fn default() -> Self {
        CabinEnvelope {
            max_roll: 40f64.to_radians(),
            max_pitch: 40f64.to_radians(),
            position_box: None,
            max_speed: None,
            max_acceleration: None,
            max_angular_speed: None,
            max_angular_acceleration: None,
        }
    }
}

/// A serial arm of `N` joints with flange and tool.
#[derive(Clone, Debug, PartialEq)]
pub struct Model<const N: usize = N_JOINTS> {
    /// Human-readable name.
    pub name: String,
    /// The joints, base to wrist.
    pub joints: [Joint; N],
    /// Flange frame relative to the last joint frame (m, rotation).
    pub flange: Isometry3<f64>,
    /// Tool (cabin reference point) frame relative to the flange frame.
    pub tool: Isometry3<f64>,
    /// Where the cabin may be asked to go.
    pub cabin: CabinEnvelope,
    /// The arm's home configuration (rad), a seed of the start-configuration IK and the reach
    /// bound besides the range centres (the KR 500: KUKA's home, A2 = −90°, A3 = 90°).
    /// `home_deg` in the model file; none: the centres only.
    pub home: Option<nalgebra::SVector<f64, N>>,
    /// The start-pose search's presets and level rule (`[start_search]`); none: the search
    /// runs from given starts only.
    pub start_search: Option<StartSearch<N>>,
}

/// What the paper's start-pose search ([`crate::experiments::startpose`]) needs to know of an
/// arm: a wrist-singular start, the joint whose barrier is the stretched elbow, and the rule
/// that keeps the cabin level, q\[level_joint\] = −Σ q\[level_sum\] with the `level_zero` joints
/// at 0. The KR 500's (`[start_search]` in kr500.toml): A5 = 0 with the forearm horizontal;
/// A3 at its barrier; A5 = −(A2 + A3), A4 = A6 = 0.
#[derive(Clone, Debug, PartialEq)]
pub struct StartSearch<const N: usize = N_JOINTS> {
    /// The wrist-singular start (rad).
    pub wrist: nalgebra::SVector<f64, N>,
    /// The joint set to its barrier for the stretched-elbow start (0-based).
    pub elbow_joint: usize,
    /// The joint that levels the cabin (0-based).
    pub level_joint: usize,
    /// The joints whose angles it cancels.
    pub level_sum: Vec<usize>,
    /// The joints at 0 in a level start.
    pub level_zero: Vec<usize>,
}

/// The KR 500 model file embedded in the library.
pub const KR500_TOML: &str = include_str!("../../../../models/kr500.toml");

/// What went wrong loading a model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{file}: cannot read model file: {source}")]
    Io {
        /// File name as given.
        file: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// TOML syntax or type error (the message contains line and column).
    #[error("{file}: {message}")]
    Parse {
        /// File name as given.
        file: String,
        /// Message from the TOML parser, with line and column.
        message: String,
    },
    /// A value is present but not acceptable.
    #[error("{file}:{line}: field `{field}`: {message}")]
    Invalid {
        /// File name as given.
        file: String,
        /// 1-based line number of the offending value (0 if unknown).
        line: usize,
        /// Dotted path of the field, e.g. `joint[2].axis`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The file declares a joint count regler does not load ([`JOINT_COUNTS`]).
    #[error("{file}: the model has {count} joints; regler loads arms of 6, 7 or 8 joints")]
    JointCount {
        /// File name as given.
        file: String,
        /// The joints the file has.
        count: usize,
    },
}

impl Model {
    /// The embedded KUKA KR 500 (SPEC §1, Table 1 ranges, conservative velocity and
    /// acceleration limits).
    pub fn kr500() -> Model {
        Model::from_toml_str(KR500_TOML, "<embedded kr500.toml>").expect("embedded KR 500 model is valid")
    }

    /// Parse a six-joint model from TOML text; `file` is used in error messages
    /// ([`Model::parse_toml`]).
    pub fn from_toml_str(text: &str, file: &str) -> Result<Model, ModelError> {
        Model::parse_toml(text, file)
    }
}

impl<const N: usize> Model<N> {
    /// Parse a model of `N` joints from TOML text; `file` is used in error messages.
    ///
    /// Units in the file: metres, degrees, deg/s, deg/s². Fields per `[[joint]]`: `name`,
    /// `axis`, `origin`, `range_deg` (omit for unlimited), `centre_deg` (default: mid-range or
    /// 0), `max_velocity_deg_s`, `max_acceleration_deg_s2`. Tables `[flange]` and `[tool]`
    /// have `origin` and optional `rpy_deg` (roll, pitch, yaw about fixed x, y, z).
    pub fn parse_toml(text: &str, file: &str) -> Result<Model<N>, ModelError> {
        file::parse_toml(text, file)
    }

    /// Joint ranges as arrays (rad); unlimited joints give ±∞.
    pub fn range_arrays(&self) -> ([f64; N], [f64; N]) {
        let mut lo = [f64::NEG_INFINITY; N];
        let mut hi = [f64::INFINITY; N];
        for (i, j) in self.joints.iter().enumerate() {
            if let Some((a, b)) = j.range {
                lo[i] = a;
                hi[i] = b;
            }
        }
        (lo, hi)
    }

    /// 1/wᵢ per joint ([`Joint::step_weight`]) for the weighted minimum-norm step; `None` when
    /// every weight is 1 (the plain minimum norm, computed without any weighting).
    pub fn inverse_step_weights(&self) -> Option<nalgebra::SVector<f64, N>> {
        if self.joints.iter().all(|j| j.step_weight == 1.0) {
            return None;
        }
        Some(nalgebra::SVector::from_fn(|i, _| 1.0 / self.joints[i].step_weight))
    }

    /// Centre angles (rad).
    pub fn centres(&self) -> nalgebra::SVector<f64, N> {
        nalgebra::SVector::from_fn(|i, _| self.joints[i].centre)
    }

    /// True if every limited joint of `q` (rad) lies inside its range (inclusive).
    pub fn within_range(&self, q: &nalgebra::SVector<f64, N>) -> bool {
        self.joints.iter().enumerate().all(|(i, j)| match j.range {
            Some((lo, hi)) => q[i] >= lo && q[i] <= hi,
            None => q[i].is_finite(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_kr500_matches_spec_table() {
        let m = Model::kr500();
        assert_eq!(m.joints[0].axis, Vector3::new(0.0, 0.0, -1.0));
        assert_eq!(m.joints[1].origin, Vector3::new(0.5, 0.0, 1.045));
        let (lo, hi) = m.joints[1].range.unwrap();
        assert!((lo.to_degrees() + 128.0).abs() < 1e-12 && (hi.to_degrees() + 42.0).abs() < 1e-12);
        assert!((m.joints[2].centre.to_degrees() - 24.0).abs() < 1e-12);
        for i in [3, 5] {
            let (lo, hi) = m.joints[i].range.unwrap();
            assert!((lo.to_degrees() + 350.0).abs() < 1e-12 && (hi.to_degrees() - 350.0).abs() < 1e-12);
            assert!(m.joints[i].objective_range().is_none(), "A4/A6 cable limits stay out of P and ω1");
        }
        assert!((m.cabin.max_pitch.to_degrees() - 40.0).abs() < 1e-12);
        assert!((m.tool.translation.vector - Vector3::new(0.0, 0.0, 0.984)).norm() < 1e-12);
    }

    fn with_edit(from: &str, to: &str) -> String {
        assert!(KR500_TOML.contains(from), "fixture text `{from}` not in kr500.toml");
        KR500_TOML.replacen(from, to, 1)
    }

    fn err_of(text: &str) -> String {
        Model::from_toml_str(text, "bad.toml").unwrap_err().to_string()
    }

    #[test]
    fn zero_axis_names_field_and_line() {
        let text = with_edit("axis = [0, 0, -1]", "axis = [0, 0, 0]");
        let line = text.lines().position(|l| l.contains("axis = [0, 0, 0]")).unwrap() + 1;
        let e = err_of(&text);
        assert!(e.contains(&format!("bad.toml:{line}:")), "{e}");
        assert!(e.contains("joint[1].axis") && e.contains("zero vector"), "{e}");
    }

    #[test]
    fn min_above_max_is_rejected() {
        let e = err_of(&with_edit("range_deg = [-128, -42]", "range_deg = [-42, -128]"));
        assert!(e.contains("joint[2].range_deg") && e.contains("must be below"), "{e}");
    }

    #[test]
    fn negative_limit_is_rejected() {
        let e = err_of(&with_edit("max_velocity_deg_s = 60", "max_velocity_deg_s = -60"));
        assert!(e.contains("joint[1].max_velocity_deg_s") && e.contains("positive"), "{e}");
    }

    #[test]
    fn not_a_number_is_a_parse_error_with_line() {
        let e = err_of(&with_edit("max_velocity_deg_s = 60", "max_velocity_deg_s = \"fast\""));
        assert!(e.starts_with("bad.toml:") && e.contains("line"), "{e}");
        let e = err_of(&with_edit("max_velocity_deg_s = 60", "max_velocity_deg_s = nan"));
        assert!(e.contains("joint[1].max_velocity_deg_s") && e.contains("finite"), "{e}");
    }

    #[test]
    fn missing_joint_is_rejected() {
        let start = KR500_TOML.rfind("[[joint]]").unwrap();
        let end = KR500_TOML[start..].find("[flange]").unwrap() + start;
        let text = format!("{}{}", &KR500_TOML[..start], &KR500_TOML[end..]);
        let e = err_of(&text);
        assert!(e.contains("expected 6 [[joint]] tables, found 5"), "{e}");
    }

    #[test]
    fn unknown_field_is_rejected() {
        let e = err_of(&with_edit("name = \"A1\"", "name = \"A1\"\nspeed = 3"));
        assert!(e.contains("speed"), "{e}");
    }

    #[test]
    fn cabin_box_must_be_ordered() {
        let text = format!("{KR500_TOML}\n").replace("[cabin]", "[cabin]\nbox_min = [0, 0, 5]\nbox_max = [1, 1, 4]");
        let e = err_of(&text);
        assert!(e.contains("cabin.box_max") && e.contains("above"), "{e}");
        let e = err_of(&with_edit("max_pitch_deg = 40", "max_pitch_deg = 120"));
        assert!(e.contains("cabin.max_pitch_deg") && e.contains("at most 90"), "{e}");
    }

    #[test]
    fn barrier_is_read_and_checked() {
        let m = Model::kr500();
        let (b, margin) = m.joints[2].barrier.expect("A3 has the stretched-elbow barrier");
        assert!((b.to_degrees() - (0.055f64 / 1.025).atan().to_degrees()).abs() < 1e-3);
        assert!((margin.to_degrees() - 2.0).abs() < 1e-12);
        let e = err_of(&with_edit("barrier_margin_deg = 2", "barrier_margin_deg = -2"));
        assert!(e.contains("joint[3].barrier_margin_deg") && e.contains("positive"), "{e}");
    }

    #[test]
    fn singular_angle_is_read_and_checked() {
        // The KR 500's wrist: A5 = 0, the MPC 5° from it; in the URDF's side file the same.
        let m = Model::kr500();
        let (s, margin) = m.joints[4].singular.expect("A5 has the wrist singularity");
        assert_eq!(s, 0.0);
        assert!((margin.to_degrees() - 5.0).abs() < 1e-12);
        assert!(m.joints.iter().enumerate().all(|(i, j)| (i == 4) == j.singular.is_some()));
        let urdf = Model::<6>::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/kr500.urdf")).unwrap();
        assert_eq!(urdf.joints[4].singular, m.joints[4].singular);
        let e = err_of(&with_edit("singular_margin_deg = 5", "singular_margin_deg = 0"));
        assert!(e.contains("joint[5].singular_margin_deg") && e.contains("positive"), "{e}");
        let e = err_of(&with_edit("singular_deg = 0\n", ""));
        assert!(e.contains("joint[5].singular_margin_deg") && e.contains("needs singular_deg"), "{e}");
        // Without the margin the default, 5°.
        let m = Model::from_toml_str(&with_edit("singular_margin_deg = 5\n", ""), "s.toml").unwrap();
        assert!((m.joints[4].singular.unwrap().1.to_degrees() - DEFAULT_SINGULAR_MARGIN_DEG).abs() < 1e-12);
    }

    #[test]
    fn step_weights_are_read_and_checked() {
        // None given: every weight 1, and no weighting at all.
        assert!(Model::kr500().joints.iter().all(|j| j.step_weight == 1.0));
        assert!(Model::kr500().inverse_step_weights().is_none());
        let m = Model::from_toml_str(&with_edit("barrier_margin_deg = 2", "barrier_margin_deg = 2\nstep_weight = 4"), "w.toml").unwrap();
        assert_eq!(m.joints[2].step_weight, 4.0);
        let w = m.inverse_step_weights().unwrap();
        assert_eq!((w[2], w[0]), (0.25, 1.0));
        for bad in ["0", "-1", "nan"] {
            let e = err_of(&with_edit("barrier_margin_deg = 2", &format!("barrier_margin_deg = 2\nstep_weight = {bad}")));
            assert!(e.contains("joint[3].step_weight") && (e.contains("positive") || e.contains("finite")), "{e}");
        }
    }

    #[test]
    fn missing_file_names_the_file() {
        let e = Model::from_file(std::path::Path::new("/nonexistent/robot.toml")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/robot.toml"), "{e}");
    }
}
