//! The core's ground floor: what every stage stands on and nothing stands under. The validated [`Cage`]
//! (and its winding number), the option names a bind runs with ([`choices`]), the triangle predicates
//! ([`geometry`]) and the transcendentals, the same bits on every platform ([`math`]). Modules here import
//! only each other and the error type; the stages import them, never the reverse.
pub(crate) mod cage;
pub(crate) mod choices;
pub(crate) mod geometry;
pub(crate) mod math;

pub use cage::{bbox, winding_number, Cage};
pub use choices::{BoundaryKind, Equation, Form, Outside, SolverKind};
