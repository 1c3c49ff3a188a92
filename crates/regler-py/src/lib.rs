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
use regler::objective::{self, Objective, Terms};
use regler::options::{ControlOptions, SimOptions};
use regler::sim::SimResult;
use regler::task::{Task, AXIS_NAMES};
use regler::Model;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A real-valued array-like argument (ints or floats, any shape), as numpy converts it to
/// float64. Refused with a TypeError naming the dtype: bools (they would become 0/1 rad),
/// complex numbers (the imaginary part dropped), objects such as None (NaN) and strings.
pub struct Reals<'py>(PyArrayLikeDyn<'py, f64, AllowTypeChange>);

impl<'a, 'py> FromPyObject<'a, 'py> for Reals<'py> {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if ob.cast::<numpy::PyArrayDyn<f64>>().is_err() {
            let a = ob.py().import("numpy")?.call_method1("asarray", (ob,))?;
            let dtype = a.getattr("dtype")?;
            let kind: String = dtype.getattr("kind")?.extract()?;
            if !matches!(kind.as_str(), "i" | "u" | "f") {
                return Err(PyTypeError::new_err(format!("expected real numbers (int or float), got an array of {}", dtype.str()?)));
            }
        }
        Ok(Reals(ob.extract()?))
    }
}

impl<'py> std::ops::Deref for Reals<'py> {
    type Target = PyArrayLikeDyn<'py, f64, AllowTypeChange>;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

pyo3::create_exception!(
    _regler,
    ReglerError,
    PyValueError,
    "An error of regler's (bad model file, option, trajectory, …); the message is the Rust error's."
);

fn err(e: impl std::fmt::Display) -> PyErr {
    ReglerError::new_err(e.to_string())
}

// ------------------------------------------------------------------------------ model

/// What a model was loaded from: kept so that a model pickles (to Dask workers) as its text.
#[derive(Clone, Debug)]
enum Source {
    Kr500,
    Toml { text: String, file: String },
    Urdf { urdf: String, file: String, side: String, side_file: String },
}

/// A model of 6, 7 or 8 joints (the kinematics, objectives, controller and simulation take
/// any; the experiments run six).
#[derive(Clone, Debug)]
enum AnyModel {
    M6(Arc<Model<6>>),
    M7(Arc<Model<7>>),
    M8(Arc<Model<8>>),
}

/// `$body` with `$m` bound to the model, whatever its joint count.
macro_rules! with_model {
    ($any:expr, $m:ident => $body:expr) => {
        match $any {
            AnyModel::M6($m) => $body,
            AnyModel::M7($m) => $body,
            AnyModel::M8($m) => $body,
        }
    };
}

/// The model for `n` joints from `parse` (called with the matching N).
fn of_count(n: usize, file: &str) -> PyResult<usize> {
    if (6..=8).contains(&n) {
        Ok(n)
    } else {
        Err(err(format!("{file}: the model has {n} joints; regler loads arms of 6, 7 or 8 joints")))
    }
}

impl Source {
    fn load(&self) -> PyResult<AnyModel> {
        match self {
            Source::Kr500 => Ok(AnyModel::M6(Arc::new(Model::kr500()))),
            Source::Toml { text, file } => match of_count(regler::model::toml_joint_count(text, file).map_err(err)?, file)? {
                6 => Ok(AnyModel::M6(Arc::new(Model::<6>::parse_toml(text, file).map_err(err)?))),
                7 => Ok(AnyModel::M7(Arc::new(Model::<7>::parse_toml(text, file).map_err(err)?))),
                _ => Ok(AnyModel::M8(Arc::new(Model::<8>::parse_toml(text, file).map_err(err)?))),
            },
            Source::Urdf { urdf, file, side, side_file } => {
                use regler::urdf::parse;
                match of_count(regler::urdf::joint_count(urdf, file, side, side_file).map_err(err)?, file)? {
                    6 => Ok(AnyModel::M6(Arc::new(parse::<6>(urdf, file, side, side_file).map_err(err)?))),
                    7 => Ok(AnyModel::M7(Arc::new(parse::<7>(urdf, file, side, side_file).map_err(err)?))),
                    _ => Ok(AnyModel::M8(Arc::new(parse::<8>(urdf, file, side, side_file).map_err(err)?))),
                }
            }
        }
    }
    fn parts(&self) -> (&'static str, Vec<String>) {
        match self {
            Source::Kr500 => ("kr500", vec![]),
            Source::Toml { text, file } => ("toml", vec![text.clone(), file.clone()]),
            Source::Urdf { urdf, file, side, side_file } => ("urdf", vec![urdf.clone(), file.clone(), side.clone(), side_file.clone()]),
        }
    }
}

fn read(path: &std::path::Path) -> PyResult<String> {
    std::fs::read_to_string(path).map_err(|e| err(format!("{}: cannot read: {e}", path.display())))
}

/// What `Model.__reduce__` returns: the constructor and its arguments.
type Reduced<'py> = (Bound<'py, PyAny>, (&'static str, Vec<String>));

/// A robot model (the data only; see `Controller` for the per-cycle state).
#[pyclass(name = "Model", module = "regler._regler", frozen)]
struct PyModel {
    model: AnyModel,
    source: Source,
}

impl PyModel {
    fn of(source: Source) -> PyResult<PyModel> {
        Ok(PyModel { model: source.load()?, source })
    }
    /// The model as the experiments need it: six joints.
    fn six(&self) -> PyResult<Arc<Model>> {
        match &self.model {
            AnyModel::M6(m) => Ok(m.clone()),
            other => Err(err(format!(
                "this model has {} joints: the kinematics, objectives, Controller and simulate take it; the experiments (startpose, amplitude, sweep) run 6-joint arms so far",
                with_model!(other, m => m.joints.len())
            ))),
        }
    }
    fn n(&self) -> usize {
        with_model!(&self.model, m => m.joints.len())
    }
    fn joints(&self) -> &[regler::model::Joint] {
        with_model!(&self.model, m => &m.joints[..])
    }
}

/// Configurations given as a (6,) or (N, 6) array (rad), row after row: borrowed from numpy
/// when the array is C-contiguous, copied otherwise.
struct Rows<'a> {
    flat: std::borrow::Cow<'a, [f64]>,
    /// Joints per row.
    n: usize,
    /// One configuration was given (the (n,) form): results drop the leading axis.
    single: bool,
}

impl Rows<'_> {
    fn len(&self) -> usize {
        self.flat.len() / self.n
    }
}

fn joint_rows<'a>(q: &'a ArrayViewD<'_, f64>, what: &str, n: usize) -> PyResult<Rows<'a>> {
    let single = match q.shape() {
        [k] if *k == n => true,
        [_, k] if *k == n => false,
        s => return Err(PyValueError::new_err(format!("{what} must have shape ({n},) or (N, {n}) (rad), got {s:?}"))),
    };
    let flat = match q.as_slice() {
        Some(s) => std::borrow::Cow::Borrowed(s),
        None => std::borrow::Cow::Owned(q.iter().copied().collect()),
    };
    Ok(Rows { flat, n, single })
}

/// One vector of six (rad, m): `what` names it in the error.
fn six(v: &ArrayViewD<'_, f64>, what: &str) -> PyResult<nalgebra::Vector6<f64>> {
    if v.ndim() == 1 && v.len() == 6 {
        Ok(nalgebra::Vector6::from_iterator(v.iter().copied()))
    } else {
        Err(PyValueError::new_err(format!("{what} must have shape (6,), got {:?}", v.shape())))
    }
}

/// Run `job` without the GIL on a thread of its own while this one answers signals: on
/// Ctrl-C (or any signal handler's exception) `stop` turns true, the job is waited for (it
/// checks `stop` and ends early) and the exception (KeyboardInterrupt) is raised.
fn interruptible<T: Send>(py: Python<'_>, job: impl FnOnce(&AtomicBool) -> T + Send) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let (tx, mut rx) = std::sync::mpsc::channel();
        let flag = &stop;
        scope.spawn(move || {
            let _ = tx.send(job(flag));
        });
        loop {
            let (back, got) = py.detach(move || {
                let got = rx.recv_timeout(std::time::Duration::from_millis(50));
                (rx, got)
            });
            rx = back;
            match got {
                Ok(v) => return Ok(v),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if let Err(e) = py.check_signals() {
                        stop.store(true, Ordering::Relaxed);
                        let _ = py.detach(move || rx.recv());
                        return Err(e);
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(pyo3::exceptions::PyRuntimeError::new_err("the computation's thread ended without a result"))
                }
            }
        }
    })
}

/// Rows fewer than this run on the calling thread, with the GIL held.
const PARALLEL_ROWS: usize = 256;

/// Outputs of `width` numbers per row, written in place by `f(q, out)`: in parallel without
/// the GIL when there are many rows (no allocation per row).
fn fill_rows(py: Python<'_>, rows: &Rows<'_>, width: usize, f: impl Fn(&[f64], &mut [f64]) + Sync + Send) -> PyResult<Vec<f64>> {
    let mut out = vec![0.0; rows.len() * width];
    if rows.len() < PARALLEL_ROWS {
        out.chunks_mut(width).zip(rows.flat.chunks_exact(rows.n)).for_each(|(o, q)| f(q, o));
    } else {
        // Ctrl-C: the rows not yet begun are skipped and KeyboardInterrupt is raised.
        let out = &mut out;
        interruptible(py, |stop| {
            let work = |(o, q): (&mut [f64], &[f64])| {
                if !stop.load(Ordering::Relaxed) {
                    f(q, o)
                }
            };
            out.par_chunks_mut(width).zip(rows.flat.par_chunks_exact(rows.n)).with_min_len(PARALLEL_ROWS).for_each(work)
        })?;
    }
    Ok(out)
}

/// As [`fill_rows`], two outputs per row (`a` and `b` numbers) into two buffers.
fn fill_rows2(
    py: Python<'_>,
    rows: &Rows<'_>,
    (a, b): (usize, usize),
    f: impl Fn(&[f64], &mut [f64], &mut [f64]) + Sync + Send,
) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let (mut oa, mut ob) = (vec![0.0; rows.len() * a], vec![0.0; rows.len() * b]);
    if rows.len() < PARALLEL_ROWS {
        oa.chunks_mut(a).zip(ob.chunks_mut(b)).zip(rows.flat.chunks_exact(rows.n)).for_each(|((x, y), q)| f(q, x, y));
    } else {
        let (ra, rb) = (&mut oa, &mut ob);
        interruptible(py, |stop| {
            let work = |((x, y), q): ((&mut [f64], &mut [f64]), &[f64])| {
                if !stop.load(Ordering::Relaxed) {
                    f(q, x, y)
                }
            };
            ra.par_chunks_mut(a)
                .zip(rb.par_chunks_mut(b))
                .zip(rows.flat.par_chunks_exact(rows.n))
                .with_min_len(PARALLEL_ROWS)
                .for_each(work)
        })?;
    }
    Ok((oa, ob))
}

/// Stack per-row outputs of `shape` into an array of `shape` (one row) or (N, *shape).
fn stacked<'py>(py: Python<'py>, single: bool, shape: &[usize], flat: Vec<f64>) -> Bound<'py, PyAny> {
    let n = flat.len() / shape.iter().product::<usize>().max(1);
    let mut full = if single { vec![] } else { vec![n] };
    full.extend_from_slice(shape);
    numpy::ndarray::ArrayD::from_shape_vec(full, flat).expect("shape matches the data").into_pyarray(py).into_any()
}

/// Which frame a kinematic call is about.
#[derive(Clone, Copy)]
enum FrameArg {
    Tool,
    Flange,
}

fn frame_arg(s: &str) -> PyResult<FrameArg> {
    match s {
        "tool" | "cabin" => Ok(FrameArg::Tool),
        "flange" => Ok(FrameArg::Flange),
        _ => Err(PyValueError::new_err(format!("frame `{s}` is not one of tool (the cabin point), flange"))),
    }
}

/// The 4×4 transform of `frame`, row-major into `out` (16 numbers).
fn homogeneous<const N: usize>(f: &Placements<N>, frame: FrameArg, out: &mut [f64]) {
    let (r, p) = match frame {
        FrameArg::Tool => (f.tool_rot, f.tool_pos),
        FrameArg::Flange => (f.flange_rot, f.flange_pos),
    };
    for i in 0..3 {
        out[4 * i..4 * i + 4].copy_from_slice(&[r[(i, 0)], r[(i, 1)], r[(i, 2)], p[i]]);
    }
    out[12..16].copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
}

/// The geometric Jacobian of `frame`'s origin, row-major into `out` (36 numbers).
fn frame_jacobian<const N: usize>(f: &Placements<N>, frame: FrameArg, out: &mut [f64]) {
    let j = point_jacobian(
        f,
        match frame {
            FrameArg::Tool => &f.tool_pos,
            FrameArg::Flange => &f.flange_pos,
        },
    );
    for i in 0..6 {
        for k in 0..N {
            out[i * N + k] = j[(i, k)];
        }
    }
}

/// The objective named `name` (CLI words, plus `p` for the joint-limit product P and `det`
/// for D = det(J·Jᵀ)) as a function of the terms.
enum ObjectiveArg {
    Named(Objective),
    LimitProduct,
    Det,
}

fn objective_arg(name: &str, k1: Option<f64>, k2: Option<f64>) -> PyResult<ObjectiveArg> {
    match name {
        "p" | "P" => return Ok(ObjectiveArg::LimitProduct),
        "det" | "D" => return Ok(ObjectiveArg::Det),
        _ => {}
    }
    let d = ControlOptions::default();
    let o = ControlOptions { objective: name.to_string(), k1: k1.unwrap_or(d.k1), k2: k2.unwrap_or(d.k2), ..d };
    let obj = o.objective().map_err(|e| PyValueError::new_err(format!("{e}, p, det")))?;
    if let Some((k, v)) = obj.bad_parameter() {
        return Err(PyValueError::new_err(format!("{k} must be a finite positive number, got {v}")));
    }
    Ok(ObjectiveArg::Named(obj))
}

#[pymethods]
impl PyModel {
    /// The embedded KUKA KR 500 (the paper's model).
    #[staticmethod]
    fn kr500() -> PyResult<PyModel> {
        PyModel::of(Source::Kr500)
    }

    /// A model from a regler TOML file (format in `models/kr500.toml`).
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<PyModel> {
        PyModel::of(Source::Toml { text: read(&path)?, file: path.display().to_string() })
    }

    /// A model from a URDF file and its side file (default `NAME.regler.toml` next to it:
    /// flange link, cabin point, envelope, acceleration limits).
    #[staticmethod]
    #[pyo3(signature = (path, side=None))]
    fn from_urdf(path: PathBuf, side: Option<PathBuf>) -> PyResult<PyModel> {
        let side = side.unwrap_or_else(|| path.with_extension("regler.toml"));
        PyModel::of(Source::Urdf {
            urdf: read(&path)?,
            file: path.display().to_string(),
            side: read(&side)?,
            side_file: side.display().to_string(),
        })
    }

    /// Rebuild from `__reduce__`'s parts (pickling).
    #[staticmethod]
    fn _from_source(kind: &str, parts: Vec<String>) -> PyResult<PyModel> {
        let p = |i: usize| parts.get(i).cloned().ok_or_else(|| PyValueError::new_err("model source parts missing"));
        PyModel::of(match kind {
            "kr500" => Source::Kr500,
            "toml" => Source::Toml { text: p(0)?, file: p(1)? },
            "urdf" => Source::Urdf { urdf: p(0)?, file: p(1)?, side: p(2)?, side_file: p(3)? },
            _ => return Err(PyValueError::new_err(format!("unknown model source `{kind}`"))),
        })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let ctor = slf.get_type().getattr("_from_source")?;
        Ok((ctor, slf.get().source.parts()))
    }

    fn __repr__(&self) -> String {
        format!("Model({:?}, {} joints)", with_model!(&self.model, m => m.name.clone()), self.n())
    }

    /// Model name.
    #[getter]
    fn name(&self) -> String {
        with_model!(&self.model, m => m.name.clone())
    }

    /// Number of joints.
    #[getter]
    fn n_joints(&self) -> usize {
        self.n()
    }

    /// Joint names, base to wrist.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.joints().iter().map(|j| j.name.clone()).collect()
    }

    /// Joint kinds: "revolute" or "prismatic" (a rail, in m).
    #[getter]
    fn joint_kinds(&self) -> Vec<&'static str> {
        self.joints().iter().map(|j| if j.kind == regler::model::JointKind::Prismatic { "prismatic" } else { "revolute" }).collect()
    }

    /// Operating ranges, (n, 2) array (rad, m for a prismatic joint); NaN for an unlimited joint.
    #[getter]
    fn ranges<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let mut a = Array2::from_elem((self.n(), 2), f64::NAN);
        for (i, j) in self.joints().iter().enumerate() {
            if let Some((lo, hi)) = j.range {
                a[(i, 0)] = lo;
                a[(i, 1)] = hi;
            }
        }
        a.into_pyarray(py).into_any()
    }

    /// Velocity limits (rad/s, m/s).
    #[getter]
    fn max_velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        Array1::from_iter(self.joints().iter().map(|j| j.max_velocity)).into_pyarray(py).into_any()
    }

    /// Acceleration limits (rad/s², m/s²).
    #[getter]
    fn max_acceleration<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        Array1::from_iter(self.joints().iter().map(|j| j.max_acceleration)).into_pyarray(py).into_any()
    }

    /// Range centres (rad, m), the preferred positions of ω1.
    #[getter]
    fn centres<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        Array1::from_iter(self.joints().iter().map(|j| j.centre)).into_pyarray(py).into_any()
    }

    /// Homogeneous transform (4, 4) of `frame` ("tool": the cabin point, or "flange") in the
    /// base frame at q (rad); (N, 4, 4) for q of shape (N, n).
    #[pyo3(signature = (q, frame="tool"))]
    fn fk<'py>(&self, py: Python<'py>, q: Reals<'py>, frame: &str) -> PyResult<Bound<'py, PyAny>> {
        let frame = frame_arg(frame)?;
        let view = q.as_array();
        let rows = joint_rows(&view, "q", self.n())?;
        let out = with_model!(&self.model, m => fill_rows(py, &rows, 16, |q, o| homogeneous(&placements(&**m, &JointsN::from_column_slice(q)), frame, o)))?;
        Ok(stacked(py, rows.single, &[4, 4], out))
    }

    /// Cabin pose (6,) = (x, y, z m; r, p, h rad, ZYX Euler) at q; (N, 6) for (N, n).
    fn pose<'py>(&self, py: Python<'py>, q: Reals<'py>) -> PyResult<Bound<'py, PyAny>> {
        let view = q.as_array();
        let rows = joint_rows(&view, "q", self.n())?;
        let out = with_model!(&self.model, m => fill_rows(py, &rows, 6, |q, o| o.copy_from_slice(tool_pose(&forward(&**m, &JointsN::from_column_slice(q))).as_slice())))?;
        Ok(stacked(py, rows.single, &[6], out))
    }

    /// Geometric Jacobian (6, n) of `frame`'s origin: rows (v_x, v_y, v_z, ω_x, ω_y, ω_z) in
    /// the base frame (m/s and rad/s per rad/s, or per m/s for a prismatic joint),
    /// Pinocchio's LOCAL_WORLD_ALIGNED; (N, 6, n) for q of shape (N, n).
    #[pyo3(signature = (q, frame="tool"))]
    fn jacobian<'py>(&self, py: Python<'py>, q: Reals<'py>, frame: &str) -> PyResult<Bound<'py, PyAny>> {
        let frame = frame_arg(frame)?;
        let view = q.as_array();
        let n = self.n();
        let rows = joint_rows(&view, "q", n)?;
        let out = with_model!(&self.model, m => fill_rows(py, &rows, 6 * n, |q, o| frame_jacobian(&placements(&**m, &JointsN::from_column_slice(q)), frame, o)))?;
        Ok(stacked(py, rows.single, &[6, n], out))
    }

    /// Both `fk` and `jacobian` of `frame` from one forward-kinematics pass: (T (4, 4),
    /// J (6, n)), or (N, 4, 4) and (N, 6, n).
    #[pyo3(signature = (q, frame="tool"))]
    fn fk_jacobian<'py>(&self, py: Python<'py>, q: Reals<'py>, frame: &str) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let frame = frame_arg(frame)?;
        let view = q.as_array();
        let n = self.n();
        let rows = joint_rows(&view, "q", n)?;
        let (t, j) = with_model!(&self.model, m => fill_rows2(py, &rows, (16, 6 * n), |q, t, j| {
            let p = placements(&**m, &JointsN::from_column_slice(q));
            homogeneous(&p, frame, t);
            frame_jacobian(&p, frame, j);
        }))?;
        Ok((stacked(py, rows.single, &[4, 4], t), stacked(py, rows.single, &[6, n], j)))
    }

    /// Value and exact gradient (rad⁻¹) of an objective at q for `task`: `name` is one of
    /// none, omega, omega-nk, omega-prime, yoshikawa, centre (the CLI's), p (joint-limit
    /// product P) or det (D = det(J·Jᵀ) of the task Jacobian). Returns (value, gradient (n,));
    /// for q of shape (N, n): (values (N,), gradients (N, n)). Where q lies outside a joint's
    /// range, the objectives of P (p, omega, omega-nk, omega-prime) are NaN, value and
    /// gradient; k1 and k2 must be finite and positive.
    #[pyo3(signature = (name, q, task="5d", k1=None, k2=None))]
    fn objective<'py>(
        &self,
        py: Python<'py>,
        name: &str,
        q: Reals<'py>,
        task: &str,
        k1: Option<f64>,
        k2: Option<f64>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let which = objective_arg(name, k1, k2)?;
        let task = Task::parse(task).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let view = q.as_array();
        let n = self.n();
        let rows = joint_rows(&view, "q", n)?;
        let single = rows.single;
        // Per row: the value, then the gradient (n).
        let out = with_model!(&self.model, m => fill_rows(py, &rows, 1 + n, |q, o| {
            let q = JointsN::from_column_slice(q);
            let tj = task.jacobian_with_derivatives(&forward(&**m, &q));
            let t = Terms::new(&**m, &q, &tj, task.dim());
            let uses_p = match &which {
                ObjectiveArg::Named(obj) => obj.uses_limit_product(),
                ObjectiveArg::LimitProduct => true,
                ObjectiveArg::Det => false,
            };
            if uses_p && !m.within_range(&q) {
                o.fill(f64::NAN);
                return;
            }
            let (v, g) = match &which {
                ObjectiveArg::Named(obj) => objective::evaluate(obj, &t),
                ObjectiveArg::LimitProduct => (t.p, t.grad_p),
                ObjectiveArg::Det => (t.d, t.grad_d),
            };
            o[0] = v;
            o[1..].copy_from_slice(g.as_slice());
        }))?;
        let values: Vec<f64> = out.chunks_exact(1 + n).map(|c| c[0]).collect();
        let grads: Vec<f64> = out.chunks_exact(1 + n).flat_map(|c| c[1..].iter().copied()).collect();
        let v = if single { values[0].into_pyobject(py)?.into_any() } else { Array1::from(values).into_pyarray(py).into_any() };
        Ok((v, stacked(py, single, &[n], grads)))
    }

    /// True where q (rad) lies inside every joint's operating range; bool or (N,) array.
    fn within_range<'py>(&self, py: Python<'py>, q: Reals<'py>) -> PyResult<Bound<'py, PyAny>> {
        let view = q.as_array();
        let rows = joint_rows(&view, "q", self.n())?;
        let r: Vec<bool> =
            with_model!(&self.model, m => rows.flat.chunks_exact(rows.n).map(|q| m.within_range(&JointsN::from_column_slice(q))).collect());
        Ok(if rows.single { r[0].into_pyobject(py)?.to_owned().into_any() } else { Array1::from(r).into_pyarray(py).into_any() })
    }
}

// ------------------------------------------------------------------------------ options

/// A keyword-argument dict as JSON (numbers, strings, booleans, None).
fn kwargs_json(kw: Option<&Bound<'_, PyDict>>) -> PyResult<serde_json::Map<String, serde_json::Value>> {
    let mut out = serde_json::Map::new();
    let Some(kw) = kw else { return Ok(out) };
    for (k, v) in kw.iter() {
        let key: String = k.extract()?;
        let val = if v.is_none() {
            serde_json::Value::Null
        } else if let Ok(b) = v.cast::<pyo3::types::PyBool>() {
            serde_json::Value::Bool(b.is_true())
        } else if let Ok(i) = v.extract::<i64>() {
            serde_json::Value::from(i)
        } else if let Ok(f) = v.extract::<f64>() {
            // NaN and ∞ have no JSON form: refuse them by name here.
            serde_json::Number::from_f64(f)
                .map(serde_json::Value::Number)
                .ok_or_else(|| PyValueError::new_err(format!("{key} must be a finite number, got {f}")))?
        } else if let Ok(s) = v.extract::<String>() {
            serde_json::Value::String(s)
        } else {
            return Err(PyTypeError::new_err(format!("{key}: expected a number, string or bool, got {}", v.get_type().name()?)));
        };
        out.insert(key, val);
    }
    Ok(out)
}

/// The field names an options struct takes (from its default serialised).
fn field_names<T: serde::Serialize + Default>() -> Vec<String> {
    match serde_json::to_value(T::default()) {
        Ok(serde_json::Value::Object(m)) => m.keys().cloned().collect(),
        _ => vec![],
    }
}

/// Split keyword arguments into controller options, simulation options and the rest (which
/// the caller takes or refuses).
fn split_options(
    kw: serde_json::Map<String, serde_json::Value>,
    with_sim: bool,
    extra: &[&str],
) -> PyResult<(ControlOptions, SimOptions, serde_json::Map<String, serde_json::Value>)> {
    let control_names = field_names::<ControlOptions>();
    let sim_names = if with_sim { field_names::<SimOptions>() } else { vec![] };
    let (mut c, mut s, mut rest) = (serde_json::Map::new(), serde_json::Map::new(), serde_json::Map::new());
    for (k, v) in kw {
        if control_names.contains(&k) {
            c.insert(k, v);
        } else if sim_names.contains(&k) {
            s.insert(k, v);
        } else if extra.contains(&k.as_str()) {
            rest.insert(k, v);
        } else {
            let mut known: Vec<&str> = control_names.iter().chain(&sim_names).map(String::as_str).chain(extra.iter().copied()).collect();
            known.sort_unstable();
            return Err(PyTypeError::new_err(format!("unexpected option `{k}`; the options are: {}", known.join(", "))));
        }
    }
    Ok((options_of(c)?, options_of(s)?, rest))
}

/// An options struct from keyword arguments; an error names the option whose value does not
/// fit (each is tried alone on top of the defaults).
fn options_of<T: serde::de::DeserializeOwned + serde::Serialize + Default>(kw: serde_json::Map<String, serde_json::Value>) -> PyResult<T> {
    match serde_json::from_value(serde_json::Value::Object(kw.clone())) {
        Ok(t) => Ok(t),
        Err(e) => {
            let Ok(serde_json::Value::Object(defaults)) = serde_json::to_value(T::default()) else { return Err(err(e)) };
            for (k, v) in kw {
                let mut one = defaults.clone();
                one.insert(k.clone(), v);
                if let Err(e) = serde_json::from_value::<T>(serde_json::Value::Object(one)) {
                    return Err(PyTypeError::new_err(format!("option `{k}`: {e}")));
                }
            }
            Err(err(e))
        }
    }
}

/// The given model, whatever its joint count, or the KR 500.
fn any_or_default(model: Option<&PyModel>) -> AnyModel {
    model.map_or_else(|| AnyModel::M6(Arc::new(Model::kr500())), |m| m.model.clone())
}

/// The given model (six joints: what the experiments run) or the KR 500.
fn model_or_default(model: Option<&PyModel>) -> PyResult<Arc<Model>> {
    model.map_or_else(|| Ok(Arc::new(Model::kr500())), PyModel::six)
}

// ------------------------------------------------------------------------------ controller

/// What one cycle returned (arrays in rad, rad/s, m).
#[pyclass(name = "Cycle", module = "regler._regler", frozen)]
struct PyCycle {
    out: CycleData,
}

/// A cycle's output, whatever the joint count (joint vectors as their entries).
struct CycleData {
    q_setpoint: Vec<f64>,
    v_setpoint: Vec<f64>,
    pose: nalgebra::Vector6<f64>,
    error: nalgebra::Vector6<f64>,
    x_followed: nalgebra::Vector6<f64>,
    det: f64,
    p: f64,
    objective: f64,
    active: Vec<u8>,
    task_scale: f64,
    fault: Option<regler::controller::Fault>,
}

impl<const N: usize> From<CycleOutput<N>> for CycleData {
    fn from(o: CycleOutput<N>) -> CycleData {
        CycleData {
            q_setpoint: o.q_setpoint.as_slice().to_vec(),
            v_setpoint: o.v_setpoint.as_slice().to_vec(),
            pose: o.pose,
            error: o.error,
            x_followed: o.x_followed,
            det: o.det,
            p: o.p,
            objective: o.objective,
            active: o.active.to_vec(),
            task_scale: o.task_scale,
            fault: o.fault,
        }
    }
}

fn array<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyAny> {
    Array1::from_iter(v.iter().copied()).into_pyarray(py).into_any()
}

fn vec6<'py>(py: Python<'py>, v: &nalgebra::Vector6<f64>) -> Bound<'py, PyAny> {
    Array1::from_iter(v.iter().copied()).into_pyarray(py).into_any()
}

#[pymethods]
impl PyCycle {
    /// Next joint set-point (rad), inside every limit.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array(py, &self.out.q_setpoint)
    }
    /// Set-point velocity (rad/s).
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        array(py, &self.out.v_setpoint)
    }
    /// Cabin pose at the fed-back q (m, rad).
    #[getter]
    fn pose<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        vec6(py, &self.out.pose)
    }
    /// Task error e (first m entries: the task's rows).
    #[getter]
    fn error<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        vec6(py, &self.out.error)
    }
    /// Desired pose after the cabin envelope (what was followed).
    #[getter]
    fn x_followed<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        vec6(py, &self.out.x_followed)
    }
    /// det(J·Jᵀ) of the task Jacobian at q.
    #[getter]
    fn det(&self) -> f64 {
        self.out.det
    }
    /// Joint-limit product P at q.
    #[getter]
    fn p(&self) -> f64 {
        self.out.p
    }
    /// Value of the configured objective at q.
    #[getter]
    fn objective(&self) -> f64 {
        self.out.objective
    }
    /// Limit flags per joint (1 range, 2 velocity, 4 acceleration bound active).
    #[getter]
    fn active<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        Array1::from_iter(self.out.active.iter().copied()).into_pyarray(py).into_any()
    }
    /// Smallest SNS task scale (1: every priority level met).
    #[getter]
    fn task_scale(&self) -> f64 {
        self.out.task_scale
    }
    /// Fault the cycle detected ("desired_not_finite", "measured_not_finite",
    /// "measured_far_outside": before any state, no set-point, q NaN) or None.
    #[getter]
    fn fault(&self) -> Option<String> {
        self.out.fault.map(|f| serde_json::to_value(f).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default())
    }
    fn __repr__(&self) -> String {
        format!("Cycle(q={:?}, fault={:?})", self.out.q_setpoint, self.out.fault)
    }
}

/// A CLIK controller for a model: one `cycle` per robot cycle (keeps the last set-point).
///
/// Keyword options are the CLI's (`regler simulate --help`) with `_` for `-`: objective,
/// mode, task, k (default 50 1/s), kg, kn, k1, k2, lambda_max, w0, sigma0, ts,
/// integrate_from, solver, priorities.
#[pyclass(name = "Controller", module = "regler._regler")]
struct PyController {
    inner: AnyController,
    options: ControlOptions,
    /// The model it was built with (None: the embedded KR 500), for pickling.
    model: Option<Py<PyModel>>,
}

/// A controller of 6, 7 or 8 joints.
enum AnyController {
    C6(Controller<6>),
    C7(Controller<7>),
    C8(Controller<8>),
}

/// `$body` with `$c` bound to the controller and `N` its joint count.
macro_rules! with_controller {
    ($any:expr, $c:ident => $body:expr) => {
        match $any {
            AnyController::C6($c) => $body,
            AnyController::C7($c) => $body,
            AnyController::C8($c) => $body,
        }
    };
}

/// A joint vector of N entries (rad, m): `what` names it in the error.
fn joints_of<const N: usize>(v: &ArrayViewD<'_, f64>, what: &str) -> PyResult<JointsN<N>> {
    if v.ndim() == 1 && v.len() == N {
        Ok(JointsN::from_iterator(v.iter().copied()))
    } else {
        Err(PyValueError::new_err(format!("{what} must have shape ({N},) (the model's joints), got {:?}", v.shape())))
    }
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (model=None, **config))]
    fn new(model: Option<Bound<'_, PyModel>>, config: Option<&Bound<'_, PyDict>>) -> PyResult<PyController> {
        let (options, _, _) = split_options(kwargs_json(config)?, false, &[])?;
        let cfg = options.config(50.0).map_err(err)?;
        let inner = match any_or_default(model.as_ref().map(|m| m.get())) {
            AnyModel::M6(m) => AnyController::C6(Controller::new(m, cfg).map_err(err)?),
            AnyModel::M7(m) => AnyController::C7(Controller::new(m, cfg).map_err(err)?),
            AnyModel::M8(m) => AnyController::C8(Controller::new(m, cfg).map_err(err)?),
        };
        Ok(PyController { inner, options, model: model.map(Bound::unbind) })
    }

    /// Rebuild from `__reduce__`'s parts: the model, the options and the running state.
    #[staticmethod]
    fn _restore(model: Option<Bound<'_, PyModel>>, options: &Bound<'_, PyDict>, state: Vec<f64>) -> PyResult<PyController> {
        let mut c = PyController::new(model, Some(options))?;
        with_controller!(&mut c.inner, ctl => {
            let s = regler::controller::ControllerState::from_numbers(&state).map_err(err)?;
            ctl.restore(&s).map_err(err)?;
        });
        Ok(c)
    }

    /// Pickling and copy.deepcopy: the model, the options and the running state (the last
    /// set-point, its velocity, the envelope's reference); the copy continues bit for bit.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let py = slf.py();
        let me = slf.borrow();
        let ctor = slf.get_type().getattr("_restore")?;
        let model = match &me.model {
            Some(m) => m.bind(py).clone().into_any(),
            None => py.None().into_bound(py),
        };
        let options = json_to_py(py, &serde_json::to_value(&me.options).map_err(err)?)?;
        let state: Vec<f64> = with_controller!(&me.inner, c => c.running_state().to_numbers());
        Ok((ctor, (model, options, state).into_pyobject(py)?.into_any()))
    }

    /// One cycle: fed-back joints q (rad), desired pose x_d (m, rad) and its rate xd_d
    /// (default zeros). NaN or ∞ in the input give a braking set-point and a fault, never an
    /// exception.
    #[pyo3(signature = (q, x_d, xd_d=None))]
    fn cycle(&mut self, q: Reals<'_>, x_d: Reals<'_>, xd_d: Option<Reals<'_>>) -> PyResult<PyCycle> {
        let x_desired = six(&x_d.as_array(), "x_d")?;
        let xd_desired = match xd_d {
            Some(v) => six(&v.as_array(), "xd_d")?,
            None => nalgebra::Vector6::zeros(),
        };
        let q = q.as_array();
        let out =
            with_controller!(&mut self.inner, c => CycleData::from(c.cycle(&CycleInput { q: joints_of(&q, "q")?, x_desired, xd_desired })));
        Ok(PyCycle { out })
    }

    /// Restart at rest at `q`: returns the joints (0-based) that start outside their range
    /// (the cycles ease them in); a non-finite q, or one more than 40° outside a range, raises
    /// ValueError and leaves the controller as it was.
    fn reset(&mut self, q: Reals<'_>) -> PyResult<Vec<usize>> {
        let q = q.as_array();
        let outside: Vec<bool> = with_controller!(&mut self.inner, c => c.reset(joints_of(&q, "q")?).map_err(|e| PyValueError::new_err(format!("reset: {e}")))?.to_vec());
        Ok(outside.iter().enumerate().filter(|(_, o)| **o).map(|(i, _)| i).collect())
    }

    /// The options this controller was built with (the CLI's names), as a dict.
    #[getter]
    fn options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &serde_json::to_value(&self.options).map_err(err)?)
    }
}

fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

// ------------------------------------------------------------------------------ simulate

fn columns<'py, const N: usize>(py: Python<'py>, r: &SimResult<N>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = r.samples.len();
    let mat = |width: usize, f: &dyn Fn(&regler::sim::Sample<N>) -> Vec<f64>| {
        let mut a = Array2::zeros((n, width));
        for (i, s) in r.samples.iter().enumerate() {
            for (c, x) in f(s).into_iter().enumerate() {
                a[(i, c)] = x;
            }
        }
        a
    };
    let pose = |f: &dyn Fn(&regler::sim::Sample<N>) -> nalgebra::Vector6<f64>| mat(6, &|s| f(s).as_slice().to_vec());
    let joints = |f: &dyn Fn(&regler::sim::Sample<N>) -> JointsN<N>| mat(N, &|s| f(s).as_slice().to_vec());
    let col = |f: &dyn Fn(&regler::sim::Sample<N>) -> f64| Array1::from_iter(r.samples.iter().map(f));
    d.set_item("t", col(&|s| s.t).into_pyarray(py))?;
    d.set_item("desired", pose(&|s| s.desired).into_pyarray(py))?;
    d.set_item("actual", pose(&|s| s.actual).into_pyarray(py))?;
    d.set_item("q", joints(&|s| s.q).into_pyarray(py))?;
    d.set_item("q_cmd", joints(&|s| s.q_cmd).into_pyarray(py))?;
    d.set_item("v_cmd", joints(&|s| s.v_cmd).into_pyarray(py))?;
    d.set_item("omega", col(&|s| s.omega).into_pyarray(py))?;
    d.set_item("omega_prime", col(&|s| s.omega_prime).into_pyarray(py))?;
    d.set_item("det", col(&|s| s.det).into_pyarray(py))?;
    d.set_item("pos_error", col(&|s| s.pos_error).into_pyarray(py))?;
    d.set_item("ang_error", col(&|s| s.ang_error).into_pyarray(py))?;
    d.set_item("task_scale", col(&|s| s.task_scale).into_pyarray(py))?;
    let mut active = Array2::<u8>::zeros((n, N));
    for (i, s) in r.samples.iter().enumerate() {
        for c in 0..N {
            active[(i, c)] = s.active[c];
        }
    }
    d.set_item("active", active.into_pyarray(py))?;
    d.set_item("start", array(py, r.start.as_slice()))?;
    d.set_item("summary", json_to_py(py, &serde_json::to_value(&r.summary).map_err(err)?)?)?;
    Ok(d)
}

/// Simulate a run as `regler simulate` does with the same options (closed loop, ideal plant
/// and eq. 12 by default; start by IK): a dict of numpy columns (t, desired, actual, q,
/// q_cmd, v_cmd, omega, omega_prime, det, pos_error, ang_error, task_scale, active, start)
/// and `summary`, a dict of the run's aggregates.
#[pyfunction]
#[pyo3(signature = (model=None, **options))]
fn simulate<'py>(py: Python<'py>, model: Option<&PyModel>, options: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyDict>> {
    let (c, s, _) = split_options(kwargs_json(options)?, true, &[])?;
    let cfg = c.config(50.0).map_err(err)?;
    with_model!(any_or_default(model), m => {
        let spec = s.spec(cfg).map_err(err)?;
        let r = interruptible(py, |stop| regler::sim::simulate_until(&*m, &spec, stop))?.map_err(err)?;
        columns(py, &r)
    })
}

// ------------------------------------------------------------------------------ experiments

/// The start-pose search of the paper (climbs (1 + ω1)·ω2 with the cabin level) from
/// `start` ("wrist", "elbow", or six joint angles in rad): a dict with start, q (rad), value,
/// converged, history (the objective per iteration).
#[pyfunction]
#[pyo3(signature = (model=None, start=None, max_iterations=20000))]
fn startpose<'py>(
    py: Python<'py>,
    model: Option<&PyModel>,
    start: Option<&Bound<'py, PyAny>>,
    max_iterations: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let model = model_or_default(model)?;
    let from = match start {
        None => SingularStart::Wrist,
        Some(s) => match s.extract::<String>() {
            Ok(w) if w == "wrist" => SingularStart::Wrist,
            Ok(w) if w == "elbow" => SingularStart::Elbow,
            Ok(w) => return Err(PyValueError::new_err(format!("start `{w}` is not wrist, elbow, or six joint angles (rad)"))),
            Err(_) => {
                let v: Vec<f64> = s.extract()?;
                if v.len() != 6 || v.iter().any(|x| !x.is_finite()) {
                    return Err(PyValueError::new_err(format!("start: expected six finite joint angles (rad), got {v:?}")));
                }
                SingularStart::Given(Joints::from_iterator(v))
            }
        },
    };
    let opts = StartPoseOptions { max_iterations, ..Default::default() };
    let q0 = from.joints(&model).map_err(err)?;
    let r = py.detach(|| climb(&model, &q0, &opts));
    let d = PyDict::new(py);
    d.set_item("start", vec6(py, &r.start))?;
    d.set_item("q", vec6(py, &r.q))?;
    d.set_item("value", r.value())?;
    d.set_item("converged", r.converged)?;
    d.set_item("history", Array1::from(r.history.clone()).into_pyarray(py))?;
    Ok(d)
}

/// The amplitude table: for each direction (`axes`, e.g. "x,y,z,r,p") and each of the four
/// objectives (none, omega, omega_nk, omega_prime), the largest sinusoid amplitude (m or rad)
/// followed within tolerance without a limit contact. Gains are calibrated on eq. 10 unless
/// `fixed_gains` (then `kg`). A list of dicts (axis, objective, k_g, amplitude, first_fail,
/// simulations).
#[pyfunction]
#[pyo3(signature = (model=None, axes="x,y,z,r,p", frequency=0.1, periods=2.0, tol_mm=5.0, tol_deg=0.5, fixed_gains=false, **control))]
#[allow(clippy::too_many_arguments)]
fn amplitude_table<'py>(
    py: Python<'py>,
    model: Option<&PyModel>,
    axes: &str,
    frequency: f64,
    periods: f64,
    tol_mm: f64,
    tol_deg: f64,
    fixed_gains: bool,
    control: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyList>> {
    let (c, _, _) = split_options(kwargs_json(control)?, false, &[])?;
    let base = c.config(50.0).map_err(err)?;
    let axes: Vec<usize> = axes
        .split(',')
        .map(|s| {
            AXIS_NAMES
                .iter()
                .position(|n| *n == s.trim())
                .ok_or_else(|| PyValueError::new_err(format!("axes: `{s}` is not one of x,y,z,r,p,h")))
        })
        .collect::<PyResult<_>>()?;
    for (n, v) in [("frequency", frequency), ("periods", periods), ("tol_mm", tol_mm), ("tol_deg", tol_deg)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(PyValueError::new_err(format!("{n} must be a positive number, got {v}")));
        }
    }
    let o = AmplitudeOptions { frequency, periods, tol_position: tol_mm * 1e-3, tol_angle: tol_deg.to_radians(), ..Default::default() };
    let model = model_or_default(model)?;
    let objectives =
        [Objective::None, Objective::Classic, Objective::NelsonKhosla { k1: c.k1 }, Objective::Modified { k1: c.k1, k2: c.k2 }];
    let cells = py.detach(|| {
        let gains: Vec<(Objective, f64)> =
            objectives.iter().map(|&ob| (ob, amplitude::choose_gain(&model, &base, ob, fixed_gains.then_some(c.kg), c.kg).0)).collect();
        amplitude::table(&model, &base, &axes, &gains, &o)
    });
    let list = PyList::empty(py);
    for cell in &cells {
        list.append(json_to_py(py, &serde_json::to_value(cell).map_err(err)?)?)?;
    }
    Ok(list)
}

/// Run the sweep cells `cells` ((M, k) array: one row of values per cell, in the order of
/// `names`) on the simulation the options describe; a list of summary dicts, one per cell, in
/// order. `regler.sweep` builds the grid and spreads chunks over Dask workers with this.
#[pyfunction]
#[pyo3(signature = (names, cells, model=None, **options))]
fn sweep_cells<'py>(
    py: Python<'py>,
    names: Vec<String>,
    cells: Reals<'py>,
    model: Option<&PyModel>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyList>> {
    let (c, s, _) = split_options(kwargs_json(options)?, true, &[])?;
    let spec = s.spec(c.config(50.0).map_err(err)?).map_err(err)?;
    let a = cells.as_array();
    if a.ndim() != 2 || a.shape()[1] != names.len() {
        return Err(PyValueError::new_err(format!(
            "cells must have shape (M, {}) for parameters {names:?}, got {:?}",
            names.len(),
            a.shape()
        )));
    }
    // Each cell as a one-cell grid: the core's sweep sets, validates and runs it.
    let grids: Vec<Grid> =
        a.outer_iter().map(|row| Grid { axes: names.iter().cloned().zip(row.iter().map(|&v| vec![v])).collect() }).collect();
    let model = model_or_default(model)?;
    // Ctrl-C: the cells not finished are left out and KeyboardInterrupt is raised.
    let results = interruptible(py, |stop| {
        grids.par_iter().map(|g| sweep::run_until(&model, &spec, g, &|| {}, stop).map(|mut v| v.pop())).collect::<Result<Vec<_>, _>>()
    })?;
    let list = PyList::empty(py);
    for cell in results.map_err(err)?.into_iter().flatten() {
        list.append(json_to_py(py, &serde_json::to_value(&cell.summary).map_err(err)?)?)?;
    }
    Ok(list)
}

/// Sample a trajectory (eq10, eq12, centre, sin:AXIS:AMPLITUDE:FREQ_HZ, or a CSV file path,
/// as for `simulate`) at times `t` (s): (poses (N, 6), pose rates (N, 6)) in m, rad, m/s, rad/s.
#[pyfunction]
fn trajectory<'py>(py: Python<'py>, name: &str, t: Reals<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let tr = regler::trajectory::Trajectory::parse(name).map_err(err)?;
    let t = t.as_array();
    if t.ndim() > 1 {
        return Err(PyValueError::new_err(format!("t must be a number or a 1-D array of times (s), got shape {:?}", t.shape())));
    }
    let (mut x, mut xd) = (Vec::with_capacity(6 * t.len()), Vec::with_capacity(6 * t.len()));
    for &ti in t.iter() {
        let (p, v) = tr.sample(ti);
        x.extend(p.iter());
        xd.extend(v.iter());
    }
    Ok((stacked(py, false, &[6], x), stacked(py, false, &[6], xd)))
}

// ------------------------------------------------------------------------------ cueing

/// (N, 3) rows of a Python array-like, `what` naming it in errors.
fn rows3(a: &ArrayViewD<'_, f64>, what: &str) -> PyResult<Vec<[f64; 3]>> {
    if a.ndim() != 2 || a.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("{what} must have shape (N, 3), got {:?}", a.shape())));
    }
    Ok(a.outer_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

fn vehicle_of(acc: &Reals<'_>, omega: &Reals<'_>, dt: f64) -> PyResult<regler::cueing::vehicle::VehicleMotion> {
    let (acc, omega) = (rows3(&acc.as_array(), "acc")?, rows3(&omega.as_array(), "omega")?);
    if acc.len() != omega.len() || !(dt.is_finite() && dt > 0.0) {
        return Err(PyValueError::new_err(format!(
            "acc ({}) and omega ({}) need as many rows, and dt > 0 (got {dt})",
            acc.len(),
            omega.len()
        )));
    }
    Ok(regler::cueing::vehicle::VehicleMotion { dt, acc, omega })
}

fn washout_params(params: Option<&Bound<'_, PyDict>>) -> PyResult<regler::cueing::washout::WashoutParams> {
    serde_json::from_value(serde_json::Value::Object(kwargs_json(params)?))
        .map_err(|e| PyTypeError::new_err(format!("washout parameters: {e}")))
}

/// A built-in vehicle scenario (braking, lane-change, slalom, sweep, take-off) at step `dt`
/// (s): a dict with t (N,), acc (N, 3) m/s² without gravity, omega (N, 3) rad/s, vehicle
/// frame x forward, y left, z up.
#[pyfunction]
#[pyo3(signature = (name, dt=0.004))]
fn vehicle_scenario<'py>(py: Python<'py>, name: &str, dt: f64) -> PyResult<Bound<'py, PyDict>> {
    let v = regler::cueing::vehicle::VehicleMotion::scenario(name, dt).map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("t", Array1::from_iter((0..v.len()).map(|k| k as f64 * dt)).into_pyarray(py))?;
    d.set_item("acc", stacked(py, false, &[3], v.acc.iter().flatten().copied().collect()))?;
    d.set_item("omega", stacked(py, false, &[3], v.omega.iter().flatten().copied().collect()))?;
    Ok(d)
}

/// The classical washout: cabin poses (N, 6) around the paper's centre for the vehicle's
/// acceleration `acc` (N, 3) and angular velocity `omega` (N, 3) every `dt` s; keyword
/// arguments are WashoutParams fields (translation_scale, translation_hp_omega, tilt_scale,
/// tilt_lp_omega, tilt_rate_max_deg_s, rotation_scale, …).
#[pyfunction]
#[pyo3(signature = (acc, omega, dt=0.004, **params))]
fn washout<'py>(
    py: Python<'py>,
    acc: Reals<'py>,
    omega: Reals<'py>,
    dt: f64,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let v = vehicle_of(&acc, &omega, dt)?;
    let p = washout_params(params)?;
    let poses = regler::cueing::washout::classical(&v, &p, &regler::trajectory::centre_pose());
    Ok(stacked(py, false, &[6], poses.iter().flat_map(|p| p.iter().copied()).collect()))
}

/// Model-predictive cueing: cabin poses (N, 6) around the paper's centre for the vehicle's
/// acceleration and angular velocity every `dt` s (its future taken as known); keyword
/// arguments are MpcParams fields (step, horizon, w_force, w_position, …, max_travel).
/// Returns (poses, solve times (s) of each QP step).
#[pyfunction]
#[pyo3(signature = (acc, omega, dt=0.004, **params))]
fn mpc_cue<'py>(
    py: Python<'py>,
    acc: Reals<'py>,
    omega: Reals<'py>,
    dt: f64,
    params: Option<&Bound<'py, PyDict>>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let v = vehicle_of(&acc, &omega, dt)?;
    let p: regler::cueing::mpc::MpcParams = serde_json::from_value(serde_json::Value::Object(kwargs_json(params)?))
        .map_err(|e| PyTypeError::new_err(format!("MPC parameters: {e}")))?;
    let run = py.detach(|| regler::cueing::mpc::cue(&v, &p, &regler::trajectory::centre_pose()));
    Ok((
        stacked(py, false, &[6], run.poses.iter().flat_map(|p| p.iter().copied()).collect()),
        Array1::from(run.solve_times).into_pyarray(py).into_any(),
    ))
}

/// Cabin poses, an (n, 6) array.
fn cabin_poses(poses: &Reals<'_>, n: usize) -> PyResult<Vec<nalgebra::Vector6<f64>>> {
    let pa = poses.as_array();
    if pa.ndim() != 2 || pa.shape()[1] != 6 || pa.shape()[0] != n {
        return Err(PyValueError::new_err(format!("poses must have shape ({n}, 6), got {:?}", pa.shape())));
    }
    Ok(pa.outer_iter().map(|r| nalgebra::Vector6::from_iterator(r.iter().copied())).collect())
}

/// The perceived-motion score of cabin poses (N, 6) against the vehicle's motion (both every
/// `dt` s): a dict with `combined` (1: a still cabin, 0: perfect) and per channel (f_x, f_y,
/// f_z, w_x, w_y, w_z) threshold, active, rms_vehicle, rms_error, relative (to a still
/// cabin's), max_error, correlation, delay_s, false_cue_s, missed_cue_s, rms_excess.
#[pyfunction]
#[pyo3(signature = (acc, omega, poses, dt=0.004))]
fn cue_score<'py>(py: Python<'py>, acc: Reals<'py>, omega: Reals<'py>, poses: Reals<'py>, dt: f64) -> PyResult<Bound<'py, PyAny>> {
    let v = vehicle_of(&acc, &omega, dt)?;
    let poses = cabin_poses(&poses, v.len())?;
    let s = py.detach(|| {
        let c = regler::cueing::score::cabin_motion(&poses, dt);
        regler::cueing::score::score(&v, &c, &Default::default(), &Default::default())
    });
    json_to_py(py, &serde_json::to_value(&s).map_err(err)?)
}

/// Cabin poses (N, 6) followed by the controller on the embedded KR 500 in closed loop (full
/// pose, ideal servo, step `dt`), the actual path scored against the vehicle's motion: a dict
/// with `score` (the combined figure: 1 a still cabin, 0 perfect), `travel` (m, the actual
/// path's largest distance from the paper's centre) and `contact_cycles` (cycles on a joint
/// range). What tuning scores.
#[pyfunction]
#[pyo3(signature = (acc, omega, poses, dt=0.004))]
fn cue_closed_loop<'py>(py: Python<'py>, acc: Reals<'py>, omega: Reals<'py>, poses: Reals<'py>, dt: f64) -> PyResult<Bound<'py, PyAny>> {
    let v = vehicle_of(&acc, &omega, dt)?;
    let poses = cabin_poses(&poses, v.len())?;
    let cfg = regler::controller::ControllerConfig { task: regler::task::Task::full(), ts: dt, ..Default::default() };
    let e = py
        .detach(|| regler::cueing::tuning::closed_loop(&regler::Model::kr500(), &cfg, &v, &poses, &regler::trajectory::centre_pose()))
        .map_err(PyValueError::new_err)?;
    json_to_py(py, &serde_json::to_value(e).map_err(err)?)
}

/// The names a sweep can vary.
#[pyfunction]
fn sweep_parameters() -> Vec<&'static str> {
    sweep::PARAMETERS.to_vec()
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
