//! The default biharmonic solve for one block of handles: eliminate the gradients (Schur complement S of
//! the coupled system, SPD), then block CG on S preconditioned by two Poisson V-cycles (Braess-Peisker:
//! S ≈ L²/2).
//!
//! The Laplacian of those V-cycles is stiffened next to the cage: L_c = L + β·diag(m), m_i the number of
//! face neighbours of node i outside the cage, β = [`CLAMPED_SHIFT`]. S carries the clamped condition (value
//! and slope given), under which a missing neighbour mirrors evenly (ghost u₋₁ = u₁, as in S = L² + 2e₁e₁ᵀ
//! for the 1-D five-point scheme), while L² with Dirichlet L is the simply supported plate (ghost u₋₁ = −u₁):
//! its rows next to the boundary are too soft, and that mismatch is what made CG's iterations grow with the
//! resolution. The shift restores most of it at no cost per iteration (the Galerkin coarse levels inherit
//! it): on the armadillo at 64, 25 CG iterations instead of 43.
//!
//! The preconditioner is L_c W L_c, so its inverse is L_c⁻¹ W⁻¹ L_c⁻¹, with W = diag(1 + γ m_i) and
//! γ = [`BETWEEN_WEIGHT`] < 0: a second free term at the same rows. In 1-D, L_c W L_c's corner is
//! L² + β[4+β, −1; −1, 0] + γ(L_c e₁)(L_c e₁)ᵀ, and β = 1, γ = −1/3 makes its first row exactly that of
//! L² + 2e₁e₁ᵀ; a shift alone cannot, since it leaves −β off the diagonal. One scale per node, applied
//! between the V-cycles, so it costs nothing.
//!
//! Input: the coupled right-hand sides (b_φ, b_g) of a block. Output: φ at the interior nodes.

use super::{block_cg, cg, multigrid};
use crate::stencil::stokes::{self, LineScratch};
use crate::stencil::{laplacian, zeros, Domain, Row};

/// β of L_c = L + β·diag(missing face neighbours). Measured, not derived. Alone (W = I), on the shipped
/// models (armadillo at 32 to 96, arm, botijo, cactus, sphere at 48) 0.75 to 1 is best and equally so
/// (0.8: 25 iterations at 64 where 0 needs 43, 2 needs 35 and 4 needs 60); spreading part of it over the
/// missing edge neighbours gained nothing. With [`BETWEEN_WEIGHT`], 1.5.
pub const CLAMPED_SHIFT: f64 = 1.5;

/// γ of W = diag(1 + γ m) between the two V-cycles (module header). Measured with [`CLAMPED_SHIFT`] on the
/// shipped models (tolerance 1e-10, `examples/solve_kernels`): β = 1.5, γ = −0.2 against the shift alone
/// (β = 0.8, γ = 0): armadillo 23 against 25 CG iterations at 64 and 30 against 35 at 128; sphere 29/33
/// and 40/46; botijo 27/29 and 36/40; arm 21/23 and 28/32; cactus 20/20 and 26/28. Never more. β = 1.2,
/// γ = −0.15 and β = 2, γ = −0.25 to −0.3 were 1 to 2 iterations worse at 128, β = 3, γ = −0.35 seven.
pub const BETWEEN_WEIGHT: f64 = -0.2;
/// 1 + γ m stays at least this (γ m would reach −1.2 at a node with all six face neighbours outside).
const BETWEEN_FLOOR: f64 = 0.2;

/// The preconditioner's hierarchy: Poisson multigrid on L_c (module header).
pub fn preconditioner(dom: &Domain) -> multigrid::Hierarchy {
    let n = dom.n() as u32;
    let missing: Vec<f64> = dom.faces.iter().map(|f| f.iter().filter(|&&j| j == n).count() as f64).collect();
    let diag: Vec<f64> = missing.iter().map(|m| laplacian::CENTER + CLAMPED_SHIFT * m).collect();
    let between: Vec<f64> = missing.iter().map(|m| 1.0 / (1.0 + BETWEEN_WEIGHT * m).max(BETWEEN_FLOOR)).collect();
    multigrid::Hierarchy::with_diagonal(dom, &diag).with_scale_between(&between)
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

/// The default solver for one block of handles: eliminate the gradients (Schur complement S, SPD), run
/// block CG (`block_cg`: the block's lanes share their search directions) on S preconditioned by two
/// V-cycles of `mg`, the hierarchy [`preconditioner`] builds. Returns φ at the interior nodes.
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
    let st = block_cg::block_pcg(
        rhs,
        &mut x,
        |p, q| stokes::apply_schur(dom, p, q, &mut lines.borrow_mut()),
        |r, z| mg.vcycle_twice(r, z, mws),
        cg::Until { tol, max_iter, on_iter },
    )?;
    Ok((x, st))
}
