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
    start_search: Option<super::file::RawStartSearch>,
    base_link: Option<String>,
    flange_link: String,
    #[serde(rename = "joint", default)]
    joints: Vec<SideJoint>,
    tool: SideFrame,
    cabin: Option<super::file::RawCabin>,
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
    singular_deg: Option<f64>,
    singular_margin_deg: Option<f64>,
    step_weight: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SideFrame {
    origin: [f64; 3],
    rpy_deg: Option<[f64; 3]>,
}

impl SideJoint {
    /// The first field given that does not belong to a joint of `kind` (a revolute joint's in
    /// degrees, a prismatic joint's in metres), and the field it should have been.
    fn wrong_unit(&self, kind: JointKind) -> Option<(&'static str, &'static str)> {
        let given = |v: bool, f: &'static str, right: &'static str| v.then_some((f, right));
        match kind {
            JointKind::Revolute => given(self.max_acceleration_m_s2.is_some(), "max_acceleration_m_s2", "max_acceleration_deg_s2")
                .or(given(self.max_velocity_m_s.is_some(), "max_velocity_m_s", "max_velocity_deg_s"))
                .or(given(self.range_m.is_some(), "range_m", "range_deg"))
                .or(given(self.centre_m.is_some(), "centre_m", "centre_deg")),
            JointKind::Prismatic => given(self.max_acceleration_deg_s2.is_some(), "max_acceleration_deg_s2", "max_acceleration_m_s2")
                .or(given(self.max_velocity_deg_s.is_some(), "max_velocity_deg_s", "max_velocity_m_s"))
                .or(given(self.range_deg.is_some(), "range_deg", "range_m"))
                .or(given(self.centre_deg.is_some(), "centre_deg", "centre_m"))
                .or(given(self.barrier_deg.is_some(), "barrier_deg", "(none: a prismatic joint has no barrier)"))
                .or(given(self.barrier_margin_deg.is_some(), "barrier_margin_deg", "(none: a prismatic joint has no barrier)"))
                .or(given(self.singular_deg.is_some(), "singular_deg", "(none: a prismatic joint has no singular angle)"))
                .or(given(self.singular_margin_deg.is_some(), "singular_margin_deg", "(none: a prismatic joint has no singular angle)")),
        }
    }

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

/// One `[[joint]]` entry of a side file: its name, the line of `[[joint]]`, and its lines as
/// (line number, text).
type SideEntry<'a> = (String, usize, Vec<(usize, &'a str)>);

/// The side file's `[[joint]]` entries.
fn side_entries(text: &str) -> Vec<SideEntry<'_>> {
    let mut out: Vec<SideEntry<'_>> = Vec::new();
    let mut open = false;
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            open = t.starts_with("[[joint]]");
            if open {
                out.push((String::new(), i + 1, Vec::new()));
            }
            continue;
        }
        if let (true, Some(e)) = (open, out.last_mut()) {
            e.2.push((i + 1, l));
            if let Some(v) = t.strip_prefix("name").map(str::trim_start).and_then(|r| r.strip_prefix('=')) {
                e.0 = v.trim().trim_matches('"').trim_matches('\'').to_string();
            }
        }
    }
    out
}

/// The line of `field` in the side file's `[[joint]]` entry for `joint` (the entry's line if
/// the field is not written there; 0 without an entry).
fn side_line(text: &str, joint: &str, field: &str) -> usize {
    let entries = side_entries(text);
    let Some((_, at, lines)) = entries.iter().find(|e| e.0 == joint) else { return 0 };
    lines.iter().find(|(_, l)| l.trim_start().strip_prefix(field).is_some_and(|r| r.trim_start().starts_with('='))).map_or(*at, |(n, _)| *n)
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
    if extra.is_some_and(|e| e.singular_deg.is_none() && e.singular_margin_deg.is_some()) {
        return Err(("singular_margin_deg", "needs singular_deg"));
    }
    let singular = match extra.and_then(|e| e.singular_deg) {
        None => None,
        Some(b) => {
            let margin = extra.and_then(|e| e.singular_margin_deg).unwrap_or(crate::model::DEFAULT_SINGULAR_MARGIN_DEG);
            if !(b.is_finite() && margin.is_finite() && margin > 0.0) {
                return Err(("singular_deg", "needs a finite angle and a positive singular_margin_deg"));
            }
            Some((b.to_radians(), margin.to_radians()))
        }
    };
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
        singular,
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
        Some(v) => Some(super::file::home_si(&joints, v).ok_or_else(|| ModelError::Invalid {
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
    start_search: Option<super::file::RawStartSearch>,
    flange_link: String,
    joints: Vec<Joint>,
    flange: Isometry3<f64>,
    tool: Isometry3<f64>,
    cabin: CabinEnvelope,
}

fn parts(urdf: &str, file: &str, side_text: &str, side_file: &str) -> Result<Parts, ModelError> {
    let invalid = |line: usize, field: String, message: String| ModelError::Invalid { file: file.to_string(), line, field, message };
    // Our own pass first: the structure urdf-rs lets through, with lines.
    let scanned = super::urdf_scan::scan(urdf, file)?;
    let robot = urdf_rs::read_from_string(&scanned.kinematics_only(urdf))
        .map_err(|e| ModelError::Parse { file: file.to_string(), message: e.to_string() })?;
    let side: Side = toml::from_str(side_text)
        .map_err(|e| ModelError::Parse { file: side_file.to_string(), message: e.to_string().trim_end().replace('\n', "\n    ") })?;
    let side_at = |line: usize, field: String, message: String| ModelError::Invalid { file: side_file.to_string(), line, field, message };
    let side_invalid =
        |field: String, message: String| side_at(line_of(side_text, field.split('.').next_back().unwrap_or(&field)), field, message);
    // A joint's field in the side file: its own entry's line.
    let side_joint = |joint: &str, f: &str, message: String| side_at(side_line(side_text, joint, f), format!("joint.{joint}.{f}"), message);
    let entries = side_entries(side_text);
    for (i, (name, line, _)) in entries.iter().enumerate() {
        if let Some((_, first, _)) = entries[..i].iter().find(|e| e.0 == *name) {
            return Err(side_at(
                *line,
                format!("joint.{name}"),
                format!("a second [[joint]] entry for `{name}` (the first on line {first})"),
            ));
        }
    }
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
    if chain.is_empty() {
        return Err(side_invalid(
            "flange_link".into(),
            format!("no joint leads to `{}`: it is the root of {file}, or not connected to it", side.flange_link),
        ));
    }
    for j in &chain {
        let seen = scanned.joint(&j.name);
        let line = seen.map_or(0, |s| s.line);
        let field = |f: &str| format!("joint `{}`: {f}", j.name);
        if let Some((of, mline)) = seen.and_then(|s| s.mimic.as_ref()) {
            return Err(invalid(
                *mline,
                field("mimic"),
                format!("mimics joint `{of}`: regler does not couple joints; end the chain before it (the side file's flange_link) or make it fixed"),
            ));
        }
        let origin = pose(&j.origin);
        if origin.translation.vector.iter().chain(j.origin.rpy.0.iter()).any(|x| !x.is_finite()) {
            return Err(invalid(line, field("origin"), "not a finite number".into()));
        }
        acc *= origin;
        let kind = if j.joint_type == urdf_rs::JointType::Prismatic { JointKind::Prismatic } else { JointKind::Revolute };
        let range = match j.joint_type {
            urdf_rs::JointType::Fixed => continue,
            // URDF 1.2: a revolute joint without lower and upper is unlimited.
            urdf_rs::JointType::Revolute if seen.is_some_and(|s| !s.has_lower && !s.has_upper) => None,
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
        if let Some((wrong, right)) = extra.and_then(|e| e.wrong_unit(kind)) {
            let k = if kind == JointKind::Prismatic { "prismatic" } else { "revolute" };
            return Err(side_joint(&j.name, wrong, format!("`{}` is a {k} joint: this field is not its kind's; use {right}", j.name)));
        }
        let side_si = extra.map(|e| e.si(kind));
        let (vel_field, acc_field, unit) = match kind {
            JointKind::Prismatic => ("max_velocity_m_s", "max_acceleration_m_s2", "m/s"),
            JointKind::Revolute => ("max_velocity_deg_s", "max_acceleration_deg_s2", "deg/s"),
        };
        let velocity = match side_si.and_then(|s| s.1) {
            Some(v) if !(v.is_finite() && v > 0.0) => {
                return Err(side_joint(&j.name, vel_field, format!("must be a positive number ({unit}), got {}", kind.from_si(v))))
            }
            Some(v) => v,
            None => j.limit.velocity,
        };
        if !(velocity.is_finite() && velocity > 0.0) {
            return Err(invalid(line, field("limit velocity"), format!("must be positive (rad/s, m/s), got {velocity}")));
        }
        let acceleration = match side_si.and_then(|s| s.0) {
            Some(a) if !(a.is_finite() && a > 0.0) => {
                return Err(side_joint(&j.name, acc_field, format!("must be a positive number ({unit}²), got {}", kind.from_si(a))))
            }
            Some(a) => a,
            None if seen.is_some_and(|s| s.has_acceleration) => {
                let a = j.limit.acceleration;
                if a == f64::INFINITY && scanned.version.as_deref() != Some("1.2") {
                    return Err(invalid(
                        line,
                        field("limit acceleration"),
                        "is read from URDF 1.2 on: add version=\"1.2\" to <robot> (or give the side file's acceleration)".into(),
                    ));
                }
                if !(a.is_finite() && a > 0.0) {
                    return Err(invalid(line, field("limit acceleration"), format!("must be a positive number (rad/s², m/s²), got {a}")));
                }
                a
            }
            None => {
                return Err(side_at(
                    entries.iter().find(|e| e.0 == j.name).map_or(0, |e| e.1),
                    format!("joint.{}.{acc_field}", j.name),
                    format!(
                        "joint `{}` (line {line} of {file}) has no acceleration limit: give URDF 1.2's <limit acceleration=…> or {acc_field} (> 0) in a [[joint]] entry with name = \"{}\"",
                        j.name, j.name
                    ),
                ))
            }
        };
        let (origin, rotation) = (acc.translation.vector, acc.rotation);
        acc = Isometry3::identity();
        let joint = movable_joint(j, kind, extra, range, axis, (origin, rotation), velocity, acceleration)
            .map_err(|(field, why)| side_joint(&j.name, field, why.into()))?;
        joints.push(joint);
    }
    if let Some(s) = side.joints.iter().find(|s| !joints.iter().any(|j| j.name == s.name)) {
        let what = if scanned.joint(&s.name).is_some() {
            "is not a movable joint on the chain"
        } else {
            "is no joint of the URDF; the chain runs"
        };
        return Err(side_at(
            entries.iter().find(|e| e.0 == s.name).map_or(0, |e| e.1),
            format!("joint.{}", s.name),
            format!("`{}` {what} to `{}`", s.name, side.flange_link),
        ));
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
    let cabin: CabinEnvelope = super::file::Checker { file: side_file, text: side_text }.cabin(&side.cabin)?;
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
