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

pub use crate::base::{Equation, SolverKind};
pub use blocks::{solve_blocks, BlockReport, SolveOptions, Solved};
pub use schur::{schur_pcg, SchurWorkspace};
