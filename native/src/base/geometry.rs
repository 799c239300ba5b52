//! Geometric predicates on triangles, shared by the voxelization (winding numbers), the boundary data
//! (closest points) and Generate Cage (clearance, self-intersection).
//!
//! Inputs are points and triangles as `DVec3` corners; outputs are scalars or yes/no answers, with the
//! tolerances each predicate states.

use super::math;
use glam::DVec3;

/// Closest point on triangle abc to p, as barycentric coordinates.
pub fn closest_barycentric(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> [f64; 3] {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return [0.0, 1.0, 0.0];
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return [1.0 - v, v, 0.0];
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return [0.0, 0.0, 1.0];
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return [1.0 - w, 0.0, w];
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return [0.0, 1.0 - w, w];
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    [1.0 - v - w, v, w]
}

/// Distance from p to triangle abc.
pub fn point_triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let w = closest_barycentric(p, a, b, c);
    (a * w[0] + b * w[1] + c * w[2] - p).length()
}

/// Solid angle of triangle abc seen from p (van Oosterom and Strackee), signed by orientation; the sum
/// over a closed surface is 4π times its winding number at p.
pub fn solid_angle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (a, b, c) = (a - p, b - p, c - p);
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let det = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * math::atan2(det, den)
}

pub fn triangles_intersect(a: &[DVec3; 3], b: &[DVec3; 3]) -> bool {
    // Early out: all of one triangle strictly on one side of the other's plane.
    let one_side = |t: &[DVec3; 3], o: &[DVec3; 3]| {
        let n = (t[1] - t[0]).cross(t[2] - t[0]);
        let eps = 1e-12 * n.length() * (o[0] - t[0]).length().max(1e-300);
        let d = o.map(|p| n.dot(p - t[0]));
        d.iter().all(|&x| x > eps) || d.iter().all(|&x| x < -eps)
    };
    if one_side(a, b) || one_side(b, a) {
        return false;
    }
    (0..3).any(|k| segment_hits_triangle(a[k], a[(k + 1) % 3], b)) || (0..3).any(|k| segment_hits_triangle(b[k], b[(k + 1) % 3], a))
}

/// Two triangles sharing exactly one vertex overlap if an edge of one, not through the shared vertex,
/// crosses the other.
pub fn shared_vertex_overlap(a: &[DVec3; 3], b: &[DVec3; 3], ia: [u32; 3], ib: [u32; 3]) -> bool {
    let sa = (0..3).find(|&k| ib.contains(&ia[k])).unwrap_or(0);
    let sb = (0..3).find(|&k| ia.contains(&ib[k])).unwrap_or(0);
    segment_hits_triangle(a[(sa + 1) % 3], a[(sa + 2) % 3], b) || segment_hits_triangle(b[(sb + 1) % 3], b[(sb + 2) % 3], a)
}

/// Whether segment pq crosses triangle t (Möller-Trumbore, with 1e-9 slack on the barycentrics).
pub fn segment_hits_triangle(p: DVec3, q: DVec3, t: &[DVec3; 3]) -> bool {
    let d = q - p;
    let e1 = t[1] - t[0];
    let e2 = t[2] - t[0];
    let h = d.cross(e2);
    let det = e1.dot(h);
    let scale = e1.length() * e2.length() * d.length();
    if det.abs() <= 1e-12 * scale {
        return false; // parallel: coplanar overlaps are caught by the other edges or the flip test
    }
    let inv = 1.0 / det;
    let s = p - t[0];
    let bu = s.dot(h) * inv;
    if !(-1e-9..=1.0 + 1e-9).contains(&bu) {
        return false;
    }
    let qv = s.cross(e1);
    let bv = d.dot(qv) * inv;
    if bv < -1e-9 || bu + bv > 1.0 + 1e-9 {
        return false;
    }
    let tt = e2.dot(qv) * inv;
    (-1e-9..=1.0 + 1e-9).contains(&tt)
}
