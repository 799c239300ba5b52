//! Stokes coordinates for cage-based deformation.
//!
//! Pipeline, one module per stage: `mesh` (OBJ, cage validation) → `voxel` (grid, inside/outside) →
//! `boundary` (per-handle data on the exterior layer) → `stencil` (the compact biharmonic scheme and the
//! Laplacian, with their right-hand sides) → `solve` (multigrid-preconditioned CG, Jacobi and direct
//! references, the free boundary's factorisation) → `weights` (trilinear sampling) → [`deform`], all built
//! on `kernels` (triangle predicates, mean value coordinates). [`method`] describes each coordinate method
//! once and [`options`] each option; [`bind()`] runs the plan a method's description gives and reports on
//! every stage. [`capture`] generates a cage for a mesh that has none and fits cage poses to a captured
//! mesh sequence; [`skinning`] fits game-engine skin weights and bones to a binding.
//!
//! The stages are internal (`pub(crate)`); the public API is what this page lists.

// Lane loops (`for l in 0..LANES`) index several blocks in lockstep; written so, they vectorise.
#![allow(clippy::needless_range_loop)]

pub mod bind;
pub mod capture;
pub mod deform;
pub mod error;
pub mod grid_form;
pub mod memory;
pub mod mesh;
pub mod method;
pub mod options;
pub mod progress;
pub mod skinning;

pub(crate) mod boundary;
pub(crate) mod kernels;
pub(crate) mod solve;
pub(crate) mod stencil;
pub(crate) mod voxel;
pub(crate) mod weights;

#[cfg(feature = "python")]
mod python;

pub use bind::{bind, Binding, FaceTerms, Report, Stage};
pub use boundary::BoundaryKind;
pub use error::{Error, Result};
pub use grid_form::GridForm;
pub use kernels::green::face_vectors;
pub use method::{Method, MethodSpec, METHODS};
pub use options::{Form, Options, Outside, DEFAULT_TOL, MAX_RESOLUTION, MIN_RESOLUTION, OPTIONS};
pub use solve::{BlockReport, Equation, SolverKind};
pub use voxel::winding::winding_number;
pub use voxel::Grid;

#[doc(hidden)]
pub use solve::kernel_timings;

// The unit tests measure peaks like the Python module does; the library itself leaves the allocator alone.
#[cfg(all(test, not(feature = "python")))]
#[global_allocator]
static ALLOC: memory::Counting = memory::Counting;
