//! Geometric multigrid for the 7-point Laplacian on the voxel mask (homogeneous Dirichlet outside).
//!
//! Level 0 is the interior of the domain with the 7-point operator 6u − Σ_F u. A coarse node (I,J,K)
//! sits at fine node (2I,2J,2K) and is active when any fine node it prolongs to is active. Prolongation
//! P is trilinear onto active fine nodes, restriction is its exact transpose, and coarse operators are
//! Galerkin products A_c = Pᵀ A P (27-point stencils): unlike rediscretised ones they stay consistent
//! with the fine operator next to the irregular boundary, where the biharmonic preconditioner is most
//! sensitive. Smoothing: red-black Gauss-Seidel on the 7-point level, lexicographic Gauss-Seidel on the
//! 27-point levels, forward before the coarse correction and backward after, symmetric sweeps on the
//! coarsest level. The V-cycle is thus a fixed symmetric positive definite operator, as CG requires.

use crate::stencil::domain::Domain;
use crate::stencil::laplacian;
use crate::stencil::{zeros32, Row, Row32, LANES};
use multiversion::multiversion;
use rayon::prelude::*;

mod cycle;
#[cfg(test)]
mod tests;

use cycle::*;

/// Stop coarsening once a level has at most this many active nodes: a few symmetric Gauss-Seidel sweeps
/// solve it well enough, and a further level costs more in bookkeeping than it saves.
const COARSEST_NODES: usize = 64;
/// Stop when every axis has at most this many nodes (nothing left to halve).
const COARSEST_AXIS: usize = 3;
/// At most this many levels (a 256³ grid needs 8).
const MAX_LEVELS: usize = 12;
/// Coarsening must shrink a level to at most 9/10 of its nodes: on very thin domains every coarse node
/// stays active and another level would only repeat the last one.
const MIN_SHRINK: (usize, usize) = (9, 10);
/// Gauss-Seidel sweeps before and after the coarse correction on the finest level and on the Galerkin
/// levels, and symmetric sweep pairs on the coarsest level: measured on the armadillo, more sweeps cost
/// more than the CG iterations they save, and a second sweep on the 27-point levels saves none.
const PRE_SWEEPS: usize = 2;
const POST_SWEEPS: usize = 2;
const GALERKIN_SWEEPS: usize = 1;
const COARSE_SWEEPS: usize = 4;
/// Ranges of fine rows whose Galerkin sums are formed in parallel (and then added in order): fixed, so the
/// coarse operators are the same on any number of threads.
const GALERKIN_CHUNKS: usize = 4;

/// The V-cycle runs in single precision: it is only a preconditioner inside a double-precision CG
/// (flexible, so the rounding of the preconditioner cannot stall it), and half the bytes per lane make
/// every sweep cheaper. Operators are assembled in f64 and stored in f32.
type P = f32;
type PRow = Row32;

enum Op {
    /// d_i u_i − Σ_F u with face neighbours (sentinel n). Numbered red nodes first (0..red), then black
    /// (see [`Hierarchy::order`]). Each colour keeps the domain's order, so a z plane's nodes of a colour
    /// are one range: plane p's red nodes are `planes[p][0]..planes[p + 1][0]`, its black ones
    /// `planes[p][1]..planes[p + 1][1]` (the last entry is [red, n]).
    Seven { nbr: Vec<[u32; 6]>, red: usize, diag: Vec<P>, inv_diag: Vec<P>, planes: Vec<[u32; 2]> },
    /// General stencil over the 27 offsets (dx,dy,dz) ∈ {-1,0,1}³: off-diagonal weights (index 13, the
    /// node itself, holds 0) and the diagonal apart, so the smoother's loop runs all 27 without a branch.
    Full { nbr: Vec<[u32; 27]>, off: Vec<[P; 27]>, diag: Vec<P>, inv_diag: Vec<P> },
}

pub struct Level {
    n: usize,
    op: Op,
    /// Prolongation from level+1 into this level: up to 8 parents per active node (sentinel-padded), and
    /// their number, 2^k for a node with k odd coordinates. Every parent weighs 1/2^k (trilinear: 1/2 per
    /// odd axis), so the weight is [`parent_weight`] of the count and not stored (32 bytes per node less
    /// to read in every restriction and prolongation).
    parents: Vec<[u32; 8]>,
    counts: Vec<u8>,
}

pub struct Hierarchy {
    pub levels: Vec<Level>,
    pub pre: usize,
    pub post: usize,
    /// Sweeps before and after the coarse correction on the 27-point levels.
    pub galerkin_sweeps: usize,
    pub coarse_sweeps: usize,
    /// The finest level numbers its nodes red first, then black, each colour in the domain's order:
    /// `order[k]` is the domain node at position k. A half sweep then streams its own colour's rows and
    /// reads the other colour's as a second stream, where with the domain's numbering both half sweeps
    /// read every cache line of u, f and the neighbour table (the colours interleave). Red-black
    /// Gauss-Seidel updates a colour's nodes independently of each other, so the result is bitwise the same.
    order: Vec<u32>,
    /// Scale applied between the two V-cycles of [`Hierarchy::vcycle_twice`] (one entry per finest node,
    /// plus the sentinel); empty for none.
    between: Vec<P>,
}

/// Per-thread scratch, one set of vectors per level.
pub struct Workspace {
    u: Vec<Vec<PRow>>,
    f: Vec<Vec<PRow>>,
    r: Vec<Vec<PRow>>,
}

#[inline]
fn off27(d: [i64; 3]) -> usize {
    ((d[0] + 1) + 3 * (d[1] + 1) + 9 * (d[2] + 1)) as usize
}

impl Hierarchy {
    /// The hierarchy of the 7-point Laplacian itself (harmonic coordinates solve with it).
    pub fn new(dom: &Domain) -> Hierarchy {
        Self::with_diagonal(dom, &vec![laplacian::CENTER; dom.n()])
    }

    /// The hierarchy of L + diag(d − 6): the 7-point Laplacian with the diagonal `diag` (one entry per
    /// interior node, each at least 6 so the operator stays SPD). The biharmonic preconditioner stiffens
    /// the rows next to the cage this way (see `solve::schur`).
    pub fn with_diagonal(dom: &Domain, diag: &[f64]) -> Hierarchy {
        assert_eq!(diag.len(), dom.n());
        let mut coords: Vec<[usize; 3]> = dom.interior.iter().map(|&b| dom.grid.coords(b as usize)).collect();
        let mut dims = dom.grid.dims;
        let mut levels = vec![Level {
            n: dom.n(),
            op: Op::Seven {
                nbr: dom.faces.clone(),
                red: 0,
                diag: diag.iter().map(|&d| d as P).collect(),
                inv_diag: diag.iter().map(|&d| (1.0 / d) as P).collect(),
                planes: Vec::new(),
            },
            parents: Vec::new(),
            counts: Vec::new(),
        }];
        loop {
            let fine_n = coords.len();
            if fine_n <= COARSEST_NODES || dims.iter().all(|&d| d <= COARSEST_AXIS) || levels.len() >= MAX_LEVELS {
                break;
            }
            let cd = dims.map(|d| d / 2 + 1);
            let cidx = |c: [usize; 3]| c[0] + cd[0] * (c[1] + cd[1] * c[2]);
            let mut map = vec![u32::MAX; cd[0] * cd[1] * cd[2]];
            for c in &coords {
                let (pcs, k) = parent_coords(*c);
                for pc in &pcs[..k] {
                    map[cidx(*pc)] = 0;
                }
            }
            let mut ccoords = Vec::new();
            for k in 0..cd[2] {
                for j in 0..cd[1] {
                    for i in 0..cd[0] {
                        let b = cidx([i, j, k]);
                        if map[b] == 0 {
                            map[b] = ccoords.len() as u32;
                            ccoords.push([i, j, k]);
                        }
                    }
                }
            }
            let nc = ccoords.len();
            if nc * MIN_SHRINK.1 > fine_n * MIN_SHRINK.0 {
                break;
            }
            let fine = levels.last_mut().unwrap();
            for c in &coords {
                let mut p = [nc as u32; 8];
                let (pcs, k) = parent_coords(*c);
                for (q, pc) in pcs[..k].iter().enumerate() {
                    p[q] = map[cidx(*pc)];
                }
                fine.parents.push(p);
                fine.counts.push(k as u8);
            }
            // Galerkin product A_c = Pᵀ A P, accumulated row by row of the fine operator: fixed ranges of
            // rows on the threads, their sums added in range order, so the operator does not depend on
            // the number of threads.
            let fine = &*fine;
            let chunk = fine.n.div_ceil(GALERKIN_CHUNKS).max(1);
            let partials: Vec<Vec<[f64; 27]>> = (0..GALERKIN_CHUNKS)
                .into_par_iter()
                .map(|c| {
                    let mut val = vec![[0.0f64; 27]; nc];
                    for i in (c * chunk).min(fine.n)..((c + 1) * chunk).min(fine.n) {
                        galerkin_row(fine, &ccoords, i, &mut val);
                    }
                    val
                })
                .collect();
            let mut partials = partials.into_iter();
            let mut val = partials.next().expect("at least one range");
            for part in partials {
                for (v, p) in val.iter_mut().zip(&part) {
                    for q in 0..27 {
                        v[q] += p[q];
                    }
                }
            }
            let nbr: Vec<[u32; 27]> = ccoords
                .iter()
                .map(|c| {
                    std::array::from_fn(|q| {
                        let d = [(q % 3) as i64 - 1, ((q / 3) % 3) as i64 - 1, (q / 9) as i64 - 1];
                        let p = [0, 1, 2].map(|x| c[x] as i64 + d[x]);
                        if (0..3).any(|x| p[x] < 0 || p[x] >= cd[x] as i64) {
                            return nc as u32;
                        }
                        let id = map[cidx([p[0] as usize, p[1] as usize, p[2] as usize])];
                        if id == u32::MAX { nc as u32 } else { id }
                    })
                })
                .collect();
            let diag: Vec<P> = val.iter().map(|v| v[13] as P).collect();
            let inv_diag = diag.iter().map(|&d| 1.0 / d).collect();
            let off = val.into_iter().map(|v| std::array::from_fn(|q| if q == 13 { 0.0 } else { v[q] as P })).collect();
            let op = Op::Full { nbr, off, diag, inv_diag };
            levels.push(Level { n: nc, op, parents: Vec::new(), counts: Vec::new() });
            coords = ccoords;
            dims = cd;
        }
        let order = colour_order(&mut levels[0], &dom.interior.iter().map(|&b| dom.grid.coords(b as usize)).collect::<Vec<_>>(), &dom.planes);
        Hierarchy { levels, pre: PRE_SWEEPS, post: POST_SWEEPS, galerkin_sweeps: GALERKIN_SWEEPS, coarse_sweeps: COARSE_SWEEPS, order, between: Vec::new() }
    }

    /// Scale each finest node's value by `w[i]` between the two V-cycles of [`Hierarchy::vcycle_twice`],
    /// which then applies L⁻¹ diag(w) L⁻¹.
    pub fn with_scale_between(mut self, w: &[f64]) -> Hierarchy {
        assert_eq!(w.len(), self.levels[0].n);
        self.between = self.order.iter().map(|&i| w[i as usize] as P).chain(std::iter::once(0.0)).collect();
        self
    }

    /// Active nodes per level, finest first.
    pub fn level_sizes(&self) -> Vec<usize> {
        self.levels.iter().map(|l| l.n).collect()
    }

    pub fn workspace(&self) -> Workspace {
        Workspace {
            u: self.levels.iter().map(|l| zeros32(l.n)).collect(),
            f: self.levels.iter().map(|l| zeros32(l.n)).collect(),
            // The 7-point level restricts its residual as it computes it (see `cycle`).
            r: self.levels.iter().map(|l| if matches!(l.op, Op::Seven { .. }) { Vec::new() } else { zeros32(l.n) }).collect(),
        }
    }

    /// z ≈ L⁻¹ r by one V-cycle (z is overwritten), in double or single precision.
    pub fn vcycle<T: From<f32> + Copy>(&self, r: &[Row], z: &mut [[T; LANES]], ws: &mut Workspace) {
        self.vcycles(1, r, z, ws);
    }

    /// z ≈ L⁻¹ W L⁻¹ r by two V-cycles, the second on the first's result in single precision, W the
    /// scale of [`Hierarchy::with_scale_between`] (the identity without one): without it, the same z as
    /// two calls of [`Hierarchy::vcycle`] (f32 → f64 → f32 is exact), minus the round trip through a
    /// double-precision vector between them.
    pub fn vcycle_twice<T: From<f32> + Copy>(&self, r: &[Row], z: &mut [[T; LANES]], ws: &mut Workspace) {
        self.vcycles(2, r, z, ws);
    }

    /// `times` V-cycles in a row, each on the last one's result, in single precision between r and z.
    fn vcycles<T: From<f32> + Copy>(&self, times: usize, r: &[Row], z: &mut [[T; LANES]], ws: &mut Workspace) {
        if self.levels.len() == 1 {
            // No coarse level, so no pipeline to fold the conversions into (a grid of a few dozen nodes).
            self.vcycles_unfused(times, r, z, ws);
            return;
        }
        for k in 0..times {
            let load = if k == 0 { Load::Gather(r) } else { Load::Between };
            finest_cycle(self, ws, load, (k + 1 == times).then_some(&mut *z));
        }
        z[self.levels[0].n] = [T::from(0.0); LANES];
    }

    /// [`Hierarchy::vcycles`] with its conversions as passes of their own: the form the fused one must
    /// equal bitwise (tests), and the one a single-level hierarchy runs.
    fn vcycles_unfused<T: From<f32> + Copy>(&self, times: usize, r: &[Row], z: &mut [[T; LANES]], ws: &mut Workspace) {
        for (f, &i) in ws.f[0].iter_mut().zip(&self.order) {
            *f = r[i as usize].map(|v| v as P);
        }
        for k in 0..times {
            if k > 0 {
                for (i, f) in ws.f[0].iter_mut().enumerate() {
                    *f = scaled_between(self, &ws.u[0], i);
                }
            }
            if self.levels.len() == 1 {
                cycle(self, 0, ws);
            } else {
                finest_cycle(self, ws, Load::Given, None::<&mut [Row32]>);
            }
        }
        for (u, &i) in ws.u[0].iter().zip(&self.order) {
            z[i as usize] = u.map(T::from);
        }
        z[self.levels[0].n] = [T::from(0.0); LANES];
    }
}

/// Where the finest level's right-hand side f comes from. Its conversion is the first stage of the
/// V-cycle's first pipeline, so it reads its source while the planes it fills are still in cache for
/// the sweeps that follow, instead of in a pass over memory of its own.
#[derive(Clone, Copy)]
enum Load<'a> {
    /// f already holds it.
    Given,
    /// f = r, the double-precision input in the domain's order, rounded and put in the colour order.
    Gather(&'a [Row]),
    /// f = W u: the last V-cycle's result, scaled by [`Hierarchy::between`].
    Between,
}

/// Fine row i's share of A_c = Pᵀ A P: Σ over i's parents I and the parents J of its stencil's nodes j
/// of w_iI a_ij w_jJ, into coarse row I at the offset of J. The coarse operators are assembled from the
/// stored (f32) fine ones, so every level is the exact Galerkin product of the operator the level above
/// smooths with.
fn galerkin_row(fine: &Level, ccoords: &[[usize; 3]], i: usize, val: &mut [[f64; 27]]) {
    let mut row = [(0usize, 0.0f64); 27];
    let mut len = 0;
    let mut push = |j: usize, a: f64| {
        row[len] = (j, a);
        len += 1;
    };
    match &fine.op {
        Op::Seven { nbr, diag, .. } => {
            for (j, a) in laplacian::row(i, &nbr[i], fine.n) {
                push(j, if j == i { diag[i] as f64 } else { a });
            }
        }
        Op::Full { nbr, off, diag, .. } => {
            push(i, diag[i] as f64);
            for q in (0..27).filter(|&q| (nbr[i][q] as usize) < fine.n && off[i][q] != 0.0) {
                push(nbr[i][q] as usize, off[i][q] as f64);
            }
        }
    }
    let wi = parent_weight(fine.counts[i]) as f64;
    for &pi in &fine.parents[i][..fine.counts[i] as usize] {
        let ci = ccoords[pi as usize];
        for &(j, a) in &row[..len] {
            let wj = parent_weight(fine.counts[j]) as f64;
            for &pj in &fine.parents[j][..fine.counts[j] as usize] {
                let cj = ccoords[pj as usize];
                let d = [0, 1, 2].map(|x| cj[x] as i64 - ci[x] as i64);
                val[pi as usize][off27(d)] += wi * a * wj;
            }
        }
    }
}

/// Renumbers the finest level red first, then black (see [`Hierarchy::order`]); returns the order.
fn colour_order(lev: &mut Level, coords: &[[usize; 3]], dom_planes: &[u32]) -> Vec<u32> {
    let n = lev.n;
    let is_red = |i: usize| (coords[i][0] + coords[i][1] + coords[i][2]) % 2 == 0;
    let order: Vec<u32> = (0..n).filter(|&i| is_red(i)).chain((0..n).filter(|&i| !is_red(i))).map(|i| i as u32).collect();
    let mut rank = vec![n as u32; n + 1];
    for (k, &i) in order.iter().enumerate() {
        rank[i as usize] = k as u32;
    }
    let Op::Seven { nbr, red, diag, inv_diag, planes } = &mut lev.op else { unreachable!("the finest level is 7-point") };
    *nbr = order.iter().map(|&i| nbr[i as usize].map(|j| rank[j as usize])).collect();
    *diag = order.iter().map(|&i| diag[i as usize]).collect();
    *inv_diag = order.iter().map(|&i| inv_diag[i as usize]).collect();
    *red = (0..n).filter(|&i| is_red(i)).count();
    // Where each z plane of the domain starts in either colour.
    let (mut next_red, mut next_black) = (0u32, *red as u32);
    for w in dom_planes.windows(2) {
        planes.push([next_red, next_black]);
        for i in w[0] as usize..w[1] as usize {
            if is_red(i) { next_red += 1 } else { next_black += 1 }
        }
    }
    planes.push([*red as u32, n as u32]);
    if !lev.parents.is_empty() {
        lev.parents = order.iter().map(|&i| lev.parents[i as usize]).collect();
        lev.counts = order.iter().map(|&i| lev.counts[i as usize]).collect();
    }
    order
}

/// The trilinear weight of each of a fine node's `count` parents: 1/count (count = 2^k, k its odd
/// coordinates; exact in f32).
#[inline(always)]
fn parent_weight(count: u8) -> P {
    1.0 / count as P
}

/// Coarse parents of fine node c (one per even axis, two per odd axis), z outermost, and their number
/// 2^k, k the odd coordinates; each weighs [`parent_weight`] of it (trilinear: 1/2 per odd axis).
fn parent_coords(c: [usize; 3]) -> ([[usize; 3]; 8], usize) {
    let axis = |v: usize| -> ([usize; 2], usize) { if v % 2 == 0 { ([v / 2, 0], 1) } else { ([(v - 1) / 2, (v + 1) / 2], 2) } };
    let (a, b, d) = (axis(c[0]), axis(c[1]), axis(c[2]));
    let mut out = [[0; 3]; 8];
    let mut len = 0;
    for &k in &d.0[..d.1] {
        for &j in &b.0[..b.1] {
            for &i in &a.0[..a.1] {
                out[len] = [i, j, k];
                len += 1;
            }
        }
    }
    (out, len)
}
