//! Robot models from URDF (`urdf-rs`), with a small side file for what URDF does not carry.
//!
//! The chain runs from the URDF's root link (or `base_link` of the side file) to the side
//! file's `flange_link`. Fixed joints on the way fold into the next movable joint's origin;
//! those after the last movable joint form the flange frame. Each movable joint becomes a
//! model joint with its URDF origin (xyz, rpy: roll, pitch, yaw about fixed x, y, z) and axis;
//! `revolute` joints take their `<limit lower upper>` as the range, `continuous` ones have
//! none; `velocity` is required, and the acceleration comes from URDF 1.2's `acceleration`
//! or from the side file.
//!
//! The side file `NAME.regler.toml` next to `NAME.urdf` (documented in
//! `models/kr500.regler.toml`) gives `flange_link`, the `[tool]` frame (cabin point), the
//! `[cabin]` envelope and per joint (by URDF name) what URDF lacks: acceleration limit, centre,
//! whether the range enters the objectives, a barrier, or an operating range narrower than
//! the URDF's.

use crate::model::{CabinEnvelope, Joint, JointKind, Model, ModelError};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Side {
    name: Option<String>,
    /// Home configuration (deg; m for a prismatic joint), one entry per movable joint.
    home_deg: Option<Vec<f64>>,
    start_search: Option<crate::model::RawStartSearch>,
    base_link: Option<String>,
    flange_link: String,
    #[serde(rename = "joint", default)]
    joints: Vec<SideJoint>,
    tool: SideFrame,
    cabin: Option<crate::model::RawCabin>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SideJoint {
    name: String,
    max_acceleration_deg_s2: Option<f64>,
    max_velocity_deg_s: Option<f64>,
    range_deg: Option<[f64; 2]>,
    centre_deg: Option<f64>,
    /// The same for a prismatic joint (m, m/s, m/s²).
    max_acceleration_m_s2: Option<f64>,
    max_velocity_m_s: Option<f64>,
    range_m: Option<[f64; 2]>,
    centre_m: Option<f64>,
    in_objectives: Option<bool>,
    barrier_deg: Option<f64>,
    barrier_margin_deg: Option<f64>,
    step_weight: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SideFrame {
    origin: [f64; 3],
    rpy_deg: Option<[f64; 3]>,
}

impl SideJoint {
    /// Acceleration, velocity, range and centre in SI units (rad or m) for a joint of `kind`.
    fn si(&self, kind: JointKind) -> (Option<f64>, Option<f64>, Option<[f64; 2]>, Option<f64>) {
        let (acc, vel, range, centre) = match kind {
            JointKind::Prismatic => (self.max_acceleration_m_s2, self.max_velocity_m_s, self.range_m, self.centre_m),
            JointKind::Revolute => (self.max_acceleration_deg_s2, self.max_velocity_deg_s, self.range_deg, self.centre_deg),
        };
        let si = |v: f64| kind.to_si(v);
        (acc.map(si), vel.map(si), range.map(|r| r.map(si)), centre.map(si))
    }
}

/// 1-based line of the first occurrence of `needle` in `text` (0 if absent).
fn line_of(text: &str, needle: &str) -> usize {
    text.find(needle).map_or(0, |at| text[..at].bytes().filter(|&b| b == b'\n').count() + 1)
}

/// The range of a revolute or prismatic joint's limit (rad or m), or its bounds if they do not
/// make one.
fn limit_range(l: &urdf_rs::JointLimit) -> Result<(f64, f64), (f64, f64)> {
    let (lo, hi) = (l.lower, l.upper);
    if lo.is_finite() && hi.is_finite() && lo < hi {
        Ok((lo, hi))
    } else {
        Err((lo, hi))
    }
}

/// A model joint from a movable URDF joint with its side-file entry: (field, why) on error.
///
/// Kept out of line on purpose: inlined into the chain loop, a release build (rustc 1.95.0)
/// returned every revolute joint's upper limit as 0 (correct in a debug build, and whenever a
/// value was printed on the way). `the_kr500_urdf_is_the_toml_model` checks the ranges.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn movable_joint(
    j: &urdf_rs::Joint,
    kind: JointKind,
    extra: Option<&SideJoint>,
    urdf_range: Option<(f64, f64)>,
    axis: Vector3<f64>,
    (origin, rotation): (Vector3<f64>, UnitQuaternion<f64>),
    max_velocity: f64,
    max_acceleration: f64,
) -> Result<Joint, (&'static str, &'static str)> {
    let (range_field, centre_field) = if kind == JointKind::Prismatic { ("range_m", "centre_m") } else { ("range_deg", "centre_deg") };
    let side = extra.map(|e| e.si(kind));
    let range = narrowed(urdf_range, side.and_then(|s| s.2)).map_err(|why| (range_field, why))?;
    let centre = match side.and_then(|s| s.3) {
        Some(c) => {
            if range.is_some_and(|(lo, hi)| c < lo || c > hi) {
                return Err((centre_field, "centre lies outside the range"));
            }
            c
        }
        None => range.map_or(0.0, |(lo, hi)| 0.5 * (lo + hi)),
    };
    if kind == JointKind::Prismatic && extra.and_then(|e| e.barrier_deg).is_some() {
        return Err(("barrier_deg", "a prismatic joint has no barrier"));
    }
    let step_weight = extra.and_then(|e| e.step_weight).unwrap_or(1.0);
    if !(step_weight.is_finite() && step_weight > 0.0) {
        return Err(("step_weight", "must be a positive number"));
    }
    let barrier = extra.and_then(|e| e.barrier_deg).map(|b| {
        let margin = extra.and_then(|e| e.barrier_margin_deg).unwrap_or(crate::model::DEFAULT_BARRIER_MARGIN_DEG);
        (b.to_radians(), margin.to_radians())
    });
    Ok(Joint {
        name: j.name.clone(),
        kind,
        axis: axis.normalize(),
        origin,
        rotation,
        range,
        centre,
        max_velocity,
        max_acceleration,
        in_objectives: extra.and_then(|e| e.in_objectives).unwrap_or(true),
        barrier,
        step_weight,
    })
}

/// The operating range: the URDF's, or the side file's (rad or m) inside it.
fn narrowed(urdf: Option<(f64, f64)>, side: Option<[f64; 2]>) -> Result<Option<(f64, f64)>, &'static str> {
    let Some([lo, hi]) = side else { return Ok(urdf) };
    if lo >= hi || lo.is_nan() || hi.is_nan() {
        return Err("min must be below max");
    }
    if let Some((ulo, uhi)) = urdf {
        if lo < ulo - 1e-12 || hi > uhi + 1e-12 {
            return Err("must lie inside the URDF's limits");
        }
    }
    Ok(Some((lo, hi)))
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, pi, ya))
}

/// Build a six-joint model from URDF text and its side file's text (`file`, `side_file`:
/// names for messages).
pub fn from_urdf_str(urdf: &str, file: &str, side_text: &str, side_file: &str) -> Result<Model, ModelError> {
    parse(urdf, file, side_text, side_file)
}

/// The number of movable joints on the chain to the side file's flange link (to choose `N`).
pub fn joint_count(urdf: &str, file: &str, side_text: &str, side_file: &str) -> Result<usize, ModelError> {
    Ok(parts(urdf, file, side_text, side_file)?.joints.len())
}

/// A model of `N` joints from URDF text and its side file's text.
pub fn parse<const N: usize>(urdf: &str, file: &str, side_text: &str, side_file: &str) -> Result<Model<N>, ModelError> {
    let p = parts(urdf, file, side_text, side_file)?;
    let n = p.joints.len();
    let joints: [Joint; N] = p.joints.try_into().map_err(|_| ModelError::Invalid {
        file: file.to_string(),
        line: 0,
        field: "joint".into(),
        message: format!("the chain to `{}` has {n} movable joints, not {N}", p.flange_link),
    })?;
    let home = match &p.home_deg {
        None => None,
        Some(v) => Some(crate::model::home_si(&joints, v).ok_or_else(|| ModelError::Invalid {
            file: side_file.to_string(),
            line: line_of(side_text, "home_deg"),
            field: "home_deg".into(),
            message: format!("expected {N} finite values (deg, m for a prismatic joint), got {v:?}"),
        })?),
    };
    let start_search = match &p.start_search {
        None => None,
        Some(s) => Some(s.resolve(&joints).map_err(|(field, message)| ModelError::Invalid {
            file: side_file.to_string(),
            line: line_of(side_text, "\n[start_search]") + 1,
            field,
            message,
        })?),
    };
    Ok(Model { name: p.name, home, start_search, joints, flange: p.flange, tool: p.tool, cabin: p.cabin })
}

/// A model's parts from URDF, the joints in a list of any length.
struct Parts {
    name: String,
    home_deg: Option<Vec<f64>>,
    start_search: Option<crate::model::RawStartSearch>,
    flange_link: String,
    joints: Vec<Joint>,
    flange: Isometry3<f64>,
    tool: Isometry3<f64>,
    cabin: CabinEnvelope,
}

fn parts(urdf: &str, file: &str, side_text: &str, side_file: &str) -> Result<Parts, ModelError> {
    let invalid = |line: usize, field: String, message: String| ModelError::Invalid { file: file.to_string(), line, field, message };
    let robot = urdf_rs::read_from_string(urdf).map_err(|e| ModelError::Parse { file: file.to_string(), message: e.to_string() })?;
    let side: Side = toml::from_str(side_text)
        .map_err(|e| ModelError::Parse { file: side_file.to_string(), message: e.to_string().trim_end().replace('\n', "\n    ") })?;
    let side_invalid = |field: String, message: String| ModelError::Invalid {
        file: side_file.to_string(),
        line: line_of(side_text, field.split('.').next_back().unwrap_or(&field)),
        field,
        message,
    };
    // Walk from the flange link up to the base.
    let by_child = |link: &str| robot.joints.iter().find(|j| j.child.link == link);
    if !robot.links.iter().any(|l| l.name == side.flange_link) {
        return Err(side_invalid("flange_link".into(), format!("no link `{}` in {file}", side.flange_link)));
    }
    let mut chain = Vec::new();
    let mut link = side.flange_link.clone();
    while side.base_link.as_deref() != Some(link.as_str()) {
        match by_child(&link) {
            Some(j) => {
                if chain.len() > robot.joints.len() {
                    return Err(invalid(0, "joint".into(), "the joints form a loop".into()));
                }
                chain.push(j);
                link = j.parent.link.clone();
            }
            None if side.base_link.is_none() => break,
            None => {
                return Err(side_invalid(
                    "base_link".into(),
                    format!("`{}` is not on the chain from `{}` to the root", side.base_link.as_deref().unwrap_or(""), side.flange_link),
                ))
            }
        }
    }
    chain.reverse();
    let mut acc = Isometry3::identity();
    let mut joints = Vec::new();
    for j in &chain {
        let line = line_of(urdf, &format!("name=\"{}\"", j.name));
        let field = |f: &str| format!("joint `{}`: {f}", j.name);
        let origin = pose(&j.origin);
        if origin.translation.vector.iter().chain(j.origin.rpy.0.iter()).any(|x| !x.is_finite()) {
            return Err(invalid(line, field("origin"), "not a finite number".into()));
        }
        acc *= origin;
        let kind = if j.joint_type == urdf_rs::JointType::Prismatic { JointKind::Prismatic } else { JointKind::Revolute };
        let range = match j.joint_type {
            urdf_rs::JointType::Fixed => continue,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic => match limit_range(&j.limit) {
                Ok(r) => Some(r),
                Err((lo, hi)) => {
                    let (what, unit) = if kind == JointKind::Prismatic { ("prismatic", "m") } else { ("revolute", "rad") };
                    return Err(invalid(
                        line,
                        field("limit lower/upper"),
                        format!("a {what} joint needs lower < upper ({unit}), got {lo} and {hi}"),
                    ));
                }
            },
            urdf_rs::JointType::Continuous => None,
            ref other => {
                return Err(invalid(
                    line,
                    field("type"),
                    format!("{other:?} joints are not supported: regler handles revolute, continuous and prismatic joints"),
                ))
            }
        };
        let axis = Vector3::from(j.axis.xyz.0);
        if !(axis.iter().all(|x| x.is_finite()) && axis.norm() > 1e-9) {
            return Err(invalid(line, field("axis xyz"), "must be a finite, non-zero vector".into()));
        }
        let extra = side.joints.iter().find(|s| s.name == j.name);
        let side_si = extra.map(|e| e.si(kind));
        let velocity = side_si.and_then(|s| s.1).unwrap_or(j.limit.velocity);
        if !(velocity.is_finite() && velocity > 0.0) {
            return Err(invalid(line, field("limit velocity"), format!("must be positive (rad/s), got {velocity}")));
        }
        let acceleration = side_si.and_then(|s| s.0).unwrap_or(j.limit.acceleration);
        if !(acceleration.is_finite() && acceleration > 0.0) {
            let acc_field = if kind == JointKind::Prismatic { "max_acceleration_m_s2" } else { "max_acceleration_deg_s2" };
            return Err(side_invalid(
                format!("joint.{}.{acc_field}", j.name),
                format!("joint `{}` has no acceleration limit: URDF (before 1.2) has none; give {acc_field} (> 0) in a [[joint]] entry with name = \"{}\"", j.name, j.name),
            ));
        }
        let (origin, rotation) = (acc.translation.vector, acc.rotation);
        acc = Isometry3::identity();
        let joint = movable_joint(j, kind, extra, range, axis, (origin, rotation), velocity, acceleration)
            .map_err(|(field, why)| side_invalid(format!("joint.{}.{field}", j.name), why.into()))?;
        joints.push(joint);
    }
    if let Some(s) = side.joints.iter().find(|s| !joints.iter().any(|j| j.name == s.name)) {
        return Err(side_invalid("joint".into(), format!("`{}` is not a movable joint on the chain to `{}`", s.name, side.flange_link)));
    }
    let t = &side.tool;
    let rpy = t.rpy_deg.unwrap_or([0.0; 3]);
    if t.origin.iter().chain(rpy.iter()).any(|x| !x.is_finite()) {
        return Err(side_invalid("tool.origin".into(), "not a finite number".into()));
    }
    let tool = Isometry3::from_parts(
        Translation3::new(t.origin[0], t.origin[1], t.origin[2]),
        UnitQuaternion::from_euler_angles(rpy[0].to_radians(), rpy[1].to_radians(), rpy[2].to_radians()),
    );
    // The envelope's fields and checks are the TOML model's.
    let cabin: CabinEnvelope = crate::model::Checker { file: side_file, text: side_text }.cabin(&side.cabin)?;
    Ok(Parts {
        name: side.name.unwrap_or(robot.name),
        home_deg: side.home_deg,
        start_search: side.start_search,
        flange_link: side.flange_link,
        joints,
        flange: acc,
        tool,
        cabin,
    })
}
