//! Flexible preconditioned conjugate gradients on a block of `LANES` independent right-hand sides that share one
//! SPD operator. Every lane has its own step lengths; a lane that has converged (or has a zero right-hand
//! side) is frozen so its solution stops changing while the others finish.

use crate::stencil::{dot, zeros, Row, LANES};

#[derive(Debug, Clone, Copy)]
pub struct CgStats {
    pub iterations: usize,
    /// True relative residual ‖b − A x‖ / ‖b‖ per lane, recomputed after the last iteration.
    pub rel_residual: Row,
}

/// Solves A x = b lane by lane from x = 0. `on_iter(iteration, worst relative residual)` may stop the
/// solve by returning an error (cancellation).
pub fn pcg<A, P, F>(
    b: &[Row],
    x: &mut [Row],
    mut op: A,
    mut pre: P,
    tol: f64,
    max_iter: usize,
    mut on_iter: F,
) -> crate::Result<CgStats>
where
    A: FnMut(&[Row], &mut [Row]),
    P: FnMut(&[Row], &mut [Row]),
    F: FnMut(usize, f64) -> crate::Result<()>,
{
    let n = b.len() - 1;
    let bnorm = dot(b, b).map(f64::sqrt);
    x.iter_mut().for_each(|v| *v = [0.0; LANES]);
    let mut r = b.to_vec();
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
        // One pass: update x and r, and take ‖r‖² and r·z_old (for the flexible β) on the way.
        let mut rr = [0.0; LANES];
        let mut r_zold = [0.0; LANES];
        for i in 0..n {
            let (pi, qi, zi) = (&p[i], &q[i], &z[i]);
            let (xi, ri) = (&mut x[i], &mut r[i]);
            for l in 0..LANES {
                xi[l] += alpha[l] * pi[l];
                ri[l] -= alpha[l] * qi[l];
                rr[l] += ri[l] * ri[l];
                r_zold[l] += ri[l] * zi[l];
            }
        }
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
        for i in 0..n {
            for l in 0..LANES {
                p[i][l] = keep[l] * (z[i][l] + beta[l] * p[i][l]);
            }
        }
    }
    // Honest final residual: recompute it rather than trusting the recurrence.
    op(x, &mut q);
    let mut res = [0.0; LANES];
    for i in 0..n {
        for l in 0..LANES {
            let d = b[i][l] - q[i][l];
            res[l] += d * d;
        }
    }
    let mut rel = [0.0; LANES];
    for l in 0..LANES {
        rel[l] = if bnorm[l] > 0.0 { res[l].sqrt() / bnorm[l] } else { 0.0 };
    }
    Ok(CgStats { iterations: it, rel_residual: rel })
}
