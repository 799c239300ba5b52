//! Green coordinates (Lipman, Levin & Cohen-Or, "Green Coordinates", SIGGRAPH 2008), in closed form.
//!
//! For a point η inside a closed, outward-oriented triangle cage (C vertices v_i, T triangles t_j with
//! unit outward normals n_j), vertex coordinates φ_i(η) and face coordinates ψ_j(η) with
//!
//! ```text
//! η = Σ_i φ_i(η) v_i + Σ_j ψ_j(η) n_j,     Σ_i φ_i(η) = 1,
//! ```
//!
//! the exact integrals over each triangle of the Green function's normal derivative against the hat
//! functions (φ) and of the Green function (ψ): the paper's Algorithm 1 and its GCTriInt. The deformation
//! is η' = Σ φ_i v'_i + Σ ψ_j s_j n'_j ([`face_vectors`]: s_j the triangle's stretch, which makes the map
//! conformal-ish rather than affine, so a shear of the cage is not reproduced: by design).
//!
//! Shapes: cage (C vertices, T triangles), N points -> φ (N x C) and ψ (N x T), row-major.
//!
//! Off the inside the integrals jump: outside the cage they reproduce 0 instead of η (Σ φ = 0), and on it
//! the solid-angle fraction of η (Σ φ = 1/2 on a face). [`green_matrices`] completes such a point with
//! (1 − Σ φ) times its affine coordinates over its nearest triangle j (η = Σ_k β_k v_k + α n_j, Σ β = 1):
//! on the cage that is the limit from inside, and outside it is the paper's extension across the face the
//! point lies beyond (analytic across that face; it jumps where the nearest face changes). The grid form
//! needs it at the nodes just outside; [`bind`](crate::bind::bind) still keeps points outside fixed or
//! refuses them.

use crate::base::geometry::point_triangle_distance;
use crate::base::math;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Sign with sign(0) = 0 (f64::signum gives ±1 at ±0), as the paper's s_ℓ needs.
#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// GCTriInt(p, v1, v2, η): the integral over the triangle (p, v1, v2) of 1 / |ξ − η| against the
/// geometry of η's projection p (the paper's Algorithm 1, signed by its convention). A degenerate triangle
/// (p on the line through v1 and v2, or on one of them) contributes 0.
///
/// The paper's θ = π − α and θ = π − α − β are the triangle's exterior angle at v1 and its angle γ at v2;
/// their sines and cosines come from cross and dot products at those corners, and 1 − cos θ without
/// cancellation, so a sliver (p all but on an edge's line: α near π, γ near 0) stays accurate where
/// arccos and 1 − cos would lose every digit.
fn tri_int(p: DVec3, v1: DVec3, v2: DVec3, eta: DVec3) -> f64 {
    let (e, pv1, pv2) = (v2 - v1, p - v1, p - v2);
    let (le, lp, l2) = (e.length(), pv1.length(), pv2.length());
    let twice_area = e.cross(pv1).length();
    if twice_area == 0.0 || le == 0.0 || lp == 0.0 || l2 == 0.0 {
        return 0.0;
    }
    // At v1: α between e and p − v1. At v2: γ between −e and p − v2. At p: β = π − α − γ.
    let (cos_a, sin_a) = (e.dot(pv1) / (le * lp), twice_area / (le * lp));
    let (cos_g, sin_g) = (-e.dot(pv2) / (le * l2), twice_area / (le * l2));
    let lambda = (twice_area / le).powi(2); // squared distance from p to the line through v1 and v2
    let c = (p - eta).length_squared();
    // The angle at p (accurate near 0 and π), which only √c β needs.
    let beta = if c > 0.0 { math::atan2(twice_area, pv1.dot(pv2)) } else { 0.0 };
    let (sc, sl) = (c.sqrt(), lambda.sqrt());
    // (sin θ, cos θ, 1 − cos θ, 1 + cos θ) for θ = π − α and θ = γ.
    let (a_minus, a_plus) = one_minus_plus(cos_a, sin_a);
    let (g_minus, g_plus) = one_minus_plus(cos_g, sin_g);
    let thetas = [(sin_a, -cos_a, a_plus, a_minus), (sin_g, cos_g, g_minus, g_plus)];
    let mut it = [0.0; 2];
    for (k, &(s, co, one_minus, one_plus)) in thetas.iter().enumerate() {
        if s == 0.0 || one_minus == 0.0 {
            continue;
        }
        let s2 = s * s;
        let at = if c > 0.0 { 2.0 * sc * math::atan(sc * co / (lambda + s2 * c).sqrt()) } else { 0.0 };
        // The paper's 1 − 2cC / (c(1 + C) + λ + R) with the subtraction done exactly: (c(1 − C) + λ + R) /
        // (c(1 + C) + λ + R), every term non-negative.
        let r = (lambda * lambda + lambda * c * s2).sqrt();
        let inner = (c * one_minus + lambda + r) / (c * one_plus + lambda + r);
        let lg = sl * math::ln(2.0 * sl * s2 / (one_minus * one_minus) * inner);
        it[k] = -sign(s) / 2.0 * (at + lg);
    }
    -1.0 / (4.0 * PI) * (it[0] - it[1] - sc * beta).abs()
}

/// (1 − cos θ, 1 + cos θ) without cancellation, from cos θ and sin θ ≥ 0.
#[inline]
fn one_minus_plus(cos: f64, sin: f64) -> (f64, f64) {
    if cos > 0.0 {
        (sin * sin / (1.0 + cos), 1.0 + cos)
    } else {
        (1.0 - cos, sin * sin / (1.0 - cos))
    }
}

/// Adds one triangle's contributions at the point η = 0 (the triangle's vertices given relative to η):
/// to φ at its three corners and to ψ of the triangle. `n` is the triangle's unit outward normal.
#[inline]
fn triangle_terms(v: [DVec3; 3], n: DVec3) -> ([f64; 3], f64) {
    let p = v[0].dot(n) * n;
    let mut sum = 0.0;
    let mut w = DVec3::ZERO;
    let mut normals = [DVec3::ZERO; 3];
    for l in 0..3 {
        let (a, b) = (v[l], v[(l + 1) % 3]);
        let s = sign((a - p).cross(b - p).dot(n));
        sum += s * tri_int(p, a, b, DVec3::ZERO);
        let q = b.cross(a);
        let ql = q.length();
        normals[l] = if ql > 0.0 { q / ql } else { DVec3::ZERO };
        w += normals[l] * tri_int(DVec3::ZERO, b, a, DVec3::ZERO);
    }
    let i = -sum.abs();
    w += n * i;
    let mut phi = [0.0; 3];
    if w.length_squared() > 1e-300 {
        for l in 0..3 {
            let nn = normals[(l + 1) % 3];
            let den = nn.dot(v[l]);
            if den != 0.0 {
                phi[l] = nn.dot(w) / den;
            }
        }
    }
    (phi, -i)
}

/// Unit normal of triangle (a, b, c), oriented by its winding (zero for a degenerate triangle).
#[inline]
pub fn unit_normal(a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    (b - a).cross(c - a).normalize_or_zero()
}

/// Writes φ (length C) and ψ (length T) of the point η.
pub fn green_into(vertices: &[DVec3], triangles: &[[u32; 3]], normals: &[DVec3], eta: DVec3, phi: &mut [f64], psi: &mut [f64]) {
    phi.iter_mut().for_each(|x| *x = 0.0);
    for (j, (t, n)) in triangles.iter().zip(normals).enumerate() {
        let idx = t.map(|i| i as usize);
        let (f, g) = triangle_terms(idx.map(|i| vertices[i] - eta), *n);
        for k in 0..3 {
            phi[idx[k]] += f[k];
        }
        psi[j] = g;
    }
}

/// Σ φ off 1 by more than this: the point is outside or on the cage (inside, round-off leaves 1e-10).
const OFF_INSIDE: f64 = 1e-6;

/// Adds (1 − Σ φ) times η's affine coordinates over its nearest triangle (see the module header) when
/// Σ φ is not 1: then Σ φ = 1 and Σ φ v + Σ ψ n = η exactly, whatever the raw integrals gave.
fn complete(vertices: &[DVec3], triangles: &[[u32; 3]], normals: &[DVec3], eta: DVec3, phi: &mut [f64], psi: &mut [f64]) {
    let gap = 1.0 - phi.iter().sum::<f64>();
    if gap.abs() <= OFF_INSIDE {
        return;
    }
    let corners = |t: &[u32; 3]| t.map(|i| vertices[i as usize]);
    let nearest = triangles
        .iter()
        .enumerate()
        .filter(|(j, _)| normals[*j] != DVec3::ZERO)
        .map(|(j, t)| {
            let [a, b, c] = corners(t);
            (j, point_triangle_distance(eta, a, b, c))
        })
        .min_by(|x, y| x.1.total_cmp(&y.1));
    let Some((j, _)) = nearest else { return };
    let ([a, b, c], n) = (corners(&triangles[j]), normals[j]);
    // η − a = β_1 (b − a) + β_2 (c − a) + α n, n a unit normal of the plane of (b − a, c − a).
    let (u, v, d) = (b - a, c - a, eta - a);
    let alpha = d.dot(n);
    let q = d - alpha * n;
    let (uu, uv, vv, qu, qv) = (u.dot(u), u.dot(v), v.dot(v), q.dot(u), q.dot(v));
    let det = uu * vv - uv * uv;
    let (b1, b2) = ((qu * vv - qv * uv) / det, (qv * uu - qu * uv) / det);
    let t = triangles[j].map(|i| i as usize);
    phi[t[0]] += gap * (1.0 - b1 - b2);
    phi[t[1]] += gap * b1;
    phi[t[2]] += gap * b2;
    psi[j] += gap * alpha;
}

/// φ (N x C) and ψ (N x T) of every point (completed where Σ φ is not 1: see the module header), row-major, in parallel over points. `cancelled` is polled
/// between blocks of points; `progress` gets the fraction of points done.
pub fn green_matrices(
    vertices: &[DVec3],
    triangles: &[[u32; 3]],
    points: &[DVec3],
    progress: &(dyn Fn(f64) -> crate::Result<()> + Sync),
) -> crate::Result<(Vec<f64>, Vec<f64>)> {
    let (c, t) = (vertices.len(), triangles.len());
    let normals: Vec<DVec3> = triangles
        .iter()
        .map(|tri| unit_normal(vertices[tri[0] as usize], vertices[tri[1] as usize], vertices[tri[2] as usize]))
        .collect();
    let mut phi = vec![0.0; points.len() * c];
    let mut psi = vec![0.0; points.len() * t];
    const BLOCK: usize = 1024;
    let blocks = points.len().div_ceil(BLOCK).max(1);
    for (b, ((pc, sc), pts)) in phi.chunks_mut(BLOCK * c.max(1)).zip(psi.chunks_mut(BLOCK * t.max(1))).zip(points.chunks(BLOCK)).enumerate() {
        pc.par_chunks_mut(c.max(1)).zip(sc.par_chunks_mut(t.max(1))).zip(pts.par_iter()).for_each(|((f, g), p)| {
            green_into(vertices, triangles, &normals, *p, f, g);
            complete(vertices, triangles, &normals, *p, f, g);
        });
        progress((b + 1) as f64 / blocks as f64)?;
    }
    Ok((phi, psi))
}

/// s_j n'_j for every triangle: the deformed triangle's unit normal times its stretch against the rest
/// triangle, s = sqrt(|u'|² |v|² − 2 (u'·v')(u·v) + |v'|² |u|²) / (sqrt(8) area), with u, v two edges of
/// the rest triangle and u', v' the same edges deformed (the paper's 3D stretch; 1 under a rotation).
pub fn face_vectors(rest: &[DVec3], deformed: &[DVec3], triangles: &[[u32; 3]]) -> Vec<DVec3> {
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| i as usize);
            let (u, v) = (rest[b] - rest[a], rest[c] - rest[a]);
            let (u2, v2) = (deformed[b] - deformed[a], deformed[c] - deformed[a]);
            let area = 0.5 * u.cross(v).length();
            if area <= 0.0 {
                return DVec3::ZERO;
            }
            let s2 = u2.length_squared() * v.length_squared() - 2.0 * u2.dot(v2) * u.dot(v) + v2.length_squared() * u.length_squared();
            let s = s2.max(0.0).sqrt() / (8f64.sqrt() * area);
            s * unit_normal(deformed[a], deformed[b], deformed[c])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let (v, f) = crate::mesh::cage::tests::cube();
        let cage = crate::mesh::validate_cage(&v, &f).unwrap();
        (cage.vertices, cage.triangles)
    }

    fn coords(v: &[DVec3], t: &[[u32; 3]], p: DVec3) -> (Vec<f64>, Vec<f64>) {
        let (phi, psi) = green_matrices(v, t, &[p], &|_| Ok(())).unwrap();
        (phi, psi)
    }

    fn reproduce(v: &[DVec3], t: &[[u32; 3]], phi: &[f64], psi: &[f64]) -> DVec3 {
        let rest = face_vectors(v, v, t);
        phi.iter().zip(v).map(|(w, c)| *w * *c).sum::<DVec3>() + psi.iter().zip(&rest).map(|(w, n)| *w * *n).sum::<DVec3>()
    }

    #[test]
    fn inside_a_cube_they_reproduce_the_point_and_sum_to_one() {
        let (v, t) = cube();
        for p in [DVec3::splat(0.5), DVec3::new(0.1, 0.7, 0.35), DVec3::new(0.97, 0.02, 0.5)] {
            let (phi, psi) = coords(&v, &t, p);
            assert!((phi.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{p}: Σφ = {}", phi.iter().sum::<f64>());
            assert!((reproduce(&v, &t, &phi, &psi) - p).length() < 1e-12, "{p}");
        }
    }

    #[test]
    fn outside_the_raw_integrals_reproduce_zero_and_the_completed_ones_the_point() {
        let (v, t) = cube();
        let normals: Vec<DVec3> = t.iter().map(|x| unit_normal(v[x[0] as usize], v[x[1] as usize], v[x[2] as usize])).collect();
        let p = DVec3::new(1.3, 0.4, 0.35);
        let (mut phi, mut psi) = (vec![0.0; v.len()], vec![0.0; t.len()]);
        green_into(&v, &t, &normals, p, &mut phi, &mut psi);
        assert!(phi.iter().sum::<f64>().abs() < 1e-12);
        assert!(reproduce(&v, &t, &phi, &psi).length() < 1e-12);
        let (phi, psi) = coords(&v, &t, p);
        assert!((phi.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((reproduce(&v, &t, &phi, &psi) - p).length() < 1e-12);
    }

    /// The completion is the continuation across the face: on the face (where the raw Σφ is 1/2) and just
    /// beyond it, the coordinates are those just inside, up to the distance moved.
    #[test]
    fn across_a_face_the_completed_coordinates_are_continuous() {
        let (v, t) = cube();
        let on = DVec3::new(1.0, 0.4, 0.35);
        let (inside, _) = coords(&v, &t, on - DVec3::X * 1e-7);
        for p in [on, on + DVec3::X * 1e-7] {
            let (phi, psi) = coords(&v, &t, p);
            assert!((phi.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{p}");
            assert!((reproduce(&v, &t, &phi, &psi) - p).length() < 1e-12, "{p}");
            let gap = phi.iter().zip(&inside).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(gap < 1e-5, "{p}: φ differs by {gap:e} from just inside");
        }
    }

    #[test]
    fn the_stretch_is_one_under_a_similarity_and_the_normal_turns_with_it() {
        let (v, t) = cube();
        let q = glam::DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), 0.7);
        let moved: Vec<DVec3> = v.iter().map(|c| 2.5 * (q * *c) + DVec3::new(1.0, -2.0, 3.0)).collect();
        let rest = face_vectors(&v, &v, &t);
        for (f, r) in face_vectors(&v, &moved, &t).iter().zip(&rest) {
            assert!((*f - 2.5 * (q * *r)).length() < 1e-12);
        }
    }
}

