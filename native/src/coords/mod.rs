//! Baseline coordinates, also offered to users: mean value coordinates (closed form, no grid) and
//! harmonic coordinates (the same grid with the 7-point Laplacian, what Blender's Mesh Deform computes).
pub mod harmonic;
pub mod mvc;
