//! The binding Python holds as it is: [`Binding`] (dense or through the grid, with Green coordinates'
//! face terms, its report and outside flags), what a bind returns and `deform` and the fits take. Its
//! arrays are NumPy arrays it holds (the core's buffers handed over without a copy, or the caller's own when
//! they are C-contiguous of the right type already); the getters return those very arrays. A binding is
//! stored as its arrays ([`Binding::to_arrays`], `np.savez`) and made again from them
//! ([`Binding::from_arrays`]); pickle goes the same way. Its parts are `terms.rs`'s classes.

use super::terms::{deform_with, shape_err, F64s, FaceTerms, GridWeights};
use super::{array_of, to_dict, to_py};
use crate::deform::{Faces, Rows};
use crate::Error;
use ndarray::{Ix1, Ix2};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple};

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

