//! Voxel stage: a regular node grid around the cage and the inside/outside classification of its nodes.
pub mod grid;
pub mod winding;

pub use grid::Grid;
pub use winding::{inside_mask, outside_flags};
