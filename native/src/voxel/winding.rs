//! Inside/outside of grid nodes by winding number.
//!
//! For a closed oriented triangle surface the winding number w(x) is 1 inside, 0 outside (and counts
//! overlaps). Per grid column along z we cast one ray and add ±1 for every signed crossing above the node:
//! O(columns x triangles) instead of O(nodes x triangles). Where a column passes within round-off of a
//! triangle edge the crossing count is ambiguous, so that column falls back to the generalized winding
//! number (sum of solid angles, Jacobson et al. 2013), which is exact for any position off the surface.
//! A node counts as inside when w >= 1/2; nodes within round-off of the surface count as outside (they then
//! carry boundary data, which is the cage's own value there).

use super::Grid;
use crate::geometry::{point_triangle_distance, solid_angle};
use crate::mesh::Cage;
use glam::DVec3;
use rayon::prelude::*;

/// Nodes closer to the surface than this fraction of the cage's diagonal count as on it (so outside), and
/// rays that pass this close to a triangle edge fall back to the generalized winding number.
const ON_SURFACE: f64 = 1e-10;

/// Generalized winding number of the triangle surface at `p` (van Oosterom-Strackee solid angles / 4π).
pub fn winding_number(cage: &Cage, p: DVec3) -> f64 {
    let mut total = 0.0;
    for t in &cage.triangles {
        let [a, b, c] = t.map(|i| cage.vertices[i as usize]);
        total += solid_angle(p, a, b, c);
    }
    total / (4.0 * std::f64::consts::PI)
}

/// Distance from p to the nearest cage triangle.
pub fn distance_to_surface(cage: &Cage, p: DVec3) -> f64 {
    cage.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| cage.vertices[i as usize]);
            point_triangle_distance(p, a, b, c)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Inside mask over all grid nodes (box order). `cancel` is polled once per column batch.
pub fn inside_mask(cage: &Cage, grid: &Grid, cancel: &(dyn Fn() -> bool + Sync)) -> crate::Result<Vec<bool>> {
    let [nx, ny, nz] = grid.dims;
    let eps = ON_SURFACE * cage.diagonal();
    // Triangles projected to xy with their z-plane, precomputed once.
    struct Tri {
        a: DVec3,
        b: DVec3,
        c: DVec3,
        lo: [f64; 2],
        hi: [f64; 2],
    }
    let tris: Vec<Tri> = cage
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| cage.vertices[i as usize]);
            Tri { a, b, c, lo: [a.x.min(b.x).min(c.x), a.y.min(b.y).min(c.y)], hi: [a.x.max(b.x).max(c.x), a.y.max(b.y).max(c.y)] }
        })
        .collect();

    let columns: Vec<Option<Vec<bool>>> = (0..nx * ny)
        .into_par_iter()
        .map(|col| {
            if col % nx == 0 && cancel() {
                return None;
            }
            let (i, j) = (col % nx, col / nx);
            let q = grid.position(i as i64, j as i64, 0);
            let (x, y) = (q.x, q.y);
            // Signed crossings (z, sign) of the vertical line through (x, y).
            let mut hits: Vec<(f64, f64)> = Vec::new();
            let mut ambiguous = false;
            for t in &tris {
                if x < t.lo[0] - eps || x > t.hi[0] + eps || y < t.lo[1] - eps || y > t.hi[1] + eps {
                    continue;
                }
                let e = |p: DVec3, q: DVec3| (q.x - p.x) * (y - p.y) - (q.y - p.y) * (x - p.x);
                let (w0, w1, w2) = (e(t.b, t.c), e(t.c, t.a), e(t.a, t.b));
                let area = w0 + w1 + w2; // twice the signed projected area
                let tol = |p: DVec3, q: DVec3| ((q.x - p.x).abs() + (q.y - p.y).abs()) * eps;
                let (t0, t1, t2) = (tol(t.b, t.c), tol(t.c, t.a), tol(t.a, t.b));
                if area.abs() <= (t0 + t1 + t2) * eps {
                    // Vertical triangle: only a line grazing it is a problem.
                    if w0.abs() <= t0 || w1.abs() <= t1 || w2.abs() <= t2 {
                        ambiguous = true;
                        break;
                    }
                    continue;
                }
                let s = area.signum();
                let (v0, v1, v2) = (s * w0, s * w1, s * w2);
                if v0 > t0 && v1 > t1 && v2 > t2 {
                    let z = (w0 * t.a.z + w1 * t.b.z + w2 * t.c.z) / area;
                    hits.push((z, s));
                } else if v0 >= -t0 && v1 >= -t1 && v2 >= -t2 {
                    // The line grazes an edge or a vertex: counting crossings is unreliable here.
                    ambiguous = true;
                    break;
                }
            }
            let mut out = vec![false; nz];
            if ambiguous {
                for (k, o) in out.iter_mut().enumerate() {
                    let p = grid.position(i as i64, j as i64, k as i64);
                    // On the surface the winding number is 1/2 either way: call such nodes outside.
                    *o = distance_to_surface(cage, p) > eps && winding_number(cage, p) >= 0.5;
                }
                return Some(out);
            }
            for (k, o) in out.iter_mut().enumerate() {
                let z = grid.origin[2] + grid.h * k as f64;
                let mut w = 0.0;
                let mut on_surface = false;
                for &(zc, s) in &hits {
                    if (zc - z).abs() <= eps {
                        on_surface = true;
                    } else if zc > z {
                        w += s;
                    }
                }
                *o = !on_surface && w >= 0.5;
            }
            Some(out)
        })
        .collect();

    let mut mask = vec![false; grid.len()];
    for (col, c) in columns.into_iter().enumerate() {
        let c = c.ok_or(crate::Error::Cancelled)?;
        let (i, j) = (col % nx, col / nx);
        for (k, v) in c.into_iter().enumerate() {
            mask[grid.index(i, j, k)] = v;
        }
    }
    Ok(mask)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::cage::tests::cube;
    use crate::mesh::validate_cage;

    #[test]
    fn winding_number_of_cube() {
        let (v, f) = cube();
        let c = validate_cage(&v, &f).unwrap();
        assert!((winding_number(&c, DVec3::splat(0.5)) - 1.0).abs() < 1e-12);
        assert!(winding_number(&c, DVec3::splat(1.5)).abs() < 1e-12);
    }

    #[test]
    fn ray_mask_agrees_with_generalized_winding_number() {
        // A grid aligned with the cube's faces and edges: every column grazes something.
        let (v, f) = cube();
        let c = validate_cage(&v, &f).unwrap();
        for res in [4, 7, 10] {
            let g = Grid::around(DVec3::ZERO, DVec3::ONE, res);
            let m = inside_mask(&c, &g, &|| false).unwrap();
            for idx in 0..g.len() {
                let [i, j, k] = g.coords(idx);
                let p = g.position(i as i64, j as i64, k as i64);
                let strictly_inside = p.min_element() > 1e-9 && p.max_element() < 1.0 - 1e-9;
                assert_eq!(m[idx], strictly_inside, "res {res} node {:?} at {p}", (i, j, k));
            }
        }
    }
}
