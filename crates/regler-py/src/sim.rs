//! Python bindings: a run as `regler simulate` makes it.

use super::*;

pub(crate) fn columns<'py, const N: usize>(py: Python<'py>, r: &SimResult<N>) -> PyResult<Bound<'py, PyDict>> {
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
    d.set_item("task_scale", col(&|s| s.status.task_scale).into_pyarray(py))?;
    let mut active = Array2::<u8>::zeros((n, N));
    for (i, s) in r.samples.iter().enumerate() {
        for c in 0..N {
            active[(i, c)] = s.status.limits[c].bits();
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
pub(crate) fn simulate<'py>(
    py: Python<'py>,
    model: Option<&PyModel>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (c, s, _) = split_options(kwargs_json(options)?, true, &[])?;
    let cfg = c.config(regler::controller::DEFAULT_K).map_err(err)?;
    with_model!(any_or_default(model), m => {
        let spec = s.spec(cfg).map_err(err)?;
        let r = interruptible(py, |stop| regler::sim::simulate_until(&*m, &spec, stop))?.map_err(err)?;
        columns(py, &r)
    })
}
