//! The grid plans' stages after voxelizing: boundary data → solve → sample (harmonic, projected harmonic,
//! Stokes with mean value or clamped data), and the free boundary's one factorisation then polish. Each
//! returns the weights with what it found ([`Computed`]).

use super::polish::{self, share_welded, Polished};
use super::report::{SolveFacts, Stages};
use super::{Computed, Validated, Voxelized, PROGRESS_BOUNDARY, PROGRESS_SOLVED, PROGRESS_VOXELIZED};
use crate::base::BoundaryKind;
use crate::boundary::{self, BoundaryData};
use crate::memory;
use crate::grid_form::GridForm;
use crate::base::Cage;
use crate::base::Form;
use crate::options::Options;
use crate::progress::Progress;
use crate::solve::free_boundary::{stokes_free_grid_form, stokes_free_weights, FreeBind};
use crate::solve::{solve_blocks, Equation, SolveOptions, Solved, SolverKind};
use crate::stencil::Domain;
use crate::weights::SamplePlan;
use crate::stencil::LANES;
use crate::error::FreeBoundaryFailure;
use crate::{Error, Result};
use glam::DVec3;
use ndarray::Array2;
use std::sync::atomic::{AtomicU64, Ordering};

/// Calibration of the free boundary's memory check: the bytes live with the factor, as counted by
/// `solve_point_constrained`, times this, plus the weights, covers what the count leaves out (faer's
/// scratch and symbolic structure, the grid): the measured peaks were 0.76 to 1.0 of the estimate (botijo
/// at 48 and 64, the sphere at 48; they read 1.14 to 1.52 of the count alone).
const FREE_FACTOR_SAFETY: f64 = 1.5;

/// Interior nodes up to which a Stokes solve whose iterative weights miss partition of unity is redone by
/// the sparse Cholesky (resolution 32 on a cube-like cage; the factor of 60k nodes takes about a second).
const DIRECT_FALLBACK_NODES: usize = 60_000;

/// Largest linear-precision defect (over the cage diagonal) a free-boundary factorisation may leave before
/// the polish: round-off of a well-posed one is far below it.
const FREE_DEFECT_TOLERANCE: f64 = 1e-6;

/// Boundary data of `kind`, a solve of `equation` per handle, trilinear sampling, and (with `polish`, and
/// unless an iteration cap stopped a solve early) the polish.
#[allow(clippy::too_many_arguments)]
pub(super) fn solved_weights(
    input: &Validated,
    vox: Voxelized,
    equation: Equation,
    kind: BoundaryKind,
    polish: bool,
    opts: &Options,
    stages: &mut Stages,
    progress: &Progress,
) -> Result<Computed> {
    let Voxelized { dom, plan, facts } = vox;
    let (bd, extra) = stages.time("boundary", || {
        let done = AtomicU64::new(0);
        let total = dom.exterior.len().max(1) as f64;
        let bd = boundary::data_at_nodes(kind, &input.cage, &dom.grid, &dom.exterior, &dom.exterior_needs_gradient, &|k| {
            let d = done.fetch_add(k as u64, Ordering::Relaxed) as f64;
            progress.report(PROGRESS_VOXELIZED + (PROGRESS_BOUNDARY - PROGRESS_VOXELIZED) * d / total).is_ok()
        })?;
        progress.check()?;
        // The corners points near or outside the cage sample beyond the exterior layer.
        let extra = boundary::values_at(kind, &input.cage, &dom.grid, &plan.extra);
        Ok((bd, extra))
    })?;
    let solved = stages.time("solve", || solve(equation, opts, &dom, &bd, progress))?;
    let sampled = stages.time("sample", || sample(input, &dom, &plan, &bd, &extra, solved, polish, opts));
    let computed = match sampled {
        // The only internal error sampling raises: the solved rows missed partition of unity. The
        // iterative Stokes solve meets its residual, but on a grid that barely resolves part of the cage
        // the Schur complement is ill-conditioned enough that its error is not (a jittered box at 16: 3e-6
        // at tol 1e-12, where the direct solve is exact to 3e-10). Small grids then take the exact solve.
        // Jacobi (the paper's prototype) is asked for by name: it is not swapped, the error says what to do.
        Err(Error::Internal(why)) if equation == Equation::Biharmonic && opts.solver != SolverKind::Direct => {
            if opts.solver != SolverKind::Multigrid || dom.n() > DIRECT_FALLBACK_NODES {
                return Err(Error::InexactSolve { why });
            }
            let exact = Options { solver: SolverKind::Direct, ..opts.clone() };
            let solved = stages.time("solve", || solve(equation, &exact, &dom, &bd, progress))?;
            let mut computed = stages.time("sample", || sample(input, &dom, &plan, &bd, &extra, solved, polish, &exact))?;
            computed.warnings.push(format!(
                "the iterative solve's weights missed partition of unity on this grid ({why}); solved exactly (sparse Cholesky) instead"
            ));
            Ok(computed)
        }
        other => other,
    };
    computed.map(|c| Computed { grid: Some(facts), ..c })
}

/// Stage "sample" of the grid plans: the rows (or the grid form), polished where the plan says and no
/// iteration cap stopped a solve early, welded vertices sharing their weight.
#[allow(clippy::too_many_arguments)]
fn sample(
    input: &Validated,
    dom: &Domain,
    plan: &SamplePlan,
    bd: &BoundaryData,
    extra: &[f64],
    solved: Solved,
    polish: bool,
    opts: &Options,
) -> Result<Computed> {
    let Solved { phi, reports, multigrid_levels } = solved;
    let facts_solve = SolveFacts { blocks: reports, multigrid_levels };
    let capped = facts_solve.rel_residual_max() > opts.tol;
    let polishing = polish && !capped;
    let mut warnings = Vec::new();
    if capped {
        // A capped solve (max_iterations) is not a bug: say so, and do not hold it to partition of unity.
        warnings.push(format!(
            "the solver stopped at relative residual {:.2e}, above the tolerance {:.0e} (iteration cap); weights are approximate",
            facts_solve.rel_residual_max(),
            opts.tol
        ));
    }
    let (weights, form, polished) = if opts.form == Form::Grid {
        // The node rows, polished at their nodes: their interpolation is then exact everywhere.
        let mut g = plan.grid_form(dom, bd, extra, &phi);
        drop(phi);
        let polished = if polishing { Some(polish_nodes(&input.cage, &mut g, opts.tol)?) } else { None };
        share_welded(&input.cage, &mut g.node_weights);
        (Array2::zeros((0, input.cage.vertices.len())), Some(g), polished)
    } else {
        let (w, stats) = plan.sample_rows(bd, extra, &phi, polishing.then_some((&input.cage, &input.pts[..])));
        drop(phi);
        let mut weights = shaped(w, input)?;
        let polished = if polishing { Some(polish::checked(stats, opts.tol)?) } else { None };
        share_welded(&input.cage, &mut weights);
        (weights, None, polished)
    };
    Ok(Computed { weights, form, faces: None, solve: Some(facts_solve), polished, grid: None, warnings })
}

/// Projects every node row of the grid form onto Σu = 1, Σu c = x_j at its node.
fn polish_nodes(cage: &Cage, g: &mut GridForm, tol: f64) -> Result<Polished> {
    let at: Vec<DVec3> = g.node_positions.iter().map(|x| DVec3::from_array(*x)).collect();
    polish::polish(cage, &at, &mut g.node_weights, tol)
}

/// Every block of handles with the chosen solver (see `solve::solve_blocks`), the progress bar shared
/// among the blocks.
fn solve(equation: Equation, opts: &Options, dom: &Domain, bd: &BoundaryData, progress: &Progress) -> Result<Solved> {
    let nblocks = bd.handles.div_ceil(LANES);
    let fractions: Vec<AtomicU64> = (0..nblocks).map(|_| AtomicU64::new(0)).collect();
    let tick = |b: usize, f: f64| -> Result<()> {
        fractions[b].store(f.to_bits(), Ordering::Relaxed);
        let mean = fractions.iter().map(|a| f64::from_bits(a.load(Ordering::Relaxed))).sum::<f64>() / nblocks as f64;
        progress.report(PROGRESS_BOUNDARY + (PROGRESS_SOLVED - PROGRESS_BOUNDARY) * mean)
    };
    let solve_opts = SolveOptions { solver: opts.solver, tol: opts.tol, max_iterations: opts.max_iterations, jacobi_omega: opts.jacobi_omega };
    solve_blocks(equation, dom, bd, &solve_opts, progress, &tick)
}

/// The free boundary (see `solve/free_boundary.rs`): one factorisation for all handles, then the same
/// polish as mean value data (the exact minimiser satisfies both identities; the polish removes the
/// factorisation's round-off, and a defect above round-off is an error).
pub(super) fn free_weights(input: &Validated, vox: Voxelized, opts: &Options, stages: &mut Stages, progress: &Progress) -> Result<Computed> {
    let Voxelized { dom, mut facts, .. } = vox;
    let (cage, pts) = (&input.cage, &input.pts);
    /// Dense rows, or the grid form.
    enum Free {
        Rows(Vec<f64>),
        Grid(GridForm),
    }
    let (w, free) = stages.time("solve", || {
        // The grid-sized estimate of the voxelize stage knows nothing of the factor's fill; judge it here,
        // from the symbolic analysis, before the factor is allocated.
        let budget = facts.memory_budget;
        let estimated = std::cell::Cell::new(facts.estimated_bytes);
        let fits = |factor: usize, other: usize| -> Result<()> {
            let safety = |b: usize| (b as f64 * FREE_FACTOR_SAFETY) as usize;
            let (factor, other) = (safety(factor), safety(other));
            let weights = pts.len() * cage.vertices.len() * std::mem::size_of::<f64>();
            let estimate = factor + other + weights;
            estimated.set(estimate);
            let growth = memory::Growth::Powers(&[(factor, 4), (other, 3)], weights);
            memory::check_budget(Some(budget), opts.resolution, estimate, growth).map(|_| ())
        };
        let bind = FreeBind {
            cage,
            pts,
            outside: &input.outside,
            dom: &dom,
            progress,
            progress_span: (PROGRESS_VOXELIZED, PROGRESS_SOLVED),
            fits: &fits,
        };
        let solved = if opts.form == Form::Grid {
            let (g, free) = stokes_free_grid_form(&bind)?;
            (Free::Grid(g), free)
        } else {
            let (w, free) = stokes_free_weights(&bind)?;
            (Free::Rows(w), free)
        };
        facts.estimated_bytes = estimated.get();
        Ok(solved)
    })?;
    facts.unknowns = free.nodes;
    let mut warnings = Vec::new();
    if free.points_mvc > 0 {
        warnings.push(format!(
            "{} points lie in grid cells not all covered by the free-boundary nodes (outside the cage); those cells' outer corners take mean value coordinates",
            free.points_mvc
        ));
    }
    stages.time("sample", || {
        let (mut weights, mut form) = match w {
            Free::Rows(w) => (shaped(w, input)?, None),
            Free::Grid(g) => (Array2::zeros((0, cage.vertices.len())), Some(g)),
        };
        let polished = match &mut form {
            Some(g) => polish_nodes(cage, g, opts.tol)?,
            None => polish::polish(cage, pts, &mut weights, opts.tol)?,
        };
        if polished.defect > FREE_DEFECT_TOLERANCE {
            return Err(Error::FreeBoundary(FreeBoundaryFailure::Imprecise { defect: polished.defect }));
        }
        match &mut form {
            Some(g) => share_welded(cage, &mut g.node_weights),
            None => share_welded(cage, &mut weights),
        }
        Ok(Computed { weights, form, faces: None, solve: None, polished: Some(polished), grid: Some(facts), warnings })
    })
}

/// The (points x handles) matrix of a row-major buffer.
pub(super) fn shaped(w: Vec<f64>, input: &Validated) -> Result<Array2<f64>> {
    Array2::from_shape_vec((input.pts.len(), input.cage.vertices.len()), w).map_err(|e| Error::Internal(e.to_string()))
}
