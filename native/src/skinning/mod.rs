//! Skinning for export: linear blend skinning weights fitted to the cage deformer ([`fit_skinning`]), so a
//! rig of one translation-only bone per cage vertex reproduces it in game engines and glTF/FBX viewers.
//! [`simplex_lsq`] is the per-vertex solver: least squares on the probability simplex.

pub mod fit_skinning;
pub mod simplex_lsq;
