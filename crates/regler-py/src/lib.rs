//! Python bindings of regler: the `regler._regler` extension module (the `regler` Python
//! package wraps it; see `python/regler/__init__.py` and the stubs `__init__.pyi`).
//!
//! Units are SI as in the core: m, rad, s; poses (x, y, z, r, p, h) with ZYX Euler angles, all
//! in the robot base frame. Batched calls take an (N, 6) array of configurations (one per
//! row), release the GIL and run on all cores (rayon).

use numpy::ndarray::{Array1, Array2, ArrayViewD};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use regler::controller::{Controller, CycleInput, CycleOutput};
use regler::experiments::amplitude::{self, AmplitudeOptions};
use regler::experiments::startpose::{climb, SingularStart, StartPoseOptions};
use regler::experiments::sweep::{self, Grid};
use regler::kinematics::{forward, placements, point_jacobian, tool_pose, Joints, JointsN, Placements};
use regler::model::AnyModel;
use regler::objective::{self, Objective, Terms};
use regler::options::{ControlOptions, SimOptions};
use regler::sim::SimResult;
use regler::task::{Task, AXIS_NAMES};
use regler::with_model;
use regler::Model;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

mod controller;
mod convert;
mod cueing;
mod experiments;
mod model;
mod options;
mod sim;

use controller::*;
use convert::*;
use cueing::*;
use experiments::*;
use model::*;
use options::*;
use sim::*;

pyo3::create_exception!(
    _regler,
    ReglerError,
    PyValueError,
    "An error of regler's (bad model file, option, trajectory, …); the message is the Rust error's."
);

pub(crate) fn err(e: impl std::fmt::Display) -> PyErr {
    ReglerError::new_err(e.to_string())
}

#[pymodule]
fn _regler(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Load numpy's C API now, with the GIL held and no signal pending: loaded lazily by the
    // first array call, a Ctrl-C during that call's run made the load fail with a panic.
    drop(numpy::PyArray1::<f64>::zeros(m.py(), 0, false));
    m.add_class::<PyModel>()?;
    m.add_class::<PyController>()?;
    m.add_class::<PyCycle>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(startpose, m)?)?;
    m.add_function(wrap_pyfunction!(amplitude_table, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_cells, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(washout, m)?)?;
    m.add_function(wrap_pyfunction!(cue_score, m)?)?;
    m.add_function(wrap_pyfunction!(cue_closed_loop, m)?)?;
    m.add_function(wrap_pyfunction!(mpc_cue, m)?)?;
    m.add("ReglerError", m.py().get_type::<ReglerError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
