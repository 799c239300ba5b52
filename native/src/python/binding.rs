//! The classes a bind returns, held by Python as they are: [`Binding`] (dense or through the grid, with
//! Green coordinates' face terms, its report and outside flags), [`GridWeights`] and [`FaceTerms`].
//! Their arrays are NumPy arrays the objects hold (the core's buffers handed over without a copy, or the
//! caller's own when they are C-contiguous of the right type already); the getters return those very
//! arrays. Deforming and interpolating run in Rust with the GIL released. A binding is stored as its
//! arrays ([`Binding::to_arrays`], `np.savez`) and made again from them ([`Binding::from_arrays`]); pickle
//! goes the same way.

use super::{array_of, guarded, to_dict, to_py};
use crate::deform::{deform_binding, shape_text, Faces, Rows};
use crate::Error;
use ndarray::{Axis, Ix1, Ix2, Ix3, IxDyn};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple};

type F64s = Py<PyArray2<f64>>;

/// The error for an array whose shape does not fit the others.
fn shape_err(what: &'static str, expected: String, got: &[usize]) -> PyErr {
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
    corners: Py<PyArray2<u32>>,
    coefficients: F64s,
    node_weights: F64s,
    node_positions: F64s,
    node_face_weights: Option<F64s>,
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

    fn nodes(&self, py: Python<'_>) -> usize {
        self.node_weights.bind(py).shape()[0]
    }

    /// Σ_k t_k Y[j_k] of per-node rows Y (M, K) -> (N, K), the GIL released.
    fn interpolate<'py>(&self, py: Python<'py>, values: &Bound<'py, PyArray2<f64>>) -> PyResult<Bound<'py, PyArray2<f64>>> {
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
    fn new(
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
    weights: PyOnceLock<F64s>,
    /// Through the grid: where `weights` is interpolated from.
    grid: Option<Py<GridWeights>>,
    triangles: Py<PyArray2<u32>>,
    rest_cage: F64s,
}

impl FaceTerms {
    fn through(grid: Py<GridWeights>, triangles: Py<PyArray2<u32>>, rest_cage: F64s) -> Self {
        FaceTerms { weights: PyOnceLock::new(), grid: Some(grid), triangles, rest_cage }
    }
}

#[pymethods]
impl FaceTerms {
    #[new]
    fn new(weights: &Bound<'_, PyAny>, triangles: &Bound<'_, PyAny>, rest_cage: &Bound<'_, PyAny>) -> PyResult<Self> {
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
    fn weights(&self, py: Python<'_>) -> PyResult<F64s> {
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

    fn __repr__(&self, py: Python<'_>) -> String {
        let through = if self.grid.is_some() { ", through the grid" } else { "" };
        format!("FaceTerms({} triangles{through})", self.triangles.bind(py).shape()[0])
    }
}

/// The result of `bind`, and what `deform` and the skinning fit take: `weights` (points x cage vertices,
/// rows sum to 1; through the grid interpolated on first read and kept), `outside` (per point: outside the
/// cage), `report` (a dict, `_native.BindReport`), `grid` (`GridWeights`, with `form="grid"`) and `faces`
/// (`FaceTerms`, Green coordinates: then `weights` are the vertex coordinates φ and `deform` adds the face
/// terms).
#[pyclass(module = "stokes_cage._native", frozen)]
pub struct Binding {
    /// The dense weights: set in dense form, interpolated from the grid on first read in grid form.
    weights: PyOnceLock<F64s>,
    outside: Py<PyArray1<bool>>,
    report: Py<PyAny>,
    grid: Option<Py<GridWeights>>,
    faces: Option<Py<FaceTerms>>,
}

impl Binding {
    /// The core's binding as the Python object, its buffers handed over without a copy; `cage` (the cage
    /// vertices bound to) becomes the face terms' rest cage.
    pub(super) fn from_core(py: Python<'_>, b: crate::Binding, cage: &[[f64; 3]]) -> PyResult<Py<Binding>> {
        let report = to_dict(py, &b.report)?.unbind();
        let outside = PyArray1::from_vec(py, b.outside).unbind();
        let owned = |a: ndarray::Array2<f64>| PyArray2::from_owned_array(py, a);
        // Green coordinates: ψ at the grid's nodes, or per point beside the triangles.
        let (node_faces, faces) = match b.faces {
            Some(f) if b.grid.is_some() => (Some(f.weights), Some((f.triangles, None))),
            Some(f) => (None, Some((f.triangles, Some(f.weights)))),
            None => (None, None),
        };
        let grid = match b.grid {
            Some(g) => {
                let (n, m) = (g.corners.len(), g.node_positions.len());
                let corners = ndarray::Array2::from_shape_vec((n, 8), g.corners.into_flattened()).expect("N x 8");
                let coefficients = ndarray::Array2::from_shape_vec((n, 8), g.coefficients.into_flattened()).expect("N x 8");
                let positions = ndarray::Array2::from_shape_vec((m, 3), g.node_positions.into_flattened()).expect("M x 3");
                let gw = GridWeights {
                    corners: PyArray2::from_owned_array(py, corners).unbind(),
                    coefficients: owned(coefficients).unbind(),
                    node_weights: owned(g.node_weights).unbind(),
                    node_positions: owned(positions).unbind(),
                    node_face_weights: node_faces.map(|w| owned(w).unbind()),
                };
                Some(Py::new(py, gw)?)
            }
            None => None,
        };
        let faces = match faces {
            Some((triangles, dense)) => {
                let t = triangles.len();
                let tris = ndarray::Array2::from_shape_vec((t, 3), triangles.into_flattened()).expect("T x 3");
                let tris = PyArray2::from_owned_array(py, tris).unbind();
                let rest = ndarray::Array2::from_shape_fn((cage.len(), 3), |(i, a)| cage[i][a]);
                let rest = owned(rest).unbind();
                let terms = match (dense, &grid) {
                    (Some(w), _) => {
                        let cell = PyOnceLock::new();
                        let _ = cell.set(py, owned(w).unbind());
                        FaceTerms { weights: cell, grid: None, triangles: tris, rest_cage: rest }
                    }
                    (None, Some(g)) => FaceTerms::through(g.clone_ref(py), tris, rest),
                    (None, None) => return Err(to_py(Error::Internal("face terms without weights or a grid".into()))),
                };
                Some(Py::new(py, terms)?)
            }
            None => None,
        };
        let weights = PyOnceLock::new();
        if grid.is_none() {
            let _ = weights.set(py, owned(b.weights).unbind());
        }
        Py::new(py, Binding { weights, outside, report, grid, faces })
    }
}

#[pymethods]
impl Binding {
    /// A binding from its parts, as `bind` makes them: the dense `weights` (N, C), or a `grid`
    /// (`GridWeights`, the weights interpolated from it on first read); `outside` (N,) bool (default: none
    /// outside); `report` (default {}); `faces` (`FaceTerms`, Green coordinates).
    #[new]
    #[pyo3(signature = (weights=None, report=None, outside=None, grid=None, faces=None))]
    fn new(
        py: Python<'_>,
        weights: Option<&Bound<'_, PyAny>>,
        report: Option<&Bound<'_, PyAny>>,
        outside: Option<&Bound<'_, PyAny>>,
        grid: Option<Py<GridWeights>>,
        faces: Option<Py<FaceTerms>>,
    ) -> PyResult<Self> {
        let cell = PyOnceLock::new();
        let weights = weights.filter(|w| !w.is_none());
        let n = match (&weights, &grid) {
            (Some(w), _) => {
                let w = array_of::<f64, Ix2>(w, "weights", "(N, C)")?;
                let n = w.shape()[0];
                let _ = cell.set(py, w.unbind());
                n
            }
            (None, Some(g)) => g.get().corners.bind(py).shape()[0],
            (None, None) => return Err(to_py(Error::NoWeights)),
        };
        let outside = match outside.filter(|o| !o.is_none()) {
            Some(o) => array_of::<bool, Ix1>(o, "outside", "(N,)")?,
            None => PyArray1::from_vec(py, vec![false; n]),
        };
        if outside.shape() != [n] {
            return Err(shape_err("outside", format!("({n},), one flag per point"), outside.shape()));
        }
        let report = match report.filter(|r| !r.is_none()) {
            Some(r) => r.clone().unbind(),
            None => PyDict::new(py).into_any().unbind(),
        };
        Ok(Binding { weights: cell, outside: outside.unbind(), report, grid, faces })
    }

    /// Points x cage vertices (N, C) float64, rows summing to 1 (0 for a point left fixed); through the
    /// grid interpolated on first read, then kept (`has_dense_weights`).
    #[getter]
    fn weights(&self, py: Python<'_>) -> PyResult<F64s> {
        let w = self.weights.get_or_try_init(py, || -> PyResult<F64s> {
            let grid = self.grid.as_ref().expect("a binding holds its weights or a grid").get();
            Ok(grid.interpolate(py, grid.node_weights.bind(py))?.unbind())
        })?;
        Ok(w.clone_ref(py))
    }

    /// Whether the (N, C) matrix is held: always in dense form; through the grid only once `weights`
    /// was read (deforming never forms it).
    #[getter]
    fn has_dense_weights(&self, py: Python<'_>) -> bool {
        self.weights.get(py).is_some()
    }

    /// Per point, outside the cage (N,) bool.
    #[getter]
    fn outside(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        self.outside.clone_ref(py)
    }

    /// What the bind reports (a dict; its keys are `_native.BindReport`'s).
    #[getter]
    fn report(&self, py: Python<'_>) -> Py<PyAny> {
        self.report.clone_ref(py)
    }

    /// The weights through the grid (`GridWeights`), or None in dense form.
    #[getter]
    fn grid(&self, py: Python<'_>) -> Option<Py<GridWeights>> {
        self.grid.as_ref().map(|g| g.clone_ref(py))
    }

    /// Green coordinates' face terms (`FaceTerms`), or None for the other methods.
    #[getter]
    fn faces(&self, py: Python<'_>) -> Option<Py<FaceTerms>> {
        self.faces.as_ref().map(|f| f.clone_ref(py))
    }

    /// p' = W c' for one pose (C, 3) -> (N, 3) or a stack (F, C, 3) -> (F, N, 3), through the grid when the
    /// binding is in grid form (W never formed), plus Green's face terms Ψ F(c'). With `rest_points` and
    /// `rest_cage`, the offset form p + W (c' − c) (+ Ψ (F(c') − F(c))), exact at rest.
    #[pyo3(signature = (cage_positions, rest_points=None, rest_cage=None))]
    fn deform<'py>(
        &self,
        py: Python<'py>,
        cage_positions: &Bound<'py, PyAny>,
        rest_points: Option<&Bound<'py, PyAny>>,
        rest_cage: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let terms = self.faces.as_ref().map(|f| f.get());
        let grid = self.grid.as_ref().map(|g| g.get());
        // Face weights at the rows the binding deforms through: the grid's nodes, or the points.
        let face_rows = match (terms, grid) {
            (Some(_), Some(g)) if g.node_face_weights.is_some() => g.node_face_weights.as_ref().map(|a| a.bind(py).clone()),
            (Some(f), _) => Some(f.weights(py)?.into_bound(py)),
            _ => None,
        };
        let face_rows = face_rows.as_ref().map(|a| a.readonly());
        let (tris, rest) = match terms {
            Some(f) => (Some(f.triangles.bind(py).readonly()), Some(f.rest_cage.bind(py).readonly())),
            None => (None, None),
        };
        let faces = match (&face_rows, &tris, &rest) {
            (Some(w), Some(t), Some(r)) => Some(Faces { weights: w.as_array(), triangles: t.as_array(), rest_cage: r.as_array() }),
            _ => None,
        };
        match grid {
            Some(g) if faces.is_none() || g.node_face_weights.is_some() => {
                let (c, t, u) = (g.corners.bind(py).readonly(), g.coefficients.bind(py).readonly(), g.node_weights.bind(py).readonly());
                let rows = Rows::Grid { corners: c.as_array(), coefficients: t.as_array(), nodes: u.as_array() };
                deform_with(py, &rows, faces.as_ref(), cage_positions, rest_points, rest_cage)
            }
            _ => {
                let w = self.weights(py)?.into_bound(py).readonly();
                deform_with(py, &Rows::Dense(w.as_array()), faces.as_ref(), cage_positions, rest_points, rest_cage)
            }
        }
    }

    /// The binding's arrays by name, to store (`np.savez(path, **b.to_arrays())`) and make again with
    /// `Binding.from_arrays`: `outside`, `report` (its JSON text, a 0-d str array), then `weights` (dense
    /// form), or `corners`, `coefficients`, `node_weights`, `node_positions` (and `node_face_weights`)
    /// through the grid; Green's `triangles`, `rest_cage` and, in dense form, `face_weights`. The arrays
    /// are the binding's own, not copies; weights interpolated from the grid are left out.
    fn to_arrays<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("outside", self.outside.bind(py))?;
        let text = py.import("json")?.getattr("dumps")?.call1((self.report.bind(py),))?;
        d.set_item("report", py.import("numpy")?.getattr("array")?.call1((text,))?)?;
        match &self.grid {
            Some(g) => {
                let g = g.get();
                d.set_item("corners", g.corners.bind(py))?;
                d.set_item("coefficients", g.coefficients.bind(py))?;
                d.set_item("node_weights", g.node_weights.bind(py))?;
                d.set_item("node_positions", g.node_positions.bind(py))?;
                if let Some(f) = &g.node_face_weights {
                    d.set_item("node_face_weights", f.bind(py))?;
                }
            }
            None => d.set_item("weights", self.weights(py)?)?,
        }
        if let Some(f) = &self.faces {
            let f = f.get();
            d.set_item("triangles", f.triangles.bind(py))?;
            d.set_item("rest_cage", f.rest_cage.bind(py))?;
            if f.grid.is_none() {
                d.set_item("face_weights", f.weights(py)?)?;
            }
        }
        Ok(d)
    }

    /// A binding from what `to_arrays` gave (a dict, or the `np.load` of an `np.savez` of it).
    #[staticmethod]
    fn from_arrays(py: Python<'_>, arrays: &Bound<'_, PyAny>) -> PyResult<Binding> {
        let get = |k: &str| -> PyResult<Option<Bound<'_, PyAny>>> {
            if arrays.contains(k)? {
                Ok(Some(arrays.get_item(k)?))
            } else {
                Ok(None)
            }
        };
        let need = |k: &'static str| -> PyResult<Bound<'_, PyAny>> {
            get(k)?.ok_or_else(|| to_py(Error::MissingArray { name: k }))
        };
        let grid = match get("corners")? {
            Some(corners) => {
                let faces = get("node_face_weights")?;
                let g = GridWeights::new(&corners, &need("coefficients")?, &need("node_weights")?, &need("node_positions")?, faces.as_ref())?;
                Some(Py::new(py, g)?)
            }
            None => None,
        };
        let faces = match get("triangles")? {
            Some(t) => {
                let rest = need("rest_cage")?;
                let terms = match (get("face_weights")?, &grid) {
                    (Some(w), _) => FaceTerms::new(&w, &t, &rest)?,
                    (None, Some(g)) if g.get().node_face_weights.is_some() => {
                        let tris = array_of::<u32, Ix2>(&t, "triangles", "(T, 3)")?.unbind();
                        FaceTerms::through(g.clone_ref(py), tris, array_of::<f64, Ix2>(&rest, "rest_cage", "(C, 3)")?.unbind())
                    }
                    _ => return Err(to_py(Error::MissingArray { name: "face_weights" })),
                };
                Some(Py::new(py, terms)?)
            }
            None => None,
        };
        let report = match get("report")? {
            Some(r) => {
                let text = r.call_method0("item")?;
                Some(py.import("json")?.getattr("loads")?.call1((text,))?)
            }
            None => None,
        };
        let weights = get("weights")?;
        Binding::new(py, weights.as_ref(), report.as_ref(), get("outside")?.as_ref(), grid, faces)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let make = py.get_type::<Binding>().getattr("from_arrays")?;
        Ok((make, (self.to_arrays(py)?,).into_pyobject(py)?))
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let form = match (&self.faces, &self.grid) {
            (Some(_), Some(_)) => "green, grid",
            (Some(_), None) => "green",
            (None, Some(_)) => "grid",
            (None, None) => "dense",
        };
        let n = self.outside.bind(py).shape()[0];
        let report = self.report.bind(py);
        let c = match report.get_item("cage_vertices") {
            Ok(v) => v.str()?.to_string(),
            Err(_) => "?".into(),
        };
        Ok(format!("Binding({n} points, {c} cage vertices, {form})"))
    }
}

/// One deformation through `rows` (and `faces`), shapes checked as `sc.deform` always did: one pose
/// (C, 3) -> (N, 3) or a stack (F, C, 3) -> (F, N, 3), the offset form with both rest arrays or neither.
fn deform_with<'py>(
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
