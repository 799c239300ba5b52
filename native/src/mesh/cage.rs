//! Cage validation: a polygon cage (triangles, quads, n-gons) becomes a closed, edge-manifold,
//! consistently and outward-oriented triangle cage, or a clear error naming the first offending edge/face.
//!
//! Input: vertices (C x 3), faces (index lists, any length >= 3). Output: [`Cage`] with the same vertices
//! (so handle l of the weights is cage vertex l) and a fan triangulation of every face.

use crate::error::{Error, Result};
use glam::DVec3;
use std::collections::HashMap;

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
    /// Things that were repaired, for the report.
    pub warnings: Vec<String>,
    /// Vertex centroid and the inverse Gram matrix of [c − centroid, 1], used to keep mean value
    /// coordinates exactly linearly precise in floating point.
    pub centroid: DVec3,
    pub gram_inverse: [[f64; 4]; 4],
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

/// Validates a polygon cage and triangulates it.
///
/// ```
/// use stokes_cage::mesh::validate_cage;
/// let v = [[0.,0.,0.],[1.,0.,0.],[0.,1.,0.],[0.,0.,1.]];
/// let f = vec![vec![0,2,1], vec![0,1,3], vec![0,3,2], vec![1,2,3]];
/// let cage = validate_cage(&v, &f).unwrap();
/// assert!(cage.signed_volume() > 0.0);
/// ```
pub fn validate_cage(vertices: &[[f64; 3]], faces: &[Vec<i64>]) -> Result<Cage> {
    if vertices.len() < 4 || faces.len() < 4 {
        return Err(Error::TooSmall { vertices: vertices.len(), faces: faces.len() });
    }
    if let Some(i) = vertices.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(Error::NonFinite { what: "cage vertex", index: i });
    }
    let verts: Vec<DVec3> = vertices.iter().map(|p| DVec3::from_array(*p)).collect();
    let (lo, hi) = bbox(&verts);
    let diag = (hi - lo).length();
    if diag <= 0.0 {
        return Err(Error::BadInput("all cage vertices are at one position; the cage encloses no volume".into()));
    }

    let mut polys: Vec<Vec<u32>> = Vec::with_capacity(faces.len());
    for (fi, f) in faces.iter().enumerate() {
        if f.len() < 3 {
            return Err(Error::DegenerateFace { face: fi, reason: "fewer than 3 corners" });
        }
        let mut poly = Vec::with_capacity(f.len());
        for &i in f {
            if i < 0 || i as usize >= verts.len() {
                return Err(Error::IndexOutOfRange { face: fi, index: i, vertex_count: verts.len() });
            }
            poly.push(i as u32);
        }
        let mut sorted = poly.clone();
        sorted.sort_unstable();
        sorted.dedup();
        if sorted.len() != poly.len() {
            return Err(Error::DegenerateFace { face: fi, reason: "a vertex is used twice in the face" });
        }
        // Newell's area vector works for non-planar n-gons too.
        let mut n = DVec3::ZERO;
        for k in 0..poly.len() {
            let a = verts[poly[k] as usize];
            let b = verts[poly[(k + 1) % poly.len()] as usize];
            n += a.cross(b);
        }
        if 0.5 * n.length() <= 1e-14 * diag * diag {
            return Err(Error::DegenerateFace { face: fi, reason: "zero area" });
        }
        polys.push(poly);
    }

    check_edges(&polys)?;

    let mut triangles = Vec::with_capacity(polys.iter().map(|p| p.len() - 2).sum());
    let mut sym_triangles = Vec::new();
    for p in &polys {
        for k in 1..p.len() - 1 {
            triangles.push([p[0], p[k], p[k + 1]]);
        }
        let fans = if p.len() == 3 { 1 } else { p.len() };
        for s in 0..fans {
            for k in 1..p.len() - 1 {
                let at = |q: usize| p[(s + q) % p.len()];
                sym_triangles.push(([at(0), at(k), at(k + 1)], 1.0 / fans as f64));
            }
        }
    }
    let centroid = verts.iter().copied().sum::<DVec3>() / verts.len() as f64;
    let mut gram = glam::DMat4::ZERO;
    for v in &verts {
        let a = (*v - centroid).extend(1.0);
        gram += glam::DMat4::from_cols(a * a.x, a * a.y, a * a.z, a * a.w);
    }
    if gram.determinant().abs() <= 1e-300 {
        return Err(Error::BadInput("all cage vertices lie in one plane; the cage encloses no volume".into()));
    }
    let gi = gram.inverse();
    let gram_inverse = std::array::from_fn(|r| std::array::from_fn(|c| gi.col(c)[r]));
    let mut cage = Cage { vertices: verts, triangles, sym_triangles, warnings: Vec::new(), centroid, gram_inverse };
    let vol = cage.signed_volume();
    if vol < 0.0 {
        for t in cage.triangles.iter_mut() {
            t.swap(1, 2);
        }
        for (t, _) in cage.sym_triangles.iter_mut() {
            t.swap(1, 2);
        }
        cage.warnings.push(
            "the cage's normals pointed inward; all faces were flipped for the bind (the cage object is unchanged)"
                .into(),
        );
    }
    Ok(cage)
}

/// Every undirected edge must be used by exactly two faces, once in each direction.
fn check_edges(polys: &[Vec<u32>]) -> Result<()> {
    // (min, max) -> list of (face, forward?)
    let mut edges: HashMap<(u32, u32), Vec<(usize, bool)>> = HashMap::new();
    let mut order: Vec<(u32, u32)> = Vec::new();
    for (fi, p) in polys.iter().enumerate() {
        for k in 0..p.len() {
            let (a, b) = (p[k], p[(k + 1) % p.len()]);
            let key = (a.min(b), a.max(b));
            let e = edges.entry(key).or_default();
            if e.is_empty() {
                order.push(key);
            }
            e.push((fi, a < b));
        }
    }
    let open = order.iter().filter(|k| edges[k].len() == 1).count();
    // Report in face order so the first message is deterministic and points at the earliest problem.
    for key in &order {
        let uses = &edges[key];
        match uses.len() {
            1 => {
                let (fi, fwd) = uses[0];
                let (a, b) = if fwd { *key } else { (key.1, key.0) };
                return Err(Error::OpenEdge { a, b, face: fi, boundary_edges: open });
            }
            2 if uses[0].1 == uses[1].1 => {
                let (a, b) = if uses[0].1 { *key } else { (key.1, key.0) };
                return Err(Error::InconsistentOrientation { a, b, face1: uses[0].0, face2: uses[1].0 });
            }
            2 => {}
            n => return Err(Error::NonManifoldEdge { a: key.0, b: key.1, faces: n }),
        }
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Unit cube [0,1]^3 as 6 outward quads.
    pub fn cube() -> (Vec<[f64; 3]>, Vec<Vec<i64>>) {
        let v = (0..8).map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64]).collect();
        let f = vec![
            vec![0, 2, 3, 1],
            vec![4, 5, 7, 6],
            vec![0, 1, 5, 4],
            vec![2, 6, 7, 3],
            vec![0, 4, 6, 2],
            vec![1, 3, 7, 5],
        ];
        (v, f)
    }

    #[test]
    fn cube_quads_are_triangulated_outward() {
        let (v, f) = cube();
        let c = validate_cage(&v, &f).unwrap();
        assert_eq!(c.triangles.len(), 12);
        assert!((c.signed_volume() - 1.0).abs() < 1e-12);
        assert!(c.warnings.is_empty());
    }

    #[test]
    fn flipped_cage_is_fixed_and_reported() {
        let (v, mut f) = cube();
        for p in f.iter_mut() {
            p.reverse();
        }
        let c = validate_cage(&v, &f).unwrap();
        assert!((c.signed_volume() - 1.0).abs() < 1e-12);
        assert_eq!(c.warnings.len(), 1);
    }

    #[test]
    fn every_validation_error_is_produced() {
        let (v, f) = cube();
        // open: drop a face
        let e = validate_cage(&v, &f[1..]).unwrap_err();
        assert!(matches!(e, Error::OpenEdge { boundary_edges: 4, .. }), "{e}");
        assert!(e.to_string().contains("not closed"));
        // non-manifold: a duplicated face shares its edges three or more times
        let mut g = f.clone();
        g.push(f[0].clone());
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::NonManifoldEdge { faces: 3, .. }));
        // one face flipped
        let mut g = f.clone();
        g[2].reverse();
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::InconsistentOrientation { .. }));
        // repeated corner
        let mut g = f.clone();
        g[0] = vec![0, 2, 2, 1];
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::DegenerateFace { face: 0, .. }));
        // zero area: collapse a face's corners onto a line
        let mut w = v.clone();
        w[2] = [0.0, 0.0, 0.0];
        w[3] = [1.0, 0.0, 0.0];
        assert!(matches!(validate_cage(&w, &f).unwrap_err(), Error::DegenerateFace { reason: "zero area", .. }));
        // index out of range and negative
        let mut g = f.clone();
        g[0][0] = 8;
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::IndexOutOfRange { index: 8, .. }));
        g[0][0] = -1;
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::IndexOutOfRange { index: -1, .. }));
        // non-finite
        let mut w = v.clone();
        w[5][1] = f64::NAN;
        assert!(matches!(validate_cage(&w, &f).unwrap_err(), Error::NonFinite { index: 5, .. }));
        // too small
        assert!(matches!(validate_cage(&v[..3], &f).unwrap_err(), Error::TooSmall { .. }));
        // fewer than 3 corners
        let mut g = f.clone();
        g[0] = vec![0, 1];
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::DegenerateFace { .. }));
        // all vertices at one spot
        let w = vec![[1.0, 1.0, 1.0]; 8];
        assert!(matches!(validate_cage(&w, &f).unwrap_err(), Error::BadInput(_)));
    }
}
