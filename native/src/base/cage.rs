//! The cage as every stage takes it: validated, closed, outward-oriented triangles over the user's vertices
//! (`mesh/cage.rs` builds it), with what the closed forms precompute; its box, volume and winding number.

use super::geometry::solid_angle;
use glam::DVec3;

#[derive(Debug, Clone)]
pub struct Cage {
    pub vertices: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Every fan triangulation of every face, weighted 1/(number of fans): a triangle face is itself
    /// with weight 1, a quad both of its triangulations with 1/2 each. Mean value coordinates and hat
    /// functions integrate over this weighted surface, so they do not depend on which diagonal a quad
    /// happened to get (a cube's centre gets exactly equal weights), and it is still a closed cycle, so
    /// partition of unity and linear precision are untouched.
    pub sym_triangles: Vec<([u32; 3], f64)>,
    /// The edges of `sym_triangles` (vertex pairs, each once) and, per triangle, the edge opposite each of
    /// its corners: the closed form of mean value coordinates needs one angle per edge, which its two (or,
    /// with fans, more) triangles then share.
    pub sym_edges: Vec<[u32; 2]>,
    pub sym_triangle_edges: Vec<[u32; 3]>,
    /// Things that were repaired, for the report.
    pub warnings: Vec<String>,
    /// Groups of vertices welded together (first = the one the faces use). Their weights are shared
    /// equally after the bind, so every input vertex stays a handle.
    pub weld_groups: Vec<Vec<u32>>,
    /// Vertex centroid and the inverse Gram matrix of [c − centroid, 1], used to keep mean value
    /// coordinates exactly linearly precise in floating point.
    pub centroid: DVec3,
    pub gram_inverse: [[f64; 4]; 4],
    /// The vertices minus the centroid, one array per axis: the per-point projections loop over these,
    /// and the loops vectorise.
    pub centered: [Vec<f64>; 3],
}

impl Cage {
    pub fn bbox(&self) -> (DVec3, DVec3) {
        bbox(&self.vertices)
    }

    pub fn diagonal(&self) -> f64 {
        let (lo, hi) = self.bbox();
        (hi - lo).length()
    }

    /// Signed volume enclosed by the triangles (positive for outward normals).
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }
}

pub fn bbox(points: &[DVec3]) -> (DVec3, DVec3) {
    points.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), p| {
        (lo.min(*p), hi.max(*p))
    })
}

/// Generalized winding number of the triangle surface at `p` (van Oosterom-Strackee solid angles / 4π).
pub fn winding_number(cage: &Cage, p: DVec3) -> f64 {
    let mut total = 0.0;
    for t in &cage.triangles {
        let [a, b, c] = t.map(|i| cage.vertices[i as usize]);
        total += solid_angle(p, a, b, c);
    }
    total / (4.0 * std::f64::consts::PI)
}

