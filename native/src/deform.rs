//! Deform stage: p' = Σ_l w_l c'_l, i.e. P' = W C' with W (N x C) and C' (C x 3), for one pose or a stack
//! of poses (F x C x 3), parallel over row blocks / poses. The offset form p' = p + W (C' − C_rest) makes
//! the rest pose exact whatever the weights (what the Blender deformer evaluates).

use ndarray::{Array2, Array3, ArrayView2, ArrayView3, Axis, Zip};
use rayon::prelude::*;

fn check(w: &ArrayView2<f64>, cage_rows: usize, cols: usize) -> crate::Result<()> {
    if w.ncols() != cage_rows || cols != 3 {
        return Err(crate::Error::BadInput(format!(
            "weights have {} columns (cage vertices) but the cage pose has shape ({cage_rows}, {cols}); \
             pass the cage positions as an array of shape ({}, 3)",
            w.ncols(),
            w.ncols()
        )));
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
        return Err(crate::Error::BadInput(format!(
            "offset deform needs rest points ({}, 3) and a rest cage of the pose's shape {:?}; got {:?} and {:?}",
            w.nrows(),
            cage.dim(),
            rest_points.dim(),
            rest_cage.dim()
        )));
    }
    let delta = &cage - &rest_cage;
    let mut out = deform(w, delta.view())?;
    Zip::from(&mut out).and(&rest_points).for_each(|o, p| *o += p);
    Ok(out)
}
