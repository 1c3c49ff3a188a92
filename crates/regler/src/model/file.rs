//! The TOML model file (`models/kr500.toml` documents the format) and the side file of a URDF
//! model: the schema as written (joint names, degrees, metres), its checks with the file, the
//! line and the field of whatever is wrong, and the reading of model files from disk. The model
//! itself is [`super::Model`]; [`super::urdf`] reads URDF and uses this file's side-file parts.

use super::{CabinEnvelope, Joint, JointKind, Model, ModelError, StartSearch, DEFAULT_BARRIER_MARGIN_DEG, DEFAULT_SINGULAR_MARGIN_DEG};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use std::path::Path;

/// A home configuration given in file units (deg; m for a prismatic joint), in SI; None if it
/// does not have one finite value per joint.
pub(crate) fn home_si<const N: usize>(joints: &[Joint; N], v: &[f64]) -> Option<nalgebra::SVector<f64, N>> {
    (v.len() == N && v.iter().all(|x| x.is_finite())).then(|| nalgebra::SVector::from_fn(|i, _| joints[i].kind.to_si(v[i])))
}

/// `[start_search]` as written (joint names, degrees).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawStartSearch {
    wrist_deg: Vec<f64>,
    elbow_joint: String,
    level_joint: String,
    level_sum: Vec<String>,
    #[serde(default)]
    level_zero: Vec<String>,
}

impl RawStartSearch {
    /// In SI with joint indices; Err((field, message)) names what is wrong.
    pub(crate) fn resolve<const N: usize>(&self, joints: &[Joint; N]) -> Result<StartSearch<N>, (String, String)> {
        let index = |field: &str, name: &str| -> Result<usize, (String, String)> {
            joints.iter().position(|j| j.name == name).ok_or_else(|| {
                let names: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
                (format!("start_search.{field}"), format!("no joint `{name}` (the joints are {})", names.join(", ")))
            })
        };
        let wrist = home_si(joints, &self.wrist_deg)
            .ok_or_else(|| ("start_search.wrist_deg".to_string(), format!("expected {N} finite angles (deg), got {:?}", self.wrist_deg)))?;
        let elbow_joint = index("elbow_joint", &self.elbow_joint)?;
        if joints[elbow_joint].barrier.is_none() {
            return Err((
                "start_search.elbow_joint".into(),
                format!("joint `{}` has no barrier_deg (the stretched elbow)", self.elbow_joint),
            ));
        }
        let level_joint = index("level_joint", &self.level_joint)?;
        let level_sum = self.level_sum.iter().map(|n| index("level_sum", n)).collect::<Result<Vec<_>, _>>()?;
        let level_zero = self.level_zero.iter().map(|n| index("level_zero", n)).collect::<Result<Vec<_>, _>>()?;
        Ok(StartSearch { wrist, elbow_joint, level_joint, level_sum, level_zero })
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    name: String,
    home_deg: Option<toml::Spanned<Vec<f64>>>,
    start_search: Option<toml::Spanned<RawStartSearch>>,
    #[serde(rename = "joint")]
    joints: toml::Spanned<Vec<RawJoint>>,
    flange: RawFrame,
    tool: RawFrame,
    cabin: Option<RawCabin>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawCabin {
    max_roll_deg: Option<toml::Spanned<f64>>,
    max_pitch_deg: Option<toml::Spanned<f64>>,
    box_min: Option<toml::Spanned<[f64; 3]>>,
    box_max: Option<toml::Spanned<[f64; 3]>>,
    max_speed_m_s: Option<toml::Spanned<f64>>,
    max_acceleration_m_s2: Option<toml::Spanned<f64>>,
    max_angular_speed_deg_s: Option<toml::Spanned<f64>>,
    max_angular_acceleration_deg_s2: Option<toml::Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawJoint {
    name: String,
    /// "revolute" (default) or "prismatic" (then range_deg etc. read as m, m/s, m/s²:
    /// range_m, max_velocity_m_s, max_acceleration_m_s2).
    kind: Option<JointKind>,
    range_m: Option<toml::Spanned<[f64; 2]>>,
    centre_m: Option<toml::Spanned<f64>>,
    max_velocity_m_s: Option<toml::Spanned<f64>>,
    max_acceleration_m_s2: Option<toml::Spanned<f64>>,
    axis: toml::Spanned<[f64; 3]>,
    origin: toml::Spanned<[f64; 3]>,
    /// Rotation of the joint frame (roll, pitch, yaw about fixed x, y, z, deg), default 0.
    rpy_deg: Option<toml::Spanned<[f64; 3]>>,
    /// Omit for an unlimited joint.
    range_deg: Option<toml::Spanned<[f64; 2]>>,
    centre_deg: Option<toml::Spanned<f64>>,
    max_velocity_deg_s: Option<toml::Spanned<f64>>,
    max_acceleration_deg_s2: Option<toml::Spanned<f64>>,
    /// Default true.
    in_objectives: Option<bool>,
    barrier_deg: Option<toml::Spanned<f64>>,
    barrier_margin_deg: Option<toml::Spanned<f64>>,
    singular_deg: Option<toml::Spanned<f64>>,
    singular_margin_deg: Option<toml::Spanned<f64>>,
    /// Default 1.
    step_weight: Option<toml::Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFrame {
    origin: toml::Spanned<[f64; 3]>,
    #[serde(default)]
    rpy_deg: Option<toml::Spanned<[f64; 3]>>,
}

pub(crate) struct Checker<'a> {
    pub(crate) file: &'a str,
    pub(crate) text: &'a str,
}

impl Checker<'_> {
    fn line(&self, span: std::ops::Range<usize>) -> usize {
        let end = span.start.min(self.text.len());
        self.text[..end].bytes().filter(|&b| b == b'\n').count() + 1
    }
    fn fail<T>(&self, span: std::ops::Range<usize>, field: String, message: impl Into<String>) -> Result<T, ModelError> {
        Err(ModelError::Invalid { file: self.file.to_string(), line: self.line(span), field, message: message.into() })
    }
    fn finite<const N: usize>(&self, v: &toml::Spanned<[f64; N]>, field: String) -> Result<[f64; N], ModelError> {
        if v.get_ref().iter().any(|x| !x.is_finite()) {
            return self.fail(v.span(), field, "not a finite number");
        }
        Ok(*v.get_ref())
    }
    fn positive(&self, v: &toml::Spanned<f64>, field: String) -> Result<f64, ModelError> {
        let x = *v.get_ref();
        if !x.is_finite() {
            return self.fail(v.span(), field, "not a finite number");
        }
        if x <= 0.0 {
            return self.fail(v.span(), field, format!("must be positive, got {x}"));
        }
        Ok(x)
    }
    /// An angle (deg) with the distance kept from it (deg, positive; `default` if not given),
    /// both in rad; none if neither is given. `field` names a field of this joint.
    fn angle_and_margin(
        &self,
        (angle, margin): (&Option<toml::Spanned<f64>>, &Option<toml::Spanned<f64>>),
        (angle_field, margin_field): (&str, &str),
        default: f64,
        field: &dyn Fn(&str) -> String,
    ) -> Result<Option<(f64, f64)>, ModelError> {
        match (angle, margin) {
            (None, None) => Ok(None),
            (None, Some(m)) => self.fail(m.span(), field(margin_field), format!("needs {angle_field}")),
            (Some(a), m) => {
                let v = *a.get_ref();
                if !v.is_finite() {
                    return self.fail(a.span(), field(angle_field), "not a finite number");
                }
                let margin = match m {
                    Some(m) => self.positive(m, field(margin_field))?,
                    None => default,
                };
                Ok(Some((v.to_radians(), margin.to_radians())))
            }
        }
    }
    fn frame(&self, f: &RawFrame, name: &str) -> Result<Isometry3<f64>, ModelError> {
        let o = self.finite(&f.origin, format!("{name}.origin"))?;
        let rpy = match &f.rpy_deg {
            Some(r) => self.finite(r, format!("{name}.rpy_deg"))?,
            None => [0.0; 3],
        };
        let rot = UnitQuaternion::from_euler_angles(rpy[0].to_radians(), rpy[1].to_radians(), rpy[2].to_radians());
        Ok(Isometry3::from_parts(Translation3::new(o[0], o[1], o[2]), rot))
    }
    fn optional_positive(&self, v: &Option<toml::Spanned<f64>>, field: &str) -> Result<Option<f64>, ModelError> {
        v.as_ref().map(|x| self.positive(x, format!("cabin.{field}"))).transpose()
    }
    pub(crate) fn cabin(&self, c: &Option<RawCabin>) -> Result<CabinEnvelope, ModelError> {
        let mut env = CabinEnvelope::default();
        let Some(c) = c else { return Ok(env) };
        for (v, field, out) in
            [(&c.max_roll_deg, "max_roll_deg", &mut env.max_roll), (&c.max_pitch_deg, "max_pitch_deg", &mut env.max_pitch)]
        {
            if let Some(v) = v {
                let x = self.positive(v, format!("cabin.{field}"))?;
                if x > 90.0 {
                    return self.fail(v.span(), format!("cabin.{field}"), format!("must be at most 90, got {x}"));
                }
                *out = x.to_radians();
            }
        }
        env.position_box = match (&c.box_min, &c.box_max) {
            (None, None) => None,
            (Some(lo), Some(hi)) => {
                let (a, b) = (self.finite(lo, "cabin.box_min".into())?, self.finite(hi, "cabin.box_max".into())?);
                if (0..3).any(|i| a[i] >= b[i]) {
                    return self.fail(hi.span(), "cabin.box_max".into(), "every entry must be above the one of box_min");
                }
                Some((a, b))
            }
            (Some(v), None) | (None, Some(v)) => {
                return self.fail(v.span(), "cabin.box_min".into(), "box_min and box_max must be given together")
            }
        };
        env.max_speed = self.optional_positive(&c.max_speed_m_s, "max_speed_m_s")?;
        env.max_acceleration = self.optional_positive(&c.max_acceleration_m_s2, "max_acceleration_m_s2")?;
        env.max_angular_speed = self.optional_positive(&c.max_angular_speed_deg_s, "max_angular_speed_deg_s")?.map(f64::to_radians);
        env.max_angular_acceleration =
            self.optional_positive(&c.max_angular_acceleration_deg_s2, "max_angular_acceleration_deg_s2")?.map(f64::to_radians);
        Ok(env)
    }
}

/// The number of `[[joint]]` tables of a TOML model (to choose `N` before parsing), or the
/// parse error.
pub fn toml_joint_count(text: &str, file: &str) -> Result<usize, ModelError> {
    let raw: RawModel = toml::from_str(text)
        .map_err(|e| ModelError::Parse { file: file.to_string(), message: e.to_string().trim_end().replace('\n', "\n    ") })?;
    Ok(raw.joints.get_ref().len())
}

/// A model file's text and, for URDF, its side file's text and name.
pub(super) fn read_model_files(path: &Path) -> Result<(String, Option<(String, String)>), ModelError> {
    let file = path.display().to_string();
    let read = |p: &Path, f: &str| std::fs::read_to_string(p).map_err(|source| ModelError::Io { file: f.to_string(), source });
    let text = read(path, &file)?;
    // URDF by its name or its content: XML starts with `<` (TOML never does), whatever the
    // file is called (`arm.xml`, `arm.urdf.xacro` expanded, …).
    let xml = text.trim_start_matches('\u{feff}').trim_start().starts_with('<');
    if !(xml || path.extension().is_some_and(|e| e.eq_ignore_ascii_case("urdf"))) {
        return Ok((text, None));
    }
    Ok((text, Some(read_side_file(path)?)))
}

/// The side file `NAME.regler.toml` of a URDF file: its text and name.
pub(super) fn read_side_file(urdf: &Path) -> Result<(String, String), ModelError> {
    let side = urdf.with_extension("regler.toml");
    let side_file = side.display().to_string();
    let side_text = std::fs::read_to_string(&side).map_err(|source| ModelError::Io {
        file: format!("{side_file} (the side file of {}: flange link, tool frame, cabin, acceleration limits)", urdf.display()),
        source,
    })?;
    Ok((side_text, side_file))
}

/// Parse a model of `N` joints from TOML text; `file` is used in error messages.
///
/// Units in the file: metres, degrees, deg/s, deg/s². Fields per `[[joint]]`: `name`,
/// `axis`, `origin`, `range_deg` (omit for unlimited), `centre_deg` (default: mid-range or
/// 0), `max_velocity_deg_s`, `max_acceleration_deg_s2`. Tables `[flange]` and `[tool]`
/// have `origin` and optional `rpy_deg` (roll, pitch, yaw about fixed x, y, z).
pub(crate) fn parse_toml<const N: usize>(text: &str, file: &str) -> Result<Model<N>, ModelError> {
    let raw: RawModel = toml::from_str(text)
        .map_err(|e| ModelError::Parse { file: file.to_string(), message: e.to_string().trim_end().replace('\n', "\n    ") })?;
    let ck = Checker { file, text };
    if raw.joints.get_ref().len() != N {
        return ck.fail(raw.joints.span(), "joint".into(), format!("expected {N} [[joint]] tables, found {}", raw.joints.get_ref().len()));
    }
    let mut joints = Vec::with_capacity(N);
    for (i, j) in raw.joints.get_ref().iter().enumerate() {
        let f = |s: &str| format!("joint[{}].{s}", i + 1);
        let axis = Vector3::from(ck.finite(&j.axis, f("axis"))?);
        let norm = axis.norm();
        if norm < 1e-9 {
            return ck.fail(j.axis.span(), f("axis"), "axis must not be the zero vector");
        }
        let origin = Vector3::from(ck.finite(&j.origin, f("origin"))?);
        let rotation = match &j.rpy_deg {
            Some(r) => {
                let [a, b, c] = ck.finite(r, f("rpy_deg"))?;
                UnitQuaternion::from_euler_angles(a.to_radians(), b.to_radians(), c.to_radians())
            }
            None => UnitQuaternion::identity(),
        };
        let kind = j.kind.unwrap_or_default();
        let prismatic = kind == JointKind::Prismatic;
        // A revolute joint's numbers are in deg, a prismatic one's in m: the field names say
        // which, and the other joint kind's fields are refused.
        let (range_field, vel_field, acc_field) = if prismatic {
            ("range_m", "max_velocity_m_s", "max_acceleration_m_s2")
        } else {
            ("range_deg", "max_velocity_deg_s", "max_acceleration_deg_s2")
        };
        let wrong = if prismatic {
            [
                j.range_deg.as_ref().map(|v| (v.span(), "range_deg")),
                j.max_velocity_deg_s.as_ref().map(|v| (v.span(), "max_velocity_deg_s")),
                j.max_acceleration_deg_s2.as_ref().map(|v| (v.span(), "max_acceleration_deg_s2")),
            ]
        } else {
            [
                j.range_m.as_ref().map(|v| (v.span(), "range_m")),
                j.max_velocity_m_s.as_ref().map(|v| (v.span(), "max_velocity_m_s")),
                j.max_acceleration_m_s2.as_ref().map(|v| (v.span(), "max_acceleration_m_s2")),
            ]
        };
        if let Some((span, name)) = wrong.into_iter().flatten().next() {
            return ck.fail(
                span,
                f(name),
                format!(
                    "not a field of a {} joint (use {range_field}, {vel_field}, {acc_field})",
                    if prismatic { "prismatic" } else { "revolute" }
                ),
            );
        }
        let to_si = |v: f64| kind.to_si(v);
        let raw_range = if prismatic { &j.range_m } else { &j.range_deg };
        let range = match raw_range {
            None => None,
            Some(r) => {
                let [lo, hi] = ck.finite(r, f(range_field))?;
                if lo >= hi {
                    return ck.fail(r.span(), f(range_field), format!("min ({lo}) must be below max ({hi})"));
                }
                Some((to_si(lo), to_si(hi)))
            }
        };
        let need = |v: &Option<toml::Spanned<f64>>, name: &str| -> Result<f64, ModelError> {
            match v {
                Some(v) => Ok(to_si(ck.positive(v, f(name))?)),
                None => ck.fail(j.axis.span(), f(name), "missing (a limit every joint needs)"),
            }
        };
        let (max_velocity, max_acceleration) = if prismatic {
            (need(&j.max_velocity_m_s, vel_field)?, need(&j.max_acceleration_m_s2, acc_field)?)
        } else {
            (need(&j.max_velocity_deg_s, vel_field)?, need(&j.max_acceleration_deg_s2, acc_field)?)
        };
        let (centre_raw, centre_field) = if prismatic { (&j.centre_m, "centre_m") } else { (&j.centre_deg, "centre_deg") };
        if let Some(c) = if prismatic { &j.centre_deg } else { &j.centre_m } {
            return ck.fail(
                c.span(),
                f(if prismatic { "centre_deg" } else { "centre_m" }),
                format!("not a field of this joint kind (use {centre_field})"),
            );
        }
        if prismatic {
            if let Some(b) = &j.barrier_deg {
                return ck.fail(b.span(), f("barrier_deg"), "a prismatic joint has no barrier");
            }
            if let Some(b) = &j.singular_deg {
                return ck.fail(b.span(), f("singular_deg"), "a prismatic joint has no singular angle");
            }
        }
        let centre = match centre_raw {
            Some(c) => {
                let v = *c.get_ref();
                if !v.is_finite() {
                    return ck.fail(c.span(), f(centre_field), "not a finite number");
                }
                let v = to_si(v);
                if let Some((lo, hi)) = range {
                    if v < lo || v > hi {
                        return ck.fail(c.span(), f(centre_field), format!("centre lies outside {range_field}"));
                    }
                }
                v
            }
            None => range.map_or(0.0, |(lo, hi)| 0.5 * (lo + hi)),
        };
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            axis: axis / norm,
            origin,
            rotation,
            range,
            centre,
            max_velocity,
            max_acceleration,
            in_objectives: j.in_objectives.unwrap_or(true),
            step_weight: match &j.step_weight {
                Some(w) => ck.positive(w, f("step_weight"))?,
                None => 1.0,
            },
            barrier: ck.angle_and_margin(
                (&j.barrier_deg, &j.barrier_margin_deg),
                ("barrier_deg", "barrier_margin_deg"),
                DEFAULT_BARRIER_MARGIN_DEG,
                &f,
            )?,
            singular: ck.angle_and_margin(
                (&j.singular_deg, &j.singular_margin_deg),
                ("singular_deg", "singular_margin_deg"),
                DEFAULT_SINGULAR_MARGIN_DEG,
                &f,
            )?,
        });
    }
    let joints: [Joint; N] = joints.try_into().expect("length checked");
    let home = match &raw.home_deg {
        None => None,
        Some(h) => match home_si(&joints, h.get_ref()) {
            Some(home) => Some(home),
            None => {
                return ck.fail(
                    h.span(),
                    "home_deg".into(),
                    format!("expected {N} finite angles (deg, m for a prismatic joint), got {:?}", h.get_ref()),
                )
            }
        },
    };
    let start_search = match &raw.start_search {
        None => None,
        Some(s) => match s.get_ref().resolve(&joints) {
            Ok(ss) => Some(ss),
            Err((field, message)) => return ck.fail(s.span(), field, message),
        },
    };
    Ok(Model {
        name: raw.name,
        home,
        start_search,
        joints,
        flange: ck.frame(&raw.flange, "flange")?,
        tool: ck.frame(&raw.tool, "tool")?,
        cabin: ck.cabin(&raw.cabin)?,
    })
}
