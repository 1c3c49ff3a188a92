//! Python bindings: start pose, amplitude table, sweeps, trajectories.

use super::*;

/// The start-pose search of the paper (climbs (1 + ω1)·ω2 with the cabin level) from
/// `start` ("wrist", "elbow", or six joint angles in rad): a dict with start, q (rad), value,
/// converged, history (the objective per iteration).
#[pyfunction]
#[pyo3(signature = (model=None, start=None, max_iterations=20000))]
pub(crate) fn startpose<'py>(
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
pub(crate) fn amplitude_table<'py>(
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
    let base = c.config(regler::controller::DEFAULT_K).map_err(err)?;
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
    // Any joint count, as the CLI's `amplitude`.
    let model = any_or_default(model);
    let objectives =
        [Objective::None, Objective::Classic, Objective::NelsonKhosla { k1: c.k1 }, Objective::Modified { k1: c.k1, k2: c.k2 }];
    let cells = py.detach(|| {
        with_model!(&model, model => {
            let gains: Vec<(Objective, f64)> = objectives
                .iter()
                .map(|&ob| (ob, amplitude::choose_gain(&**model, &base, ob, fixed_gains.then_some(c.kg), c.kg).0))
                .collect();
            amplitude::table(&**model, &base, &axes, &gains, &o)
        })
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
pub(crate) fn sweep_cells<'py>(
    py: Python<'py>,
    names: Vec<String>,
    cells: Reals<'py>,
    model: Option<&PyModel>,
    options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyList>> {
    let (c, s, _) = split_options(kwargs_json(options)?, true, &[])?;
    let cfg = c.config(regler::controller::DEFAULT_K).map_err(err)?;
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
    // Any joint count, as the CLI's `sweep`.
    let model = any_or_default(model);
    let list = PyList::empty(py);
    with_model!(&model, model => {
        let spec = s.spec(cfg).map_err(err)?;
        // Ctrl-C: the cells not finished are left out and KeyboardInterrupt is raised.
        let results = interruptible(py, |stop| {
            grids.par_iter().map(|g| sweep::run_until(&**model, &spec, g, &|| {}, stop).map(|mut v| v.pop())).collect::<Result<Vec<_>, _>>()
        })?;
        for cell in results.map_err(err)?.into_iter().flatten() {
            list.append(json_to_py(py, &serde_json::to_value(&cell.summary).map_err(err)?)?)?;
        }
    });
    Ok(list)
}

/// Sample a trajectory (eq10, eq12, centre, sin:AXIS:AMPLITUDE:FREQ_HZ, or a CSV file path,
/// as for `simulate`) at times `t` (s): (poses (N, 6), pose rates (N, 6)) in m, rad, m/s, rad/s.
#[pyfunction]
pub(crate) fn trajectory<'py>(py: Python<'py>, name: &str, t: Reals<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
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
