//! What a bind reports: every stage's time and peak memory, and what each stage found, assembled once at
//! the end from the facts the stages return ([`Report::assemble`]). Python receives it as a dict whose
//! keys the stub's `BindReport` TypedDict lists (`_native.pyi`, checked both ways by the tests).

use super::{Computed, GridFacts, Validated};
use crate::base::BoundaryKind;
use crate::memory;
use crate::method::Method;
use crate::grid_form::GridForm;
use crate::base::{Form, Outside};
use crate::options::Options;
use crate::solve::{BlockReport, SolverKind};
use crate::voxel::Grid;
use crate::Result;
use serde::Serialize;
use std::time::Instant;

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
    pub form: Option<Form>,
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
    /// Unknowns of the coupled compact system (φ and three gradient components per interior node), or of
    /// the free boundary's factorisation (one per node of its node set).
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
    /// Whether the weights were projected onto Σw = 1, Σwc = p (Stokes with mean value data, projected harmonic;
    /// in grid form, each node row at its node).
    pub polished: bool,
    /// Grid nodes the grid form holds weights for (0 in dense form).
    pub grid_nodes: usize,
    pub stages: Vec<Stage>,
    pub seconds: f64,
    pub peak_bytes: usize,
    /// Worker threads the bind ran on: rayon's pool, one per CPU the OS lets this process use
    /// (RAYON_NUM_THREADS overrides it).
    pub threads: usize,
    pub warnings: Vec<String>,
}

impl Report {
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|_| "{}".into())
    }

    /// The report of a finished bind, from what its stages returned. `pou` is max |Σw − 1| over the final
    /// rows; `extends_mvc` whether points outside the cage read mean value coordinates (else the hat at
    /// the closest cage point).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn assemble(
        opts: &Options,
        input: &Validated,
        computed: Computed,
        form: Option<&GridForm>,
        stages: Stages,
        pou: f64,
        extends_mvc: bool,
        t0: Instant,
    ) -> Report {
        let Computed { solve, polished, grid, warnings: stage_warnings, .. } = computed;
        let GridFacts {
            grid,
            interior_nodes,
            exterior_nodes,
            unknowns,
            estimated_bytes,
            memory_budget,
            points_all_corners_inside,
            points_near_cage,
            points_outside_grid_interior,
        } = grid.unwrap_or_default();
        let solve = solve.unwrap_or_default();
        let (points, outside) = (input.pts.len(), input.points_outside);
        let mut warnings = input.cage.warnings.clone();
        warnings.extend(stage_warnings);
        let fixed = if opts.outside == Outside::Fixed { outside } else { 0 };
        if fixed > 0 {
            warnings.push(format!(
                "{outside} of {points} points lie outside the cage and were left fixed (zero weights: they stay put in the offset form)"
            ));
        } else if outside > 0 {
            warnings.push(format!(
                "{outside} of {points} points lie outside the cage; their weights extend the boundary data ({}) and still sum to 1",
                if extends_mvc { "mean value coordinates" } else { "hat at the closest cage point" }
            ));
        }
        let stages = stages.0;
        Report {
            method: Some(opts.method),
            form: Some(opts.form),
            boundary: Some(opts.boundary),
            solver: Some(opts.solver),
            resolution: opts.resolution,
            tol: opts.tol,
            grid,
            cage_vertices: input.cage.vertices.len(),
            cage_triangles: input.cage.triangles.len(),
            points,
            interior_nodes,
            exterior_nodes,
            unknowns,
            multigrid_levels: solve.multigrid_levels,
            iterations_max: solve.blocks.iter().map(|b| b.iterations).max().unwrap_or(0),
            rel_residual_max: solve.rel_residual_max(),
            blocks: solve.blocks,
            points_all_corners_inside,
            points_near_cage,
            points_outside_grid_interior,
            points_outside_cage: outside,
            partition_of_unity_error: polished.map_or(pou, |p| p.pou),
            points_fixed: fixed,
            estimated_bytes,
            memory_budget,
            linear_precision_defect: polished.map_or(0.0, |p| p.defect),
            polish_max_change: polished.map_or(0.0, |p| p.change),
            polished: polished.is_some(),
            grid_nodes: form.map_or(0, |g| g.node_weights.nrows()),
            seconds: t0.elapsed().as_secs_f64(),
            peak_bytes: stages.iter().map(|s| s.peak_bytes).max().unwrap_or(0),
            stages,
            threads: rayon::current_num_threads(),
            warnings,
        }
    }
}

/// What the solve stage found, for the report.
#[derive(Debug, Default)]
pub(super) struct SolveFacts {
    pub blocks: Vec<BlockReport>,
    pub multigrid_levels: usize,
}

impl SolveFacts {
    pub fn rel_residual_max(&self) -> f64 {
        self.blocks.iter().map(|b| b.rel_residual).fold(0.0, f64::max)
    }
}

/// The stages as they ran: each one's time and peak heap.
#[derive(Default)]
pub(super) struct Stages(Vec<Stage>);

impl Stages {
    /// Runs one stage, recording its time and peak heap if it succeeds.
    pub fn time<T>(&mut self, name: &'static str, f: impl FnOnce() -> Result<T>) -> Result<T> {
        memory::reset_peak();
        let t = Instant::now();
        let out = f()?;
        self.0.push(Stage { name, seconds: t.elapsed().as_secs_f64(), peak_bytes: memory::peak() });
        Ok(out)
    }
}
