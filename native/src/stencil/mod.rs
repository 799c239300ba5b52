//! The discrete operators on the voxel domain: topology (interior nodes, exterior layer, grid lines),
//! the compact biharmonic scheme (coupled M and its Schur complement S) and the 7-point Laplacian.
pub mod domain;
pub mod stokes;

pub use domain::Domain;

/// Right-hand sides are solved in blocks of this many handles, laid innermost ([node][lane]) so one
/// stencil pass serves the whole block with SIMD and every neighbour gather is one cache line.
pub const LANES: usize = 8;
