//! PyO3 layer only: NumPy arrays in and out, the GIL released during the bind, progress and cancel, and
//! every Rust error (or panic) turned into a Python exception with the same message.

use crate::bind::bind as core_bind;
use crate::options::Options;
use crate::progress::Progress;
use crate::Error;
use numpy::{PyArray2, PyArray3, PyArray4, PyReadonlyArray2, PyReadonlyArray3};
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

/// The exception for a core error: the message, plus what it points at as attributes (`kind`, `edge`,
/// `face`, `faces`, `vertices`, `point`, `count`, `max_resolution`; see `Error::location`), so callers such
/// as the Blender add-on read fields instead of parsing text.
fn to_py(e: Error) -> PyErr {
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
fn to_dict<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let fail = |e: String| StokesCageError::new_err(format!("internal error: a report did not convert ({e})"));
    let value = serde_json::to_value(value).map_err(|e| fail(e.to_string()))?;
    pythonize(py, &value).map_err(|e| fail(e.to_string()))
}

/// Runs `f`, turning a panic into an error rather than unwinding into Python.
fn guarded<T>(f: impl FnOnce() -> crate::Result<T>) -> crate::Result<T> {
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
fn points3<'a>(a: &'a PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<&'a [[f64; 3]]> {
    let shape = a.as_array().shape().to_vec();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(StokesCageError::new_err(format!("{what} must have shape (N, 3); got {shape:?}")));
    }
    let flat = a
        .as_slice()
        .map_err(|_| StokesCageError::new_err(format!("{what} must be C-contiguous float64")))?;
    // SAFETY: [f64; 3] has the size and alignment of three f64, and the slice holds exactly 3N values.
    Ok(unsafe { std::slice::from_raw_parts(flat.as_ptr() as *const [f64; 3], shape[0]) })
}

#[pyfunction]
#[pyo3(signature = (cage_vertices, cage_faces, points, method, resolution, boundary, solver, tol, max_iterations=None, progress=None, outside="deform", memory_budget=None, form="dense"))]
#[allow(clippy::too_many_arguments)]
fn bind<'py>(
    py: Python<'py>,
    cage_vertices: PyReadonlyArray2<'py, f64>,
    cage_faces: Vec<Vec<i64>>,
    points: PyReadonlyArray2<'py, f64>,
    method: &str,
    resolution: usize,
    boundary: &str,
    solver: &str,
    tol: f64,
    max_iterations: Option<usize>,
    progress: Option<Py<PyAny>>,
    outside: &str,
    memory_budget: Option<usize>,
    form: &str,
) -> PyResult<BindResult<'py>> {
    let opts = Options {
        method: method.parse().map_err(to_py)?,
        resolution,
        boundary: boundary.parse().map_err(to_py)?,
        solver: solver.parse().map_err(to_py)?,
        tol,
        max_iterations,
        outside: outside.parse().map_err(to_py)?,
        memory_budget,
        form: form.parse().map_err(to_py)?,
        ..Options::default()
    };
    let cv = points3(&cage_vertices, "cage_vertices")?;
    let pts = points3(&points, "points")?;
    let raised: Mutex<Option<PyErr>> = Mutex::new(None);
    let callback = py_callback(&progress, &raised);
    let result = py.detach(|| {
        guarded(|| {
            let prog = Progress::new(Some(&callback));
            core_bind(cv, &cage_faces, pts, &opts, &prog)
        })
    });
    if let Some(e) = raised.lock().unwrap().take() {
        return Err(e);
    }
    let b = result.map_err(to_py)?;
    let report = to_dict(py, &b.report)?;
    let grid = b.grid.map(|g| {
        let n = g.corners.len();
        let corners = ndarray::Array2::from_shape_vec((n, 8), g.corners.into_iter().flatten().collect()).expect("shape");
        let coefficients = ndarray::Array2::from_shape_vec((n, 8), g.coefficients.into_iter().flatten().collect()).expect("shape");
        let m = g.node_positions.len();
        let positions = ndarray::Array2::from_shape_vec((m, 3), g.node_positions.into_iter().flatten().collect()).expect("shape");
        (
            PyArray2::from_owned_array(py, corners),
            PyArray2::from_owned_array(py, coefficients),
            PyArray2::from_owned_array(py, g.node_weights),
            PyArray2::from_owned_array(py, positions),
        )
    });
    let faces = b.faces.map(|f| {
        let t = f.triangles.len();
        let tris = ndarray::Array2::from_shape_vec((t, 3), f.triangles.into_iter().flatten().collect()).expect("shape");
        (PyArray2::from_owned_array(py, f.weights), PyArray2::from_owned_array(py, tris))
    });
    Ok((PyArray2::from_owned_array(py, b.weights), b.outside, report, grid, faces))
}

/// s_j n'_j per cage triangle (Green coordinates' face vectors): the deformed triangle's unit normal times
/// its stretch against the rest triangle.
#[pyfunction]
fn face_vectors<'py>(
    py: Python<'py>,
    rest_cage: PyReadonlyArray2<'py, f64>,
    cage: PyReadonlyArray2<'py, f64>,
    triangles: PyReadonlyArray2<'py, u32>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (rest, moved) = (points3(&rest_cage, "rest_cage")?, points3(&cage, "cage_positions")?);
    if rest.len() != moved.len() {
        return Err(StokesCageError::new_err(format!(
            "the cage pose has {} vertices but the binding's cage has {}; pass positions of shape ({}, 3)",
            moved.len(),
            rest.len(),
            rest.len()
        )));
    }
    let t = triangles.as_array();
    if t.ncols() != 3 || t.iter().any(|&i| i as usize >= rest.len()) {
        return Err(StokesCageError::new_err("triangles must have shape (T, 3) and index the cage's vertices"));
    }
    let tris: Vec<[u32; 3]> = t.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    let to = |a: &[[f64; 3]]| a.iter().map(|p| glam::DVec3::from_array(*p)).collect::<Vec<_>>();
    let f = crate::kernels::green::face_vectors(&to(rest), &to(moved), &tris);
    Ok(PyArray2::from_owned_array(py, ndarray::Array2::from_shape_fn((f.len(), 3), |(j, a)| f[j][a])))
}

#[pyfunction]
fn deform<'py>(py: Python<'py>, weights: PyReadonlyArray2<'py, f64>, cage: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (w, c) = (weights.as_array(), cage.as_array());
    let out = py.detach(|| guarded(|| crate::deform::deform(w, c))).map_err(to_py)?;
    Ok(PyArray2::from_owned_array(py, out))
}

#[pyfunction]
fn deform_stack<'py>(py: Python<'py>, weights: PyReadonlyArray2<'py, f64>, poses: PyReadonlyArray3<'py, f64>) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let (w, c) = (weights.as_array(), poses.as_array());
    let out = py.detach(|| guarded(|| crate::deform::deform_stack(w, c))).map_err(to_py)?;
    Ok(PyArray3::from_owned_array(py, out))
}

#[pyfunction]
fn deform_offset<'py>(
    py: Python<'py>,
    weights: PyReadonlyArray2<'py, f64>,
    rest_points: PyReadonlyArray2<'py, f64>,
    rest_cage: PyReadonlyArray2<'py, f64>,
    cage: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (w, p, rc, c) = (weights.as_array(), rest_points.as_array(), rest_cage.as_array(), cage.as_array());
    let out = py.detach(|| guarded(|| crate::deform::deform_offset(w, p, rc, c))).map_err(to_py)?;
    Ok(PyArray2::from_owned_array(py, out))
}

#[pyfunction]
fn load_obj<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<(Bound<'py, PyArray2<f64>>, Vec<Vec<u32>>)> {
    let m = py.detach(|| guarded(|| crate::mesh::read_obj(&path))).map_err(to_py)?;
    let v = ndarray::Array2::from_shape_fn((m.vertices.len(), 3), |(i, a)| m.vertices[i][a]);
    Ok((PyArray2::from_owned_array(py, v), m.faces))
}

/// What the OS says about memory, read the way this platform reports it: `physical` and `available`
/// bytes (None where it would not say), this process's `peak_resident` bytes, the `default_budget` a bind
/// gets without `memory_budget`, and `source` (which calls were read).
#[pyfunction]
fn system_memory(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    let d = pyo3::types::PyDict::new(py);
    let m = crate::memory::system_memory();
    d.set_item("physical", m.map(|m| m.physical))?;
    d.set_item("available", m.and_then(|m| m.available))?;
    d.set_item("peak_resident", crate::memory::peak_resident())?;
    d.set_item("default_budget", crate::memory::default_budget())?;
    d.set_item("source", crate::memory::SYSTEM_SOURCE)?;
    Ok(d)
}

/// Panics inside the core on purpose, to test that a panic becomes an exception, never a crash.
#[pyfunction]
fn _panic_for_test(py: Python<'_>) -> PyResult<()> {
    py.detach(|| guarded(|| -> crate::Result<()> { panic!("deliberate test panic") })).map_err(to_py)
}

/// Progress callback adapter: a Python callable returning False cancels; its exception is kept.
fn py_callback<'a>(progress: &'a Option<Py<PyAny>>, raised: &'a Mutex<Option<PyErr>>) -> impl Fn(f64) -> bool + Sync + 'a {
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

#[pyfunction]
#[pyo3(signature = (points, faces, target_vertices=100, offset=None, progress=None))]
fn generate_cage<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    faces: Vec<Vec<u32>>,
    target_vertices: usize,
    offset: Option<f64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<u32>>, Bound<'py, PyAny>)> {
    use crate::capture::generate_cage::{generate_cage as core, CageOptions};
    let pts = points3(&points, "vertices")?;
    let raised = Mutex::new(None);
    let callback = py_callback(&progress, &raised);
    let opts = CageOptions { target_vertices, offset, ..CageOptions::default() };
    let result = py.detach(|| guarded(|| core(pts, &faces, &opts, &Progress::new(Some(&callback)))));
    if let Some(e) = raised.lock().unwrap().take() {
        return Err(e);
    }
    let g = result.map_err(to_py)?;
    let nv = g.vertices.len();
    let nf = g.faces.len();
    let v = ndarray::Array2::from_shape_vec((nv, 3), g.vertices.into_iter().flatten().collect()).expect("shape");
    let f = ndarray::Array2::from_shape_vec((nf, 3), g.faces.into_iter().flatten().collect()).expect("shape");
    let report = to_dict(py, &g.report)?;
    Ok((PyArray2::from_owned_array(py, v), PyArray2::from_owned_array(py, f), report))
}

#[pyfunction]
#[pyo3(signature = (weights, frames, rest_cage, cage_edges, regularization))]
fn fit_cage_sequence<'py>(
    py: Python<'py>,
    weights: PyReadonlyArray2<'py, f64>,
    frames: PyReadonlyArray3<'py, f64>,
    rest_cage: PyReadonlyArray2<'py, f64>,
    cage_edges: Vec<[u32; 2]>,
    regularization: f64,
) -> PyResult<(Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>, Bound<'py, PyAny>)> {
    let shape = weights.as_array().shape().to_vec();
    let (n, c) = (shape[0], shape[1]);
    let fshape = frames.as_array().shape().to_vec();
    if fshape[1] != n || fshape[2] != 3 {
        return Err(StokesCageError::new_err(format!(
            "frames must have shape (frames, {n}, 3) for weights bound to {n} vertices; got {fshape:?}"
        )));
    }
    let w = weights.as_slice().map_err(|_| StokesCageError::new_err("weights must be C-contiguous float64"))?;
    let p = frames.as_slice().map_err(|_| StokesCageError::new_err("frames must be C-contiguous float64"))?;
    let rc = rest_cage.as_slice().map_err(|_| StokesCageError::new_err("rest_cage must be C-contiguous float64"))?;
    let fit = py
        .detach(|| guarded(|| crate::capture::fit_sequence::fit_cage_sequence(w, n, c, p, rc, &cage_edges, regularization)))
        .map_err(to_py)?;
    let nf = fit.report.frames;
    let cages = ndarray::Array3::from_shape_vec((nf, c, 3), fit.cages).expect("shape");
    let res = ndarray::Array3::from_shape_vec((nf, n, 3), fit.residuals).expect("shape");
    let report = to_dict(py, &fit.report)?;
    Ok((PyArray3::from_owned_array(py, cages), PyArray3::from_owned_array(py, res), report))
}

#[pyfunction]
#[pyo3(signature = (weights, cage_frames, rest_cage, max_influences, static_bone, regularization, rest_points=None, progress=None, max_bones=None, targets=None))]
#[allow(clippy::too_many_arguments)]
fn fit_skinning<'py>(
    py: Python<'py>,
    weights: PyReadonlyArray2<'py, f64>,
    cage_frames: PyReadonlyArray3<'py, f64>,
    rest_cage: PyReadonlyArray2<'py, f64>,
    max_influences: usize,
    static_bone: bool,
    regularization: f64,
    rest_points: Option<PyReadonlyArray2<'py, f64>>,
    progress: Option<Py<PyAny>>,
    max_bones: Option<usize>,
    targets: Option<PyReadonlyArray3<'py, f64>>,
) -> PyResult<SkinningResult<'py>> {
    use crate::skinning::fit_skinning::{fit_skinning as core, SkinningInput, SkinningOptions};
    let shape = weights.as_array().shape().to_vec();
    let (n, c) = (shape[0], shape[1]);
    let contiguous = |what: &str| StokesCageError::new_err(format!("{what} must be C-contiguous float64"));
    let input = SkinningInput {
        weights: weights.as_slice().map_err(|_| contiguous("weights"))?,
        vertices: n,
        cage_vertices: c,
        cage_frames: cage_frames.as_slice().map_err(|_| contiguous("cage_frames"))?,
        rest_cage: rest_cage.as_slice().map_err(|_| contiguous("rest_cage"))?,
        rest_points: match &rest_points {
            Some(p) => Some(p.as_slice().map_err(|_| contiguous("rest_points"))?),
            None => None,
        },
        targets: match &targets {
            Some(t) => Some(t.as_slice().map_err(|_| contiguous("targets"))?),
            None => None,
        },
    };
    let opts = SkinningOptions { max_influences, static_bone, regularization, max_bones };
    let raised = Mutex::new(None);
    let callback = py_callback(&progress, &raised);
    let result = py.detach(|| guarded(|| core(&input, &opts, &Progress::new(Some(&callback)))));
    if let Some(e) = raised.lock().unwrap().take() {
        return Err(e);
    }
    let fit = result.map_err(to_py)?;
    let k = fit.influences;
    let idx = ndarray::Array2::from_shape_vec((n, k), fit.indices).expect("shape");
    let w = ndarray::Array2::from_shape_vec((n, k), fit.weights).expect("shape");
    let report = to_dict(py, &fit.report)?;
    let bones = fit.bones.map(|(transforms, heads)| {
        let nf = cage_frames.as_array().shape()[0];
        let b = heads.len() / 3;
        let t = ndarray::Array4::from_shape_vec((nf, b, 4, 3), transforms).expect("shape");
        let h = ndarray::Array2::from_shape_vec((b, 3), heads).expect("shape");
        (PyArray4::from_owned_array(py, t), PyArray2::from_owned_array(py, h))
    });
    Ok((PyArray2::from_owned_array(py, idx), PyArray2::from_owned_array(py, w), report, bones))
}

/// The weights (empty in grid form), the outside flags, the report, in grid form (corners (N, 8),
/// coefficients (N, 8), node weights (M, C), node positions (M, 3)), and with face terms (face weights
/// (N, T), triangles (T, 3)).
type BindResult<'py> = (
    Bound<'py, PyArray2<f64>>,
    Vec<bool>,
    Bound<'py, PyAny>,
    Option<(Bound<'py, PyArray2<u32>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)>,
    Option<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<u32>>)>,
);

/// Indices, weights, the report (a dict) and, with a bone budget, (transforms (F, B, 4, 3): R's rows then T;
/// heads (B, 3)).
type SkinningResult<'py> = (
    Bound<'py, PyArray2<i32>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyAny>,
    Option<(Bound<'py, PyArray4<f64>>, Bound<'py, PyArray2<f64>>)>,
);

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    m.add_function(wrap_pyfunction!(bind, m)?)?;
    m.add_function(wrap_pyfunction!(deform, m)?)?;
    m.add_function(wrap_pyfunction!(deform_stack, m)?)?;
    m.add_function(wrap_pyfunction!(deform_offset, m)?)?;
    m.add_function(wrap_pyfunction!(face_vectors, m)?)?;
    m.add_function(wrap_pyfunction!(load_obj, m)?)?;
    m.add_function(wrap_pyfunction!(generate_cage, m)?)?;
    m.add_function(wrap_pyfunction!(fit_cage_sequence, m)?)?;
    m.add_function(wrap_pyfunction!(fit_skinning, m)?)?;
    m.add_function(wrap_pyfunction!(system_memory, m)?)?;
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
    m.add("MIN_RESOLUTION", crate::options::MIN_RESOLUTION)?;
    m.add("MAX_RESOLUTION", crate::options::MAX_RESOLUTION)?;
    m.add("DEFAULT_TOL", crate::options::DEFAULT_TOL)?;
    // The names each option accepts, from the parsers' own tables (the stub's Literals are checked against
    // them both ways, tests/test_errors_and_stub.py).
    let names = pyo3::types::PyDict::new(m.py());
    names.set_item("method", crate::Method::names().collect::<Vec<_>>())?;
    names.set_item("boundary", crate::BoundaryKind::NAMES.iter().map(|x| x.0).collect::<Vec<_>>())?;
    names.set_item("solver", crate::SolverKind::NAMES.iter().map(|x| x.0).collect::<Vec<_>>())?;
    names.set_item("outside", crate::Outside::NAMES.iter().map(|x| x.0).collect::<Vec<_>>())?;
    names.set_item("form", crate::Form::NAMES.iter().map(|x| x.0).collect::<Vec<_>>())?;
    m.add("OPTION_NAMES", names)?;
    // Every method's description and every option's (default, range or choices): the add-on builds its
    // properties and panel from these.
    m.add("METHODS", to_dict(m.py(), &crate::METHODS.iter().map(MethodRow::from).collect::<Vec<_>>())?)?;
    m.add("OPTIONS", to_dict(m.py(), &crate::OPTIONS)?)?;
    Ok(())
}

/// A method's description as Python sees it (`_native.pyi`'s `MethodInfo`).
#[derive(Serialize)]
struct MethodRow {
    name: &'static str,
    aliases: &'static [&'static str],
    label: &'static str,
    description: &'static str,
    when: &'static str,
    /// Whether it solves on the voxel grid (and so takes `resolution`).
    grid: bool,
    /// "laplace", "biharmonic" or None (closed form).
    equation: Option<&'static str>,
    /// The boundary data it always uses, or None where the `boundary` option chooses.
    boundary: Option<&'static str>,
    /// "always", "never", or the boundary data with which rows are projected onto the identities.
    polish: &'static str,
    /// Whether its bindings have face coordinates beside the vertex weights (Green coordinates).
    face_terms: bool,
    options: &'static [&'static str],
}

impl From<&crate::MethodSpec> for MethodRow {
    fn from(s: &crate::MethodSpec) -> MethodRow {
        use crate::method::{BoundarySource, Needs, Polish};
        let boundary_name = |k: crate::BoundaryKind| crate::BoundaryKind::NAMES.iter().find(|x| x.1 == k).map(|x| x.0).unwrap_or("?");
        let (equation, boundary, polish) = match s.needs {
            Needs::ClosedForm(_) => (None, None, "never"),
            Needs::Grid { equation, boundary, polish } => (
                Some(match equation {
                    crate::Equation::Laplace => "laplace",
                    crate::Equation::Biharmonic => "biharmonic",
                }),
                match boundary {
                    BoundarySource::Fixed(k) => Some(boundary_name(k)),
                    BoundarySource::Chosen => None,
                },
                match polish {
                    Polish::Never => "never",
                    Polish::Always => "always",
                    Polish::With(k) => boundary_name(k),
                },
            ),
        };
        MethodRow {
            name: s.name,
            aliases: s.aliases,
            label: s.label,
            description: s.description,
            when: s.when,
            grid: s.needs_grid(),
            equation,
            boundary,
            polish,
            face_terms: s.face_terms(),
            options: s.options,
        }
    }
}
