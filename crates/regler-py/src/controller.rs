//! Python bindings: one controller cycle from Python (`Controller`, `Cycle`).

use super::*;

/// What one cycle returned (arrays in rad, rad/s, m).
#[pyclass(name = "Cycle", module = "regler._regler", frozen)]
pub(crate) struct PyCycle {
    out: CycleData,
}

/// A cycle's output, whatever the joint count (joint vectors as their entries).
pub(crate) struct CycleData {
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
            active: o.status.limits.iter().map(|f| f.bits()).collect(),
            task_scale: o.status.task_scale,
            fault: o.status.fault,
        }
    }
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
pub(crate) struct PyController {
    inner: AnyController,
    options: ControlOptions,
    /// The model it was built with (None: the embedded KR 500), for pickling.
    model: Option<Py<PyModel>>,
}

/// A controller of 6, 7 or 8 joints.
pub(crate) enum AnyController {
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

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (model=None, **config))]
    fn new(model: Option<Bound<'_, PyModel>>, config: Option<&Bound<'_, PyDict>>) -> PyResult<PyController> {
        let (options, _, _) = split_options(kwargs_json(config)?, false, &[])?;
        let cfg = options.config(regler::controller::DEFAULT_K).map_err(err)?;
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
