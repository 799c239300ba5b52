//! Harmonic coordinates (Joshi et al. 2007) on the same voxel grid: per handle, the 7-point Laplacian
//! 6 φ0 − Σ_F φ = 0 at interior nodes, with φ = hat at the closest cage point on the exterior layer.
//! This is what Blender's Mesh Deform computes; it is the fair baseline, solved here by multigrid-
//! preconditioned CG (the V-cycle is built for exactly this operator).

use crate::boundary::BoundaryData;
use crate::stencil::domain::{EXT, FACES, NONE};
use crate::stencil::{zeros, Domain, Row, LANES};

/// Right-hand side of the Laplace system for handles h0..h0+LANES.
pub fn laplace_rhs(dom: &Domain, bd: &BoundaryData, h0: usize) -> Vec<Row> {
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
