//! A binding through the grid: per point the 8 corners of its grid cell and their trilinear coefficients,
//! and per grid node used, its C weights. The dense weights are their interpolation,
//! W(p) = Σ_k t_k(p) U(j_k), so they never need to exist: a deformation is p' = Σ_k t_k Y(j_k) with Y = U C' (nodes x 3), a pass
//! over the nodes and an 8-term gather per point, and the binding costs N x 8 + M x C numbers instead of
//! N x C (M nodes: about as many as the points on a 15k-vertex mesh at resolution 64, 15x fewer on a 240k
//! one).
//!
//! Exactness: where each node row satisfies Σ_l u_l = 1 and Σ_l u_l c_l = x_j (the node's position),
//! trilinear interpolation (which reproduces affine functions: Σ_k t_k = 1, Σ_k t_k x_jk = p) gives
//! Σ_l w_l = 1 and Σ_l w_l c_l = p at every point, and W is continuous across cells. Methods that polish
//! project each node row onto those identities at its node; the projection w − A⁺(A w − [x; 1]) is affine
//! in (w, x) with A fixed by the cage, so this gives the dense form's per-point polish, to round-off.
//!
//! Shapes: `corners` N x 8 (rows of `node_weights`), `coefficients` N x 8 (summing to 1, or all 0 for a
//! point left fixed), `node_weights` M x C row-major, `node_positions` M x 3.

use ndarray::{Array2, ArrayView2, Zip};
use rayon::prelude::*;

/// Σ_k t_k Y(j_k) for every point, of per-node rows Y (M x K) -> N x K: each row summed from zero, corner
/// by corner in the order the cell lists them (W itself when Y = U; a pose's points when Y = U C'). Every
/// corner must be a row of `values`.
pub fn interpolate(corners: ArrayView2<u32>, coefficients: ArrayView2<f64>, values: ArrayView2<f64>) -> Array2<f64> {
    let mut out = Array2::zeros((corners.nrows(), values.ncols()));
    Zip::from(out.rows_mut()).and(corners.rows()).and(coefficients.rows()).par_for_each(|mut row, js, ts| {
        for (&j, &t) in js.iter().zip(ts) {
            row.iter_mut().zip(values.row(j as usize)).for_each(|(w, &a)| *w += t * a);
        }
    });
    out
}

#[derive(Debug, Clone)]
pub struct GridForm {
    pub corners: Vec<[u32; 8]>,
    pub coefficients: Vec<[f64; 8]>,
    pub node_weights: Array2<f64>,
    pub node_positions: Vec<[f64; 3]>,
}

impl GridForm {
    pub fn points(&self) -> usize {
        self.corners.len()
    }

    /// The dense weights W (points x handles): each row the trilinear sum of its corners' rows.
    pub fn dense(&self) -> Array2<f64> {
        let n = self.points();
        let corners = ArrayView2::from_shape((n, 8), self.corners.as_flattened()).expect("N x 8");
        let coefficients = ArrayView2::from_shape((n, 8), self.coefficients.as_flattened()).expect("N x 8");
        interpolate(corners, coefficients, self.node_weights.view())
    }

    /// p' = Σ_k t_k (U C')_{j_k} for one pose of the cage (handles x 3); with `rest` (the rest points and
    /// the rest cage), the offset form p' = p + Σ_k t_k (U (C' − C))_{j_k}, exact at rest.
    pub fn deform(&self, cage: ArrayView2<f64>, rest: Option<(ArrayView2<f64>, ArrayView2<f64>)>) -> Array2<f64> {
        let moved = match rest {
            Some((_, rest_cage)) => &cage - &rest_cage,
            None => cage.to_owned(),
        };
        let y = self.node_weights.dot(&moved);
        let mut out = match rest {
            Some((points, _)) => points.to_owned(),
            None => Array2::zeros((self.points(), 3)),
        };
        out.axis_iter_mut(ndarray::Axis(0)).into_par_iter().zip(self.corners.par_iter().zip(&self.coefficients)).for_each(
            |(mut p, (js, ts))| {
                for (&j, &t) in js.iter().zip(ts) {
                    for a in 0..3 {
                        p[a] += t * y[(j as usize, a)];
                    }
                }
            },
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    /// Two points in one unit cell of a 2 x 2 x 2 node block; node j's weights put all of it on handle j
    /// mod 2, so W is computable by hand.
    fn two_points() -> GridForm {
        let corners = vec![[0, 1, 2, 3, 4, 5, 6, 7]; 2];
        let coefficients = vec![[0.125; 8], [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]];
        let node_weights = Array2::from_shape_fn((8, 2), |(j, l)| if j % 2 == l { 1.0 } else { 0.0 });
        let node_positions = (0..8).map(|j| [(j & 1) as f64, ((j >> 1) & 1) as f64, ((j >> 2) & 1) as f64]).collect();
        GridForm { corners, coefficients, node_weights, node_positions }
    }

    #[test]
    fn dense_is_the_interpolation_and_deform_agrees_with_it() {
        let g = two_points();
        let w = g.dense();
        assert_eq!(w, array![[0.5, 0.5], [1.0, 0.0]]);
        let cage = array![[0.0, 1.0, 2.0], [4.0, 5.0, 6.0]];
        assert_eq!(g.deform(cage.view(), None), w.dot(&cage));
        let rest_cage = array![[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]];
        let rest = array![[0.5, 0.5, 0.5], [0.0, 0.0, 0.0]];
        let offset = g.deform(cage.view(), Some((rest.view(), rest_cage.view())));
        assert_eq!(offset, &rest + &w.dot(&(&cage - &rest_cage)));
    }
}
