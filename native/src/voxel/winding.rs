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
use crate::base::geometry::point_triangle_distance;
use crate::base::winding_number;
use crate::base::Cage;
use glam::DVec3;
use rayon::prelude::*;

/// Nodes closer to the surface than this fraction of the cage's diagonal count as on it (so outside), and
/// rays that pass this close to a triangle edge fall back to the generalized winding number.
const ON_SURFACE: f64 = 1e-10;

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

/// A cage triangle with its xy bounding box, for vertical rays.
struct Tri {
    a: DVec3,
    b: DVec3,
    c: DVec3,
    lo: [f64; 2],
    hi: [f64; 2],
}

fn projected_triangles(cage: &Cage) -> Vec<Tri> {
    cage.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| cage.vertices[i as usize]);
            Tri { a, b, c, lo: [a.x.min(b.x).min(c.x), a.y.min(b.y).min(c.y)], hi: [a.x.max(b.x).max(c.x), a.y.max(b.y).max(c.y)] }
        })
        .collect()
}

enum Crossing {
    Miss,
    /// The vertical line through (x, y) crosses the triangle's plane at z, with the triangle's orientation
    /// as seen from above (±1).
    Hit(f64, f64),
    /// The line grazes an edge or a vertex (or lies in a vertical triangle): counting is unreliable.
    Ambiguous,
}

fn crossing(t: &Tri, x: f64, y: f64, eps: f64) -> Crossing {
    if x < t.lo[0] - eps || x > t.hi[0] + eps || y < t.lo[1] - eps || y > t.hi[1] + eps {
        return Crossing::Miss;
    }
    let e = |p: DVec3, q: DVec3| (q.x - p.x) * (y - p.y) - (q.y - p.y) * (x - p.x);
    let (w0, w1, w2) = (e(t.b, t.c), e(t.c, t.a), e(t.a, t.b));
    let area = w0 + w1 + w2; // twice the signed projected area
    let tol = |p: DVec3, q: DVec3| ((q.x - p.x).abs() + (q.y - p.y).abs()) * eps;
    let (t0, t1, t2) = (tol(t.b, t.c), tol(t.c, t.a), tol(t.a, t.b));
    if area.abs() <= (t0 + t1 + t2) * eps {
        // Vertical triangle: only a line grazing it is a problem.
        return if w0.abs() <= t0 || w1.abs() <= t1 || w2.abs() <= t2 { Crossing::Ambiguous } else { Crossing::Miss };
    }
    let s = area.signum();
    let (v0, v1, v2) = (s * w0, s * w1, s * w2);
    if v0 > t0 && v1 > t1 && v2 > t2 {
        Crossing::Hit((w0 * t.a.z + w1 * t.b.z + w2 * t.c.z) / area, s)
    } else if v0 >= -t0 && v1 >= -t1 && v2 >= -t2 {
        Crossing::Ambiguous
    } else {
        Crossing::Miss
    }
}

/// Inside mask over all grid nodes (box order). `cancel` is polled once per column batch.
pub fn inside_mask(cage: &Cage, grid: &Grid, cancel: &(dyn Fn() -> bool + Sync)) -> crate::Result<Vec<bool>> {
    let [nx, ny, nz] = grid.dims;
    let eps = ON_SURFACE * cage.diagonal();
    let tris = projected_triangles(cage);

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
                match crossing(t, x, y, eps) {
                    Crossing::Miss => {}
                    Crossing::Hit(z, s) => hits.push((z, s)),
                    Crossing::Ambiguous => {
                        ambiguous = true;
                        break;
                    }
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

/// Per point: outside the cage, i.e. generalized winding number below 1/2, the same answer as
/// `winding_number(cage, p) < 0.5` for every point, in O(triangles above the point) instead of O(triangles).
/// A closed cage's winding number off its surface is the signed count of surface crossings of a vertical
/// ray, so each point counts the crossings of the few triangles whose xy box holds it (a bucket grid over
/// xy finds them). Points on the surface (a crossing within round-off) or whose ray grazes an edge take the
/// generalized winding number itself. 1,000,000 points: 0.1 s instead of 2 s.
pub fn outside_flags(cage: &Cage, pts: &[DVec3]) -> Vec<bool> {
    let eps = ON_SURFACE * cage.diagonal();
    let tris = projected_triangles(cage);
    let (lo, hi) = cage.bbox();
    // About two triangles per bucket side: each bucket then holds a handful of triangles.
    let nb = ((tris.len() as f64).sqrt() * 2.0).ceil().clamp(1.0, 512.0) as usize;
    let size = [((hi.x - lo.x) / nb as f64).max(f64::MIN_POSITIVE), ((hi.y - lo.y) / nb as f64).max(f64::MIN_POSITIVE)];
    let cell = |v: f64, a: usize| (((v - [lo.x, lo.y][a]) / size[a]).floor().max(0.0) as usize).min(nb - 1);
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); nb * nb];
    for (ti, t) in tris.iter().enumerate() {
        let (i0, i1) = (cell(t.lo[0] - 2.0 * eps, 0), cell(t.hi[0] + 2.0 * eps, 0));
        let (j0, j1) = (cell(t.lo[1] - 2.0 * eps, 1), cell(t.hi[1] + 2.0 * eps, 1));
        for j in j0..=j1 {
            for i in i0..=i1 {
                buckets[i + nb * j].push(ti as u32);
            }
        }
    }
    pts.par_iter()
        .map(|p| {
            if (p.x - lo.x).min(hi.x - p.x) < -eps || (p.y - lo.y).min(hi.y - p.y) < -eps || (p.z - lo.z).min(hi.z - p.z) < -eps {
                return true; // outside the cage's box: winding number 0
            }
            let mut w = 0.0;
            for &ti in &buckets[cell(p.x, 0) + nb * cell(p.y, 1)] {
                match crossing(&tris[ti as usize], p.x, p.y, eps) {
                    Crossing::Miss => {}
                    Crossing::Hit(z, s) if (z - p.z).abs() > eps => {
                        if z > p.z {
                            w += s;
                        }
                    }
                    // On the surface, or a grazing ray: the generalized winding number decides.
                    _ => return winding_number(cage, *p) < 0.5,
                }
            }
            w < 0.5
        })
        .collect()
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

    #[test]
    fn outside_flags_agree_with_the_generalized_winding_number() {
        // A cube (rays along its faces and edges graze) and an octahedron with uneven vertices; points on
        // the surfaces, edges and vertices, on the face planes, inside, outside and outside the box.
        let (v, f) = cube();
        let oct_v = vec![[1.1, 0.1, 0.05], [-0.9, -0.05, 0.1], [0.07, 1.2, -0.1], [0.03, -1.0, 0.12], [0.1, 0.05, 1.3], [-0.08, 0.1, -0.95]];
        let oct_f = vec![vec![0, 2, 4], vec![2, 1, 4], vec![1, 3, 4], vec![3, 0, 4], vec![2, 0, 5], vec![1, 2, 5], vec![3, 1, 5], vec![0, 3, 5]];
        for c in [validate_cage(&v, &f).unwrap(), validate_cage(&oct_v, &oct_f).unwrap()] {
            let mut pts = Vec::new();
            let mut seed = 12345u64;
            let mut rnd = || {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            };
            for _ in 0..4000 {
                pts.push(DVec3::new(rnd() * 3.0 - 1.0, rnd() * 3.0 - 1.0, rnd() * 3.0 - 1.0));
            }
            for i in 0..=8 {
                for j in 0..=8 {
                    for k in 0..=8 {
                        pts.push(DVec3::new(i as f64, j as f64, k as f64) / 8.0 * 1.5 - DVec3::splat(0.25));
                    }
                }
            }
            for t in &c.triangles {
                let [a, b, cc] = t.map(|i| c.vertices[i as usize]);
                pts.extend([a, (a + b) * 0.5, (a + b + cc) / 3.0, (a + b + cc) / 3.0 + (b - a).cross(cc - a) * 1e-3]);
            }
            let fast = outside_flags(&c, &pts);
            for (p, o) in pts.iter().zip(&fast) {
                assert_eq!(*o, winding_number(&c, *p) < 0.5, "point {p}");
            }
            assert!(fast.iter().any(|&o| o) && fast.iter().any(|&o| !o));
        }
    }
}
