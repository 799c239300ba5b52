//! The paper's iteration: Jacobi sweeps on the coupled compact system M x = b, damped.
//!
//! x ← x + ω D⁻¹ (b − M x) with D = diag(48 for φ rows, 4 for gradient rows). Undamped (ω = 1) it
//! diverges: the checkerboard mode is amplified by about −1.5 per sweep. With ω ≤ 0.8 it converges to the
//! direct solution, but the slowest mode decays like 87/n⁴ per sweep, so this is a reference for tiny
//! grids, not a solver.

use crate::stencil::stokes::{apply_coupled, CENTER, PADE_CENTER};
use crate::stencil::{zeros, Domain, Row, LANES};

#[derive(Debug, Clone, Copy)]
pub struct JacobiStats {
    pub iterations: usize,
    pub rel_residual: Row,
}

/// Runs damped Jacobi from zero until every lane's relative residual is at most `tol` or `max_iter`
/// sweeps. Returns (φ, g, stats). `on_iter` may cancel.
pub fn jacobi<F>(
    dom: &Domain,
    bphi: &[Row],
    bg: &[Vec<Row>; 3],
    omega: f64,
    tol: f64,
    max_iter: usize,
    mut on_iter: F,
) -> crate::Result<(Vec<Row>, [Vec<Row>; 3], JacobiStats)>
where
    F: FnMut(usize, f64) -> crate::Result<()>,
{
    let n = dom.n();
    let mut phi = zeros(n);
    let mut g = [zeros(n), zeros(n), zeros(n)];
    let mut yphi = zeros(n);
    let mut yg = [zeros(n), zeros(n), zeros(n)];
    let mut bn = [0.0; LANES];
    for i in 0..n {
        for l in 0..LANES {
            bn[l] += bphi[i][l] * bphi[i][l] + (0..3).map(|a| bg[a][i][l] * bg[a][i][l]).sum::<f64>();
        }
    }
    let bn = bn.map(f64::sqrt);
    let mut it = 0;
    let mut rel = [0.0; LANES];
    loop {
        apply_coupled(dom, &phi, &g, &mut yphi, &mut yg);
        let mut rn = [0.0; LANES];
        for i in 0..n {
            for l in 0..LANES {
                let rp = bphi[i][l] - yphi[i][l];
                rn[l] += rp * rp;
                for a in 0..3 {
                    let rg = bg[a][i][l] - yg[a][i][l];
                    rn[l] += rg * rg;
                }
            }
        }
        let mut worst: f64 = 0.0;
        for l in 0..LANES {
            rel[l] = if bn[l] > 0.0 { rn[l].sqrt() / bn[l] } else { 0.0 };
            worst = worst.max(rel[l]);
        }
        if worst <= tol || it >= max_iter || !worst.is_finite() {
            break;
        }
        for i in 0..n {
            for l in 0..LANES {
                phi[i][l] += omega * (bphi[i][l] - yphi[i][l]) / CENTER;
                for a in 0..3 {
                    g[a][i][l] += omega * (bg[a][i][l] - yg[a][i][l]) / PADE_CENTER;
                }
            }
        }
        it += 1;
        on_iter(it, worst)?;
    }
    Ok((phi, g, JacobiStats { iterations: it, rel_residual: rel }))
}
