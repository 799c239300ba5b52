//! The compact second-order biharmonic scheme (Altas-Erhel-Gupta / Stephenson type), per interior node 0
//! with face neighbours F and edge neighbours E, unknowns φ and the scaled gradient g = h∇φ:
//!
//!   φ row:  48 φ0 − 10 Σ_F φ + Σ_E φ + 3 Σ_a [g_a(0+e_a) − g_a(0−e_a)] = 0
//!   g rows: g_a(0−e_a) + 4 g_a(0) + g_a(0+e_a) − 3 [φ(0+e_a) − φ(0−e_a)] = 0     (Padé relation)
//!
//! As a matrix over interior unknowns, M = [[A, 3D], [3Dᵀ, T]] with A the 19-point part,
//! (D_a g)(i) = g(i+e_a) − g(i−e_a) and T_a = tridiag(1, 4, 1) along each grid line: symmetric positive
//! definite. Known exterior values move to the right-hand side. Eliminating g gives the SPD Schur complement
//! S = A − 9 Σ_a D_a T_a⁻¹ D_aᵀ, applied matrix-free (one 19-point pass plus a Thomas solve per line).
//!
//! All vectors are blocks of `LANES` handles: row i = values of node i for every lane; row n is zero.

use super::{zeros, Domain, Row, LANES};
use crate::boundary::BoundaryData;
use crate::stencil::domain::{EDGES, EXT, FACES, NONE};
use multiversion::multiversion;

/// φ row: weight of the node itself.
pub const CENTER: f64 = 48.0;
/// φ row: weight of each of the 6 face neighbours.
pub const FACE: f64 = -10.0;
/// φ row: weight of each of the 12 edge neighbours.
pub const EDGE: f64 = 1.0;
/// Coupling between φ and the scaled gradient: +3 (g(0+e) − g(0−e)) in the φ row, −3 (φ(0+e) − φ(0−e))
/// in the g row, so that M stays symmetric.
pub const COUPLING: f64 = 3.0;
/// g row (Padé relation): diagonal of tridiag(1, 4, 1) along each grid line.
pub const PADE_CENTER: f64 = 4.0;
/// g row: the two neighbours along the line.
pub const PADE_SIDE: f64 = 1.0;

/// y = A x (19-point part).
#[inline(always)]
pub fn apply_a(dom: &Domain, x: &[Row], y: &mut [Row]) {
    for i in 0..dom.n() {
        y[i] = a_row(dom, x, i);
    }
}

/// Row i of A x.
#[inline(always)]
fn a_row(dom: &Domain, x: &[Row], i: usize) -> Row {
    let f = &dom.faces[i];
    let e = &dom.edges[i];
    // Whole rows, so the lane loops vectorise (indexing inside them did not).
    let (mut sf, mut se) = ([0.0; LANES], [0.0; LANES]);
    for &q in f {
        let r = &x[q as usize];
        for l in 0..LANES {
            sf[l] += r[l];
        }
    }
    for &q in e {
        let r = &x[q as usize];
        for l in 0..LANES {
            se[l] += r[l];
        }
    }
    let xi = &x[i];
    let mut acc = [0.0; LANES];
    for l in 0..LANES {
        acc[l] = CENTER * xi[l] + FACE * sf[l] + EDGE * se[l];
    }
    acc
}

/// Thomas coefficients of tridiag(PADE_SIDE, PADE_CENTER, PADE_SIDE) = tridiag(1, 4, 1), shared by every line: they depend only on the position along
/// the line, never on its length (elimination runs from the start).
pub struct Thomas {
    pub cp: Vec<f64>,
    pub inv_m: Vec<f64>,
}

impl Thomas {
    pub fn new(max_len: usize) -> Thomas {
        let mut cp = Vec::with_capacity(max_len);
        let mut inv_m = Vec::with_capacity(max_len);
        let mut prev = 0.0;
        for _ in 0..max_len {
            let m = PADE_CENTER - PADE_SIDE * prev;
            inv_m.push(1.0 / m);
            prev = PADE_SIDE / m;
            cp.push(prev);
        }
        Thomas { cp, inv_m }
    }

    /// Solves tridiag(1,4,1) z = t in place.
    #[inline(always)]
    pub fn solve(&self, t: &mut [Row]) {
        let m = t.len();
        if m == 0 {
            return;
        }
        for l in 0..LANES {
            t[0][l] *= self.inv_m[0];
        }
        for k in 1..m {
            let prev = t[k - 1];
            for l in 0..LANES {
                t[k][l] = (t[k][l] - prev[l]) * self.inv_m[k];
            }
        }
        for k in (0..m - 1).rev() {
            let next = t[k + 1];
            for l in 0..LANES {
                t[k][l] -= self.cp[k] * next[l];
            }
        }
    }
}

/// Workspace for line passes: one line's values for the gather form, one value per node for the z lines,
/// and one z plane's values for the x and y lines (which never leave their plane).
pub struct LineScratch {
    pub thomas: Thomas,
    buf: Vec<Row>,
    t: Vec<Row>,
    /// The x and y lines' values within the current plane (`Domain::planes`), plus a zero row for the
    /// ends of runs.
    plane: [Vec<Row>; 2],
}

impl LineScratch {
    pub fn new(dom: &Domain) -> LineScratch {
        let max_len = dom.lines.iter().map(|l| l.max_len).max().unwrap_or(0);
        let widest = dom.planes.windows(2).map(|w| (w[1] - w[0]) as usize).max().unwrap_or(0);
        LineScratch {
            thomas: Thomas::new(max_len),
            buf: vec![[0.0; LANES]; max_len],
            t: zeros(dom.n()),
            plane: [zeros(widest), zeros(widest)],
        }
    }
}

/// Solves tridiag(1,4,1) in place on the values `t` of one grid run `seg`, then y += coef · D of the
/// result along the run (neighbours beyond the run are exterior and vanish).
#[inline(always)]
fn solve_run_add_d(thomas: &Thomas, seg: &[u32], t: &mut [Row], y: &mut [Row], coef: f64) {
    const Z: Row = [0.0; LANES];
    thomas.solve(t);
    let m = seg.len();
    for k in 0..m {
        let lo = if k > 0 { t[k - 1] } else { Z };
        let hi = if k + 1 < m { t[k + 1] } else { Z };
        let yk = &mut y[seg[k] as usize];
        for l in 0..LANES {
            yk[l] += coef * (hi[l] - lo[l]);
        }
    }
}

/// y = S x = A x − 9 Σ_a D_a T_a⁻¹ D_aᵀ x, in two passes over memory instead of seven (at 128 the vectors
/// are 16 MB, far beyond the caches, so the product costs what it streams).
///
/// Each line solve is tridiag(1,4,1)'s forward elimination in increasing node id (a node's predecessor
/// along any axis has a smaller id) and its back substitution in decreasing id, each finished value
/// scattered to its two line neighbours (D_a). Ids follow the box order, so a z plane is one id range,
/// and x and y lines never leave their plane: the forward pass walks plane after plane, computing A x and
/// all three eliminations per node, then finishes the plane's x and y lines backwards while the plane is
/// still in cache (their values live in a plane-sized buffer). Only the z lines span planes; their
/// values take one vector, finished by a second, backward pass. Same operations per line as
/// [`Thomas::solve`], in another order across lines.
///
/// Two copies chosen at run time, plain x86-64 and AVX2, as for the V-cycle (`solve::multigrid`): a row
/// of 8 f64 lanes is four SSE operations or two AVX ones, and the result is bitwise the same.
#[multiversion(targets("x86_64+avx+avx2"))]
pub fn apply_schur(dom: &Domain, x: &[Row], y: &mut [Row], ws: &mut LineScratch) {
    const Z: Row = [0.0; LANES];
    let n = dom.n();
    let coef = -COUPLING * COUPLING;
    let th = &ws.thomas;
    let pos = [&dom.lines[0].pos, &dom.lines[1].pos, &dom.lines[2].pos];
    let tz = &mut ws.t;
    tz[n] = Z;
    let [tx, ty] = &mut ws.plane;
    for w in dom.planes.windows(2) {
        let (p0, p1) = (w[0] as usize, w[1] as usize);
        let len = p1 - p0;
        tx[len] = Z;
        ty[len] = Z;
        // Plane-local index of an in-plane line neighbour; the sentinel maps to the zero row.
        let loc = |j: u32| if j as usize == n { len } else { j as usize - p0 };
        for i in p0..p1 {
            y[i] = a_row(dom, x, i);
            let f = &dom.faces[i];
            // Dᵀx at node i, then the forward elimination (the sentinel's t and x are zero).
            let m = |a: usize| th.inv_m[pos[a][i] as usize];
            tx[i - p0] = eliminate(&x[f[0] as usize], &x[f[1] as usize], &tx[loc(f[0])], m(0));
            ty[i - p0] = eliminate(&x[f[2] as usize], &x[f[3] as usize], &ty[loc(f[2])], m(1));
            tz[i] = eliminate(&x[f[4] as usize], &x[f[5] as usize], &tz[f[4] as usize], m(2));
        }
        for i in (p0..p1).rev() {
            let f = &dom.faces[i];
            for (a, t) in [&mut *tx, &mut *ty].into_iter().enumerate() {
                let next = t[loc(f[2 * a + 1])];
                let r = substitute(&mut t[i - p0], &next, th.cp[pos[a][i] as usize]);
                scatter_d(y, f[2 * a] as usize, f[2 * a + 1] as usize, coef, &r);
            }
        }
    }
    for i in (0..n).rev() {
        let f = &dom.faces[i];
        let next = tz[f[5] as usize];
        let r = substitute(&mut tz[i], &next, th.cp[pos[2][i] as usize]);
        scatter_d(y, f[4] as usize, f[5] as usize, coef, &r);
    }
    // The scatters from the ends of runs landed on the sentinel row.
    y[n] = Z;
}

/// One node's step of tridiag(1,4,1)'s forward elimination on Dᵀx: (x(lo) − x(hi) − t(lo)) / m.
#[inline(always)]
fn eliminate(xl: &Row, xh: &Row, tl: &Row, inv_m: f64) -> Row {
    let mut r = [0.0; LANES];
    for l in 0..LANES {
        r[l] = (xl[l] - xh[l] - tl[l]) * inv_m;
    }
    r
}

/// One node's step of the back substitution, t −= cp · t(next), in place; returns the finished value.
#[inline(always)]
fn substitute(t: &mut Row, next: &Row, cp: f64) -> Row {
    for l in 0..LANES {
        t[l] -= cp * next[l];
    }
    *t
}

/// y += coef · D of one finished value r: +r at its run predecessor lo, −r at its successor hi.
#[inline(always)]
fn scatter_d(y: &mut [Row], lo: usize, hi: usize, coef: f64, r: &Row) {
    let yl = &mut y[lo];
    for l in 0..LANES {
        yl[l] += coef * r[l];
    }
    let yh = &mut y[hi];
    for l in 0..LANES {
        yh[l] -= coef * r[l];
    }
}

/// Right-hand sides of the coupled system for handles `h0 .. h0+LANES` (lanes past the last handle are 0):
/// returns (b_φ, [b_g_x, b_g_y, b_g_z]).
pub fn coupled_rhs(dom: &Domain, bd: &BoundaryData, h0: usize) -> (Vec<Row>, [Vec<Row>; 3]) {
    let n = dom.n();
    let bphi = phi_rhs(dom, bd, h0);
    let mut bg = [zeros(n), zeros(n), zeros(n)];
    for (i, &b) in dom.interior.iter().enumerate() {
        for f in 0..6 {
            add_gradient_rhs(dom, bd, h0, b as usize, f, &mut bg[f / 2][i]);
        }
    }
    (bphi, bg)
}

/// The handles of the block from h0 that exist (the last block may have fewer than `LANES`).
fn lanes_from(bd: &BoundaryData, h0: usize) -> usize {
    LANES.min(bd.handles.saturating_sub(h0))
}

/// Face f's axis and side: (f / 2, −1 for the lower neighbour, +1 for the upper) in [`FACES`]' order.
#[inline]
fn face_axis(f: usize) -> (usize, f64) {
    (f / 2, if f % 2 == 1 { 1.0 } else { -1.0 })
}

/// The exterior node behind a neighbour code, if it is one.
#[inline]
fn exterior(c: u32) -> Option<usize> {
    (c != NONE && c & EXT != 0).then(|| (c & !EXT) as usize)
}

/// b_φ: at each interior node, −10 φ_F + 3 (±g_a) over its exterior face neighbours and −EDGE φ_E over
/// its exterior edge neighbours.
fn phi_rhs(dom: &Domain, bd: &BoundaryData, h0: usize) -> Vec<Row> {
    let mut bphi = zeros(dom.n());
    let lanes = lanes_from(bd, h0);
    for (i, &b) in dom.interior.iter().enumerate() {
        let b = b as usize;
        let mut rp = [0.0; LANES];
        for (f, d) in FACES.iter().enumerate() {
            if let Some(e) = exterior(dom.code_at(b, *d)) {
                let (a, sign) = face_axis(f);
                for l in 0..lanes {
                    rp[l] -= FACE * bd.phi(e, h0 + l) + COUPLING * sign * bd.grad(e, a, h0 + l);
                }
            }
        }
        for d in EDGES.iter() {
            if let Some(e) = exterior(dom.code_at(b, *d)) {
                for l in 0..lanes {
                    rp[l] -= EDGE * bd.phi(e, h0 + l);
                }
            }
        }
        bphi[i] = rp;
    }
    bphi
}

/// Face f's share of b_g at box node b, if that neighbour is exterior: the g row along a = f / 2 reads
/// g_a(±) + 3 (φ(−) − φ(+)), so g_out += −(g − 3 (±φ)).
#[inline]
fn add_gradient_rhs(dom: &Domain, bd: &BoundaryData, h0: usize, b: usize, f: usize, out: &mut Row) {
    if let Some(e) = exterior(dom.code_at(b, FACES[f])) {
        let (a, sign) = face_axis(f);
        for l in 0..lanes_from(bd, h0) {
            out[l] -= PADE_SIDE * bd.grad(e, a, h0 + l) - COUPLING * sign * bd.phi(e, h0 + l);
        }
    }
}

/// The Schur right-hand side b_S = b_φ − 3 Σ_a D_a T_a⁻¹ b_g_a straight from the boundary data: bitwise
/// [`schur_rhs`] of [`coupled_rhs`], without the three b_g vectors (48 MB written and read back per block
/// at 128). b_g_a is nonzero only at the two ends of each a-run, the nodes whose a-neighbour can be
/// exterior (the others' a-neighbours are in the run), so each run's line solve starts from its ends.
pub fn schur_rhs_of_data(dom: &Domain, bd: &BoundaryData, h0: usize, ws: &mut LineScratch) -> Vec<Row> {
    let mut b = phi_rhs(dom, bd, h0);
    for a in 0..3 {
        for seg in dom.lines[a].runs() {
            let m = seg.len();
            let t = &mut ws.buf[..m];
            t.fill([0.0; LANES]);
            for (k, f) in [(0, 2 * a), (m - 1, 2 * a + 1)] {
                add_gradient_rhs(dom, bd, h0, dom.interior[seg[k] as usize] as usize, f, &mut t[k]);
            }
            solve_run_add_d(&ws.thomas, seg, t, &mut b, -COUPLING);
        }
    }
    b
}

/// y += coef · D_a T_a⁻¹ v (one axis).
fn add_d_tinv(dom: &Domain, a: usize, v: &[Row], y: &mut [Row], coef: f64, ws: &mut LineScratch) {
    for seg in dom.lines[a].runs() {
        let t = &mut ws.buf[..seg.len()];
        for (tk, &i) in t.iter_mut().zip(seg) {
            *tk = v[i as usize];
        }
        solve_run_add_d(&ws.thomas, seg, t, y, coef);
    }
}

/// Schur right-hand side b_S = b_φ − 3 Σ_a D_a T_a⁻¹ b_g_a.
pub fn schur_rhs(dom: &Domain, bphi: &[Row], bg: &[Vec<Row>; 3], ws: &mut LineScratch) -> Vec<Row> {
    let mut b = bphi.to_vec();
    for a in 0..3 {
        add_d_tinv(dom, a, &bg[a], &mut b, -COUPLING, ws);
    }
    b
}

/// Coupled product (yφ, y_g) = M (φ, g), used by the Jacobi reference and the tests.
pub fn apply_coupled(dom: &Domain, phi: &[Row], g: &[Vec<Row>; 3], yphi: &mut [Row], yg: &mut [Vec<Row>; 3]) {
    apply_a(dom, phi, yphi);
    for i in 0..dom.n() {
        let f = &dom.faces[i];
        for a in 0..3 {
            let (lo, hi) = (f[2 * a] as usize, f[2 * a + 1] as usize);
            for l in 0..LANES {
                yphi[i][l] += COUPLING * (g[a][hi][l] - g[a][lo][l]);
                yg[a][i][l] = PADE_SIDE * g[a][lo][l] + PADE_CENTER * g[a][i][l] + PADE_SIDE * g[a][hi][l]
                    + COUPLING * (phi[lo][l] - phi[hi][l]);
            }
        }
    }
}

/// The coupled matrix M as (row, col, value) triplets over the interior unknowns, order [φ; g_x; g_y; g_z]:
/// the same scheme as `apply_coupled`, written out for the direct solver and the tests.
pub fn coupled_triplets(dom: &Domain) -> Vec<(usize, usize, f64)> {
    let n = dom.n();
    let mut t = Vec::with_capacity(n * 40);
    for i in 0..n {
        t.push((i, i, CENTER));
        for &q in &dom.faces[i] {
            if (q as usize) < n {
                t.push((i, q as usize, FACE));
            }
        }
        for &q in &dom.edges[i] {
            if (q as usize) < n {
                t.push((i, q as usize, EDGE));
            }
        }
        for a in 0..3 {
            let gi = n * (1 + a) + i;
            let (lo, hi) = (dom.faces[i][2 * a] as usize, dom.faces[i][2 * a + 1] as usize);
            t.push((gi, gi, PADE_CENTER));
            if hi < n {
                t.push((i, n * (1 + a) + hi, COUPLING)); // φ row: +3 g_a(i+e_a)
                t.push((gi, n * (1 + a) + hi, PADE_SIDE));
                t.push((gi, hi, -COUPLING)); // g row: −3 φ(i+e_a)
            }
            if lo < n {
                t.push((i, n * (1 + a) + lo, -COUPLING));
                t.push((gi, n * (1 + a) + lo, PADE_SIDE));
                t.push((gi, lo, COUPLING));
            }
        }
    }
    t
}

/// Relative residual ‖b − M (φ, g)‖ / ‖b‖ of the coupled system, per lane.
pub fn coupled_residual(dom: &Domain, phi: &[Row], g: &[Vec<Row>; 3], bphi: &[Row], bg: &[Vec<Row>; 3]) -> Row {
    let n = dom.n();
    let mut yp = zeros(n);
    let mut yg = [zeros(n), zeros(n), zeros(n)];
    apply_coupled(dom, phi, g, &mut yp, &mut yg);
    let (mut rn, mut bn) = ([0.0; LANES], [0.0; LANES]);
    for i in 0..n {
        for l in 0..LANES {
            rn[l] += (bphi[i][l] - yp[i][l]).powi(2);
            bn[l] += bphi[i][l].powi(2);
            for a in 0..3 {
                rn[l] += (bg[a][i][l] - yg[a][i][l]).powi(2);
                bn[l] += bg[a][i][l].powi(2);
            }
        }
    }
    std::array::from_fn(|l| if bn[l] > 0.0 { (rn[l] / bn[l]).sqrt() } else { 0.0 })
}
