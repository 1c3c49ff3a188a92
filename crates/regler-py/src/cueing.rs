//! Python bindings: motion cueing: scenarios, the washout, the score, the linear MPC.

use super::*;

/// (N, 3) rows of a Python array-like, `what` naming it in errors.
pub(crate) fn rows3(a: &ArrayViewD<'_, f64>, what: &str) -> PyResult<Vec<[f64; 3]>> {
    if a.ndim() != 2 || a.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("{what} must have shape (N, 3), got {:?}", a.shape())));
    }
    Ok(a.outer_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

pub(crate) fn vehicle_of(acc: &Reals<'_>, omega: &Reals<'_>, dt: f64) -> PyResult<regler::cueing::vehicle::VehicleMotion> {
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

pub(crate) fn washout_params(params: Option<&Bound<'_, PyDict>>) -> PyResult<regler::cueing::washout::WashoutParams> {
    serde_json::from_value(serde_json::Value::Object(kwargs_json(params)?))
        .map_err(|e| PyTypeError::new_err(format!("washout parameters: {e}")))
}

/// A built-in vehicle scenario (braking, lane-change, slalom, sweep, take-off) at step `dt`
/// (s): a dict with t (N,), acc (N, 3) m/s² without gravity, omega (N, 3) rad/s, vehicle
/// frame x forward, y left, z up.
#[pyfunction]
#[pyo3(signature = (name, dt=0.004))]
pub(crate) fn vehicle_scenario<'py>(py: Python<'py>, name: &str, dt: f64) -> PyResult<Bound<'py, PyDict>> {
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
pub(crate) fn washout<'py>(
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
pub(crate) fn mpc_cue<'py>(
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
pub(crate) fn cabin_poses(poses: &Reals<'_>, n: usize) -> PyResult<Vec<nalgebra::Vector6<f64>>> {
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
pub(crate) fn cue_score<'py>(
    py: Python<'py>,
    acc: Reals<'py>,
    omega: Reals<'py>,
    poses: Reals<'py>,
    dt: f64,
) -> PyResult<Bound<'py, PyAny>> {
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
pub(crate) fn cue_closed_loop<'py>(
    py: Python<'py>,
    acc: Reals<'py>,
    omega: Reals<'py>,
    poses: Reals<'py>,
    dt: f64,
) -> PyResult<Bound<'py, PyAny>> {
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
pub(crate) fn sweep_parameters() -> Vec<&'static str> {
    sweep::PARAMETERS.to_vec()
}
