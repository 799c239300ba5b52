//! Stokes coordinates for cage-based deformation.
//!
//! Pipeline, one module per stage: [`mesh`] (OBJ, cage validation) → [`voxel`] (grid, inside/outside) →
//! [`boundary`] (per-handle data on the exterior layer) → [`stencil`] (the compact biharmonic scheme) →
//! [`solve`] (multigrid-preconditioned CG, Jacobi and direct references) → [`weights`] (trilinear sampling)
//! → [`deform`]. [`coords`] holds the baselines (mean value and harmonic coordinates). [`bind::bind`] runs
//! the whole pipeline and reports on every stage. [`capture`] generates a cage for a mesh that has none and
//! fits cage poses to a captured mesh sequence.

// Lane loops (`for l in 0..LANES`) index several blocks in lockstep; written so, they vectorise.
#![allow(clippy::needless_range_loop)]

pub mod bind;
pub mod boundary;
pub mod capture;
pub mod coords;
pub mod deform;
pub mod error;
pub mod geometry;
pub mod memory;
pub mod mesh;
pub mod progress;
pub mod skinning;
pub mod solve;
pub mod stencil;
pub mod voxel;
pub mod weights;

#[cfg(feature = "python")]
mod python;

pub use bind::{bind, Binding, Method, Options, Report, DEFAULT_TOL};
pub use error::{Error, Result};

// The unit tests measure peaks like the Python module does; the library itself leaves the allocator alone.
#[cfg(all(test, not(feature = "python")))]
#[global_allocator]
static ALLOC: memory::Counting = memory::Counting;
