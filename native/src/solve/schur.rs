//! The default biharmonic solve for one block of handles: eliminate the gradients (Schur complement S of
//! the coupled system, SPD), then CG on S preconditioned by two Poisson V-cycles (Braess-Peisker: S ≈ L²/2).
//!
//! The Laplacian of those V-cycles is stiffened next to the cage: L_c = L + β·diag(m), m_i the number of
//! face neighbours of node i outside the cage, β = [`CLAMPED_SHIFT`]. S carries the clamped condition (value
//! and slope given), under which a missing neighbour mirrors evenly (ghost u₋₁ = u₁, as in S = L² + 2e₁e₁ᵀ
//! for the 1-D five-point scheme), while L² with Dirichlet L is the simply supported plate (ghost u₋₁ = −u₁):
//! its rows next to the boundary are too soft, and that mismatch is what made CG's iterations grow with the
//! resolution. The shift restores most of it at no cost per iteration (the Galerkin coarse levels inherit
//! it): on the armadillo at 64, 25 CG iterations instead of 43.
//!
//! Input: the coupled right-hand sides (b_φ, b_g) of a block. Output: φ at the interior nodes.

use super::{cg, multigrid};
use crate::stencil::stokes::{self, LineScratch};
use crate::stencil::{laplacian, zeros, Domain, Row};

/// β of L_c = L + β·diag(missing face neighbours). Measured, not derived: on the shipped models (armadillo at
/// 32 to 96, arm, botijo, cactus, sphere at 48) 0.75 to 1 is best and equally so (0.8: 25 iterations at 64
/// where 0 needs 43, 2 needs 35 and 4 needs 60); spreading part of it over the missing edge neighbours
/// gained nothing.
pub const CLAMPED_SHIFT: f64 = 0.8;

/// The preconditioner's hierarchy: Poisson multigrid on L_c (module header).
pub fn preconditioner(dom: &Domain) -> multigrid::Hierarchy {
    let n = dom.n() as u32;
    let diag: Vec<f64> = dom
        .faces
        .iter()
        .map(|f| laplacian::CENTER + CLAMPED_SHIFT * f.iter().filter(|&&j| j == n).count() as f64)
        .collect();
    multigrid::Hierarchy::with_diagonal(dom, &diag)
}

/// Per-thread scratch for [`schur_pcg`].
pub struct SchurWorkspace {
    mg: multigrid::Workspace,
    lines: LineScratch,
}

impl SchurWorkspace {
    pub fn new(dom: &Domain, mg: &multigrid::Hierarchy) -> Self {
        SchurWorkspace { mg: mg.workspace(), lines: LineScratch::new(dom) }
    }

    /// The line-solve scratch, for `stokes::schur_rhs`.
    pub fn lines(&mut self) -> &mut LineScratch {
        &mut self.lines
    }
}

/// The default solver for one block of handles: eliminate the gradients (Schur complement S, SPD), run CG
/// on S preconditioned by two V-cycles of `mg`, the hierarchy [`preconditioner`] builds. Returns φ at the
/// interior nodes.
#[allow(clippy::too_many_arguments)]
pub fn schur_pcg(
    dom: &Domain,
    mg: &multigrid::Hierarchy,
    ws: &mut SchurWorkspace,
    bphi: &[Row],
    bg: &[Vec<Row>; 3],
    tol: f64,
    max_iter: usize,
    on_iter: impl FnMut(usize, f64) -> crate::Result<()>,
) -> crate::Result<(Vec<Row>, cg::CgStats)> {
    let rhs = stokes::schur_rhs(dom, bphi, bg, &mut ws.lines);
    schur_pcg_rhs(dom, mg, ws, &rhs, tol, max_iter, on_iter)
}

/// [`schur_pcg`] from the Schur right-hand side (`stokes::schur_rhs`), so that a caller can drop the
/// coupled right-hand sides, four vectors, before the iteration (128 MB at resolution 128 on two threads).
#[allow(clippy::too_many_arguments)]
pub fn schur_pcg_rhs(
    dom: &Domain,
    mg: &multigrid::Hierarchy,
    ws: &mut SchurWorkspace,
    rhs: &[Row],
    tol: f64,
    max_iter: usize,
    on_iter: impl FnMut(usize, f64) -> crate::Result<()>,
) -> crate::Result<(Vec<Row>, cg::CgStats)> {
    let mut x = zeros(dom.n());
    let SchurWorkspace { mg: mws, lines } = ws;
    let lines = std::cell::RefCell::new(lines);
    let st = cg::pcg(
        rhs,
        &mut x,
        |p, q| stokes::apply_schur(dom, p, q, &mut lines.borrow_mut()),
        |r, z| mg.vcycle_twice(r, z, mws),
        tol,
        max_iter,
        on_iter,
    )?;
    Ok((x, st))
}
