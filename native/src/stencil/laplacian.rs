//! The 7-point Laplacian on the voxel domain, (L u)(0) = 6 u0 − Σ_F u, with homogeneous Dirichlet values
//! outside (face neighbours that are not interior point to the zero row). Harmonic coordinates solve with
//! it, and the multigrid that preconditions both schemes is built on it (S ≈ L²/2 for the biharmonic one).
//!
//! Input: the domain's face neighbours (n x 6) and a block vector x (n + 1 rows). Output: y = L x. With
//! it, [`rhs`]: harmonic coordinates' right-hand side from the boundary data on the exterior layer.

use super::domain::{EXT, FACES, NONE};
use super::{zeros, Domain, Row, LANES};
use crate::boundary::BoundaryData;

/// Weight of the node itself.
pub const CENTER: f64 = 6.0;
/// Weight of each of the 6 face neighbours.
pub const FACE: f64 = -1.0;

/// The row of L at node i as (column, value) pairs, neighbours outside the n interior nodes dropped.
pub fn row(i: usize, faces: &[u32; 6], n: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
    std::iter::once((i, CENTER)).chain(faces.iter().filter(move |&&j| (j as usize) < n).map(|&j| (j as usize, FACE)))
}

/// y = L x over the interior rows (y's sentinel row is zeroed).
pub fn apply(faces: &[[u32; 6]], x: &[Row], y: &mut [Row]) {
    let n = faces.len();
    for i in 0..n {
        let nb = &faces[i];
        for l in 0..LANES {
            y[i][l] = CENTER * x[i][l]
                + FACE
                    * (x[nb[0] as usize][l] + x[nb[1] as usize][l] + x[nb[2] as usize][l]
                        + x[nb[3] as usize][l] + x[nb[4] as usize][l] + x[nb[5] as usize][l]);
        }
    }
    y[n] = [0.0; LANES];
}

/// Right-hand side of harmonic coordinates for handles h0..h0+LANES: per handle, 6 φ0 − Σ_F φ = 0 at the
/// interior nodes with φ = the boundary data's value on the exterior layer, so b = Σ over exterior face
/// neighbours of φ (Joshi et al. 2007; with clamped data this is what Blender's Mesh Deform solves).
pub fn rhs(dom: &Domain, bd: &BoundaryData, h0: usize) -> Vec<Row> {
    let mut b = zeros(dom.n());
    let lanes = LANES.min(bd.handles.saturating_sub(h0));
    for (i, &bx) in dom.interior.iter().enumerate() {
        for d in FACES.iter() {
            let c = dom.code_at(bx as usize, *d);
            if c != NONE && c & EXT != 0 {
                let e = (c & !EXT) as usize;
                for l in 0..lanes {
                    b[i][l] += bd.phi(e, h0 + l);
                }
            }
        }
    }
    b
}
