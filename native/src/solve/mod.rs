//! Solve stage: three solvers over the same discrete system, so each can check the others.
//! - `multigrid` (default): CG on the Schur complement S, preconditioned by two Poisson V-cycles
//!   (Braess-Peisker: S ≈ L²/2), handle blocks in parallel.
//! - `jacobi`: the paper's iteration on the coupled system, damped (undamped diverges); tiny grids only.
//! - `direct`: sparse Cholesky of the coupled matrix M (faer), exact; small grids, the reference.
pub mod cg;
pub mod direct;
pub mod jacobi;
pub mod multigrid;

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    Multigrid,
    Jacobi,
    Direct,
}

impl std::str::FromStr for SolverKind {
    type Err = crate::Error;
    fn from_str(s: &str) -> crate::Result<Self> {
        match s {
            "multigrid" | "mg" | "auto" => Ok(SolverKind::Multigrid),
            "jacobi" => Ok(SolverKind::Jacobi),
            "direct" | "cholesky" => Ok(SolverKind::Direct),
            _ => Err(crate::Error::BadOption(format!(
                "unknown solver '{s}'; use \"multigrid\" (fast, default), \"direct\" (sparse Cholesky, small grids) or \"jacobi\" (damped, reference on tiny grids)"
            ))),
        }
    }
}

use crate::stencil::stokes::{self, LineScratch, Row};
use crate::stencil::Domain;

/// Per-thread scratch for [`schur_pcg`].
pub struct SchurWorkspace {
    mg: multigrid::Workspace,
    lines: LineScratch,
    tmp: Vec<Row>,
}

impl SchurWorkspace {
    pub fn new(dom: &Domain, mg: &multigrid::Hierarchy) -> Self {
        SchurWorkspace { mg: mg.workspace(), lines: LineScratch::new(dom), tmp: stokes::zeros(dom.n()) }
    }
}

/// The default solver for one block of handles: eliminate the gradients (Schur complement S, SPD), run CG
/// on S preconditioned by two Poisson V-cycles (S ≈ L²/2). Returns φ at the interior nodes.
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
    let mut x = stokes::zeros(dom.n());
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
