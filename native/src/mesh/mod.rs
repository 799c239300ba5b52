//! Mesh stage: reading OBJ files and turning a user's polygon cage into a validated triangle cage.
pub(crate) mod cage;
pub(crate) mod obj;
pub(crate) mod pieces;

pub use cage::validate_cage;
pub use obj::{parse_obj, read_obj, ObjMesh};
pub use pieces::piece_of_vertex;
