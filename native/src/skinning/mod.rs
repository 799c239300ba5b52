//! Skinning for export: linear blend skinning weights fitted to the cage deformer ([`fit_skinning`]), so a
//! rig of one translation-only bone per cage vertex reproduces it in game engines and glTF/FBX viewers.
//! [`rigid_bones`] fits a rig within a bone budget instead (rigid bones, Le and Deng 2012).
//! [`simplex_lsq`] is the per-vertex solver: least squares on the probability simplex.

pub mod fit_skinning;
pub mod rigid_bones;
pub mod simplex_lsq;
