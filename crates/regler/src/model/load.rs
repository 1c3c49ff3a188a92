//! Reading a model file, whichever its format: TOML ([`super::file`]) or URDF with its side
//! file ([`crate::urdf`]). The model's data (`mod.rs`) knows neither.

use super::file::{read_model_files, read_side_file, toml_joint_count};
use super::{Model, ModelError};
use std::path::Path;

impl Model {
    /// Load a model file: TOML (format documented in `models/kr500.toml`), or URDF
    /// (named `.urdf`, or any file whose text starts with `<`) with its side file `NAME.regler.toml` next to it ([`crate::urdf`]).
    pub fn from_file(path: &Path) -> Result<Model, ModelError> {
        Model::load(path)
    }

    /// A model from URDF text read from `path`, with the side file `NAME.regler.toml` next to
    /// it (flange link, tool frame, cabin envelope, acceleration limits).
    pub fn from_urdf(path: &Path, urdf: &str) -> Result<Model, ModelError> {
        let (side_text, side_file) = read_side_file(path)?;
        crate::urdf::from_urdf_str(urdf, &path.display().to_string(), &side_text, &side_file)
    }

    /// The number of joints of a model file (TOML or URDF with its side file), to choose `N`
    /// for [`Model::load`].
    pub fn joint_count_of(path: &Path) -> Result<usize, ModelError> {
        let (text, side) = read_model_files(path)?;
        let file = path.display().to_string();
        match side {
            Some((side_text, side_file)) => crate::urdf::joint_count(&text, &file, &side_text, &side_file),
            None => toml_joint_count(&text, &file),
        }
    }
}

impl<const N: usize> Model<N> {
    /// Load a model file of `N` joints: TOML, or URDF with its side file `NAME.regler.toml`
    /// next to it ([`Model::joint_count_of`] tells N).
    pub fn load(path: &Path) -> Result<Model<N>, ModelError> {
        let file = path.display().to_string();
        match read_model_files(path)? {
            (text, Some((side_text, side_file))) => crate::urdf::parse::<N>(&text, &file, &side_text, &side_file),
            (text, None) => Model::<N>::parse_toml(&text, &file),
        }
    }
}
