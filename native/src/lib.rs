//! Stokes coordinates for cage-based deformation.
//!
//! Pipeline, one module per stage: `mesh` (OBJ, cage validation) → `voxel` (grid, inside/outside) →
//! `boundary` (per-handle data on the exterior layer) → `stencil` (the compact biharmonic scheme and the
//! Laplacian, with their right-hand sides) → `solve` (multigrid-preconditioned CG, Jacobi and direct
//! references, the free boundary's factorisation) → `weights` (trilinear sampling) → `deform`, all built
//! on `kernels` (mean value and Green coordinates), which stand on `base`, the ground floor (the [`Cage`],
//! the option names, the triangle predicates). `method` describes each coordinate method once and
//! `options` each option; [`bind()`] runs the plan a method's description gives and reports on every
//! stage. `capture` generates a cage for a mesh that has none and fits cage poses to a captured mesh
//! sequence; `skinning` fits game-engine skin weights and bones to a binding.
//!
//! Every module is internal (`pub(crate)`); the public API is what this page re-exports. No module imports
//! one that imports it back (`scripts/module_cycles.py` checks the graph).

// Lane loops (`for l in 0..LANES`) index several blocks in lockstep; written so, they vectorise.
#![allow(clippy::needless_range_loop)]

pub(crate) mod base;
pub(crate) mod error;
pub(crate) mod method;
pub(crate) mod options;
pub(crate) mod progress;
pub(crate) mod memory;

pub(crate) mod mesh;
pub(crate) mod kernels;
pub(crate) mod voxel;
pub(crate) mod boundary;
pub(crate) mod stencil;
pub(crate) mod solve;
pub(crate) mod weights;
pub(crate) mod bind;
pub(crate) mod grid_form;
pub(crate) mod deform;

pub(crate) mod capture;
pub(crate) mod skinning;

#[cfg(feature = "python")]
mod python;

// The bind and what it is run with.
pub use base::{bbox, winding_number, BoundaryKind, Cage, Equation, Form, Outside, SolverKind};
pub use bind::{bind, Binding, FaceTerms, Report, Stage};
pub use error::{Error, Flatness, FreeBoundaryFailure, Limit, Location, Mismatch, Result, Task};
pub use method::{Method, MethodSpec, METHODS};
pub use options::{Options, DEFAULT_TOL, MAX_RESOLUTION, MIN_RESOLUTION, OPTIONS};
pub use progress::Progress;
pub use solve::BlockReport;
pub use voxel::Grid;
// Reading and checking meshes.
pub use mesh::{parse_obj, piece_of_vertex, read_obj, validate_cage, ObjMesh};
// Deforming: the dense weights, the grid form, the face terms.
pub use deform::{deform, deform_offset, deform_stack};
pub use grid_form::GridForm;
pub use kernels::green::face_vectors;
// Performance capture and skinning.
pub use capture::fit_sequence::{fit_cage_sequence, FitReport, SequenceFit};
pub use capture::generate_cage::{clearance, generate_cage, topology, triangles_intersect, CageOptions, CageReport, GeneratedCage};
pub use skinning::fit_skinning::{fit_skinning, Skinning, SkinningInput, SkinningOptions, SkinningReport, DEFAULT_REGULARIZATION};
pub use skinning::simplex_lsq::simplex_lsq;
// Memory: the counting allocator a binary installs, and what it counts.
pub use memory::{current as heap_current, default_budget, peak as heap_peak, peak_resident, reset_peak as reset_heap_peak, system_memory, Counting, SystemMemory, SYSTEM_SOURCE};

#[doc(hidden)]
pub use solve::kernel_timings;

// The unit tests measure peaks like the Python module does; the library itself leaves the allocator alone.
#[cfg(all(test, not(feature = "python")))]
#[global_allocator]
static ALLOC: memory::Counting = memory::Counting;
