//! The default biharmonic solve for one block of handles: eliminate the gradients (Schur complement S of
//! the coupled system, SPD), then CG on S preconditioned by two Poisson V-cycles (Braess-Peisker: S ≈ L²/2).
//!
//! Input: the coupled right-hand sides (b_φ, b_g) of a block. Output: φ at the interior nodes.

use super::{cg, multigrid};
use crate::stencil::stokes::{self, LineScratch};
use crate::stencil::{zeros, Domain, Row};

/// Per-thread scratch for [`schur_pcg`].
pub struct SchurWorkspace {
    mg: multigrid::Workspace,
    lines: LineScratch,
    tmp: Vec<Row>,
}

impl SchurWorkspace {
    pub fn new(dom: &Domain, mg: &multigrid::Hierarchy) -> Self {
        SchurWorkspace { mg: mg.workspace(), lines: LineScratch::new(dom), tmp: zeros(dom.n()) }
    }
}

/// The default solver for one block of handles: eliminate the gradients (Schur complement S, SPD), run CG
/// on S preconditioned by two Poisson V-cycles (S ≈ L²/2). Returns φ at the interior nodes.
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
    let mut x = zeros(dom.n());
    let SchurWorkspace { mg: mws, lines, tmp } = ws;
    let lines = std::cell::RefCell::new(lines);
    let st = cg::pcg(
        &rhs,
        &mut x,
        |p, q| stokes::apply_schur(dom, p, q, &mut lines.borrow_mut()),
        |r, z| {
            mg.vcycle(r, tmp, mws);
            mg.vcycle(tmp, z, mws);
        },
        tol,
        max_iter,
        on_iter,
    )?;
    Ok((x, st))
}
