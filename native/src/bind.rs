//! The whole bind: cage → voxels → boundary data → solve → weights, with a report of every stage. [`bind`]
//! reads as that pipeline, one short function per stage (validate, voxelize, boundary, solve, sample); the
//! work of each lives in its own module.
//!
//! Input: cage vertices (C x 3), cage polygons, points (N x 3). Output: W (N x C, row-major, rows summing
//! to 1) and a [`Report`].

use crate::boundary::{self, BoundaryData, BoundaryKind};
use crate::coords::mvc;
use crate::coords::stokes_free::stokes_free_weights;
use crate::mesh::{validate_cage, Cage};
use crate::progress::Progress;
use crate::solve::{solve_blocks, Equation, SolveOptions, SolverKind, Solved};
use crate::stencil::{Domain, LANES};
use crate::voxel::{inside_mask, outside_flags, Grid};
use crate::weights::{max3, nan_as_infinity, polish_residuals, SamplePlan};
use crate::{memory, Error, Result};
use glam::DVec3;
use ndarray::Array2;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

pub use crate::memory::{default_budget, estimate_bytes};
pub use crate::solve::BlockReport;
pub use crate::stencil::stokes::coupled_residual;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    Stokes,
    Harmonic,
    /// Harmonic coordinates with each row projected onto Σw = 1, Σw c = p: exact, and the smoothest
    /// deformer measured (see docs/comparison.md).
    ProjectedHarmonic,
    Mvc,
}

impl Method {
    /// Every name the parser accepts: Python's `OPTION_NAMES["method"]`, which the typed stub is checked
    /// against.
    pub const NAMES: &'static [(&'static str, Method)] = &[
        ("projected_harmonic", Method::ProjectedHarmonic),
        ("stokes", Method::Stokes),
        ("harmonic", Method::Harmonic),
        ("mvc", Method::Mvc),
        ("mean_value", Method::Mvc),
    ];

    /// Whether the weights solve the Laplace equation (harmonic coordinates, projected or not).
    pub fn is_harmonic(self) -> bool {
        matches!(self, Method::Harmonic | Method::ProjectedHarmonic)
    }
}

impl std::str::FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match Self::NAMES.iter().find(|(name, _)| *name == s) {
            Some(&(_, method)) => Ok(method),
            None => Err(Error::BadOption(format!(
                "unknown method '{s}'; use \"stokes\" (biharmonic), \"projected_harmonic\" (harmonic made exact), \"harmonic\" (like Mesh Deform) or \"mvc\" (mean value, no grid)"
            ))),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Options {
    pub method: Method,
    /// Cells along the cage's longest axis, 16..=256.
    pub resolution: usize,
    pub boundary: BoundaryKind,
    pub solver: SolverKind,
    /// Relative residual every handle's solve must reach ([`DEFAULT_TOL`] unless set).
    pub tol: f64,
    /// Iteration cap; `None` picks a default per solver.
    pub max_iterations: Option<usize>,
    /// Damping of the Jacobi reference.
    pub jacobi_omega: f64,
    /// What to do with points outside the cage.
    pub outside: Outside,
    /// Refuse a bind whose estimated memory exceeds this many bytes; `None`: half the physical memory.
    pub memory_budget: Option<usize>,
}

/// Points outside the cage (winding number below 1/2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outside {
    /// Weights from the boundary data extended outside (mean value coordinates or the closest hat):
    /// finite, summing to one, continuous across the cage.
    Deform,
    /// Zero weight rows: in the offset form p' = p + W (C' − C) these points stay where they are.
    Fixed,
    /// Refuse the bind, saying how many points lie outside.
    Refuse,
}

impl Outside {
    /// Every name the parser accepts: Python's `OPTION_NAMES["outside"]`, which the typed stub is checked
    /// against.
    pub const NAMES: &'static [(&'static str, Outside)] =
        &[("deform", Outside::Deform), ("fixed", Outside::Fixed), ("refuse", Outside::Refuse)];
}

impl std::str::FromStr for Outside {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match Self::NAMES.iter().find(|(name, _)| *name == s) {
            Some(&(_, rule)) => Ok(rule),
            None => Err(Error::BadOption(format!(
                "unknown outside rule '{s}'; use \"deform\" (extend the weights), \"fixed\" (leave those points in place) or \"refuse\""
            ))),
        }
    }
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::ProjectedHarmonic,
            resolution: 64,
            boundary: BoundaryKind::Mvc,
            solver: SolverKind::Multigrid,
            tol: DEFAULT_TOL,
            max_iterations: None,
            jacobi_omega: 0.8,
            outside: Outside::Deform,
            memory_budget: None,
        }
    }
}

/// The default relative residual of every handle's solve, matched to what the weights need: Blender stores
/// them as float32 attributes (rounding 6e-8), and at 1e-8 every weight of the shipped models agrees with a
/// tol = 1e-13 solve to 7e-8 at resolution 64 and 1.5e-7 at 128, where 1e-10 cost 20% to 25% more CG
/// iterations (`scripts/bench_bind.py --tolerance-check 64 128`).
pub const DEFAULT_TOL: f64 = 1e-8;

/// Largest deviation from Σw = 1 a converged solve may show, at least 1e-6 and [`POU_PER_TOL`] × tol:
/// above it something is wrong (a bug), since the exact discrete solution reproduces constants and each
/// weight's solve is off by a few times tol at most. The deviation sums those errors over the handles:
/// 3e-7 at tol 1e-8 on the shipped models (botijo at 64), against a limit of 1e-5.
const POU_TOLERANCE: f64 = 1e-6;
const POU_PER_TOL: f64 = 1e3;

/// The partition-of-unity limit for solves to relative residual `tol` ([`POU_TOLERANCE`]).
fn pou_limit(tol: f64) -> f64 {
    POU_TOLERANCE.max(POU_PER_TOL * tol)
}

/// Calibration of the free boundary's memory check: the bytes live with the factor, as counted by
/// `solve_point_constrained`, times this, plus the weights, covers what the count leaves out (faer's
/// scratch and symbolic structure, the grid): the measured peaks were 0.76 to 1.0 of the estimate (botijo
/// at 48 and 64, the sphere at 48; they read 1.14 to 1.52 of the count alone).
const FREE_FACTOR_SAFETY: f64 = 1.5;

/// Largest linear-precision defect (over the cage diagonal) a free-boundary factorisation may leave before
/// the polish: round-off of a well-posed one is far below it.
const FREE_DEFECT_TOLERANCE: f64 = 1e-6;
/// Where each stage ends on the progress bar (the solve takes the rest, to 0.98; sampling the last 2%).
const PROGRESS_VALIDATED: f64 = 0.01;
const PROGRESS_VOXELIZED: f64 = 0.03;
const PROGRESS_BOUNDARY: f64 = 0.15;
const PROGRESS_SOLVED: f64 = 0.98;

pub const MIN_RESOLUTION: usize = 16;
pub const MAX_RESOLUTION: usize = 256;

#[derive(Debug, Clone, Serialize)]
pub struct Stage {
    pub name: &'static str,
    pub seconds: f64,
    /// Peak live heap during the stage, bytes.
    pub peak_bytes: usize,
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct Report {
    pub method: Option<Method>,
    pub boundary: Option<BoundaryKind>,
    pub solver: Option<SolverKind>,
    pub resolution: usize,
    pub tol: f64,
    pub grid: Option<Grid>,
    pub cage_vertices: usize,
    pub cage_triangles: usize,
    pub points: usize,
    pub interior_nodes: usize,
    pub exterior_nodes: usize,
    /// Unknowns of the coupled compact system (φ and three gradient components per interior node).
    pub unknowns: usize,
    pub multigrid_levels: usize,
    pub blocks: Vec<BlockReport>,
    pub iterations_max: usize,
    pub rel_residual_max: f64,
    pub points_all_corners_inside: usize,
    pub points_near_cage: usize,
    pub points_outside_grid_interior: usize,
    pub points_outside_cage: usize,
    /// max |Σ_l w_l − 1| of the weights as solved (before any polish).
    pub partition_of_unity_error: f64,
    /// Points given zero rows by `outside = fixed`.
    pub points_fixed: usize,
    /// Estimated peak memory of the bind, and the budget it was checked against (bytes).
    pub estimated_bytes: usize,
    pub memory_budget: usize,
    /// max |Σ_l w_l c_l − p| / cage diagonal as solved, before the polish (Stokes with mean value data:
    /// solver round-off; projected harmonic: the harmonic weights' own defect).
    pub linear_precision_defect: f64,
    /// Largest change of any one weight made by the polish (its correction reaches every handle).
    pub polish_max_change: f64,
    /// Whether the weights were projected onto Σw = 1, Σwc = p (Stokes with mean value data, projected harmonic).
    pub polished: bool,
    pub stages: Vec<Stage>,
    pub seconds: f64,
    pub peak_bytes: usize,
    pub warnings: Vec<String>,
}

#[derive(Debug)]
pub struct Binding {
    /// Points x cage vertices.
    pub weights: Array2<f64>,
    /// Per point: outside the cage (winding number below 1/2).
    pub outside: Vec<bool>,
    pub report: Report,
}

struct Timer {
    t: Instant,
}

impl Timer {
    fn start() -> Timer {
        memory::reset_peak();
        Timer { t: Instant::now() }
    }
    fn stop(self, name: &'static str, report: &mut Report) {
        report.stages.push(Stage { name, seconds: self.t.elapsed().as_secs_f64(), peak_bytes: memory::peak() });
    }
}

fn check_points(points: &[[f64; 3]]) -> Result<Vec<DVec3>> {
    if points.is_empty() {
        return Err(Error::BadInput("no points to bind: the mesh has no vertices".into()));
    }
    if let Some(i) = points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(Error::NonFinite { what: "mesh vertex", index: i });
    }
    Ok(points.iter().map(|p| DVec3::from_array(*p)).collect())
}

/// Binds points to a cage.
///
/// ```
/// use stokes_cage::bind::{bind, Options};
/// use stokes_cage::progress::Progress;
/// let v: Vec<[f64;3]> = (0..8).map(|i| [(i&1) as f64, ((i>>1)&1) as f64, ((i>>2)&1) as f64]).collect();
/// let f = vec![vec![0,2,3,1], vec![4,5,7,6], vec![0,1,5,4], vec![2,6,7,3], vec![0,4,6,2], vec![1,3,7,5]];
/// let opts = Options { resolution: 16, ..Options::default() };
/// let b = bind(&v, &f, &[[0.5, 0.5, 0.5]], &opts, &Progress::none()).unwrap();
/// assert!((b.weights.sum() - 1.0).abs() < 1e-8);
/// ```
pub fn bind(
    cage_vertices: &[[f64; 3]],
    cage_faces: &[Vec<i64>],
    points: &[[f64; 3]],
    opts: &Options,
    progress: &Progress,
) -> Result<Binding> {
    let t0 = Instant::now();
    let mut report = Report::for_options(opts, points.len());
    check_options(opts)?;
    let (cage, pts, outside) = validate(cage_vertices, cage_faces, points, opts.outside, &mut report)?;
    progress.report(PROGRESS_VALIDATED)?;
    let weights = if opts.method == Method::Mvc {
        mean_value_weights(&cage, &pts, &mut report)?
    } else {
        let (dom, plan) = voxelize(&cage, &pts, opts, &mut report, progress)?;
        progress.report(PROGRESS_VOXELIZED)?;
        if opts.method == Method::Stokes && opts.boundary == BoundaryKind::Free {
            let weights = free_stage(&cage, &pts, &outside, &dom, opts, &mut report, progress)?;
            return finish(weights, outside, opts.outside, report, t0, progress);
        }
        let kind = if opts.method.is_harmonic() { BoundaryKind::Clamped } else { opts.boundary };
        let (bd, extra) = boundary_stage(kind, &cage, &dom, &plan, &mut report, progress)?;
        let solved = solve_stage(opts, &dom, &bd, &mut report, progress)?;
        sample_stage(&cage, &pts, &plan, &bd, &extra, solved, kind, opts, &mut report)?
    };
    finish(weights, outside, opts.outside, report, t0, progress)
}

impl Report {
    fn for_options(opts: &Options, points: usize) -> Report {
        Report {
            method: Some(opts.method),
            boundary: Some(opts.boundary),
            solver: Some(opts.solver),
            resolution: opts.resolution,
            tol: opts.tol,
            points,
            ..Report::default()
        }
    }
}

fn check_options(opts: &Options) -> Result<()> {
    if opts.method != Method::Mvc && !(MIN_RESOLUTION..=MAX_RESOLUTION).contains(&opts.resolution) {
        return Err(Error::BadOption(format!(
            "resolution {} is out of range; use {MIN_RESOLUTION} to {MAX_RESOLUTION} cells along the cage's longest axis (64 is a good default)",
            opts.resolution
        )));
    }
    if !(opts.tol > 0.0 && opts.tol < 1.0) {
        return Err(Error::BadOption(format!("tol {} must be between 0 and 1 ({DEFAULT_TOL:e} is the default)", opts.tol)));
    }
    Ok(())
}

/// Stage "validate": the points, the cage, and which points lie outside (first, so refusing them, or an
/// entirely outside mesh, costs no solve).
fn validate(
    cage_vertices: &[[f64; 3]],
    cage_faces: &[Vec<i64>],
    points: &[[f64; 3]],
    rule: Outside,
    report: &mut Report,
) -> Result<(Cage, Vec<DVec3>, Vec<bool>)> {
    let timer = Timer::start();
    let pts = check_points(points)?;
    let cage = validate_cage(cage_vertices, cage_faces)?;
    report.cage_vertices = cage.vertices.len();
    report.cage_triangles = cage.triangles.len();
    report.warnings.extend(cage.warnings.iter().cloned());
    let outside = classify_outside(&cage, &pts, rule, report)?;
    timer.stop("validate", report);
    Ok((cage, pts, outside))
}

/// Stage "mvc": mean value coordinates in closed form, no grid.
fn mean_value_weights(cage: &Cage, pts: &[DVec3], report: &mut Report) -> Result<Array2<f64>> {
    let timer = Timer::start();
    let w = mvc::mvc_matrix(cage, pts);
    timer.stop("mvc", report);
    let mut weights =
        Array2::from_shape_vec((pts.len(), cage.vertices.len()), w).map_err(|e| Error::Internal(e.to_string()))?;
    share_welded(cage, &mut weights);
    Ok(weights)
}

/// Stage "voxelize": the grid around the cage, its interior domain, the memory check, and where each point
/// samples the grid.
fn voxelize(cage: &Cage, pts: &[DVec3], opts: &Options, report: &mut Report, progress: &Progress) -> Result<(Domain, SamplePlan)> {
    let timer = Timer::start();
    let (lo, hi) = cage.bbox();
    let grid = Grid::around(lo, hi, opts.resolution);
    report.grid = Some(grid);
    let mask = inside_mask(cage, &grid, &|| progress.is_cancelled())?;
    let dom = Domain::new(grid, &mask);
    drop(mask);
    if dom.n() == 0 {
        return Err(Error::EmptyInterior { resolution: opts.resolution });
    }
    report.interior_nodes = dom.n();
    report.exterior_nodes = dom.exterior.len();
    report.unknowns = 4 * dom.n();
    check_memory(&dom, cage.vertices.len(), pts.len(), opts, report)?;
    let plan = SamplePlan::new(&dom, pts);
    report.points_all_corners_inside = plan.all_interior;
    report.points_outside_grid_interior = plan.none_interior;
    report.points_near_cage = pts.len() - plan.all_interior - plan.none_interior;
    timer.stop("voxelize", report);
    Ok((dom, plan))
}

/// Refuses a bind whose estimated peak exceeds the budget, before anything large is allocated, naming the
/// largest resolution that fits.
fn check_memory(dom: &Domain, handles: usize, points: usize, opts: &Options, report: &mut Report) -> Result<()> {
    let budget = opts.memory_budget.unwrap_or_else(memory::default_budget);
    let parts = memory::estimate_bytes(dom.n(), dom.exterior.len(), handles, points);
    let estimate = parts.0 + parts.1 + parts.2;
    report.estimated_bytes = estimate;
    report.memory_budget = budget;
    if estimate > budget {
        let max_resolution = memory::max_resolution_within(budget, parts, opts.resolution, MIN_RESOLUTION);
        return Err(Error::TooBig { resolution: opts.resolution, estimated: estimate, budget, max_resolution });
    }
    Ok(())
}

/// Stage "boundary": every handle's values and slopes on the exterior layer, and the extra values the
/// points near the cage sample.
fn boundary_stage(
    kind: BoundaryKind,
    cage: &Cage,
    dom: &Domain,
    plan: &SamplePlan,
    report: &mut Report,
    progress: &Progress,
) -> Result<(BoundaryData, Vec<f64>)> {
    let timer = Timer::start();
    let done = AtomicU64::new(0);
    let total = dom.exterior.len().max(1) as f64;
    let bd = boundary::data_at_nodes(kind, cage, &dom.grid, &dom.exterior, &dom.exterior_needs_gradient, &|k| {
        let d = done.fetch_add(k as u64, Ordering::Relaxed) as f64;
        progress.report(PROGRESS_VOXELIZED + (PROGRESS_BOUNDARY - PROGRESS_VOXELIZED) * d / total).is_ok()
    })?;
    progress.check()?;
    let extra = plan.extra_values(kind, cage, dom);
    timer.stop("boundary", report);
    Ok((bd, extra))
}

/// Stages "solve" and "sample" of the free boundary (see `coords/stokes_free.rs`): one factorisation for
/// all handles, then the same polish as mean value data (the exact minimiser satisfies both identities;
/// the polish removes the factorisation's round-off, and a defect above round-off is an error).
fn free_stage(
    cage: &Cage,
    pts: &[DVec3],
    outside: &[bool],
    dom: &Domain,
    opts: &Options,
    report: &mut Report,
    progress: &Progress,
) -> Result<Array2<f64>> {
    let timer = Timer::start();
    // The grid-sized estimate of the voxelize stage knows nothing of the factor's fill; judge it here, from
    // the symbolic analysis, before the factor is allocated.
    let budget = opts.memory_budget.unwrap_or_else(memory::default_budget);
    let estimated = std::cell::Cell::new(report.estimated_bytes);
    let fits = |factor: usize, other: usize| -> Result<()> {
        let safety = |b: usize| (b as f64 * FREE_FACTOR_SAFETY) as usize;
        let (factor, other) = (safety(factor), safety(other));
        let weights = pts.len() * cage.vertices.len() * std::mem::size_of::<f64>();
        let estimate = factor + other + weights;
        estimated.set(estimate);
        if estimate > budget {
            let max_resolution = memory::max_resolution_for_factor(budget, (factor, other, weights), opts.resolution, MIN_RESOLUTION);
            return Err(Error::TooBig { resolution: opts.resolution, estimated: estimate, budget, max_resolution });
        }
        Ok(())
    };
    let solved = stokes_free_weights(cage, pts, outside, dom, progress, (PROGRESS_VOXELIZED, PROGRESS_SOLVED), &fits);
    report.estimated_bytes = estimated.get();
    let (w, free) = solved?;
    report.unknowns = free.nodes;
    if free.points_mvc > 0 {
        report.warnings.push(format!(
            "{} points lie in grid cells not all covered by the free-boundary nodes (outside the cage); those cells' outer corners take mean value coordinates",
            free.points_mvc
        ));
    }
    timer.stop("solve", report);
    let timer = Timer::start();
    let mut weights = Array2::from_shape_vec((pts.len(), cage.vertices.len()), w).map_err(|e| Error::Internal(e.to_string()))?;
    polish(cage, pts, &mut weights, report)?;
    if report.linear_precision_defect > FREE_DEFECT_TOLERANCE {
        return Err(Error::BadInput(format!(
            "the free-boundary weights miss linear precision by {:.1e} of the cage size: the energy is nearly singular at this \
             resolution (a thin part of the cage the grid does not resolve); raise the resolution or use boundary=\"mvc\"",
            report.linear_precision_defect
        )));
    }
    share_welded(cage, &mut weights);
    timer.stop("sample", report);
    Ok(weights)
}

/// Stage "solve": every block of handles with the chosen solver (see `solve::solve_blocks`).
fn solve_stage(opts: &Options, dom: &Domain, bd: &BoundaryData, report: &mut Report, progress: &Progress) -> Result<Solved> {
    let timer = Timer::start();
    let nblocks = bd.handles.div_ceil(LANES);
    let fractions: Vec<AtomicU64> = (0..nblocks).map(|_| AtomicU64::new(0)).collect();
    let tick = |b: usize, f: f64| -> Result<()> {
        fractions[b].store(f.to_bits(), Ordering::Relaxed);
        let mean = fractions.iter().map(|a| f64::from_bits(a.load(Ordering::Relaxed))).sum::<f64>() / nblocks as f64;
        progress.report(PROGRESS_BOUNDARY + (PROGRESS_SOLVED - PROGRESS_BOUNDARY) * mean)
    };
    let equation = if opts.method.is_harmonic() { Equation::Laplace } else { Equation::Biharmonic };
    let solve_opts = SolveOptions {
        solver: opts.solver,
        tol: opts.tol,
        max_iterations: opts.max_iterations,
        jacobi_omega: opts.jacobi_omega,
    };
    let solved = solve_blocks(equation, dom, bd, &solve_opts, progress, &tick)?;
    report.multigrid_levels = solved.multigrid_levels;
    timer.stop("solve", report);
    Ok(solved)
}

/// Stage "sample": W = the boundary part plus the trilinear samples of every solved block; Stokes weights
/// with mean value data are then polished onto the identities they satisfy exactly.
#[allow(clippy::too_many_arguments)]
fn sample_stage(
    cage: &Cage,
    pts: &[DVec3],
    plan: &SamplePlan,
    bd: &BoundaryData,
    extra: &[f64],
    solved: Solved,
    kind: BoundaryKind,
    opts: &Options,
    report: &mut Report,
) -> Result<Array2<f64>> {
    let timer = Timer::start();
    let hcount = cage.vertices.len();
    for rep in &solved.reports {
        report.iterations_max = report.iterations_max.max(rep.iterations);
        report.rel_residual_max = report.rel_residual_max.max(rep.rel_residual);
        report.blocks.push(rep.clone());
    }
    let capped = report.rel_residual_max > opts.tol;
    let polishing = !capped && (opts.method == Method::Stokes && kind == BoundaryKind::Mvc || opts.method == Method::ProjectedHarmonic);
    let interior = solved.phi;
    // Per row, folded by max (when polishing): the solved row's partition-of-unity error, its linear
    // precision defect and how far the projection moved it. Unpolished rows are checked in `finish`.
    let (w, stats) = plan.sample_rows(bd, extra, &interior, polishing.then_some((cage, pts)));
    drop(interior);
    let mut weights = Array2::from_shape_vec((pts.len(), hcount), w).map_err(|e| Error::Internal(e.to_string()))?;
    if capped {
        // A capped solve (max_iterations) is not a bug: say so, and do not hold it to partition of unity.
        report.warnings.push(format!(
            "the solver stopped at relative residual {:.2e}, above the tolerance {:.0e} (iteration cap); weights are approximate",
            report.rel_residual_max, opts.tol
        ));
    } else if polishing {
        record_polish(stats, report)?;
    }
    share_welded(cage, &mut weights);
    timer.stop("sample", report);
    Ok(weights)
}

/// The exact discrete solution with mean value data satisfies Σ_l w_l = 1 and Σ_l w_l c_l = p at every
/// point (the scheme reproduces linear functions and the data are linear-exact). The iterative solution
/// misses them slightly (6e-10 of the diagonal at resolution 128 with tol 1e-10, 2e-5 before the
/// preconditioner's clamped shift). Projecting
/// each row orthogonally onto that affine set can only bring it closer to the exact discrete solution
/// (the exact one lies in the set), so it is done, and the defect it removed is reported.
fn polish(cage: &Cage, pts: &[DVec3], w: &mut Array2<f64>, report: &mut Report) -> Result<()> {
    let diag = cage.diagonal();
    let stats = w
        .axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .zip(pts.par_iter())
        .map(|(mut row, p)| polish_row(cage, *p, row.as_slice_mut().expect("weights are row-major"), diag))
        .reduce(|| [0.0; 3], max3);
    record_polish(stats, report)
}

/// Projects one row onto Σ w = 1, Σ w c = p (`mvc::project_onto`, with the residuals it reads also giving
/// the row's errors); returns [|Σ w − 1|, the defect |Σ w c − p| over the diagonal, the largest change of
/// a weight], NaN as infinity so that folding by `max` keeps it.
fn polish_row(cage: &Cage, p: DVec3, row: &mut [f64], diag: f64) -> [f64; 3] {
    let (res, [pou, defect]) = polish_residuals(cage, mvc::moments(cage, row), p, diag);
    let change = mvc::correct(cage, res, row);
    [pou, defect, change].map(nan_as_infinity)
}

/// The polish's figures [partition-of-unity error of the solved rows, defect, largest change] into the
/// report; solved rows that do not sum to one are a bug, so an error.
fn record_polish([pou, defect, change]: [f64; 3], report: &mut Report) -> Result<()> {
    report.partition_of_unity_error = pou;
    if !pou.is_finite() || pou > pou_limit(report.tol) {
        return Err(Error::Internal(format!("solved weights do not sum to one (max deviation {pou:.3e})")));
    }
    report.polish_max_change = change;
    report.linear_precision_defect = defect;
    report.polished = true;
    Ok(())
}

/// Welded duplicates carry no faces, so their weight went to the vertex the faces use: share it equally,
/// so moving all copies together moves the mesh exactly as one vertex would.
fn share_welded(cage: &Cage, w: &mut Array2<f64>) {
    for g in &cage.weld_groups {
        for mut row in w.rows_mut() {
            let total: f64 = g.iter().map(|&i| row[i as usize]).sum();
            for &i in g {
                row[i as usize] = total / g.len() as f64;
            }
        }
    }
}

/// Which points lie outside the cage (winding number below 1/2); refuses where the rule or the input says so.
fn classify_outside(cage: &Cage, pts: &[DVec3], rule: Outside, report: &mut Report) -> Result<Vec<bool>> {
    let flags = outside_flags(cage, pts);
    let n_out = flags.iter().filter(|&&f| f).count();
    report.points_outside_cage = n_out;
    if n_out == pts.len() {
        return Err(Error::AllOutside { points: pts.len() });
    }
    if rule == Outside::Refuse && n_out > 0 {
        let first = flags.iter().position(|&f| f).unwrap_or(0);
        return Err(Error::PointsOutside { count: n_out, total: pts.len(), first });
    }
    Ok(flags)
}

fn finish(
    mut weights: Array2<f64>,
    outside: Vec<bool>,
    rule: Outside,
    mut report: Report,
    t0: Instant,
    progress: &Progress,
) -> Result<Binding> {
    // Partition of unity holds to round-off because the scheme reproduces constants; a violation means a
    // bug, so it is an error, never silently rescaled away.
    // In parallel (a serial pass over a million points' weights took 0.15 s), NaN as infinity so that
    // folding by `max` keeps it.
    let err = weights
        .axis_iter(ndarray::Axis(0))
        .into_par_iter()
        .map(|r| nan_as_infinity((r.sum() - 1.0).abs()))
        .reduce(|| 0.0, f64::max);
    if !report.polished {
        report.partition_of_unity_error = err;
    }
    // A capped solve (max_iterations) stopped above the tolerance; the grid-free MVC path has no solve.
    let capped = report.rel_residual_max > report.tol;
    if !err.is_finite() || (err > pou_limit(report.tol) && !capped) {
        return Err(Error::Internal(format!("weights do not sum to one (max deviation {err:.3e})")));
    }
    if rule == Outside::Fixed && report.points_outside_cage > 0 {
        for (mut row, _) in weights.rows_mut().into_iter().zip(&outside).filter(|(_, f)| **f) {
            row.fill(0.0);
        }
        report.points_fixed = report.points_outside_cage;
        report.warnings.push(format!(
            "{} of {} points lie outside the cage and were left fixed (zero weights: they stay put in the offset form)",
            report.points_outside_cage, report.points
        ));
    } else if report.points_outside_cage > 0 {
        report.warnings.push(format!(
            "{} of {} points lie outside the cage; their weights extend the boundary data ({}) and still sum to 1",
            report.points_outside_cage,
            report.points,
            if report.method == Some(Method::Mvc) || report.boundary == Some(BoundaryKind::Mvc) && report.method == Some(Method::Stokes) {
                "mean value coordinates"
            } else {
                "hat at the closest cage point"
            }
        ));
    }
    report.seconds = t0.elapsed().as_secs_f64();
    report.peak_bytes = report.stages.iter().map(|s| s.peak_bytes).max().unwrap_or(0);
    progress.report(1.0)?;
    Ok(Binding { weights, outside, report })
}

impl Report {
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|_| "{}".into())
    }
}
