//! PyO3 layer only: NumPy arrays in and out (without copies where the layout allows), the GIL released
//! during long work, progress and cancel, and every Rust error (or panic) turned into a Python exception
//! with the same message, in one place ([`to_py`]).
//!
//! - `functions.rs`: the module's functions (bind, the raw deforms, OBJ, capture, skinning, memory);
//! - `binding.rs`: `Binding`, the class a bind returns; `terms.rs`: its parts `GridWeights` and `FaceTerms`;
//! - `tables.rs`: the method and option tables as Python sees them.

mod binding;
mod functions;
mod tables;
mod terms;

use crate::Error;
use numpy::{Element, PyArray, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pythonize::pythonize;
use serde::Serialize;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;

// The report's per-stage peaks count through this allocator; only the Python module installs it.
#[global_allocator]
static ALLOC: crate::memory::Counting = crate::memory::Counting;

pyo3::create_exception!(_native, StokesCageError, PyValueError, "A bind or deform could not be done; the message says why and what to do.");
pyo3::create_exception!(_native, Cancelled, PyException, "The progress callback cancelled the bind; nothing was changed.");

/// The exception for a core error, the one place a Rust error becomes a Python one: the message, plus what
/// it points at as attributes (`kind`, `edge`, `face`, `faces`, `vertices`, `point`, `count`,
/// `max_resolution`; see `Error::location`), so callers such as the Blender add-on read fields instead of
/// parsing text.
pub(crate) fn to_py(e: Error) -> PyErr {
    if e == Error::Cancelled {
        return Cancelled::new_err(e.to_string());
    }
    let err = StokesCageError::new_err(e.to_string());
    Python::attach(|py| {
        let at = e.location();
        let value = err.value(py);
        let set = |name: &str, v: Bound<'_, PyAny>| {
            let _ = value.setattr(name, v);
        };
        let or_none = |v: Option<usize>| v.into_pyobject(py).map(|o| o.into_any()).unwrap();
        set("kind", e.kind().into_pyobject(py).unwrap().into_any());
        set("edge", at.edge.into_pyobject(py).unwrap().into_any());
        set("face", or_none(at.face));
        set("faces", pyo3::types::PyTuple::new(py, &at.faces).unwrap().into_any());
        set("vertices", pyo3::types::PyTuple::new(py, &at.vertices).unwrap().into_any());
        set("point", or_none(at.point));
        set("count", or_none(at.count));
        set("max_resolution", or_none(at.max_resolution));
    });
    err
}

/// A report (or any serde value) as the Python dict, lists and numbers it serialises to, through its JSON
/// value so that Python sees exactly what the JSON form says (fixed-size arrays as lists, NaN as None).
pub(crate) fn to_dict<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let fail = |e: String| to_py(Error::Internal(format!("a report did not convert ({e})")));
    let value = serde_json::to_value(value).map_err(|e| fail(e.to_string()))?;
    pythonize(py, &value).map_err(|e| fail(e.to_string()))
}

/// Runs `f`, turning a panic into an error rather than unwinding into Python.
pub(crate) fn guarded<T>(f: impl FnOnce() -> crate::Result<T>) -> crate::Result<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(Error::Internal(format!("panic: {msg}")))
        }
    }
}

/// Views an (N, 3) C-contiguous float64 array as points without copying.
pub(crate) fn points3<'a>(a: &'a numpy::PyReadonlyArray2<'_, f64>, what: &'static str) -> PyResult<&'a [[f64; 3]]> {
    let shape = a.as_array().shape().to_vec();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(to_py(Error::Shape { what, expected: "(N, 3)".into(), got: crate::deform::shape_text(&shape) }));
    }
    let flat = a.as_slice().map_err(|_| to_py(Error::Layout { what, layout: "C-contiguous float64" }))?;
    // SAFETY: [f64; 3] has the size and alignment of three f64, and the slice holds exactly 3N values.
    Ok(unsafe { std::slice::from_raw_parts(flat.as_ptr() as *const [f64; 3], shape[0]) })
}

/// A C-contiguous slice of an array the core reads flat.
pub(crate) fn flat<'a, T: Element, D: ndarray::Dimension>(a: &'a numpy::PyReadonlyArray<'_, T, D>, what: &'static str) -> PyResult<&'a [T]> {
    a.as_slice().map_err(|_| to_py(Error::Layout { what, layout: "C-contiguous float64" }))
}

/// Any array-like as a C-contiguous NumPy array of `T` with `D`'s dimensions: the object itself when it
/// is one already (no copy), else `numpy.ascontiguousarray(obj, dtype)`; a wrong number of dimensions is
/// [`Error::Shape`] naming `what` and the `expected` shape.
pub(crate) fn array_of<'py, T: Element, D: ndarray::Dimension>(
    obj: &Bound<'py, PyAny>,
    what: &'static str,
    expected: &str,
) -> PyResult<Bound<'py, PyArray<T, D>>> {
    let py = obj.py();
    if let Ok(a) = obj.cast::<PyArray<T, D>>() {
        if a.is_c_contiguous() {
            return Ok(a.clone());
        }
    }
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("dtype", T::get_dtype(py))?;
    let a = py.import("numpy")?.getattr("ascontiguousarray")?.call((obj,), Some(&kwargs))?;
    match a.cast::<PyArray<T, D>>() {
        Ok(a) => Ok(a.clone()),
        Err(_) => {
            let shape = a.cast::<PyUntypedArray>().map(|u| u.shape().to_vec()).unwrap_or_default();
            Err(to_py(Error::Shape { what, expected: expected.into(), got: crate::deform::shape_text(&shape) }))
        }
    }
}

/// Progress callback adapter: a Python callable returning False cancels; its exception is kept.
pub(crate) fn py_callback<'a>(progress: &'a Option<Py<PyAny>>, raised: &'a Mutex<Option<PyErr>>) -> impl Fn(f64) -> bool + Sync + 'a {
    move |f: f64| -> bool {
        let Some(cb) = progress.as_ref() else { return true };
        Python::attach(|py| match cb.call1(py, (f,)) {
            Ok(v) => !v.bind(py).is(&*pyo3::types::PyBool::new(py, false)),
            Err(e) => {
                *raised.lock().unwrap() = Some(e);
                false
            }
        })
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    functions::register(m)?;
    m.add_class::<binding::Binding>()?;
    m.add_class::<terms::GridWeights>()?;
    m.add_class::<terms::FaceTerms>()?;
    let err_type = m.py().get_type::<StokesCageError>();
    // Class-level defaults, so errors raised from Python (input checks) carry the same fields.
    err_type.setattr("kind", "bad_input")?;
    for name in ["edge", "face", "point", "count", "max_resolution"] {
        err_type.setattr(name, m.py().None())?;
    }
    err_type.setattr("faces", pyo3::types::PyTuple::empty(m.py()))?;
    err_type.setattr("vertices", pyo3::types::PyTuple::empty(m.py()))?;
    m.add("StokesCageError", err_type)?;
    m.add("Cancelled", m.py().get_type::<Cancelled>())?;
    tables::register(m)
}
