//! The solve stage of a bind: every block of `LANES` handles solved with the chosen solver, blocks in
//! parallel. Harmonic coordinates solve the 7-point Laplace system (multigrid-preconditioned CG); Stokes
//! coordinates solve the coupled compact system with the solver the options name.
//!
//! Input: the domain, the boundary data of every handle, the options. Output: φ at the interior nodes per
//! block (n + 1 rows of `LANES` lanes) with its block report, and the multigrid depth.

use super::cg::{pcg, Until};
use super::direct::Direct;
use super::jacobi::jacobi;
use super::multigrid::Hierarchy;
use super::schur::schur_pcg_rhs;
use super::SchurWorkspace;
use crate::base::{Equation, SolverKind};
use crate::boundary::BoundaryData;
use crate::progress::Progress;
use crate::stencil::laplacian;
use crate::stencil::stokes::{self, coupled_residual};
use crate::stencil::{zeros, Domain, Row, LANES};
use crate::Result;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Mutex;

/// CG iteration cap when the options give none (multigrid-preconditioned CG needs 20 to 200).
const DEFAULT_CG_ITERATIONS: usize = 2000;
/// Sweep cap of the Jacobi reference when the options give none (it converges like 87/n⁴ per sweep).
const DEFAULT_JACOBI_SWEEPS: usize = 10_000_000;
/// Jacobi reports progress every this many sweeps (a report costs more than a sweep on tiny grids).
const JACOBI_REPORT_EVERY: usize = 16;

#[derive(Debug, Clone, Copy)]
pub struct SolveOptions {
    pub solver: SolverKind,
    /// Relative residual every handle's solve must reach.
    pub tol: f64,
    /// Iteration cap; `None` picks a default per solver.
    pub max_iterations: Option<usize>,
    /// Damping of the Jacobi reference.
    pub jacobi_omega: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BlockReport {
    pub first_handle: usize,
    pub handles: usize,
    pub iterations: usize,
    pub rel_residual: f64,
}

pub struct Solved {
    /// φ at the interior nodes, node-major (interior nodes x handles, row-major): each block is copied in
    /// as soon as it is solved, so only the blocks in flight are held twice, and sampling reads a
    /// corner's values as one contiguous row.
    pub phi: Vec<f64>,
    /// Per block, its report.
    pub reports: Vec<BlockReport>,
    /// Levels of the multigrid hierarchy (0 where none was built).
    pub multigrid_levels: usize,
}

/// Solves every block of handles. `tick(block, fraction)` reports each block's progress and may cancel.
pub fn solve_blocks(
    equation: Equation,
    dom: &Domain,
    bd: &BoundaryData,
    opts: &SolveOptions,
    progress: &Progress,
    tick: &(dyn Fn(usize, f64) -> Result<()> + Sync),
) -> Result<Solved> {
    let hcount = bd.handles;
    let nblocks = hcount.div_ceil(LANES);
    let tol = opts.tol;
    let report = |b: usize, iterations: usize, rel: &Row| block_report(b, hcount, iterations, rel);
    let on_cg = |b: usize| move |_: usize, rel: f64| tick(b, progress_of(rel, tol));
    // Node-major φ, filled block by block as they finish (`store`).
    let out = Mutex::new(vec![0.0; dom.n() * hcount]);
    let store = |out: &Mutex<Vec<f64>>, b: usize, phi: Vec<Row>, rep: BlockReport| -> BlockReport {
        let lanes = rep.handles;
        let mut m = out.lock().expect("no panic while storing");
        for (row, v) in m.chunks_exact_mut(hcount).zip(&phi) {
            row[b * LANES..b * LANES + lanes].copy_from_slice(&v[..lanes]);
        }
        rep
    };
    match (equation, opts.solver) {
        (Equation::Laplace, _) => {
            let mg = Hierarchy::new(dom);
            let max_iter = opts.max_iterations.unwrap_or(DEFAULT_CG_ITERATIONS);
            let reports = (0..nblocks)
                .into_par_iter()
                .map_init(
                    || mg.workspace(),
                    |ws, b| {
                        let rhs = laplacian::rhs(dom, bd, b * LANES);
                        let mut x = zeros(dom.n());
                        let st = pcg(&rhs, &mut x, |p, q| laplacian::apply(&dom.faces, p, q), |r, z| mg.vcycle(r, z, ws), Until { tol, max_iter, on_iter: on_cg(b) })?;
                        Ok(store(&out, b, x, report(b, st.iterations, &st.rel_residual)))
                    },
                )
                .collect::<Result<_>>()?;
            Ok(Solved { phi: out.into_inner().expect("no panic while storing"), reports, multigrid_levels: mg.levels.len() })
        }
        (Equation::Biharmonic, SolverKind::Multigrid) => {
            let mg = super::schur::preconditioner(dom);
            let max_iter = opts.max_iterations.unwrap_or(DEFAULT_CG_ITERATIONS);
            let reports = (0..nblocks)
                .into_par_iter()
                .map_init(
                    || SchurWorkspace::new(dom, &mg),
                    |ws, b| {
                        let rhs = stokes::schur_rhs_of_data(dom, bd, b * LANES, ws.lines());
                        let (x, st) = schur_pcg_rhs(dom, &mg, ws, &rhs, tol, max_iter, on_cg(b))?;
                        Ok(store(&out, b, x, report(b, st.iterations, &st.rel_residual)))
                    },
                )
                .collect::<Result<_>>()?;
            Ok(Solved { phi: out.into_inner().expect("no panic while storing"), reports, multigrid_levels: mg.levels.len() })
        }
        (Equation::Biharmonic, SolverKind::Jacobi) => {
            let max_iter = opts.max_iterations.unwrap_or(DEFAULT_JACOBI_SWEEPS);
            let reports = (0..nblocks)
                .into_par_iter()
                .map(|b| {
                    let (bphi, bg) = stokes::coupled_rhs(dom, bd, b * LANES);
                    let (phi, _, st) = jacobi(dom, &bphi, &bg, opts.jacobi_omega, tol, max_iter, |it, rel| {
                        if it % JACOBI_REPORT_EVERY == 0 { tick(b, progress_of(rel, tol)) } else { progress.check() }
                    })?;
                    Ok(store(&out, b, phi, report(b, st.iterations, &st.rel_residual)))
                })
                .collect::<Result<_>>()?;
            Ok(Solved { phi: out.into_inner().expect("no panic while storing"), reports, multigrid_levels: 0 })
        }
        (Equation::Biharmonic, SolverKind::Direct) => {
            let direct = Direct::factor(dom)?;
            progress.check()?;
            let reports = (0..nblocks)
                .into_par_iter()
                .map(|b| {
                    let (bphi, bg) = stokes::coupled_rhs(dom, bd, b * LANES);
                    let (phi, g) = direct.solve(&bphi, &bg);
                    let rel = coupled_residual(dom, &phi, &g, &bphi, &bg);
                    tick(b, 1.0)?;
                    Ok(store(&out, b, phi, report(b, 1, &rel)))
                })
                .collect::<Result<_>>()?;
            Ok(Solved { phi: out.into_inner().expect("no panic while storing"), reports, multigrid_levels: 0 })
        }
    }
}

/// Progress of an iterative solve from its relative residual: the fraction of the way, in orders of
/// magnitude, from 1 down to the tolerance.
fn progress_of(rel: f64, tol: f64) -> f64 {
    if rel <= tol { 1.0 } else { (rel.max(1e-300).ln() / tol.ln()).clamp(0.0, 1.0) }
}

fn block_report(b: usize, hcount: usize, iterations: usize, rel: &Row) -> BlockReport {
    let handles = LANES.min(hcount - b * LANES);
    BlockReport {
        first_handle: b * LANES,
        handles,
        iterations,
        rel_residual: rel[..handles].iter().cloned().fold(0.0, f64::max),
    }
}
