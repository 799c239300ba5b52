//! The closed-form coordinates every stage builds on: mean value coordinates with the projection onto
//! Σw = 1, Σw c = p, and their exact gradient; Green coordinates. They stand on the ground floor
//! ([`crate::base`]: the cage, the triangle predicates, the transcendentals) and know nothing of grids or
//! binds.
pub(crate) mod green;
pub(crate) mod mvc;
pub(crate) mod mvc_gradient;
