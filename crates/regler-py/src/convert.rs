//! Python bindings: what crosses between numpy and Rust: real-valued array arguments
//! ([`Reals`]), rows of configurations and their batched outputs (in parallel without the
//! GIL, Ctrl-C answered), vectors and JSON back to Python.

use super::*;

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

/// Configurations given as a (6,) or (N, 6) array (rad), row after row: borrowed from numpy
/// when the array is C-contiguous, copied otherwise.
pub(crate) struct Rows<'a> {
    pub(crate) flat: std::borrow::Cow<'a, [f64]>,
    /// Joints per row.
    pub(crate) n: usize,
    /// One configuration was given (the (n,) form): results drop the leading axis.
    pub(crate) single: bool,
}

impl Rows<'_> {
    pub(crate) fn len(&self) -> usize {
        self.flat.len() / self.n
    }
}

pub(crate) fn joint_rows<'a>(q: &'a ArrayViewD<'_, f64>, what: &str, n: usize) -> PyResult<Rows<'a>> {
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
pub(crate) fn six(v: &ArrayViewD<'_, f64>, what: &str) -> PyResult<nalgebra::Vector6<f64>> {
    if v.ndim() == 1 && v.len() == 6 {
        Ok(nalgebra::Vector6::from_iterator(v.iter().copied()))
    } else {
        Err(PyValueError::new_err(format!("{what} must have shape (6,), got {:?}", v.shape())))
    }
}

/// Run `job` without the GIL on a thread of its own while this one answers signals: on
/// Ctrl-C (or any signal handler's exception) `stop` turns true, the job is waited for (it
/// checks `stop` and ends early) and the exception (KeyboardInterrupt) is raised.
pub(crate) fn interruptible<T: Send>(py: Python<'_>, job: impl FnOnce(&AtomicBool) -> T + Send) -> PyResult<T> {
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
pub(crate) const PARALLEL_ROWS: usize = 256;

/// Outputs of `width` numbers per row, written in place by `f(q, out)`: in parallel without
/// the GIL when there are many rows (no allocation per row).
pub(crate) fn fill_rows(py: Python<'_>, rows: &Rows<'_>, width: usize, f: impl Fn(&[f64], &mut [f64]) + Sync + Send) -> PyResult<Vec<f64>> {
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
pub(crate) fn fill_rows2(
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
pub(crate) fn stacked<'py>(py: Python<'py>, single: bool, shape: &[usize], flat: Vec<f64>) -> Bound<'py, PyAny> {
    let n = flat.len() / shape.iter().product::<usize>().max(1);
    let mut full = if single { vec![] } else { vec![n] };
    full.extend_from_slice(shape);
    numpy::ndarray::ArrayD::from_shape_vec(full, flat).expect("shape matches the data").into_pyarray(py).into_any()
}

/// A vector as a numpy array.
pub(crate) fn array<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyAny> {
    Array1::from_iter(v.iter().copied()).into_pyarray(py).into_any()
}

/// A six-vector as a numpy array.
pub(crate) fn vec6<'py>(py: Python<'py>, v: &nalgebra::Vector6<f64>) -> Bound<'py, PyAny> {
    Array1::from_iter(v.iter().copied()).into_pyarray(py).into_any()
}

/// A joint vector of N entries (rad, m): `what` names it in the error.
pub(crate) fn joints_of<const N: usize>(v: &ArrayViewD<'_, f64>, what: &str) -> PyResult<JointsN<N>> {
    if v.ndim() == 1 && v.len() == N {
        Ok(JointsN::from_iterator(v.iter().copied()))
    } else {
        Err(PyValueError::new_err(format!("{what} must have shape ({N},) (the model's joints), got {:?}", v.shape())))
    }
}

/// A JSON value as Python objects (through the json module).
pub(crate) fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}
