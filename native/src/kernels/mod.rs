//! Kernels every stage builds on, the bottom layer: triangle predicates (closest point, distance, solid
//! angle, intersections), mean value coordinates in closed form with the projection onto Σw = 1,
//! Σw c = p, and their exact gradient; Green coordinates in closed form; the transcendentals they call, the
//! same bits on every platform (`math`). They know nothing of grids or binds.
pub mod geometry;
pub mod green;
pub mod math;
pub mod mvc;
pub mod mvc_gradient;
