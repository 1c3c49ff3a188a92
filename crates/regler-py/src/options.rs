//! Python bindings: the controller's options from Python keyword arguments.

use super::*;

/// A keyword-argument dict as JSON (numbers, strings, booleans, None).
pub(crate) fn kwargs_json(kw: Option<&Bound<'_, PyDict>>) -> PyResult<serde_json::Map<String, serde_json::Value>> {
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
pub(crate) fn field_names<T: serde::Serialize + Default>() -> Vec<String> {
    match serde_json::to_value(T::default()) {
        Ok(serde_json::Value::Object(m)) => m.keys().cloned().collect(),
        _ => vec![],
    }
}

/// Split keyword arguments into controller options, simulation options and the rest (which
/// the caller takes or refuses).
pub(crate) fn split_options(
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
pub(crate) fn options_of<T: serde::de::DeserializeOwned + serde::Serialize + Default>(
    kw: serde_json::Map<String, serde_json::Value>,
) -> PyResult<T> {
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
pub(crate) fn any_or_default(model: Option<&PyModel>) -> AnyModel {
    model.map_or_else(AnyModel::kr500, |m| m.model.clone())
}

/// The given model, six joints (what `startpose` runs), or the KR 500.
pub(crate) fn model_or_default(model: Option<&PyModel>) -> PyResult<Arc<Model>> {
    model.map_or_else(|| Ok(Arc::new(Model::kr500())), PyModel::six)
}
