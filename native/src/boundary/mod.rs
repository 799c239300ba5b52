//! Boundary stage: per-handle data on the exterior layer of the grid.
//!
//! The compact scheme reads φ at exterior face and edge neighbours and the full gradient at exterior face
//! neighbours. On the cage, φ_l is the hat ("fall-off") function of cage vertex l. Off the cage:
//! - `Mvc` (default): φ and ∇φ of mean value coordinates at the node (the exact gradient, see
//!   `kernels/mvc_gradient.rs`; central differences only where the closed form has no derivative). MVC restricted to the cage are the hats, and since the data
//!   reproduce constants and linear functions exactly, the solved weights are partitions of unity and
//!   exactly linearly precise.
//! - `Clamped`: φ = hat at the closest cage point, ∇φ = 0 (the paper's no-slip reading). Partition of unity
//!   holds, linear precision does not.
//!
//! Gradients are stored scaled as g = h∇φ, the unknown the symmetric form of the scheme uses.

pub mod hat;

use crate::kernels::mvc::mvc_into;
use crate::kernels::mvc_gradient::{mvc_gradient_into, GradientScratch};
use crate::base::BoundaryKind;
use crate::base::Cage;
use crate::voxel::Grid;
use glam::DVec3;
use rayon::prelude::*;

/// Central-difference step of the slopes, over the grid step: small against h so the slope is the node's
/// own, large against round-off.
const SLOPE_STEP: f64 = 1e-3;

/// φ and g = h∇φ for every handle at a list of nodes: phi[node * H + l], grad[(node * 3 + a) * H + l].
#[derive(Debug, Clone)]
pub struct BoundaryData {
    pub handles: usize,
    pub phi: Vec<f64>,
    pub grad: Vec<f64>,
}

impl BoundaryData {
    #[inline]
    pub fn phi(&self, node: usize, l: usize) -> f64 {
        self.phi[node * self.handles + l]
    }
    #[inline]
    pub fn grad(&self, node: usize, a: usize, l: usize) -> f64 {
        self.grad[(node * 3 + a) * self.handles + l]
    }
}

/// Values φ_l(x) of the boundary function for all handles (no gradient): MVC or closest-point hat.
pub fn values_into(kind: BoundaryKind, cage: &Cage, x: DVec3, out: &mut [f64], scratch: &mut [(f64, DVec3)]) {
    match kind {
        BoundaryKind::Mvc | BoundaryKind::Free => mvc_into(cage, x, out, scratch),
        BoundaryKind::Clamped => hat::closest_hat_into(cage, x, out),
    }
}

/// Values of every handle's boundary function (no gradient) at grid nodes given by grid coordinates,
/// which may lie outside the grid's box: the corners that points near or outside the cage sample but
/// that are neither interior nor on the exterior layer. Node-major (nodes x handles).
pub fn values_at(kind: BoundaryKind, cage: &Cage, grid: &Grid, nodes: &[[i64; 3]]) -> Vec<f64> {
    let h = cage.vertices.len();
    let mut out = vec![0.0; nodes.len() * h];
    out.par_chunks_mut(h.max(1)).zip(nodes.par_iter()).for_each_init(
        || vec![(0.0, DVec3::ZERO); h],
        |s, (row, q)| values_into(kind, cage, grid.position(q[0], q[1], q[2]), row, s),
    );
    out
}

/// Boundary data at grid nodes given by box index; gradients only where `needs_gradient` says so (the
/// others keep zero, which the scheme never reads). `tick` is called per chunk and returns false to cancel.
pub fn data_at_nodes(
    kind: BoundaryKind,
    cage: &Cage,
    grid: &Grid,
    nodes: &[u32],
    needs_gradient: &[bool],
    tick: &(dyn Fn(usize) -> bool + Sync),
) -> crate::Result<BoundaryData> {
    let hcount = cage.vertices.len();
    let mut phi = vec![0.0; nodes.len() * hcount];
    let mut grad = vec![0.0; nodes.len() * 3 * hcount];
    let delta = SLOPE_STEP * grid.h;
    const CHUNK: usize = 64;
    let ok = phi
        .par_chunks_mut(CHUNK * hcount)
        .zip(grad.par_chunks_mut(CHUNK * 3 * hcount))
        .zip(nodes.par_chunks(CHUNK).zip(needs_gradient.par_chunks(CHUNK)))
        .map_init(
            || (vec![(0.0, DVec3::ZERO); hcount], vec![0.0; hcount], vec![0.0; hcount], vec![0.0; 3 * hcount], GradientScratch::default()),
            |(s, wp, wm, gq, sd), ((pc, gc), (nc, ng))| {
                if !tick(nc.len()) {
                    return false;
                }
                for (q, &b) in nc.iter().enumerate() {
                    let [i, j, k] = grid.coords(b as usize);
                    let x = grid.position(i as i64, j as i64, k as i64);
                    let values = &mut pc[q * hcount..(q + 1) * hcount];
                    let g = &mut gc[q * 3 * hcount..(q + 1) * 3 * hcount];
                    // Exact slopes where the closed form has them (off the surface and the face planes),
                    // differences where it has not (there they never straddle a kink).
                    if kind == BoundaryKind::Mvc && ng[q] && mvc_gradient_into(cage, x, grid.h, values, gq, sd) {
                        for a in 0..3 {
                            g[a * hcount..(a + 1) * hcount].copy_from_slice(&gq[a * hcount..(a + 1) * hcount]);
                        }
                        continue;
                    }
                    values_into(kind, cage, x, values, s);
                    if kind == BoundaryKind::Mvc && ng[q] {
                        for a in 0..3 {
                            let mut e = DVec3::ZERO;
                            e[a] = delta;
                            mvc_into(cage, x + e, wp, s);
                            mvc_into(cage, x - e, wm, s);
                            for l in 0..hcount {
                                g[a * hcount + l] = grid.h * (wp[l] - wm[l]) / (2.0 * delta);
                            }
                        }
                    }
                }
                true
            },
        )
        .all(|x| x);
    if !ok {
        return Err(crate::Error::Cancelled);
    }
    Ok(BoundaryData { handles: hcount, phi, grad })
}
