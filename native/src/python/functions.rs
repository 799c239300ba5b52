//! The module's functions: the bind (returning a [`Binding`]), the raw deforms of an (N, C) matrix, the
//! face vectors, OBJ, Generate Cage and the sequence fit, the skinning fit, what the OS says about memory.

use super::binding::Binding;
use super::{flat, guarded, points3, py_callback, to_dict, to_py};
use crate::bind::bind as core_bind;
use crate::deform::shape_text;
use crate::options::Options;
use crate::progress::Progress;
use crate::Error;
use numpy::{PyArray2, PyArray3, PyArray4, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;
use std::sync::Mutex;

pub(super) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    m.add_function(wrap_pyfunction!(bind, m)?)?;
    m.add_function(wrap_pyfunction!(grid_frame, m)?)?;
    m.add_function(wrap_pyfunction!(deform, m)?)?;
    m.add_function(wrap_pyfunction!(deform_stack, m)?)?;
    m.add_function(wrap_pyfunction!(deform_offset, m)?)?;
    m.add_function(wrap_pyfunction!(face_vectors, m)?)?;
    m.add_function(wrap_pyfunction!(load_obj, m)?)?;
    m.add_function(wrap_pyfunction!(generate_cage, m)?)?;
    m.add_function(wrap_pyfunction!(fit_cage_sequence, m)?)?;
    m.add_function(wrap_pyfunction!(fit_skinning, m)?)?;
    m.add_function(wrap_pyfunction!(system_memory, m)?)?;
    Ok(())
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
) -> PyResult<Py<Binding>> {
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
    Binding::from_core(py, b, cv)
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
        let expected = format!("({}, 3), one position per vertex of the binding's cage", rest.len());
        return Err(to_py(Error::Shape { what: "cage_positions", expected, got: format!("({}, 3)", moved.len()) }));
    }
    let t = triangles.as_array();
    if t.ncols() != 3 || t.iter().any(|&i| i as usize >= rest.len()) {
        let expected = format!("(T, 3), indexing the cage's {} vertices", rest.len());
        return Err(to_py(Error::Shape { what: "triangles", expected, got: shape_text(t.shape()) }));
    }
    let faces = crate::deform::Faces { weights: ndarray::ArrayView2::from_shape((0, t.nrows()), &[]).expect("empty"), triangles: t, rest_cage: rest_cage.as_array() };
    Ok(PyArray2::from_owned_array(py, crate::deform::pose_face_vectors(&faces, cage.as_array())))
}

/// The grid a grid-method bind of this cage at this resolution uses: {"origin": [x, y, z], "h": cell size,
/// "dims": [nx, ny, nz] nodes}; node (i, j, k) sits at origin + h (i, j, k).
#[pyfunction]
fn grid_frame<'py>(py: Python<'py>, cage_vertices: PyReadonlyArray2<'py, f64>, resolution: usize) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let cage: Vec<glam::DVec3> = points3(&cage_vertices, "cage_vertices")?.iter().map(|p| glam::DVec3::from_array(*p)).collect();
    let grid = crate::Grid::for_cage(&cage, resolution).map_err(to_py)?;
    let out = pyo3::types::PyDict::new(py);
    out.set_item("origin", grid.origin.to_vec())?;
    out.set_item("h", grid.h)?;
    out.set_item("dims", grid.dims.to_vec())?;
    Ok(out)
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
        let expected = format!("(frames, {n}, 3) for weights bound to {n} vertices");
        return Err(to_py(Error::Shape { what: "frames", expected, got: shape_text(&fshape) }));
    }
    let (w, p, rc) = (flat(&weights, "weights")?, flat(&frames, "frames")?, flat(&rest_cage, "rest_cage")?);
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
    let input = SkinningInput {
        weights: flat(&weights, "weights")?,
        vertices: n,
        cage_vertices: c,
        cage_frames: flat(&cage_frames, "cage_frames")?,
        rest_cage: flat(&rest_cage, "rest_cage")?,
        rest_points: match &rest_points {
            Some(p) => Some(flat(p, "rest_points")?),
            None => None,
        },
        targets: match &targets {
            Some(t) => Some(flat(t, "targets")?),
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

/// Indices, weights, the report (a dict) and, with a bone budget, (transforms (F, B, 4, 3): R's rows then T;
/// heads (B, 3)).
pub(super) type SkinningResult<'py> = (
    Bound<'py, PyArray2<i32>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyAny>,
    Option<(Bound<'py, PyArray4<f64>>, Bound<'py, PyArray2<f64>>)>,
);

