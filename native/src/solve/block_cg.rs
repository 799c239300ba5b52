//! Block preconditioned conjugate gradients (O'Leary 1980) on the `LANES` right-hand sides of a block,
//! which share one SPD operator A: where plain CG searches each lane's own Krylov space, block CG searches
//! their sum, so every lane's iterate also gains from the directions the other lanes found. On the Schur
//! complement of the biharmonic scheme, whose largest preconditioned eigenvalues belong to a few modes at
//! the cage that every handle excites, that saves a fifth of the iterations (armadillo at 128, tolerance
//! 1e-10: 25 instead of 30).
//!
//! With the n x s blocks X, R = B − A X, Z = M⁻¹ R and the direction block P (s = `LANES`):
//!
//!   Q = A P,  G = PᵀQ,  α = G⁻¹ PᵀR,  X += P α,  R −= Q α,  Z = M⁻¹ R,  β = −G⁻¹ QᵀZ,  P = Z + P β
//!
//! β makes the new P A-orthogonal to the last one explicitly (PᵀA(Z + Pβ) = QᵀZ + Gβ = 0), which keeps
//! the iteration sound with a preconditioner that rounds (the single-precision V-cycles), as the flexible
//! β of plain CG does. G is factored by a Cholesky that drops a column whose pivot vanishes against the
//! earlier ones: a zero right-hand side (the unused lanes of the last block) or a direction that has
//! become dependent. A dropped column takes no step in that iteration and may come back in the next.
//!
//! Lanes are coupled, so a converged lane is not frozen: it keeps improving until the last lane meets the
//! tolerance.

use super::cg::{recompute_residual, relative, start, CgStats, Until};
use crate::stencil::{dot, zeros, zeros32, Row, Row32, LANES};
use multiversion::multiversion;

/// s x s matrix over the lanes, row-major: `m[a][b]`.
type Mat = [[f64; LANES]; LANES];

/// A column whose Cholesky pivot falls below this fraction of its diagonal is dependent on the earlier
/// ones (its independent part is 1e-5 of its length, far above the 1e-8 rounding of the Gram sums).
const DEPENDENT_PIVOT: f64 = 1e-10;

/// Restarts from the recomputed residual at most this many times (each costs a few iterations; where
/// rounding keeps B − A X above the tolerance, more would not help).
const RESTARTS: usize = 3;

/// Solves A X = B for every lane from X = 0 (same contract as [`super::cg::pcg`]): `op` applies A,
/// `pre` the preconditioner, and `until` says when to stop.
///
/// Z is stored in single precision: it is the single-precision V-cycles' output, so nothing is lost,
/// and two of the passes each iteration makes over memory read half the bytes. (P cannot follow: with
/// single-precision directions, a solve to 1e-12 stalled above its tolerance.)
pub fn block_pcg<A, P, F>(b: &[Row], x: &mut [Row], mut op: A, mut pre: P, until: Until<F>) -> crate::Result<CgStats>
where
    A: FnMut(&[Row], &mut [Row]),
    P: FnMut(&[Row], &mut [Row32]),
    F: FnMut(usize, f64) -> crate::Result<()>,
{
    let Until { tol, max_iter, mut on_iter } = until;
    let n = b.len() - 1;
    let (mut r, bnorm) = start(b, x);
    let mut z = zeros32(n);
    let mut q = zeros(n);
    let mut p = zeros(n);
    let mut it = 0;
    let unconverged = |rr: &Row| -> Option<f64> {
        let worst = (0..LANES).filter(|&l| bnorm[l] > 0.0).map(|l| rr[l].sqrt() / bnorm[l]).fold(0.0, f64::max);
        (worst > tol).then_some(worst)
    };
    let mut rr = dot(&r, &r);
    let mut restarts = 0;
    loop {
        // (Re)start: the directions from the preconditioned residual.
        pre(&r, &mut z);
        for (pi, zi) in p.iter_mut().zip(&z) {
            *pi = zi.map(f64::from);
        }
        // X += P α is applied when P is next read, by the pass that forms the new P (or after the loop):
        // one pass over P less per iteration, and the same X bitwise.
        let mut pending: Option<Mat> = None;
        while it < max_iter && unconverged(&rr).is_some() {
            op(&p, &mut q);
            let (g, c) = grams_pq_pr(&p[..n], &q[..n], &r[..n]);
            let f = Factor::new(&g);
            if f.rank() == 0 {
                break; // No direction left (every column dependent): restart from the residual, below.
            }
            let alpha = f.solve(&c);
            rr = step_r(&mut r[..n], &q[..n], &alpha);
            pending = Some(alpha);
            it += 1;
            let worst = unconverged(&rr);
            on_iter(it, worst.unwrap_or(0.0))?;
            if worst.is_none() {
                break;
            }
            pre(&r, &mut z);
            let e = gram(&q[..n], &z[..n]);
            let mut beta = f.solve(&e);
            beta.iter_mut().flatten().for_each(|v| *v = -*v);
            step_x_p(&mut x[..n], &mut p[..n], &z[..n], &alpha, &beta);
            pending = None;
        }
        if let Some(alpha) = pending {
            step_x(&mut x[..n], &p[..n], &alpha);
        }
        // The recurrence drifts from B − A X by rounding; near a tight tolerance (1e-12 on a small grid)
        // it can meet the tolerance while B − A X does not. Recompute it, and where it falls short,
        // restart from it (residual replacement): the cost is the one product the closing check needs.
        rr = recompute_residual(b, x, &mut r, &mut q, &mut op);
        if unconverged(&rr).is_none() || it >= max_iter || restarts == RESTARTS {
            return Ok(CgStats { iterations: it, rel_residual: relative(&rr, &bnorm) });
        }
        restarts += 1;
    }
}

/// Cholesky factor of the live principal submatrix of G: columns are taken in order, and one whose pivot
/// vanishes against the live ones before it is dropped.
struct Factor {
    l: Mat,
    live: [bool; LANES],
}

impl Factor {
    fn new(g: &Mat) -> Factor {
        let mut l = [[0.0; LANES]; LANES];
        let mut live = [false; LANES];
        for i in 0..LANES {
            let d = g[i][i];
            if !(d.is_finite() && d > 0.0) {
                continue;
            }
            let mut row = [0.0; LANES];
            for j in (0..i).filter(|&j| live[j]) {
                let s: f64 = g[i][j] - (0..j).filter(|&k| live[k]).map(|k| row[k] * l[j][k]).sum::<f64>();
                row[j] = s / l[j][j];
            }
            let pivot = d - (0..i).filter(|&k| live[k]).map(|k| row[k] * row[k]).sum::<f64>();
            if pivot > DEPENDENT_PIVOT * d {
                row[i] = pivot.sqrt();
                l[i] = row;
                live[i] = true;
            }
        }
        Factor { l, live }
    }

    fn rank(&self) -> usize {
        self.live.iter().filter(|&&v| v).count()
    }

    /// Y with G_LL Y_L = C_L for every column of C, and zero rows for the dropped columns.
    fn solve(&self, c: &Mat) -> Mat {
        let (l, live) = (&self.l, &self.live);
        let mut y = [[0.0; LANES]; LANES];
        for col in 0..LANES {
            // Forward: L w = c, then back: Lᵀ y = w, over the live indices.
            let mut w = [0.0; LANES];
            for i in (0..LANES).filter(|&i| live[i]) {
                let s: f64 = c[i][col] - (0..i).filter(|&k| live[k]).map(|k| l[i][k] * w[k]).sum::<f64>();
                w[i] = s / l[i][i];
            }
            for i in (0..LANES).rev().filter(|&i| live[i]) {
                let s: f64 = w[i] - (i + 1..LANES).filter(|&k| live[k]).map(|k| l[k][i] * y[k][col]).sum::<f64>();
                y[i][col] = s / l[i][i];
            }
        }
        y
    }
}

/// Nodes per tile of the Gram kernels: three tiles of rows (24 KB) stay in L1 while each pair of rows of
/// the result is accumulated over them (all 64 or 128 sums at once would not fit in the registers).
const TILE: usize = 128;
/// Rows of the result accumulated per pass over a tile.
const ROWS: usize = 2;

/// G = PᵀQ and C = PᵀR in one pass over memory. AVX2 copies of these kernels are chosen at run time; the
/// sums run in the same order in both, so the result does not depend on the CPU.
#[multiversion(targets("x86_64+avx+avx2"))]
fn grams_pq_pr(p: &[Row], q: &[Row], r: &[Row]) -> (Mat, Mat) {
    let mut g = [[0.0; LANES]; LANES];
    let mut c = [[0.0; LANES]; LANES];
    for ((pt, qt), rt) in p.chunks(TILE).zip(q.chunks(TILE)).zip(r.chunks(TILE)) {
        for a0 in (0..LANES).step_by(ROWS) {
            let mut ga = [[0.0; LANES]; ROWS];
            let mut ca = [[0.0; LANES]; ROWS];
            for ((pi, qi), ri) in pt.iter().zip(qt).zip(rt) {
                for k in 0..ROWS {
                    let s = pi[a0 + k];
                    for l in 0..LANES {
                        ga[k][l] += s * qi[l];
                        ca[k][l] += s * ri[l];
                    }
                }
            }
            for k in 0..ROWS {
                for l in 0..LANES {
                    g[a0 + k][l] += ga[k][l];
                    c[a0 + k][l] += ca[k][l];
                }
            }
        }
    }
    (g, c)
}

/// AᵀB over the rows, tiled as [`grams_pq_pr`].
#[multiversion(targets("x86_64+avx+avx2"))]
fn gram(a: &[Row], b: &[Row32]) -> Mat {
    let mut g = [[0.0; LANES]; LANES];
    for (at, bt) in a.chunks(TILE).zip(b.chunks(TILE)) {
        for k0 in (0..LANES).step_by(2 * ROWS) {
            let mut gk = [[0.0; LANES]; 2 * ROWS];
            for (ai, bi) in at.iter().zip(bt) {
                for k in 0..2 * ROWS {
                    let s = ai[k0 + k];
                    for l in 0..LANES {
                        gk[k][l] += s * bi[l] as f64;
                    }
                }
            }
            for k in 0..2 * ROWS {
                for l in 0..LANES {
                    g[k0 + k][l] += gk[k][l];
                }
            }
        }
    }
    g
}

/// Row i of p α (the lanes' step along the block's directions).
#[inline(always)]
fn times(pi: &Row, m: &Mat) -> Row {
    let mut d = [0.0; LANES];
    for a in 0..LANES {
        let s = pi[a];
        for l in 0..LANES {
            d[l] += s * m[a][l];
        }
    }
    d
}

/// Row by row, r −= q α; returns ‖r‖² per lane.
#[multiversion(targets("x86_64+avx+avx2"))]
fn step_r(r: &mut [Row], q: &[Row], alpha: &Mat) -> Row {
    let mut rr = [0.0; LANES];
    for (ri, qi) in r.iter_mut().zip(q) {
        let dr = times(qi, alpha);
        for l in 0..LANES {
            ri[l] -= dr[l];
            rr[l] += ri[l] * ri[l];
        }
    }
    rr
}

/// Row by row, x += p α, then p = z + p β: the last step's X update rides on the pass that forms the new P.
#[multiversion(targets("x86_64+avx+avx2"))]
fn step_x_p(x: &mut [Row], p: &mut [Row], z: &[Row32], alpha: &Mat, beta: &Mat) {
    for ((xi, pi), zi) in x.iter_mut().zip(p.iter_mut()).zip(z) {
        let dx = times(pi, alpha);
        for l in 0..LANES {
            xi[l] += dx[l];
        }
        let mut acc = zi.map(f64::from);
        for a in 0..LANES {
            let s = pi[a];
            for l in 0..LANES {
                acc[l] += s * beta[a][l];
            }
        }
        *pi = acc;
    }
}

/// Row by row, x += p α (the last step's, when no new P follows).
#[multiversion(targets("x86_64+avx+avx2"))]
fn step_x(x: &mut [Row], p: &[Row], alpha: &Mat) {
    for (xi, pi) in x.iter_mut().zip(p) {
        let dx = times(pi, alpha);
        for l in 0..LANES {
            xi[l] += dx[l];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small SPD tridiagonal operator (1-D Laplacian plus a shift), solved by a dense elimination.
    fn op(x: &[Row], y: &mut [Row]) {
        let n = x.len() - 1;
        for i in 0..n {
            for l in 0..LANES {
                let left = if i > 0 { x[i - 1][l] } else { 0.0 };
                y[i][l] = 2.5 * x[i][l] - left - x[i + 1][l];
            }
        }
        y[n] = [0.0; LANES];
    }

    fn dense_solve(n: usize, b: &[f64]) -> Vec<f64> {
        // Thomas on tridiag(−1, 2.5, −1).
        let (mut c, mut d) = (vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            let m = 2.5 + if i > 0 { c[i - 1] } else { 0.0 };
            c[i] = -1.0 / m;
            d[i] = (b[i] + if i > 0 { d[i - 1] } else { 0.0 }) / m;
        }
        let mut y = vec![0.0; n];
        for i in (0..n).rev() {
            y[i] = d[i] - if i + 1 < n { c[i] * y[i + 1] } else { 0.0 };
        }
        y
    }

    #[test]
    fn solves_every_lane_including_dependent_and_zero_ones() {
        let n = 200;
        let mut b = crate::stencil::zeros(n);
        for i in 0..n {
            let t = i as f64 / n as f64;
            b[i] = [1.0, t, t * t, (7.0 * t).sin(), 0.0, 2.0 - 3.0 * t, (i % 5) as f64, 0.0];
        }
        // Lane 5 is a combination of lanes 0 and 1: dependent from the start. Lanes 4 and 7 are zero.
        let mut x = crate::stencil::zeros(n);
        // Identity preconditioner, rounded to single precision as the V-cycles' output is.
        let pre = |r: &[Row], z: &mut [Row32]| {
            for (zi, ri) in z.iter_mut().zip(r) {
                *zi = ri.map(|v| v as f32);
            }
        };
        let st = block_pcg(&b, &mut x, op, pre, Until { tol: 1e-12, max_iter: 500, on_iter: |_, _| Ok(()) }).unwrap();
        assert!(st.iterations < 60, "{} iterations", st.iterations);
        for l in 0..LANES {
            let col: Vec<f64> = (0..n).map(|i| b[i][l]).collect();
            let want = dense_solve(n, &col);
            let err = (0..n).map(|i| (x[i][l] - want[i]).abs()).fold(0.0, f64::max);
            let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1.0);
            assert!(err <= 1e-10 * scale, "lane {l}: error {err:e}");
            assert!(st.rel_residual[l] <= 1e-11, "lane {l}: residual {:e}", st.rel_residual[l]);
        }
    }

    #[test]
    fn factor_drops_a_dependent_column_and_solves_the_rest() {
        let mut g = [[0.0; LANES]; LANES];
        for i in 0..LANES {
            g[i][i] = 2.0 + i as f64;
        }
        // Column 3 equal to column 1: G's rows and columns 1 and 3 equal.
        for k in 0..LANES {
            g[3][k] = g[1][k];
            g[k][3] = g[k][1];
        }
        g[3][3] = g[1][1];
        let f = Factor::new(&g);
        assert_eq!(f.rank(), LANES - 1);
        assert!(!f.live[3]);
        let mut c = [[0.0; LANES]; LANES];
        c[0][0] = 4.0;
        c[1][1] = 3.0;
        let y = f.solve(&c);
        assert!((y[0][0] - 2.0).abs() < 1e-15 && (y[1][1] - 1.0).abs() < 1e-15 && y[3][1] == 0.0);
    }
}
