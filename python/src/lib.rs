//! `feeddiag` for Python: a thin PyO3 layer over the engine crate (`crates/feeddiag`), as
//! `src/cli/` is for the command line.
//!
//! Every call returns plain Python values: the dicts are the engine's JSON documents
//! ([`feeddiag::documents`]) converted value for value, so they have the keys and the
//! numbers of the command line's `--json` output; samples are numpy `float64` arrays.
//! Heavy work runs with the GIL released; a bad input raises `feeddiag.Error` (a
//! `ValueError`) with the engine's message, and a panic in the engine raises
//! `feeddiag.InternalError` instead of taking the interpreter down.

#![forbid(unsafe_code)]

use std::panic::AssertUnwindSafe;

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;

mod analysis;
mod library;
mod machine;
mod record;

create_exception!(
    feeddiag,
    Error,
    PyValueError,
    "A request feeddiag refuses: a bad argument, an unreadable or unfit file, a record the analysis cannot use. The message is the engine's (it names the file, the field and what was expected)."
);
create_exception!(
    feeddiag,
    InternalError,
    Error,
    "A failure of the engine itself (a panic caught at the binding's boundary), not of the input: please report it."
);

/// An [`Error`] with `msg`.
pub(crate) fn err(msg: impl std::fmt::Display) -> PyErr {
    Error::new_err(msg.to_string())
}

/// An engine error and its causes, each said once (as the command line prints it: a
/// cause whose text its parent's message already holds is not repeated).
pub(crate) fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = String::new();
    let mut cur: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(c) = cur {
        let t = c.to_string();
        if !t.is_empty() && !out.contains(&t) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&t);
        }
        cur = c.source();
    }
    out
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

fn internal(p: &(dyn std::any::Any + Send)) -> PyErr {
    InternalError::new_err(format!(
        "internal failure (panic: {}); please report it with the call that caused it",
        panic_text(p)
    ))
}

/// Run `f` with the GIL released (other Python threads run meanwhile); a panic becomes
/// [`InternalError`].
pub(crate) fn detached<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce() -> PyResult<T> + Send,
{
    py.detach(|| match std::panic::catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(internal(p.as_ref())),
    })
}

/// Run `f` holding the GIL; a panic becomes [`InternalError`].
pub(crate) fn guarded<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match std::panic::catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(internal(p.as_ref())),
    }
}

/// A JSON value as the Python value `json.loads` makes of its text: `null` → `None`,
/// integers → `int`, other numbers → `float` (the same `f64`), arrays → `list`, objects →
/// `dict`.
pub(crate) fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => {
            if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// Any serialisable engine value as a Python value (through its JSON form).
pub(crate) fn ser_to_py<'py, T: serde::Serialize>(
    py: Python<'py>,
    v: &T,
) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(v).map_err(|e| InternalError::new_err(e.to_string()))?;
    to_py(py, &v)
}

/// A keyword argument that must be a finite number > 0.
pub(crate) fn positive(name: &str, v: Option<f64>) -> PyResult<Option<f64>> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => {
            Err(err(format!("{name}={x} (expected a finite value > 0)")))
        }
        o => Ok(o),
    }
}

/// The shaft speed, Hz, of `speed_rad_s` or `rpm` (at most one).
pub(crate) fn shaft_hz(speed_rad_s: Option<f64>, rpm: Option<f64>) -> PyResult<Option<f64>> {
    match (speed_rad_s, rpm) {
        (Some(_), Some(_)) => Err(err(
            "speed_rad_s and rpm: give the shaft speed one way (rad/s or rev/min), not both",
        )),
        (Some(w), None) => {
            Ok(positive("speed_rad_s", Some(w))?.map(|w| w / (2.0 * std::f64::consts::PI)))
        }
        (None, Some(r)) => Ok(positive("rpm", Some(r))?.map(|r| r / 60.0)),
        (None, None) => Ok(None),
    }
}

/// The feeddiag engine: condition monitoring and diagnostics of ball-screw feed systems
/// (the Liu et al. 2023 model, signature libraries, bearing diagnostics).
#[pymodule]
fn _feeddiag(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("Error", py.get_type::<Error>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<record::Record>()?;
    m.add_class::<machine::Machine>()?;
    m.add_class::<library::SignatureLibrary>()?;
    m.add_class::<library::LibraryStream>()?;
    m.add_function(wrap_pyfunction!(record::read_record, m)?)?;
    m.add_function(wrap_pyfunction!(machine::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::features, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::diagnose_bearing, m)?)?;
    m.add_function(wrap_pyfunction!(library::build_library, m)?)?;
    Ok(())
}
