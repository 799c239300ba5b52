//! Mesh stage: reading OBJ files and turning a user's polygon cage into a validated triangle cage.
pub mod cage;
pub mod obj;
pub mod pieces;

pub use cage::{validate_cage, Cage};
pub use obj::{read_obj, ObjMesh};
