//! Deform stage: p' = Σ_l w_l c'_l, i.e. P' = W C' with W (N x C) and C' (C x 3), for one pose or a stack
//! of poses (F x C x 3), parallel over row blocks / poses. The offset form p' = p + W (C' − C_rest) makes
//! the rest pose exact whatever the weights (what the Blender deformer evaluates).

use ndarray::{Array2, Array3, ArrayView2, ArrayView3, Axis, Zip};
use crate::error::Mismatch;
use rayon::prelude::*;

fn check(w: &ArrayView2<f64>, cage_rows: usize, cols: usize) -> crate::Result<()> {
    if w.ncols() != cage_rows || cols != 3 {
        return Err(crate::Error::Mismatch(Mismatch::PoseColumns { columns: w.ncols(), pose: (cage_rows, cols) }));
    }
    Ok(())
}

/// P' = W C' for one pose.
///
/// ```
/// use ndarray::array;
/// let w = array![[0.5, 0.5], [1.0, 0.0]];
/// let c = array![[0.0, 0.0, 0.0], [2.0, 4.0, 6.0]];
/// let p = stokes_cage::deform(w.view(), c.view()).unwrap();
/// assert_eq!(p, array![[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]]);
/// ```
pub fn deform(w: ArrayView2<f64>, cage: ArrayView2<f64>) -> crate::Result<Array2<f64>> {
    check(&w, cage.nrows(), cage.ncols())?;
    let mut out = Array2::<f64>::zeros((w.nrows(), 3));
    let rows = 2048;
    out.axis_chunks_iter_mut(Axis(0), rows)
        .into_par_iter()
        .zip(w.axis_chunks_iter(Axis(0), rows).into_par_iter())
        .for_each(|(mut o, wc)| o.assign(&wc.dot(&cage)));
    Ok(out)
}

/// P'_f = W C'_f for a stack of poses (F x C x 3) -> (F x N x 3).
pub fn deform_stack(w: ArrayView2<f64>, poses: ArrayView3<f64>) -> crate::Result<Array3<f64>> {
    let (_, c, d) = poses.dim();
    check(&w, c, d)?;
    let mut out = Array3::<f64>::zeros((poses.len_of(Axis(0)), w.nrows(), 3));
    out.axis_iter_mut(Axis(0))
        .into_par_iter()
        .zip(poses.axis_iter(Axis(0)).into_par_iter())
        .for_each(|(mut o, p)| o.assign(&w.dot(&p)));
    Ok(out)
}

/// Offset form: P' = P_rest + W (C' − C_rest).
pub fn deform_offset(
    w: ArrayView2<f64>,
    rest_points: ArrayView2<f64>,
    rest_cage: ArrayView2<f64>,
    cage: ArrayView2<f64>,
) -> crate::Result<Array2<f64>> {
    check(&w, cage.nrows(), cage.ncols())?;
    if rest_cage.dim() != cage.dim() || rest_points.dim() != (w.nrows(), 3) {
        return Err(crate::Error::Mismatch(Mismatch::OffsetRest {
            points: w.nrows(),
            pose: cage.dim(),
            rest_points: rest_points.dim(),
            rest_cage: rest_cage.dim(),
        }));
    }
    let delta = &cage - &rest_cage;
    let mut out = deform(w, delta.view())?;
    Zip::from(&mut out).and(&rest_points).for_each(|o, p| *o += p);
    Ok(out)
}

/// A binding's rows as views, for [`deform_binding`]: the dense weights W (N x C), or the grid's cells
/// (corners and coefficients, N x 8) and node rows U (M x C).
#[cfg_attr(not(feature = "python"), allow(dead_code))] // the Python module's: Binding.deform
pub enum Rows<'a> {
    Dense(ArrayView2<'a, f64>),
    Grid { corners: ArrayView2<'a, u32>, coefficients: ArrayView2<'a, f64>, nodes: ArrayView2<'a, f64> },
}

/// Green coordinates' face terms as views: ψ (rows as the binding's: its points, or through the grid its
/// nodes; x T), the triangles (T x 3) and the rest cage (C x 3) each triangle's stretch is measured against.
#[cfg_attr(not(feature = "python"), allow(dead_code))] // the Python module's: Binding.deform
pub struct Faces<'a> {
    pub weights: ArrayView2<'a, f64>,
    pub triangles: ArrayView2<'a, u32>,
    pub rest_cage: ArrayView2<'a, f64>,
}

#[cfg_attr(not(feature = "python"), allow(dead_code))] // the Python module's: Binding.deform
impl Rows<'_> {
    fn handles(&self) -> usize {
        match self {
            Rows::Dense(w) => w.ncols(),
            Rows::Grid { nodes, .. } => nodes.ncols(),
        }
    }

    fn points(&self) -> usize {
        match self {
            Rows::Dense(w) => w.nrows(),
            Rows::Grid { corners, .. } => corners.nrows(),
        }
    }
}

/// s_j n'_j (T x 3) of one pose (C x 3): [`face_vectors`](crate::kernels::green::face_vectors) on views.
#[cfg_attr(not(feature = "python"), allow(dead_code))] // the Python module's: Binding.deform
pub fn pose_face_vectors(faces: &Faces, pose: ArrayView2<f64>) -> Array2<f64> {
    let to = |a: ArrayView2<f64>| a.rows().into_iter().map(|r| glam::DVec3::new(r[0], r[1], r[2])).collect::<Vec<_>>();
    let tris: Vec<[u32; 3]> = faces.triangles.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    let f = crate::kernels::green::face_vectors(&to(faces.rest_cage), &to(pose), &tris);
    Array2::from_shape_fn((f.len(), 3), |(j, a)| f[j][a])
}

/// p' for every pose of a stack (F x C x 3) -> F x N x 3, through whatever a binding holds: the dense
/// weights (P' = W C'), or the grid (Y = U C' per node, then 8 per point; W is never formed), plus Green's
/// face terms Ψ F(C') (F the triangles' stretched normals). With `rest` (the rest points, the rest cage),
/// the offset form p + W (C' − C) (+ Ψ (F(C') − F(C))), exact at rest.
#[cfg_attr(not(feature = "python"), allow(dead_code))] // the Python module's: Binding.deform
pub fn deform_binding(
    rows: &Rows,
    faces: Option<&Faces>,
    poses: ArrayView3<f64>,
    rest: Option<(ArrayView2<f64>, ArrayView2<f64>)>,
) -> crate::Result<Array3<f64>> {
    let (c, n) = (rows.handles(), rows.points());
    let with_c = || format!("(C, 3) or (F, C, 3) with C = {c}");
    if poses.dim().1 != c || poses.dim().2 != 3 {
        return Err(crate::Error::Shape { what: "cage_positions", expected: with_c(), got: shape_text(&poses.shape()[1..]) });
    }
    if let Some((points, rest_cage)) = rest {
        if points.dim() != (n, 3) {
            return Err(crate::Error::Shape { what: "rest_points", expected: format!("({n}, 3)"), got: shape_text(points.shape()) });
        }
        if rest_cage.dim() != (c, 3) {
            return Err(crate::Error::Shape { what: "rest_cage", expected: format!("({c}, 3)"), got: shape_text(rest_cage.shape()) });
        }
    }
    if let Some(f) = faces {
        let t = f.triangles.nrows();
        if f.rest_cage.dim() != (c, 3) || f.triangles.ncols() != 3 || f.triangles.iter().any(|&i| i as usize >= c) {
            return Err(crate::Error::Shape { what: "the face terms' triangles and rest cage", expected: format!("(T, 3) indexing ({c}, 3)"), got: shape_text(f.rest_cage.shape()) });
        }
        if f.weights.ncols() != t {
            return Err(crate::Error::Shape { what: "the face weights", expected: format!("(rows, {t})"), got: shape_text(f.weights.shape()) });
        }
    }
    let rest_faces = match (faces, rest) {
        (Some(f), Some((_, rest_cage))) => Some(pose_face_vectors(f, rest_cage)),
        _ => None,
    };
    let mut out = Array3::zeros((poses.dim().0, n, 3));
    for (mut o, pose) in out.axis_iter_mut(Axis(0)).zip(poses.axis_iter(Axis(0))) {
        let moved = match rest {
            Some((_, rest_cage)) => &pose - &rest_cage,
            None => pose.to_owned(),
        };
        let face_terms = faces.map(|f| {
            let v = pose_face_vectors(f, pose);
            let v = match &rest_faces {
                Some(r) => v - r,
                None => v,
            };
            (f, v)
        });
        // The values the rows combine: the pose's own at the points (dense), or at the grid's nodes.
        let at_rows = |w: ArrayView2<f64>| -> crate::Result<Array2<f64>> {
            let mut y = deform(w, moved.view())?;
            if let Some((f, v)) = &face_terms {
                y += &f.weights.dot(v);
            }
            Ok(y)
        };
        let p = match rows {
            Rows::Dense(w) => at_rows(*w)?,
            Rows::Grid { corners, coefficients, nodes } => {
                crate::grid_form::interpolate(*corners, *coefficients, at_rows(*nodes)?.view())
            }
        };
        o.assign(&p);
        if let Some((points, _)) = rest {
            o += &points;
        }
    }
    Ok(out)
}

/// A shape as Python writes it: `(3,)`, `(5, 2)`.
#[cfg_attr(not(feature = "python"), allow(dead_code))] // the Python module's: Binding.deform
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}
