//! The parts of a binding, each a class of its own: [`GridWeights`] (a binding through the grid: cells,
//! coefficients and node rows) and [`FaceTerms`] (Green coordinates' face part), built by a bind or from
//! stored arrays; and [`deform_with`], the one deformation every class runs (shapes checked as `sc.deform`
//! always did, the GIL released).

use super::{array_of, guarded, to_py};
use crate::deform::{deform_binding, shape_text, Faces, Rows};
use crate::Error;
use ndarray::{Axis, Ix2, Ix3, IxDyn};
use numpy::{PyArray2, PyArray3, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyTuple;

pub(super) type F64s = Py<PyArray2<f64>>;

/// The error for an array whose shape does not fit the others.
pub(super) fn shape_err(what: &'static str, expected: String, got: &[usize]) -> PyErr {
    to_py(Error::Shape { what, expected, got: shape_text(got) })
}

/// A binding through the grid (`bind(..., form="grid")`): per point the 8 nodes of its grid cell
/// (`corners` (N, 8) uint32, rows of `node_weights`) and their trilinear `coefficients` (N, 8), summing to
/// 1 (all 0 for a point left fixed); per node used, its weights `node_weights` (M, C), and its position
/// `node_positions` (M, 3); Green coordinates add their face coordinates at the nodes,
/// `node_face_weights` (M, T). The dense weights are the interpolation W = Σ_k t_k U[j_k], never needed to
/// deform.
#[pyclass(module = "stokes_cage._native", frozen)]
pub struct GridWeights {
    pub(super) corners: Py<PyArray2<u32>>,
    pub(super) coefficients: F64s,
    pub(super) node_weights: F64s,
    pub(super) node_positions: F64s,
    pub(super) node_face_weights: Option<F64s>,
}

impl GridWeights {
    fn checked(
        corners: Bound<'_, PyArray2<u32>>,
        coefficients: Bound<'_, PyArray2<f64>>,
        node_weights: Bound<'_, PyArray2<f64>>,
        node_positions: Bound<'_, PyArray2<f64>>,
        node_face_weights: Option<Bound<'_, PyArray2<f64>>>,
    ) -> PyResult<Self> {
        let (n, m) = (corners.shape()[0], node_weights.shape()[0]);
        if corners.shape()[1] != 8 {
            return Err(shape_err("corners", "(N, 8): a grid cell's 8 nodes per point".into(), corners.shape()));
        }
        if coefficients.shape() != [n, 8] {
            return Err(shape_err("coefficients", format!("({n}, 8), as the corners"), coefficients.shape()));
        }
        if node_positions.shape() != [m, 3] {
            return Err(shape_err("node_positions", format!("({m}, 3), one per row of node_weights"), node_positions.shape()));
        }
        if let Some(f) = &node_face_weights {
            if f.shape()[0] != m {
                return Err(shape_err("node_face_weights", format!("({m}, T), one row per row of node_weights"), f.shape()));
            }
        }
        if corners.readonly().as_array().iter().any(|&j| j as usize >= m) {
            return Err(shape_err("corners", format!("(N, 8) with every entry a row of the {m} node weights"), corners.shape()));
        }
        Ok(GridWeights {
            corners: corners.unbind(),
            coefficients: coefficients.unbind(),
            node_weights: node_weights.unbind(),
            node_positions: node_positions.unbind(),
            node_face_weights: node_face_weights.map(Bound::unbind),
        })
    }

    pub(super) fn nodes(&self, py: Python<'_>) -> usize {
        self.node_weights.bind(py).shape()[0]
    }

    /// Σ_k t_k Y[j_k] of per-node rows Y (M, K) -> (N, K), the GIL released.
    pub(super) fn interpolate<'py>(&self, py: Python<'py>, values: &Bound<'py, PyArray2<f64>>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = self.nodes(py);
        if values.shape()[0] != m {
            return Err(shape_err("node_values", format!("({m}, K), one row per grid node"), values.shape()));
        }
        let (c, t, v) = (self.corners.bind(py).readonly(), self.coefficients.bind(py).readonly(), values.readonly());
        let (c, t, v) = (c.as_array(), t.as_array(), v.as_array());
        let out = py.detach(|| guarded(|| Ok(crate::grid_form::interpolate(c, t, v)))).map_err(to_py)?;
        Ok(PyArray2::from_owned_array(py, out))
    }
}

#[pymethods]
impl GridWeights {
    #[new]
    #[pyo3(signature = (corners, coefficients, node_weights, node_positions, node_face_weights=None))]
    pub(super) fn new(
        corners: &Bound<'_, PyAny>,
        coefficients: &Bound<'_, PyAny>,
        node_weights: &Bound<'_, PyAny>,
        node_positions: &Bound<'_, PyAny>,
        node_face_weights: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let faces = match node_face_weights.filter(|f| !f.is_none()) {
            Some(f) => Some(array_of::<f64, Ix2>(f, "node_face_weights", "(M, T)")?),
            None => None,
        };
        GridWeights::checked(
            array_of::<u32, Ix2>(corners, "corners", "(N, 8)")?,
            array_of::<f64, Ix2>(coefficients, "coefficients", "(N, 8)")?,
            array_of::<f64, Ix2>(node_weights, "node_weights", "(M, C)")?,
            array_of::<f64, Ix2>(node_positions, "node_positions", "(M, 3)")?,
            faces,
        )
    }

    /// Per point, the rows of `node_weights` at its cell's 8 corners, (N, 8) uint32.
    #[getter]
    fn corners(&self, py: Python<'_>) -> Py<PyArray2<u32>> {
        self.corners.clone_ref(py)
    }

    /// Per point, the trilinear coefficients of its 8 corners, (N, 8), summing to 1 (0 for a point left fixed).
    #[getter]
    fn coefficients(&self, py: Python<'_>) -> F64s {
        self.coefficients.clone_ref(py)
    }

    /// Per grid node used, its weights (M, C), each row summing to 1.
    #[getter]
    fn node_weights(&self, py: Python<'_>) -> F64s {
        self.node_weights.clone_ref(py)
    }

    /// Per grid node used, its position (M, 3).
    #[getter]
    fn node_positions(&self, py: Python<'_>) -> F64s {
        self.node_positions.clone_ref(py)
    }

    /// Green coordinates' face coordinates at the nodes (M, T), or None.
    #[getter]
    fn node_face_weights(&self, py: Python<'_>) -> Option<F64s> {
        self.node_face_weights.as_ref().map(|a| a.clone_ref(py))
    }

    /// W (N, C): each row the trilinear sum of its corners' rows; or the same interpolation of other
    /// per-node rows (M, K), such as `node_face_weights`.
    #[pyo3(signature = (node_values=None))]
    fn dense<'py>(&self, py: Python<'py>, node_values: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let values = match node_values.filter(|v| !v.is_none()) {
            Some(v) => array_of::<f64, Ix2>(v, "node_values", "(M, K)")?,
            None => self.node_weights.bind(py).clone(),
        };
        self.interpolate(py, &values)
    }

    /// Σ_k t_k y[j_k] per point of per-node vectors y (M, D) -> (N, D), or (F, M, D) -> (F, N, D).
    fn gather<'py>(&self, py: Python<'py>, node_values: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let y = array_of::<f64, IxDyn>(node_values, "node_values", "(M, D) or (F, M, D)")?;
        match y.ndim() {
            2 => Ok(self.interpolate(py, &y.cast_into::<PyArray2<f64>>()?)?.into_any()),
            3 => {
                let frames = y.cast_into::<PyArray3<f64>>()?;
                let (f, m, d) = (frames.shape()[0], frames.shape()[1], frames.shape()[2]);
                if m != self.nodes(py) {
                    return Err(shape_err("node_values", format!("(F, {}, D), one row per grid node", self.nodes(py)), frames.shape()));
                }
                let (c, t, v) = (self.corners.bind(py).readonly(), self.coefficients.bind(py).readonly(), frames.readonly());
                let (c, t, v) = (c.as_array(), t.as_array(), v.as_array());
                let out = py
                    .detach(|| {
                        guarded(|| {
                            let mut out = ndarray::Array3::zeros((f, c.nrows(), d));
                            for (mut o, y) in out.axis_iter_mut(Axis(0)).zip(v.axis_iter(Axis(0))) {
                                o.assign(&crate::grid_form::interpolate(c, t, y));
                            }
                            Ok(out)
                        })
                    })
                    .map_err(to_py)?;
                Ok(PyArray3::from_owned_array(py, out).into_any())
            }
            _ => Err(shape_err("node_values", "(M, D) or (F, M, D)".into(), y.shape())),
        }
    }

    /// p' = Σ_k t_k (U c')[j_k] for one pose (C, 3) -> (N, 3) or a stack (F, C, 3) -> (F, N, 3): a pass
    /// over the nodes, then 8 per point. With `rest_points` and `rest_cage`, the offset form.
    #[pyo3(signature = (cage_positions, rest_points=None, rest_cage=None))]
    fn deform<'py>(
        &self,
        py: Python<'py>,
        cage_positions: &Bound<'py, PyAny>,
        rest_points: Option<&Bound<'py, PyAny>>,
        rest_cage: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (c, t, u) = (self.corners.bind(py).readonly(), self.coefficients.bind(py).readonly(), self.node_weights.bind(py).readonly());
        let rows = Rows::Grid { corners: c.as_array(), coefficients: t.as_array(), nodes: u.as_array() };
        deform_with(py, &rows, None, cage_positions, rest_points, rest_cage)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let (py, g) = (slf.py(), slf.get());
        let args = (g.corners(py), g.coefficients(py), g.node_weights(py), g.node_positions(py), g.node_face_weights(py));
        Ok((slf.get_type().into_any(), args.into_pyobject(py)?))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let faces = if self.node_face_weights.is_some() { ", face weights" } else { "" };
        format!("GridWeights({} points, {} nodes{faces})", self.corners.bind(py).shape()[0], self.nodes(py))
    }
}

/// The face part of Green coordinates (`method="green"`): `weights` ψ (N, T) over the cage's `triangles`
/// (T, 3) uint32, fanned and oriented outward as the bind did it, and the `rest_cage` (C, 3) each
/// triangle's stretch is measured against. A pose c' moves a point to Σ_i φ_i c'_i + Σ_j ψ_j s_j n'_j (n'_j
/// the deformed triangle's unit normal, s_j its stretch). Through the grid, `weights` is interpolated from
/// the grid's `node_face_weights` on first read (and kept); the deformation never needs it.
#[pyclass(module = "stokes_cage._native", frozen)]
pub struct FaceTerms {
    pub(super) weights: PyOnceLock<F64s>,
    /// Through the grid: where `weights` is interpolated from.
    pub(super) grid: Option<Py<GridWeights>>,
    pub(super) triangles: Py<PyArray2<u32>>,
    pub(super) rest_cage: F64s,
}

impl FaceTerms {
    pub(super) fn through(grid: Py<GridWeights>, triangles: Py<PyArray2<u32>>, rest_cage: F64s) -> Self {
        FaceTerms { weights: PyOnceLock::new(), grid: Some(grid), triangles, rest_cage }
    }
}

#[pymethods]
impl FaceTerms {
    #[new]
    pub(super) fn new(weights: &Bound<'_, PyAny>, triangles: &Bound<'_, PyAny>, rest_cage: &Bound<'_, PyAny>) -> PyResult<Self> {
        let (w, t) = (array_of::<f64, Ix2>(weights, "weights", "(N, T)")?, array_of::<u32, Ix2>(triangles, "triangles", "(T, 3)")?);
        let rc = array_of::<f64, Ix2>(rest_cage, "rest_cage", "(C, 3)")?;
        if t.shape()[1] != 3 || w.shape()[1] != t.shape()[0] || rc.shape()[1] != 3 {
            let expected = format!("(N, {}) over triangles (T, 3) of a rest cage (C, 3)", t.shape()[0]);
            return Err(shape_err("weights", expected, w.shape()));
        }
        let cell = PyOnceLock::new();
        let _ = cell.set(weights.py(), w.unbind());
        Ok(FaceTerms { weights: cell, grid: None, triangles: t.unbind(), rest_cage: rc.unbind() })
    }

    /// ψ (N, T); through the grid interpolated from `node_face_weights` on first read.
    #[getter]
    pub(super) fn weights(&self, py: Python<'_>) -> PyResult<F64s> {
        let w = self.weights.get_or_try_init(py, || -> PyResult<F64s> {
            let grid = self.grid.as_ref().expect("face terms hold their weights or a grid").get();
            let nodes = grid.node_face_weights.as_ref().ok_or_else(|| to_py(Error::Internal("grid face terms without node face weights".into())))?;
            Ok(grid.interpolate(py, nodes.bind(py))?.unbind())
        })?;
        Ok(w.clone_ref(py))
    }

    /// The cage's triangles (T, 3) uint32, as the bind oriented them.
    #[getter]
    fn triangles(&self, py: Python<'_>) -> Py<PyArray2<u32>> {
        self.triangles.clone_ref(py)
    }

    /// The rest cage (C, 3) the stretch is measured against.
    #[getter]
    fn rest_cage(&self, py: Python<'_>) -> F64s {
        self.rest_cage.clone_ref(py)
    }

    /// s_j n'_j (T, 3) for one pose (C, 3), or (F, T, 3) for a stack (F, C, 3); at rest, the unit normals.
    fn vectors<'py>(&self, py: Python<'py>, cage_positions: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let c = array_of::<f64, IxDyn>(cage_positions, "cage_positions", "(C, 3) or (F, C, 3)")?;
        let (t, rc) = (self.triangles.bind(py).readonly(), self.rest_cage.bind(py).readonly());
        let cages = rc.as_array().nrows();
        let shape = c.shape().to_vec();
        if !(shape.len() == 2 || shape.len() == 3) || shape[shape.len() - 2..] != [cages, 3] {
            return Err(shape_err("cage_positions", format!("(C, 3) or (F, C, 3) with C = {cages}"), &shape));
        }
        let empty = ndarray::Array2::<f64>::zeros((0, t.as_array().nrows()));
        let faces = Faces { weights: empty.view(), triangles: t.as_array(), rest_cage: rc.as_array() };
        let c = c.readonly();
        let view = c.as_array();
        if shape.len() == 2 {
            let pose = view.into_dimensionality::<Ix2>().expect("2-d");
            return Ok(PyArray2::from_owned_array(py, crate::deform::pose_face_vectors(&faces, pose)).into_any());
        }
        let poses = view.into_dimensionality::<Ix3>().expect("3-d");
        let mut out = ndarray::Array3::zeros((shape[0], t.as_array().nrows(), 3));
        for (mut o, pose) in out.axis_iter_mut(Axis(0)).zip(poses.axis_iter(Axis(0))) {
            o.assign(&crate::deform::pose_face_vectors(&faces, pose));
        }
        Ok(PyArray3::from_owned_array(py, out).into_any())
    }

    /// Pickled as its three arrays (through the grid, ψ interpolated first): a FaceTerms on its own carries
    /// no grid to interpolate from once unpickled.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let (py, f) = (slf.py(), slf.get());
        let args = (f.weights(py)?, f.triangles(py), f.rest_cage(py));
        Ok((slf.get_type().into_any(), args.into_pyobject(py)?))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let through = if self.grid.is_some() { ", through the grid" } else { "" };
        format!("FaceTerms({} triangles{through})", self.triangles.bind(py).shape()[0])
    }
}

/// One deformation through `rows` (and `faces`), shapes checked as `sc.deform` always did: one pose
/// (C, 3) -> (N, 3) or a stack (F, C, 3) -> (F, N, 3), the offset form with both rest arrays or neither.
pub(super) fn deform_with<'py>(
    py: Python<'py>,
    rows: &Rows,
    faces: Option<&Faces>,
    cage_positions: &Bound<'py, PyAny>,
    rest_points: Option<&Bound<'py, PyAny>>,
    rest_cage: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (rest_points, rest_cage) = (rest_points.filter(|r| !r.is_none()), rest_cage.filter(|r| !r.is_none()));
    if rest_points.is_some() != rest_cage.is_some() {
        return Err(to_py(Error::OffsetNeedsBoth));
    }
    let c = array_of::<f64, IxDyn>(cage_positions, "cage_positions", "(C, 3) or (F, C, 3)")?;
    let shape = c.shape().to_vec();
    if !(shape.len() == 2 || shape.len() == 3) || shape[shape.len() - 1] != 3 {
        return Err(shape_err("cage_positions", "(C, 3) or (F, C, 3)".into(), &shape));
    }
    let rest = match (rest_points, rest_cage) {
        (Some(p), Some(c)) => Some((array_of::<f64, Ix2>(p, "rest_points", "(N, 3)")?.readonly(), array_of::<f64, Ix2>(c, "rest_cage", "(C, 3)")?.readonly())),
        _ => None,
    };
    let rest = rest.as_ref().map(|(p, c)| (p.as_array(), c.as_array()));
    let c = c.readonly();
    let view = c.as_array();
    let poses = match shape.len() {
        2 => view.into_dimensionality::<Ix2>().expect("2-d").insert_axis(Axis(0)),
        _ => view.into_dimensionality::<Ix3>().expect("3-d"),
    };
    let out = py.detach(|| guarded(|| deform_binding(rows, faces, poses, rest))).map_err(to_py)?;
    Ok(match shape.len() {
        2 => PyArray2::from_owned_array(py, out.index_axis_move(Axis(0), 0)).into_any(),
        _ => PyArrayDyn::from_owned_array(py, out.into_dyn()).into_any(),
    })
}
