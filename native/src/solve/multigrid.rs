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

/// Row i of W u (u itself without a scale).
#[inline(always)]
fn scaled_between(h: &Hierarchy, u: &[PRow], i: usize) -> PRow {
    if h.between.is_empty() { u[i] } else { scale_row(u[i], h.between[i]) }
}

/// One V-cycle from the finest (7-point) level: its sweeps, residual and transfers as two pipelines over
/// its z planes (`pipeline`), the first loading f from `load`, the second storing u into `z` in the
/// domain's order when given (the conversion then rides on the last stage, as the load on the first).
#[multiversion(targets("x86_64+avx+avx2"))]
fn finest_cycle<T: From<f32> + Copy>(h: &Hierarchy, ws: &mut Workspace, load: Load, z: Option<&mut [[T; LANES]]>) {
    ws.f[1].iter_mut().for_each(|v| *v = [0.0; LANES]);
    let (fine, coarse) = ws.f.split_at_mut(1);
    let mut io = Io::<T> { load, store: None };
    let stages = pre_stages(h.pre, !matches!(load, Load::Given));
    pipeline(h, &stages, &mut ws.u[0], &mut fine[0], &[], &mut coarse[0], &mut io);
    cycle(h, 1, ws);
    let (head, tail) = ws.u.split_at_mut(1);
    let mut io = Io { load: Load::Given, store: z };
    let stages = post_stages(h.post, io.store.is_some());
    pipeline(h, &stages, &mut head[0], &mut ws.f[0], &tail[0], &mut [], &mut io);
}

/// The pipeline's ends: f's source and u's destination, both in the domain's order ([`Hierarchy::order`]).
struct Io<'a, 'z, T> {
    load: Load<'a>,
    store: Option<&'z mut [[T; LANES]]>,
}

/// One V-cycle from 27-point level `l` down, or on the coarsest level (ws.f[l] in, ws.u[l] out). Compiled twice, for plain x86-64 and for
/// AVX2, and chosen at run time: the wheel targets plain x86-64, where an 8-lane row takes two SSE
/// operations instead of one AVX one. Rust never contracts a·b + c into an FMA and the lanes are
/// independent, so both copies give bitwise the same result.
#[multiversion(targets("x86_64+avx+avx2"))]
fn cycle(h: &Hierarchy, l: usize, ws: &mut Workspace) {
    let lev = &h.levels[l];
    // u starts at zero, so the first forward sweep reads only the nodes it has already updated and writes
    // every node: no zeroing, and half the stencil (see `first_sweep`).
    if l + 1 == h.levels.len() {
        for k in 0..h.coarse_sweeps {
            if k == 0 {
                first_sweep(lev, &mut ws.u[l], &ws.f[l]);
            } else {
                smooth(lev, &mut ws.u[l], &ws.f[l], true);
            }
            smooth(lev, &mut ws.u[l], &ws.f[l], false);
        }
        return;
    }
    debug_assert!(matches!(lev.op, Op::Full { .. }), "the 7-point level above the coarsest runs `finest_cycle`");
    let sweeps = h.galerkin_sweeps;
    first_sweep(lev, &mut ws.u[l], &ws.f[l]);
    for _ in 1..sweeps {
        smooth(lev, &mut ws.u[l], &ws.f[l], true);
    }
    // The residual and its restriction.
    ws.f[l + 1].iter_mut().for_each(|v| *v = [0.0; LANES]);
    let (fine, coarse) = ws.f.split_at_mut(l + 1);
    let (u, f, cf, r) = (&ws.u[l], &fine[l], &mut coarse[0], &mut ws.r[l]);
    match &lev.op {
        // After one lexicographic sweep from zero, r = f − A u is minus the upper half of the stencil:
        // the diagonal and the lower half are what the sweep solved for.
        Op::Full { nbr, off, .. } if sweeps == 1 => {
            for i in 0..lev.n {
                r[i] = neg_row(stencil27_upper(u, &nbr[i], &off[i]));
            }
        }
        _ => residual(lev, u, f, r),
    }
    restrict(lev, r, cf, 0..lev.n);
    cycle(h, l + 1, ws);
    let (head, tail) = ws.u.split_at_mut(l + 1);
    for i in 0..lev.n {
        prolong_row(lev, &mut head[l], &tail[0], i);
    }
    for _ in 0..sweeps {
        smooth(lev, &mut ws.u[l], &ws.f[l], false);
    }
}

/// One step of the 7-point level's sweeps, on one colour of one z plane (see [`pipeline`]).
#[derive(Clone, Copy, Debug)]
enum Half {
    /// f from the pipeline's source ([`Load`]), both colours.
    Load,
    /// Red nodes from u = 0: u = f / d (a forward sweep's first half, which reads no black node).
    FirstRed,
    /// A red-black Gauss-Seidel half sweep: u = (f + Σ_F u) / d.
    Red,
    Black,
    /// u += P u_coarse.
    ProlongRed,
    ProlongBlack,
    /// The residual f − L u at red nodes, restricted into the coarse right-hand side as it is computed.
    Restrict,
    /// u into the pipeline's destination, both colours.
    Store,
}

/// Before the coarse correction: the first forward sweep from zero, `pre − 1` more, then the residual.
/// After a red-black sweep, black nodes (updated last, from their red neighbours) have none: only the red
/// half is computed and restricted.
fn pre_stages(pre: usize, load: bool) -> Vec<Half> {
    let mut st = if load { vec![Half::Load] } else { vec![] };
    st.extend([Half::FirstRed, Half::Black]);
    for _ in 1..pre {
        st.extend([Half::Red, Half::Black]);
    }
    st.push(Half::Restrict);
    st
}

/// After it: the prolongation, then `post` backward sweeps (black first). The first black half sweep
/// rewrites every black node from its red neighbours alone (Gauss-Seidel never reads the value it
/// replaces), so the correction is prolonged onto red nodes only.
fn post_stages(post: usize, store: bool) -> Vec<Half> {
    let mut st = vec![Half::ProlongRed];
    if post == 0 {
        st.push(Half::ProlongBlack);
    }
    for _ in 0..post {
        st.extend([Half::Black, Half::Red]);
    }
    if store {
        st.push(Half::Store);
    }
    st
}

/// Runs `stages` over the 7-point level as one pass over its z planes: at step s, stage j works on
/// plane s − j. A node's face neighbours lie in its own plane and the two next to it, and stage j at
/// plane p reads only what stage j − 1 wrote there (done at this step for plane p + 1, earlier for p and
/// p − 1), while stage j + 1 reads plane p's new values only from planes it reaches later. So every node
/// sees exactly the values the stages would give run one after the other over the whole level: the
/// result is bitwise the same, but u and f stream from memory once instead of once per stage, with
/// a few planes in cache between (at 128, a level-0 vector of 8 single-precision lanes is 8 MB).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pipeline<T: From<f32> + Copy>(h: &Hierarchy, stages: &[Half], u: &mut [PRow], f: &mut [PRow], uc: &[PRow], cf: &mut [PRow], io: &mut Io<T>) {
    let lev = &h.levels[0];
    let Op::Seven { nbr, diag, inv_diag, planes, .. } = &lev.op else { unreachable!("a pipeline runs on the 7-point level") };
    let np = planes.len() - 1;
    for s in 0..np + stages.len() - 1 {
        for (j, &stage) in stages.iter().enumerate() {
            if s < j || s - j >= np {
                continue;
            }
            let (this, next) = (planes[s - j], planes[s - j + 1]);
            let reds = this[0] as usize..next[0] as usize;
            let blacks = this[1] as usize..next[1] as usize;
            match stage {
                Half::Load => {
                    for i in reds.chain(blacks) {
                        f[i] = match io.load {
                            Load::Given => unreachable!("no load stage without a source"),
                            Load::Gather(r) => r[h.order[i] as usize].map(|v| v as P),
                            Load::Between => scaled_between(h, u, i),
                        };
                    }
                }
                Half::Store => {
                    let z = io.store.as_deref_mut().expect("no store stage without a destination");
                    for i in reds.chain(blacks) {
                        z[h.order[i] as usize] = u[i].map(T::from);
                    }
                }
                Half::FirstRed => {
                    for i in reds {
                        u[i] = scale_row(f[i], inv_diag[i]);
                    }
                }
                Half::Red | Half::Black => {
                    for i in if matches!(stage, Half::Red) { reds } else { blacks } {
                        u[i] = scale_row(add_rows(f[i], sum_faces(u, &nbr[i])), inv_diag[i]);
                    }
                }
                Half::ProlongRed | Half::ProlongBlack => {
                    for i in if matches!(stage, Half::ProlongRed) { reds } else { blacks } {
                        prolong_row(lev, u, uc, i);
                    }
                }
                Half::Restrict => {
                    for i in reds {
                        restrict_row(lev, residual7(u, f, &nbr[i], diag[i], i), cf, i);
                    }
                }
            }
        }
    }
    u[lev.n] = [0.0; LANES];
}

/// u_i += (P u_coarse)_i: fine node i's share of the coarse correction.
#[inline(always)]
fn prolong_row(lev: &Level, u: &mut [PRow], uc: &[PRow], i: usize) {
    let mut acc = u[i];
    let k = lev.counts[i] as usize;
    let w = parent_weight(lev.counts[i]);
    for q in 0..k {
        let src = &uc[lev.parents[i][q] as usize];
        for c in 0..LANES {
            acc[c] += w * src[c];
        }
    }
    u[i] = acc;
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

/// One Gauss-Seidel sweep; `forward` and its reverse are adjoint to each other. Neighbour rows are
/// copied out whole so the lane loops vectorise (indexing inside them did not).
#[inline(always)]
fn smooth(lev: &Level, u: &mut [PRow], f: &[PRow], forward: bool) {
    match &lev.op {
        Op::Seven { nbr, red, inv_diag, .. } => {
            let (reds, blacks) = (0..*red, *red..lev.n);
            for range in if forward { [reds, blacks] } else { [blacks, reds] } {
                for i in range {
                    let s = add_rows(f[i], sum_faces(u, &nbr[i]));
                    u[i] = scale_row(s, inv_diag[i]);
                }
            }
        }
        Op::Full { nbr, off, inv_diag, .. } => {
            // Plain loops with an inlined step: a closure handed to `for_each` was compiled on its own,
            // outside the AVX2 copy of the V-cycle.
            #[inline(always)]
            fn step(u: &mut [PRow], f: &[PRow], nb: &[u32; 27], off: &[P; 27], inv_diag: P, i: usize) {
                let s = sub_rows(f[i], stencil27(u, nb, off));
                u[i] = scale_row(s, inv_diag);
            }
            if forward {
                for i in 0..lev.n {
                    step(u, f, &nbr[i], &off[i], inv_diag[i], i);
                }
            } else {
                for i in (0..lev.n).rev() {
                    step(u, f, &nbr[i], &off[i], inv_diag[i], i);
                }
            }
        }
    }
}

/// coarse_f += Pᵀ r over the fine nodes given.
#[inline(always)]
fn restrict(lev: &Level, fine_r: &[PRow], coarse_f: &mut [PRow], nodes: impl Iterator<Item = usize>) {
    for i in nodes {
        restrict_row(lev, fine_r[i], coarse_f, i);
    }
}

/// coarse_f += Pᵀ e_i r_i: fine node i's residual `ri` spread over its parents.
#[inline(always)]
fn restrict_row(lev: &Level, ri: PRow, coarse_f: &mut [PRow], i: usize) {
    let k = lev.counts[i] as usize;
    let wr = scale_row(ri, parent_weight(lev.counts[i]));
    for q in 0..k {
        let dst = &mut coarse_f[lev.parents[i][q] as usize];
        for c in 0..LANES {
            dst[c] += wr[c];
        }
    }
}

/// The first forward Gauss-Seidel sweep from u = 0, without reading u first: on the 7-point level the red
/// nodes have only black neighbours, still zero (u = f / d), and the black ones then read red nodes only;
/// on the 27-point levels, nodes are numbered lexicographically, so the neighbours at offsets 0..13 come
/// before the node (already updated) and those at 14..27 after it (still zero). Writes every node.
#[inline(always)]
fn first_sweep(lev: &Level, u: &mut [PRow], f: &[PRow]) {
    match &lev.op {
        Op::Seven { nbr, red, inv_diag, .. } => {
            for i in 0..*red {
                u[i] = scale_row(f[i], inv_diag[i]);
            }
            for i in *red..lev.n {
                u[i] = scale_row(add_rows(f[i], sum_faces(u, &nbr[i])), inv_diag[i]);
            }
        }
        Op::Full { nbr, off, inv_diag, .. } => {
            for i in 0..lev.n {
                u[i] = scale_row(sub_rows(f[i], stencil27_lower(u, &nbr[i], &off[i])), inv_diag[i]);
            }
        }
    }
    u[lev.n] = [0.0; LANES];
}

/// r = f − L u.
#[inline(always)]
fn residual(lev: &Level, u: &[PRow], f: &[PRow], r: &mut [PRow]) {
    let n = lev.n;
    // The 7-point level restricts its residual inside its pipeline (`pipeline`, `Half::Restrict`).
    let Op::Full { nbr, off, diag, .. } = &lev.op else { unreachable!("only the 27-point levels form r") };
    for i in 0..n {
        r[i] = sub_rows(sub_rows(f[i], stencil27(u, &nbr[i], &off[i])), scale_row(u[i], diag[i]));
    }
    r[n] = [0.0; LANES];
}

/// One node's 7-point residual: f − (d u − Σ_F u) = (f + Σ_F u) − d u.
#[inline(always)]
fn residual7(u: &[PRow], f: &[PRow], nb: &[u32; 6], d: P, i: usize) -> PRow {
    sub_rows(add_rows(f[i], sum_faces(u, nb)), scale_row(u[i], d))
}

#[inline(always)]
fn sum_faces(u: &[PRow], nb: &[u32; 6]) -> PRow {
    let (a, b, c) = (&u[nb[0] as usize], &u[nb[1] as usize], &u[nb[2] as usize]);
    let (d, e, g) = (&u[nb[3] as usize], &u[nb[4] as usize], &u[nb[5] as usize]);
    let mut s = [0.0; LANES];
    for l in 0..LANES {
        s[l] = ((a[l] + b[l]) + (c[l] + d[l])) + (e[l] + g[l]);
    }
    s
}

/// Σ_q off_q u(nb_q) over the 27 offsets (off_13 = 0).
#[inline(always)]
fn stencil27(u: &[PRow], nb: &[u32; 27], off: &[P; 27]) -> PRow {
    let (mut s0, s1, s2) = stencil_triples(u, nb, off, 0, 9);
    for l in 0..LANES {
        s0[l] += s1[l] + s2[l];
    }
    s0
}

/// Σ_q off_q u(nb_q) over the offsets 0..13, the neighbours numbered before the node.
#[inline(always)]
fn stencil27_lower(u: &[PRow], nb: &[u32; 27], off: &[P; 27]) -> PRow {
    stencil27_half(u, nb, off, 0)
}

/// Σ_q off_q u(nb_q) over the offsets 14..27, the neighbours numbered after the node.
#[inline(always)]
fn stencil27_upper(u: &[PRow], nb: &[u32; 27], off: &[P; 27]) -> PRow {
    stencil27_half(u, nb, off, 14)
}

/// Σ_q off_q u(nb_q) over the 13 offsets from q0: four triples and one more.
#[inline(always)]
fn stencil27_half(u: &[PRow], nb: &[u32; 27], off: &[P; 27], q0: usize) -> PRow {
    let (mut s0, s1, s2) = stencil_triples(u, nb, off, q0, 4);
    let (x, a) = (&u[nb[q0 + 12] as usize], off[q0 + 12]);
    for l in 0..LANES {
        s0[l] += a * x[l] + (s1[l] + s2[l]);
    }
    s0
}

/// The offsets q0 .. q0 + 3·triples in three sums, one per x offset: independent chains, and no indexed
/// accumulator array (which kept them in memory).
#[inline(always)]
fn stencil_triples(u: &[PRow], nb: &[u32; 27], off: &[P; 27], q0: usize, triples: usize) -> (PRow, PRow, PRow) {
    let (mut s0, mut s1, mut s2) = ([0.0 as P; LANES], [0.0 as P; LANES], [0.0 as P; LANES]);
    for k in 0..triples {
        let q = q0 + 3 * k;
        let (x0, x1, x2) = (&u[nb[q] as usize], &u[nb[q + 1] as usize], &u[nb[q + 2] as usize]);
        let (a0, a1, a2) = (off[q], off[q + 1], off[q + 2]);
        for l in 0..LANES {
            s0[l] += a0 * x0[l];
            s1[l] += a1 * x1[l];
            s2[l] += a2 * x2[l];
        }
    }
    (s0, s1, s2)
}

#[inline(always)]
fn neg_row(mut a: PRow) -> PRow {
    for v in &mut a {
        *v = -*v;
    }
    a
}

#[inline(always)]
fn add_rows(mut a: PRow, b: PRow) -> PRow {
    for l in 0..LANES {
        a[l] += b[l];
    }
    a
}

#[inline(always)]
fn sub_rows(mut a: PRow, b: PRow) -> PRow {
    for l in 0..LANES {
        a[l] -= b[l];
    }
    a
}

#[inline(always)]
fn scale_row(mut a: PRow, s: P) -> PRow {
    for v in &mut a {
        *v *= s;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::voxel::Grid;

    /// A lumpy ball on a 23³ grid: irregular planes, runs that start and end everywhere.
    fn lumpy_domain() -> Domain {
        let grid = Grid { origin: [-1.1; 3], h: 0.1, dims: [23; 3] };
        let mask: Vec<bool> = (0..grid.len())
            .map(|b| {
                let [i, j, k] = grid.coords(b);
                let p = grid.position(i as i64, j as i64, k as i64);
                p.length_squared() + 0.3 * (4.0 * p.x).sin() * (3.0 * p.z).cos() < 0.8
            })
            .collect();
        Domain::new(grid, &mask)
    }

    fn random_rows(n: usize, seed: u64) -> Vec<Row> {
        let mut s = seed;
        let mut v = vec![[0.0; LANES]; n + 1];
        for row in v.iter_mut().take(n) {
            for x in row.iter_mut() {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                *x = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            }
        }
        v
    }

    #[test]
    fn the_plane_pipeline_gives_bitwise_the_v_cycle_of_its_stages_run_one_after_the_other() {
        let dom = lumpy_domain();
        let n = dom.n();
        let piped = Hierarchy::new(&dom);
        assert!(piped.levels.len() >= 3, "want a real hierarchy, got {:?}", piped.level_sizes());
        let mut whole = Hierarchy::new(&dom);
        // One "plane" per colour: every stage then runs over the whole level before the next starts.
        let Op::Seven { red, planes, .. } = &mut whole.levels[0].op else { unreachable!() };
        assert!(planes.len() > 10, "the domain should span many planes");
        *planes = vec![[0, *red as u32], [*red as u32, n as u32]];
        let r = random_rows(n, 3);
        let (mut a, mut b): (Vec<Row>, Vec<Row>) = (vec![[0.0; LANES]; n + 1], vec![[0.0; LANES]; n + 1]);
        let (mut wa, mut wb) = (piped.workspace(), whole.workspace());
        piped.vcycle_twice(&r, &mut a, &mut wa);
        whole.vcycle_twice(&r, &mut b, &mut wb);
        assert!(a.iter().zip(&b).all(|(x, y)| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits())));
        assert!(a[..n].iter().any(|row| row[0] != 0.0));
    }

    #[test]
    fn conversions_folded_into_the_pipeline_give_bitwise_those_done_as_passes_of_their_own() {
        let dom = lumpy_domain();
        let n = dom.n();
        // A scale between the V-cycles that differs from node to node, as the preconditioner's does.
        let w: Vec<f64> = (0..n).map(|i| 0.6 + 0.4 * ((i * 7919) % 13) as f64 / 13.0).collect();
        let h = Hierarchy::new(&dom).with_scale_between(&w);
        let r = random_rows(n, 11);
        let mut ws = h.workspace();
        for times in [1, 2] {
            let (mut a, mut b) = (zeros32(n), zeros32(n));
            h.vcycles(times, &r, &mut a, &mut ws);
            h.vcycles_unfused(times, &r, &mut b, &mut ws);
            assert!(a.iter().zip(&b).all(|(x, y)| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits())), "{times} V-cycles");
            assert!(a[..n].iter().all(|row| row.iter().all(|v| v.is_finite())) && a[..n].iter().any(|row| row[0] != 0.0));
            // The double-precision destination holds the same values.
            let mut c: Vec<Row> = vec![[1.0; LANES]; n + 1];
            h.vcycles(times, &r, &mut c, &mut ws);
            assert!(a.iter().zip(&c).all(|(x, y)| x.iter().zip(y).all(|(p, q)| *p as f64 == *q)));
        }
    }

    /// Level l's operator as rows of (column, value), diagonal included.
    fn sparse_rows(lev: &Level) -> Vec<Vec<(usize, f64)>> {
        (0..lev.n)
            .map(|i| match &lev.op {
                Op::Seven { nbr, diag, .. } => std::iter::once((i, diag[i] as f64))
                    .chain(nbr[i].iter().filter(|&&j| (j as usize) < lev.n).map(|&j| (j as usize, -1.0)))
                    .collect(),
                Op::Full { nbr, off, diag, .. } => std::iter::once((i, diag[i] as f64))
                    .chain((0..27).filter(|&q| (nbr[i][q] as usize) < lev.n).map(|q| (nbr[i][q] as usize, off[i][q] as f64)))
                    .collect(),
            })
            .collect()
    }

    #[test]
    fn every_coarse_operator_is_the_galerkin_product_of_the_one_above() {
        // Against Pᵀ A P formed densely from the stored fine operator and the prolongation's parents.
        let dom = lumpy_domain();
        let h = Hierarchy::with_diagonal(&dom, &(0..dom.n()).map(|i| 6.0 + (i % 3) as f64 * 0.75).collect::<Vec<_>>());
        assert!(h.levels.len() >= 3);
        for l in 0..h.levels.len() - 1 {
            let (fine, coarse) = (&h.levels[l], &h.levels[l + 1]);
            let (n, nc) = (fine.n, coarse.n);
            let prolong: Vec<Vec<(usize, f64)>> = (0..n)
                .map(|i| fine.parents[i][..fine.counts[i] as usize].iter().map(|&c| (c as usize, 1.0 / fine.counts[i] as f64)).collect())
                .collect();
            let mut ap = vec![0.0; n * nc];
            for (i, row) in sparse_rows(fine).iter().enumerate() {
                for &(j, a) in row {
                    for &(c, w) in &prolong[j] {
                        ap[i * nc + c] += a * w;
                    }
                }
            }
            let mut want = vec![0.0; nc * nc];
            for i in 0..n {
                for &(c, w) in &prolong[i] {
                    for d in 0..nc {
                        want[c * nc + d] += w * ap[i * nc + d];
                    }
                }
            }
            let mut got = vec![0.0; nc * nc];
            for (c, row) in sparse_rows(coarse).iter().enumerate() {
                for &(d, a) in row {
                    got[c * nc + d] += a;
                }
            }
            let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let worst = want.iter().zip(&got).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            // Stored in f32: a relative rounding of 6e-8 per entry.
            assert!(worst <= 1e-6 * scale, "level {}: off by {worst} of {scale}", l + 1);
        }
    }

    #[test]
    fn a_v_cycle_is_symmetric_and_positive() {
        // CG needs a fixed SPD preconditioner: the sweeps after the coarse correction must be the adjoint
        // of those before it. In single precision, symmetric to a few ulps of the products.
        let dom = lumpy_domain();
        let n = dom.n();
        let h = Hierarchy::new(&dom);
        let (x, y) = (random_rows(n, 5), random_rows(n, 6));
        let (mut vx, mut vy): (Vec<Row>, Vec<Row>) = (vec![[0.0; LANES]; n + 1], vec![[0.0; LANES]; n + 1]);
        let mut ws = h.workspace();
        h.vcycle(&x, &mut vx, &mut ws);
        h.vcycle(&y, &mut vy, &mut ws);
        let dot = |a: &[Row], b: &[Row]| -> Row { std::array::from_fn(|l| a.iter().zip(b).map(|(p, q)| p[l] * q[l]).sum()) };
        let (xvy, yvx, xvx) = (dot(&x, &vy), dot(&y, &vx), dot(&x, &vx));
        for l in 0..LANES {
            assert!((xvy[l] - yvx[l]).abs() <= 1e-5 * xvx[l], "lane {l}: {} vs {}", xvy[l], yvx[l]);
            assert!(xvx[l] > 0.0);
        }
    }
}
