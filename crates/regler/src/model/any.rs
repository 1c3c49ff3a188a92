//! A model of 6, 7 or 8 joints as a file gives it, chosen once at load ([`AnyModel`]), and the
//! one dispatch to code generic in the joint count ([`crate::with_model!`]), which the CLI
//! and the Python package share.

use super::{file, Model, ModelError, KR500_TOML};
use std::path::Path;
use std::sync::Arc;

/// The joint counts regler loads.
pub const JOINT_COUNTS: std::ops::RangeInclusive<usize> = 6..=8;

/// A model of 6, 7 or 8 joints.
#[derive(Clone, Debug)]
pub enum AnyModel {
    /// Six joints (the KR 500).
    M6(Arc<Model<6>>),
    /// Seven joints (an arm on a rail).
    M7(Arc<Model<7>>),
    /// Eight joints (CyberMotion: rail, arm, cabin axis).
    M8(Arc<Model<8>>),
}

/// `$body` with `$m` bound to the `Arc<Model<N>>` of an [`AnyModel`] (by value; pass a
/// reference to borrow), whatever its joint count: one arm of the match per count.
#[macro_export]
macro_rules! with_model {
    ($any:expr, $m:ident => $body:expr) => {
        match $any {
            $crate::model::AnyModel::M6($m) => $body,
            $crate::model::AnyModel::M7($m) => $body,
            $crate::model::AnyModel::M8($m) => $body,
        }
    };
}

impl AnyModel {
    /// The embedded KR 500.
    pub fn kr500() -> AnyModel {
        AnyModel::M6(Arc::new(Model::kr500()))
    }

    /// The joint count.
    pub fn joints(&self) -> usize {
        match self {
            AnyModel::M6(_) => 6,
            AnyModel::M7(_) => 7,
            AnyModel::M8(_) => 8,
        }
    }

    /// The six-joint model, or None.
    pub fn six(&self) -> Option<&Arc<Model<6>>> {
        match self {
            AnyModel::M6(m) => Some(m),
            _ => None,
        }
    }

    /// Parse with `parse::<N>` for the joint count `n` that `file` declares.
    fn of_count(
        n: usize,
        file: &str,
        parse6: impl FnOnce() -> Result<Model<6>, ModelError>,
        parse7: impl FnOnce() -> Result<Model<7>, ModelError>,
        parse8: impl FnOnce() -> Result<Model<8>, ModelError>,
    ) -> Result<AnyModel, ModelError> {
        Ok(match n {
            6 => AnyModel::M6(Arc::new(parse6()?)),
            7 => AnyModel::M7(Arc::new(parse7()?)),
            8 => AnyModel::M8(Arc::new(parse8()?)),
            count => return Err(ModelError::JointCount { file: file.to_string(), count }),
        })
    }

    /// A model from TOML text, with the joint count the text declares.
    pub fn parse_toml(text: &str, file: &str) -> Result<AnyModel, ModelError> {
        let n = file::toml_joint_count(text, file)?;
        AnyModel::of_count(n, file, || Model::parse_toml(text, file), || Model::parse_toml(text, file), || Model::parse_toml(text, file))
    }

    /// A model from URDF text and its side file's text, with the URDF's joint count.
    pub fn parse_urdf(urdf: &str, file: &str, side_text: &str, side_file: &str) -> Result<AnyModel, ModelError> {
        use crate::urdf::parse;
        let n = crate::urdf::joint_count(urdf, file, side_text, side_file)?;
        AnyModel::of_count(
            n,
            file,
            || parse(urdf, file, side_text, side_file),
            || parse(urdf, file, side_text, side_file),
            || parse(urdf, file, side_text, side_file),
        )
    }
}

impl Model {
    /// Load a model file of 6, 7 or 8 joints (TOML, or URDF with its side file next to it, as
    /// [`Model::load`]) as the model of its own joint count.
    pub fn load_any(path: &Path) -> Result<AnyModel, ModelError> {
        let f = path.display().to_string();
        match file::read_model_files(path)? {
            (text, Some((side_text, side_file))) => AnyModel::parse_urdf(&text, &f, &side_text, &side_file),
            (text, None) => AnyModel::parse_toml(&text, &f),
        }
    }

    /// [`Model::load_any`] of `path`, or the embedded KR 500 where there is none.
    pub fn load_any_or_kr500(path: Option<&Path>) -> Result<AnyModel, ModelError> {
        match path {
            Some(p) => Model::load_any(p),
            None => AnyModel::parse_toml(KR500_TOML, "<embedded kr500.toml>"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_joints(n: usize) -> String {
        let one = "[[joint]]\nname = \"A{i}\"\naxis = [0, 0, 1]\norigin = [0, 0, 0.5]\nrange_deg = [-90, 90]\nmax_velocity_deg_s = 60\nmax_acceleration_deg_s2 = 200\n\n";
        let joints: String = (1..=n).map(|i| one.replace("{i}", &i.to_string())).collect();
        format!("name = \"arm\"\n\n{joints}[flange]\norigin = [0, 0, 0.2]\n\n[tool]\norigin = [0, 0, 0.1]\n")
    }

    #[test]
    fn a_file_loads_as_the_model_of_its_own_joint_count_and_other_counts_are_refused_by_name() {
        for n in JOINT_COUNTS {
            let m = AnyModel::parse_toml(&with_joints(n), "arm.toml").unwrap();
            assert_eq!(m.joints(), n);
            let names: Vec<String> = with_model!(&m, m => m.joints.iter().map(|j| j.name.clone()).collect());
            assert_eq!(names.len(), n);
            assert_eq!(names.last().unwrap(), &format!("A{n}"));
        }
        for n in [5, 9] {
            let e = AnyModel::parse_toml(&with_joints(n), "arm.toml").unwrap_err().to_string();
            assert_eq!(e, format!("arm.toml: the model has {n} joints; regler loads arms of 6, 7 or 8 joints"));
        }
        assert_eq!(Model::load_any_or_kr500(None).unwrap().six().unwrap().joints, Model::kr500().joints);
    }
}
