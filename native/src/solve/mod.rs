//! Solve stage: three solvers over the same discrete system, so each can check the others.
//! - `multigrid` (default): CG on the Schur complement S, preconditioned by two Poisson V-cycles
//!   (Braess-Peisker: S ≈ L²/2), handle blocks in parallel.
//! - `jacobi`: the paper's iteration on the coupled system, damped (undamped diverges); tiny grids only.
//! - `direct`: sparse Cholesky of the coupled matrix M (faer), exact; small grids, the reference.
//!
//! [`solve_blocks`] (in `blocks.rs`) picks among them for a bind and runs every block of handles.
pub mod block_cg;
pub mod blocks;
pub mod cg;
pub mod direct;
pub mod free_boundary;
pub mod jacobi;
pub mod kernel_timings;
pub mod multigrid;
pub mod point_constrained;
pub mod schur;
#[cfg(test)]
mod numerics_tests;

pub use blocks::{solve_blocks, BlockReport, Equation, SolveOptions, Solved};
pub use schur::{schur_pcg, SchurWorkspace};

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    Multigrid,
    Jacobi,
    Direct,
}

impl SolverKind {
    /// Every name the parser accepts: Python's `OPTION_NAMES["solver"]`, which the typed stub is checked
    /// against.
    pub const NAMES: &'static [(&'static str, SolverKind)] = &[
        ("multigrid", SolverKind::Multigrid),
        ("mg", SolverKind::Multigrid),
        ("auto", SolverKind::Multigrid),
        ("direct", SolverKind::Direct),
        ("cholesky", SolverKind::Direct),
        ("jacobi", SolverKind::Jacobi),
    ];
}

impl std::str::FromStr for SolverKind {
    type Err = crate::Error;
    fn from_str(s: &str) -> crate::Result<Self> {
        match Self::NAMES.iter().find(|(name, _)| *name == s) {
            Some(&(_, kind)) => Ok(kind),
            None => Err(crate::Error::BadOption(format!(
                "unknown solver '{s}'; use \"multigrid\" (fast, default), \"direct\" (sparse Cholesky, small grids) or \"jacobi\" (damped, reference on tiny grids)"
            ))),
        }
    }
}

