//! Flexible preconditioned conjugate gradients on a block of `LANES` independent right-hand sides that share one
//! SPD operator. Every lane has its own step lengths; a lane that has converged (or has a zero right-hand
//! side) is frozen so its solution stops changing while the others finish.

use crate::stencil::{dot, zeros, Row, LANES};
use multiversion::multiversion;

#[derive(Debug, Clone, Copy)]
pub struct CgStats {
    pub iterations: usize,
    /// True relative residual ‖b − A x‖ / ‖b‖ per lane, recomputed after the last iteration.
    pub rel_residual: Row,
}

/// When a CG solve stops: every lane at relative residual `tol`, or after `max_iter` iterations; and
/// `on_iter(iteration, worst relative residual)`, called after each iteration, which may stop it by
/// returning an error (cancellation).
pub struct Until<F> {
    pub tol: f64,
    pub max_iter: usize,
    pub on_iter: F,
}

/// The start both CGs share: x = 0, r = b, and ‖b‖ per lane.
pub(super) fn start(b: &[Row], x: &mut [Row]) -> (Vec<Row>, Row) {
    x.iter_mut().for_each(|v| *v = [0.0; LANES]);
    (b.to_vec(), dot(b, b).map(f64::sqrt))
}

/// Solves A x = b lane by lane from x = 0.
pub fn pcg<A, P, F>(b: &[Row], x: &mut [Row], mut op: A, mut pre: P, until: Until<F>) -> crate::Result<CgStats>
where
    A: FnMut(&[Row], &mut [Row]),
    P: FnMut(&[Row], &mut [Row]),
    F: FnMut(usize, f64) -> crate::Result<()>,
{
    let Until { tol, max_iter, mut on_iter } = until;
    let n = b.len() - 1;
    let (mut r, bnorm) = start(b, x);
    let mut z = zeros(n);
    let mut q = zeros(n);
    pre(&r, &mut z);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut active = [false; LANES];
    for l in 0..LANES {
        active[l] = bnorm[l] > 0.0;
    }
    let mut it = 0;
    while it < max_iter && active.iter().any(|&a| a) {
        op(&p, &mut q);
        let pq = dot(&p, &q);
        let mut alpha = [0.0; LANES];
        for l in 0..LANES {
            if active[l] && pq[l] > 0.0 {
                alpha[l] = rz[l] / pq[l];
            }
        }
        let (rr, r_zold) = step_x_r(&mut x[..n], &mut r[..n], &p[..n], &q[..n], &z[..n], &alpha);
        it += 1;
        let mut worst: f64 = 0.0;
        for l in 0..LANES {
            if active[l] {
                let rel = rr[l].sqrt() / bnorm[l];
                if rel <= tol || pq[l] <= 0.0 {
                    active[l] = false;
                } else {
                    worst = worst.max(rel);
                }
            }
        }
        on_iter(it, worst)?;
        if !active.iter().any(|&a| a) {
            break;
        }
        // Flexible (Polak-Ribière) β = rₖ₊₁·(zₖ₊₁ − zₖ) / rₖ·zₖ: identical to Fletcher-Reeves for a fixed
        // preconditioner, and robust to one that rounds (the single-precision V-cycles).
        pre(&r, &mut z);
        let rz_new = dot(&r, &z);
        let mut beta = [0.0; LANES];
        let mut keep = [0.0; LANES];
        for l in 0..LANES {
            if active[l] {
                keep[l] = 1.0;
                beta[l] = if rz[l] != 0.0 { ((rz_new[l] - r_zold[l]) / rz[l]).max(0.0) } else { 0.0 };
            }
            rz[l] = rz_new[l];
        }
        step_p(&mut p[..n], &z[..n], &beta, &keep);
    }
    let rr = recompute_residual(b, x, &mut r, &mut q, op);
    Ok(CgStats { iterations: it, rel_residual: relative(&rr, &bnorm) })
}

/// r = b − A x, recomputed rather than trusted from the recurrence; returns ‖r‖² per lane. `q` is scratch.
pub(super) fn recompute_residual(b: &[Row], x: &[Row], r: &mut [Row], q: &mut [Row], mut op: impl FnMut(&[Row], &mut [Row])) -> Row {
    let n = b.len() - 1;
    op(x, q);
    for ((ri, bi), qi) in r.iter_mut().zip(b).zip(q.iter()) {
        *ri = std::array::from_fn(|l| bi[l] - qi[l]);
    }
    r[n] = [0.0; LANES];
    dot(&r[..n], &r[..n])
}

/// ‖r‖ / ‖b‖ per lane from ‖r‖² and ‖b‖ (0 where b is).
pub(super) fn relative(rr: &Row, bnorm: &Row) -> Row {
    std::array::from_fn(|l| if bnorm[l] > 0.0 { rr[l].sqrt() / bnorm[l] } else { 0.0 })
}

/// x += α p, r −= α q in one pass, returning ‖r‖² and r·z (z the previous preconditioned residual, for
/// the flexible β). AVX2 copy chosen at run time, as for the V-cycle; the sums run in the same order.
#[multiversion(targets("x86_64+avx+avx2"))]
fn step_x_r(x: &mut [Row], r: &mut [Row], p: &[Row], q: &[Row], z: &[Row], alpha: &Row) -> (Row, Row) {
    let mut rr = [0.0; LANES];
    let mut r_zold = [0.0; LANES];
    for ((((xi, ri), pi), qi), zi) in x.iter_mut().zip(r.iter_mut()).zip(p).zip(q).zip(z) {
        for l in 0..LANES {
            xi[l] += alpha[l] * pi[l];
            ri[l] -= alpha[l] * qi[l];
            rr[l] += ri[l] * ri[l];
            r_zold[l] += ri[l] * zi[l];
        }
    }
    (rr, r_zold)
}

/// p = keep · (z + β p), lane by lane (keep 0 freezes a converged lane).
#[multiversion(targets("x86_64+avx+avx2"))]
fn step_p(p: &mut [Row], z: &[Row], beta: &Row, keep: &Row) {
    for (pi, zi) in p.iter_mut().zip(z) {
        for l in 0..LANES {
            pi[l] = keep[l] * (zi[l] + beta[l] * pi[l]);
        }
    }
}
