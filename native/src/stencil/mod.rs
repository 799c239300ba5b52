//! The discrete scheme on the voxel domain: topology (interior nodes, exterior layer, grid lines), the
//! compact biharmonic scheme (coupled M, its Schur complement S, its assembled matrix, its coefficients),
//! the 7-point Laplacian, and the lane vectors every operator works on.
pub mod domain;
pub mod hessian;
pub mod lanes;
pub mod laplacian;
pub mod stokes;

pub use domain::Domain;
pub use lanes::{dot, zeros, zeros32, Row, Row32, LANES};
