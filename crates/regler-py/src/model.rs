//! Python bindings: the robot model: FK, Jacobians, objectives, batched over configurations.

use super::*;

/// What a model was loaded from: kept so that a model pickles (to Dask workers) as its text.
#[derive(Clone, Debug)]
pub(crate) enum Source {
    Kr500,
    Toml { text: String, file: String },
    Urdf { urdf: String, file: String, side: String, side_file: String },
}

impl Source {
    fn load(&self) -> PyResult<AnyModel> {
        match self {
            Source::Kr500 => Ok(AnyModel::kr500()),
            Source::Toml { text, file } => AnyModel::parse_toml(text, file).map_err(err),
            Source::Urdf { urdf, file, side, side_file } => AnyModel::parse_urdf(urdf, file, side, side_file).map_err(err),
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

pub(crate) fn read(path: &std::path::Path) -> PyResult<String> {
    std::fs::read_to_string(path).map_err(|e| err(format!("{}: cannot read: {e}", path.display())))
}

/// What `Model.__reduce__` returns: the constructor and its arguments.
pub(crate) type Reduced<'py> = (Bound<'py, PyAny>, (&'static str, Vec<String>));

/// A robot model (the data only; see `Controller` for the per-cycle state).
#[pyclass(name = "Model", module = "regler._regler", frozen)]
pub(crate) struct PyModel {
    pub(crate) model: AnyModel,
    source: Source,
}

impl PyModel {
    fn of(source: Source) -> PyResult<PyModel> {
        Ok(PyModel { model: source.load()?, source })
    }
    /// The model as `startpose` needs it (six joints, as the CLI's).
    pub(crate) fn six(&self) -> PyResult<Arc<Model>> {
        self.model.six().cloned().ok_or_else(|| {
            err(format!(
                "this model has {} joints: the kinematics, objectives, Controller, simulate, amplitude_table and sweep take it; startpose runs 6-joint arms so far (as the CLI)",
                self.model.joints()
            ))
        })
    }
    fn n(&self) -> usize {
        self.model.joints()
    }
    fn joints(&self) -> &[regler::model::Joint] {
        with_model!(&self.model, m => &m.joints[..])
    }
}

/// Which frame a kinematic call is about.
#[derive(Clone, Copy)]
pub(crate) enum FrameArg {
    Tool,
    Flange,
}

pub(crate) fn frame_arg(s: &str) -> PyResult<FrameArg> {
    match s {
        "tool" | "cabin" => Ok(FrameArg::Tool),
        "flange" => Ok(FrameArg::Flange),
        _ => Err(PyValueError::new_err(format!("frame `{s}` is not one of tool (the cabin point), flange"))),
    }
}

/// The 4×4 transform of `frame`, row-major into `out` (16 numbers).
pub(crate) fn homogeneous<const N: usize>(f: &Placements<N>, frame: FrameArg, out: &mut [f64]) {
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
pub(crate) fn frame_jacobian<const N: usize>(f: &Placements<N>, frame: FrameArg, out: &mut [f64]) {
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
pub(crate) enum ObjectiveArg {
    Named(Objective),
    LimitProduct,
    Det,
}

pub(crate) fn objective_arg(name: &str, k1: Option<f64>, k2: Option<f64>) -> PyResult<ObjectiveArg> {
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
