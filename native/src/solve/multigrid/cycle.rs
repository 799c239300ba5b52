//! The V-cycle itself: the finest level's sweeps, residual and transfers as pipelines over its z planes,
//! the coarse levels' Gauss-Seidel sweeps, restriction, prolongation, and the row arithmetic they share.
//! The hierarchy it runs on is built in `mod.rs`.

use super::*;

/// Row i of W u (u itself without a scale).
#[inline(always)]
pub(super) fn scaled_between(h: &Hierarchy, u: &[PRow], i: usize) -> PRow {
    if h.between.is_empty() { u[i] } else { scale_row(u[i], h.between[i]) }
}

/// One V-cycle from the finest (7-point) level: its sweeps, residual and transfers as two pipelines over
/// its z planes (`pipeline`), the first loading f from `load`, the second storing u into `z` in the
/// domain's order when given (the conversion then rides on the last stage, as the load on the first).
#[multiversion(targets("x86_64+avx+avx2"))]
pub(super) fn finest_cycle<T: From<f32> + Copy>(h: &Hierarchy, ws: &mut Workspace, load: Load, z: Option<&mut [[T; LANES]]>) {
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
pub(super) struct Io<'a, 'z, T> {
    load: Load<'a>,
    store: Option<&'z mut [[T; LANES]]>,
}

/// One V-cycle from 27-point level `l` down, or on the coarsest level (ws.f[l] in, ws.u[l] out). Compiled twice, for plain x86-64 and for
/// AVX2, and chosen at run time: the wheel targets plain x86-64, where an 8-lane row takes two SSE
/// operations instead of one AVX one. Rust never contracts a·b + c into an FMA and the lanes are
/// independent, so both copies give bitwise the same result.
#[multiversion(targets("x86_64+avx+avx2"))]
pub(super) fn cycle(h: &Hierarchy, l: usize, ws: &mut Workspace) {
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
pub(super) enum Half {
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
pub(super) fn pre_stages(pre: usize, load: bool) -> Vec<Half> {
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
pub(super) fn post_stages(post: usize, store: bool) -> Vec<Half> {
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
pub(super) fn pipeline<T: From<f32> + Copy>(h: &Hierarchy, stages: &[Half], u: &mut [PRow], f: &mut [PRow], uc: &[PRow], cf: &mut [PRow], io: &mut Io<T>) {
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
pub(super) fn prolong_row(lev: &Level, u: &mut [PRow], uc: &[PRow], i: usize) {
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


/// One Gauss-Seidel sweep; `forward` and its reverse are adjoint to each other. Neighbour rows are
/// copied out whole so the lane loops vectorise (indexing inside them did not).
#[inline(always)]
pub(super) fn smooth(lev: &Level, u: &mut [PRow], f: &[PRow], forward: bool) {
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
pub(super) fn restrict(lev: &Level, fine_r: &[PRow], coarse_f: &mut [PRow], nodes: impl Iterator<Item = usize>) {
    for i in nodes {
        restrict_row(lev, fine_r[i], coarse_f, i);
    }
}

/// coarse_f += Pᵀ e_i r_i: fine node i's residual `ri` spread over its parents.
#[inline(always)]
pub(super) fn restrict_row(lev: &Level, ri: PRow, coarse_f: &mut [PRow], i: usize) {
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
pub(super) fn first_sweep(lev: &Level, u: &mut [PRow], f: &[PRow]) {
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
pub(super) fn residual(lev: &Level, u: &[PRow], f: &[PRow], r: &mut [PRow]) {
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
pub(super) fn residual7(u: &[PRow], f: &[PRow], nb: &[u32; 6], d: P, i: usize) -> PRow {
    sub_rows(add_rows(f[i], sum_faces(u, nb)), scale_row(u[i], d))
}

#[inline(always)]
pub(super) fn sum_faces(u: &[PRow], nb: &[u32; 6]) -> PRow {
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
pub(super) fn stencil27(u: &[PRow], nb: &[u32; 27], off: &[P; 27]) -> PRow {
    let (mut s0, s1, s2) = stencil_triples(u, nb, off, 0, 9);
    for l in 0..LANES {
        s0[l] += s1[l] + s2[l];
    }
    s0
}

/// Σ_q off_q u(nb_q) over the offsets 0..13, the neighbours numbered before the node.
#[inline(always)]
pub(super) fn stencil27_lower(u: &[PRow], nb: &[u32; 27], off: &[P; 27]) -> PRow {
    stencil27_half(u, nb, off, 0)
}

/// Σ_q off_q u(nb_q) over the offsets 14..27, the neighbours numbered after the node.
#[inline(always)]
pub(super) fn stencil27_upper(u: &[PRow], nb: &[u32; 27], off: &[P; 27]) -> PRow {
    stencil27_half(u, nb, off, 14)
}

/// Σ_q off_q u(nb_q) over the 13 offsets from q0: four triples and one more.
#[inline(always)]
pub(super) fn stencil27_half(u: &[PRow], nb: &[u32; 27], off: &[P; 27], q0: usize) -> PRow {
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
pub(super) fn stencil_triples(u: &[PRow], nb: &[u32; 27], off: &[P; 27], q0: usize, triples: usize) -> (PRow, PRow, PRow) {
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
pub(super) fn neg_row(mut a: PRow) -> PRow {
    for v in &mut a {
        *v = -*v;
    }
    a
}

#[inline(always)]
pub(super) fn add_rows(mut a: PRow, b: PRow) -> PRow {
    for l in 0..LANES {
        a[l] += b[l];
    }
    a
}

#[inline(always)]
pub(super) fn sub_rows(mut a: PRow, b: PRow) -> PRow {
    for l in 0..LANES {
        a[l] -= b[l];
    }
    a
}

#[inline(always)]
pub(super) fn scale_row(mut a: PRow, s: P) -> PRow {
    for v in &mut a {
        *v *= s;
    }
    a
}

