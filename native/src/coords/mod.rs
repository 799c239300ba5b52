//! Baseline coordinates, also offered to users: mean value coordinates (closed form, no grid) and
//! harmonic coordinates (the same grid with the 7-point Laplacian, what Blender's Mesh Deform computes),
//! and the exact gradient of mean value coordinates that the boundary data take their slopes from.
pub mod harmonic;
pub mod mvc;
pub mod mvc_gradient;
pub mod stokes_free;
