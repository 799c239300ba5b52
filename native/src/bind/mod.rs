//! The whole bind: cage → voxels → boundary data → solve → weights, with a report of every stage. [`bind`]
//! reads as that pipeline: it validates, asks the method's description for its [`Plan`] once, and runs
//! that plan's stages (`grid.rs`: boundary, solve, sample; the free boundary; or the closed form), each
//! returning what it found; [`Report::assemble`] builds the report once from those facts.
//!
//! Input: cage vertices (C x 3), cage polygons, points (N x 3). Output: W (N x C, row-major, rows summing
//! to 1) and a [`Report`].

mod grid;
mod polish;
mod report;

pub use report::{Report, Stage};

use crate::base::BoundaryKind;
use crate::grid_form::GridForm;
use crate::kernels::{green, mvc};
use crate::memory;
use crate::base::Cage;
use crate::mesh::validate_cage;
use crate::method::{Kernel, Plan};
use crate::base::{Form, Outside};
use crate::options::{self, Options};
use crate::progress::Progress;
use crate::stencil::Domain;
use crate::voxel::{inside_mask, outside_flags, Grid};
use crate::weights::SamplePlan;
use crate::error::Task;
use crate::{Error, Result};
use glam::DVec3;
use ndarray::Array2;
use polish::{partition_of_unity_error, pou_limit, share_welded, Polished};
use report::{SolveFacts, Stages};
use std::time::Instant;

/// Where each stage ends on the progress bar (the solve takes the rest, to 0.98; sampling the last 2%).
const PROGRESS_VALIDATED: f64 = 0.01;
const PROGRESS_VOXELIZED: f64 = 0.03;
const PROGRESS_BOUNDARY: f64 = 0.15;
const PROGRESS_SOLVED: f64 = 0.98;

#[derive(Debug)]
pub struct Binding {
    /// Points x cage vertices; empty (0 x C) when the binding is in grid form (`grid.dense()` gives them).
    pub weights: Array2<f64>,
    /// The weights through the grid, with `form = Grid`.
    pub grid: Option<GridForm>,
    /// Per point: outside the cage (winding number below 1/2).
    pub outside: Vec<bool>,
    /// The face coordinates of a method with face terms (Green coordinates).
    pub faces: Option<FaceTerms>,
    pub report: Report,
}

/// Face coordinates: ψ (points x triangles, or in grid form the grid's nodes x triangles, rows of the
/// binding's `grid`) over the cage's triangles as the bind oriented them (outward; a polygon face fanned
/// from its first corner), which the deformation must use.
#[derive(Debug, Clone)]
pub struct FaceTerms {
    pub weights: Array2<f64>,
    pub triangles: Vec<[u32; 3]>,
}

/// The validated input: the cage, the points, and which points lie outside the cage.
struct Validated {
    cage: Cage,
    pts: Vec<DVec3>,
    outside: Vec<bool>,
    points_outside: usize,
}

/// The voxelized interior, where each point samples it, and what the report says of both.
struct Voxelized {
    dom: Domain,
    plan: SamplePlan,
    facts: GridFacts,
}

/// The grid's figures for the report.
#[derive(Debug, Default)]
struct GridFacts {
    grid: Option<Grid>,
    interior_nodes: usize,
    exterior_nodes: usize,
    unknowns: usize,
    estimated_bytes: usize,
    memory_budget: usize,
    points_all_corners_inside: usize,
    points_near_cage: usize,
    points_outside_grid_interior: usize,
}

/// The weights as a plan computed them (dense, or empty beside the grid form), with what its stages found.
struct Computed {
    weights: Array2<f64>,
    form: Option<GridForm>,
    faces: Option<FaceTerms>,
    solve: Option<SolveFacts>,
    polished: Option<Polished>,
    grid: Option<GridFacts>,
    warnings: Vec<String>,
}

/// Binds points to a cage.
///
/// ```
/// use stokes_cage::{bind, Options};
/// use stokes_cage::Progress;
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
    options::check(opts)?;
    let mut stages = Stages::default();
    let input = stages.time("validate", || validate(cage_vertices, cage_faces, points, opts.outside))?;
    progress.report(PROGRESS_VALIDATED)?;
    let plan = opts.method.spec().plan(opts.boundary);
    let computed = match plan {
        Plan::ClosedForm(Kernel::MeanValue) => closed_form(&input, &mut stages)?,
        Plan::ClosedForm(Kernel::Green) => green_form(&input, opts, &mut stages, progress)?,
        Plan::Grid { equation, boundary, polish } => {
            let vox = voxelized(&input, opts, &mut stages, progress)?;
            grid::solved_weights(&input, vox, equation, boundary, polish, opts, &mut stages, progress)?
        }
        Plan::FreeBoundary => {
            let vox = voxelized(&input, opts, &mut stages, progress)?;
            grid::free_weights(&input, vox, opts, &mut stages, progress)?
        }
    };
    let extends_mvc = match plan {
        Plan::Grid { boundary, .. } => boundary == BoundaryKind::Mvc,
        Plan::ClosedForm(_) | Plan::FreeBoundary => true,
    };
    finish(opts, input, computed, stages, extends_mvc, t0, progress)
}

fn check_points(points: &[[f64; 3]]) -> Result<Vec<DVec3>> {
    if points.is_empty() {
        return Err(Error::EmptyMesh { task: Task::Bind });
    }
    if let Some(i) = points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(Error::NonFinite { what: "mesh vertex", index: i });
    }
    Ok(points.iter().map(|p| DVec3::from_array(*p)).collect())
}

/// Stage "validate": the points, the cage, and which points lie outside (first, so refusing them, or an
/// entirely outside mesh, costs no solve).
fn validate(cage_vertices: &[[f64; 3]], cage_faces: &[Vec<i64>], points: &[[f64; 3]], rule: Outside) -> Result<Validated> {
    let pts = check_points(points)?;
    let cage = validate_cage(cage_vertices, cage_faces)?;
    let outside = outside_flags(&cage, &pts);
    let points_outside = outside.iter().filter(|&&f| f).count();
    if points_outside == pts.len() {
        return Err(Error::AllOutside { points: pts.len() });
    }
    if rule == Outside::Refuse && points_outside > 0 {
        let first = outside.iter().position(|&f| f).unwrap_or(0);
        return Err(Error::PointsOutside { count: points_outside, total: pts.len(), first });
    }
    Ok(Validated { cage, pts, outside, points_outside })
}

/// Stage "mvc": mean value coordinates in closed form, no grid.
fn closed_form(input: &Validated, stages: &mut Stages) -> Result<Computed> {
    let w = stages.time("mvc", || Ok(mvc::mvc_matrix(&input.cage, &input.pts)))?;
    let mut weights = grid::shaped(w, input)?;
    share_welded(&input.cage, &mut weights);
    Ok(Computed { weights, form: None, faces: None, solve: None, polished: None, grid: None, warnings: Vec::new() })
}

/// Stage "green": vertex and face coordinates of every point inside the cage (points outside get zero
/// rows, so `outside = fixed` leaves them in place; with `deform` they are refused: the closed form has no
/// extension), or with `form = grid` at the grid nodes of the points' cells ([`green_grid`], whose nodes
/// outside the cage carry an extension, so `deform` takes points outside there).
fn green_form(input: &Validated, opts: &Options, stages: &mut Stages, progress: &Progress) -> Result<Computed> {
    if opts.outside == Outside::Deform && input.points_outside > 0 && opts.form != Form::Grid {
        let first = input.outside.iter().position(|&f| f).unwrap_or(0);
        return Err(Error::NoExtension { method: "Green", count: input.points_outside, total: input.pts.len(), first });
    }
    if opts.form == Form::Grid {
        return green_grid(input, opts, stages, progress);
    }
    let cage = &input.cage;
    let inside: Vec<DVec3> = input.pts.iter().zip(&input.outside).filter(|(_, o)| !**o).map(|(p, _)| *p).collect();
    let span = PROGRESS_SOLVED - PROGRESS_VALIDATED;
    let (phi, psi) = stages.time("green", || {
        green::green_matrices(&cage.vertices, &cage.triangles, &inside, &|f| progress.report(PROGRESS_VALIDATED + span * f))
    })?;
    let (n, c, t) = (input.pts.len(), cage.vertices.len(), cage.triangles.len());
    let (mut weights, faces) = if input.points_outside == 0 {
        // Every point inside: the kernel's buffers are the matrices (no second copy of N x (C + T)).
        (Array2::from_shape_vec((n, c), phi).expect("N x C"), Array2::from_shape_vec((n, t), psi).expect("N x T"))
    } else {
        let (mut weights, mut faces) = (Array2::zeros((n, c)), Array2::zeros((n, t)));
        let rows = input.outside.iter().enumerate().filter(|(_, o)| !**o).map(|(i, _)| i);
        for (k, i) in rows.enumerate() {
            weights.row_mut(i).assign(&ndarray::ArrayView1::from(&phi[k * c..(k + 1) * c]));
            faces.row_mut(i).assign(&ndarray::ArrayView1::from(&psi[k * t..(k + 1) * t]));
        }
        (weights, faces)
    };
    share_welded(cage, &mut weights);
    let faces = Some(FaceTerms { weights: faces, triangles: cage.triangles.clone() });
    Ok(Computed { weights, form: None, faces, solve: None, polished: None, grid: None, warnings: Vec::new() })
}

/// Green coordinates through the grid: per point the 8 nodes of its cell (the grid the grid methods use
/// at this resolution) and their trilinear coefficients; per node its φ and ψ (completed at the nodes
/// outside the cage: the extension across the nearest face). The interpolated coordinates keep Σφ = 1 and
/// the rest reproduction exactly (trilinear interpolation reproduces affine functions), but Green
/// coordinates are not trilinear: how far the interpolation strays is `scripts/green_grid.py`'s measure.
/// The face coordinates' rows (`FaceTerms::weights`) are then the nodes' too.
fn green_grid(input: &Validated, opts: &Options, stages: &mut Stages, progress: &Progress) -> Result<Computed> {
    let cage = &input.cage;
    let (lo, hi) = cage.bbox();
    let grid = Grid::around(lo, hi, opts.resolution);
    // Deform: points outside the cage take their cells too (the nodes' extension moves them); Fixed: none.
    let keep_all = vec![false; input.pts.len()];
    let skipped = if opts.outside == Outside::Deform { &keep_all } else { &input.outside };
    let (corners, coefficients, nodes) = stages.time("voxelize", || Ok(cells_of(&grid, &input.pts, skipped)))?;
    if opts.outside == Outside::Deform {
        // A point past the grid's box has no cell, and so no extension either.
        let none: Vec<usize> = (0..input.pts.len()).filter(|&i| coefficients[i].iter().sum::<f64>() == 0.0).collect();
        if let Some(&first) = none.first() {
            return Err(Error::NoExtension { method: "Green", count: none.len(), total: input.pts.len(), first });
        }
    }
    let (c, t) = (cage.vertices.len(), cage.triangles.len());
    let bytes_at = |nodes: usize| 8 * nodes * (c + t) + 72 * input.pts.len();
    let m = nodes.len();
    let at = |r: usize| bytes_at(cells_of(&Grid::around(lo, hi, r), &input.pts, skipped).2.len());
    let (bytes, budget) = memory::check_budget(opts.memory_budget, opts.resolution, bytes_at(m), memory::Growth::Computed(&at))?;
    progress.report(PROGRESS_VOXELIZED)?;
    let positions: Vec<DVec3> = nodes.iter().map(|q| grid.position(q[0], q[1], q[2])).collect();
    let span = PROGRESS_SOLVED - PROGRESS_VOXELIZED;
    let (phi, psi) = stages.time("green", || {
        green::green_matrices(&cage.vertices, &cage.triangles, &positions, &|f| progress.report(PROGRESS_VOXELIZED + span * f))
    })?;
    let mut node_weights = Array2::from_shape_vec((m, c), phi).expect("M x C");
    share_welded(cage, &mut node_weights);
    let form = GridForm { corners, coefficients, node_weights, node_positions: positions.iter().map(|p| p.to_array()).collect() };
    let faces = Some(FaceTerms { weights: Array2::from_shape_vec((m, t), psi).expect("M x T"), triangles: cage.triangles.clone() });
    let facts = GridFacts { grid: Some(grid), estimated_bytes: bytes, memory_budget: budget, ..GridFacts::default() };
    Ok(Computed { weights: Array2::zeros((0, c)), form: Some(form), faces, solve: None, polished: None, grid: Some(facts), warnings: Vec::new() })
}

/// Each point's cell corners as rows of a node list (the distinct corners, in box order) with their
/// trilinear coefficients, and the nodes' grid coordinates. Points outside the cage (`outside`) get no
/// cell (node 0, coefficients 0: the fixed rule's zero row), so only cells within the cage's box, which
/// the grid pads, are listed.
#[allow(clippy::type_complexity)]
fn cells_of(grid: &Grid, pts: &[DVec3], outside: &[bool]) -> (Vec<[u32; 8]>, Vec<[f64; 8]>, Vec<[i64; 3]>) {
    let none = [([0i64; 3], 0.0); 8];
    let cells: Vec<Option<[([i64; 3], f64); 8]>> = pts
        .iter()
        .zip(outside)
        .map(|(p, o)| {
            let cell = grid.cell_corners(*p);
            (!o && cell.iter().all(|(q, _)| grid.box_index(*q).is_some())).then_some(cell)
        })
        .collect();
    let key = |q: [i64; 3]| grid.box_index(q).unwrap_or(0);
    let mut keys: Vec<usize> = cells.iter().flatten().flat_map(|cell| cell.iter().map(|(q, _)| key(*q))).collect();
    keys.sort_unstable();
    keys.dedup();
    let row = |q: [i64; 3]| keys.binary_search(&key(q)).unwrap_or(0) as u32;
    let corners = cells.iter().map(|cell| cell.map_or([0; 8], |c| c.map(|(q, _)| row(q)))).collect();
    let coefficients = cells.iter().map(|cell| cell.unwrap_or(none).map(|(_, w)| w)).collect();
    let nodes = keys.iter().map(|&k| grid.coords(k).map(|x| x as i64)).collect();
    (corners, coefficients, nodes)
}

/// Stage "voxelize", timed, and its share of the progress bar.
fn voxelized(input: &Validated, opts: &Options, stages: &mut Stages, progress: &Progress) -> Result<Voxelized> {
    let vox = stages.time("voxelize", || voxelize(input, opts, progress))?;
    progress.report(PROGRESS_VOXELIZED)?;
    Ok(vox)
}

/// The grid around the cage, its interior domain, the memory check, and where each point
/// samples the grid.
fn voxelize(input: &Validated, opts: &Options, progress: &Progress) -> Result<Voxelized> {
    let (cage, pts) = (&input.cage, &input.pts);
    let (lo, hi) = cage.bbox();
    let grid = Grid::around(lo, hi, opts.resolution);
    let mask = inside_mask(cage, &grid, &|| progress.is_cancelled())?;
    let dom = Domain::new(grid, &mask);
    drop(mask);
    if dom.n() == 0 {
        return Err(Error::EmptyInterior { resolution: opts.resolution });
    }
    let (estimated_bytes, memory_budget) = check_memory(&dom, cage.vertices.len(), pts.len(), opts)?;
    let plan = SamplePlan::new(&dom, pts);
    let facts = GridFacts {
        grid: Some(grid),
        interior_nodes: dom.n(),
        exterior_nodes: dom.exterior.len(),
        unknowns: 4 * dom.n(),
        estimated_bytes,
        memory_budget,
        points_all_corners_inside: plan.all_interior,
        points_near_cage: pts.len() - plan.all_interior - plan.none_interior,
        points_outside_grid_interior: plan.none_interior,
    };
    Ok(Voxelized { dom, plan, facts })
}

/// Refuses a bind whose estimated peak exceeds the budget, before anything large is allocated, naming the
/// largest resolution that fits; returns (the estimate, the budget).
fn check_memory(dom: &Domain, handles: usize, points: usize, opts: &Options) -> Result<(usize, usize)> {
    let (volume, surface, fixed) = memory::estimate_bytes(dom.n(), dom.exterior.len(), handles, points);
    let growth = memory::Growth::Powers(&[(volume, 3), (surface, 2)], fixed);
    memory::check_budget(opts.memory_budget, opts.resolution, volume + surface + fixed, growth)
}

/// Holds the weights to partition of unity (it holds to round-off because the scheme reproduces
/// constants; a violation means a bug, so it is an error, never silently rescaled away), applies the
/// outside rule, and assembles the report.
fn finish(
    opts: &Options,
    input: Validated,
    mut computed: Computed,
    stages: Stages,
    extends_mvc: bool,
    t0: Instant,
    progress: &Progress,
) -> Result<Binding> {
    // Rows that `outside = fixed` zeroes (or that a closed form left zero) are not held to Σw = 1.
    let err = match &computed.form {
        Some(g) => partition_of_unity_error(&g.node_weights, None),
        None => partition_of_unity_error(&computed.weights, (opts.outside == Outside::Fixed).then_some(&input.outside[..])),
    };
    // A capped solve (max_iterations) stopped above the tolerance; the grid-free MVC path has no solve.
    let capped = computed.solve.as_ref().is_some_and(|s| s.rel_residual_max() > opts.tol);
    if !err.is_finite() || (err > pou_limit(opts.tol) && !capped) {
        return Err(Error::Internal(format!("weights do not sum to one (max deviation {err:.3e})")));
    }
    if opts.outside == Outside::Fixed && input.points_outside > 0 {
        let fixed = input.outside.iter().enumerate().filter(|(_, f)| **f).map(|(i, _)| i);
        match &mut computed.form {
            Some(g) => fixed.for_each(|i| g.coefficients[i] = [0.0; 8]),
            None => fixed.for_each(|i| computed.weights.row_mut(i).fill(0.0)),
        }
    }
    let weights = std::mem::replace(&mut computed.weights, Array2::zeros((0, 0)));
    let grid = computed.form.take();
    let faces = computed.faces.take();
    let report = Report::assemble(opts, &input, computed, grid.as_ref(), stages, err, extends_mvc, t0);
    progress.report(1.0)?;
    Ok(Binding { weights, grid, outside: input.outside, faces, report })
}
