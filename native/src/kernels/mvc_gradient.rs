//! Mean value coordinates with their exact gradient: λ_l(x) and ∇λ_l(x) (C values and C x 3 slopes) at a
//! point off the cage. The closed form of `mvc.rs` (Ju, Schaefer & Warren 2005) is evaluated in forward-mode
//! dual numbers (a value and its three slopes, [`D`]), so the slope is the derivative of the same formula, smooth wherever the
//! coordinates are: everywhere off the cage surface. Finite differences of the coordinates, which the
//! boundary data used before, straddle the surface next to it, where mean value coordinates are only C0,
//! and so jumped when a node or the cage moved by a hair.
//!
//! Both are projected onto the identities they satisfy exactly: Σ λ = 1, Σ λ c = x, and so Σ ∇λ = 0,
//! Σ c ∇λᵀ = I. Returns false (nothing written) where the closed form has no derivative to offer: on or
//! within round-off of a cage triangle, at a cage vertex, or in the plane of a triangle outside it (there
//! the triangle's term is 0/0); callers fall back to differences, which are exact there to O(δ²) because the
//! coordinates are smooth across the plane of a triangle away from it.

use super::mvc::{half_angle_trig, project_onto};
use crate::base::math;
use crate::base::Cage;
use glam::DVec3;
use std::f64::consts::PI;
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

/// A value with its slopes along x, y and z: forward-mode differentiation with the three slopes in a
/// plain array. num-dual's vector duals (which this replaced) keep the slopes in an `Option`, so every
/// operation branched on it and went through nalgebra: 68% of this stage's instructions were that.
#[derive(Clone, Copy, Debug)]
struct D {
    re: f64,
    d: [f64; 3],
}

impl D {
    fn constant(re: f64) -> D {
        D { re, d: [0.0; 3] }
    }
    fn scale(self, s: f64, re: f64) -> D {
        D { re, d: self.d.map(|v| v * s) }
    }
    fn sqrt(self) -> D {
        let r = self.re.sqrt();
        self.scale(0.5 / r, r)
    }
    /// atan2(self, x): the angle of (x, self), d = (x dy − y dx) / (x² + y²).
    fn atan2(self, x: D) -> D {
        let n = 1.0 / (x.re * x.re + self.re * self.re);
        D { re: math::atan2(self.re, x.re), d: std::array::from_fn(|a| (x.re * self.d[a] - self.re * x.d[a]) * n) }
    }
}

impl Add for D {
    type Output = D;
    fn add(self, o: D) -> D {
        D { re: self.re + o.re, d: std::array::from_fn(|a| self.d[a] + o.d[a]) }
    }
}
impl Sub for D {
    type Output = D;
    fn sub(self, o: D) -> D {
        D { re: self.re - o.re, d: std::array::from_fn(|a| self.d[a] - o.d[a]) }
    }
}
impl Mul for D {
    type Output = D;
    fn mul(self, o: D) -> D {
        D { re: self.re * o.re, d: std::array::from_fn(|a| self.d[a] * o.re + self.re * o.d[a]) }
    }
}
impl Div for D {
    type Output = D;
    fn div(self, o: D) -> D {
        let inv = 1.0 / o.re;
        let q = self.re * inv;
        D { re: q, d: std::array::from_fn(|a| (self.d[a] - q * o.d[a]) * inv) }
    }
}
impl Add<f64> for D {
    type Output = D;
    fn add(self, o: f64) -> D {
        D { re: self.re + o, d: self.d }
    }
}
impl Sub<f64> for D {
    type Output = D;
    fn sub(self, o: f64) -> D {
        D { re: self.re - o, d: self.d }
    }
}
impl Mul<f64> for D {
    type Output = D;
    fn mul(self, o: f64) -> D {
        self.scale(o, self.re * o)
    }
}
impl Neg for D {
    type Output = D;
    fn neg(self) -> D {
        self.scale(-1.0, -self.re)
    }
}
impl AddAssign for D {
    fn add_assign(&mut self, o: D) {
        *self = *self + o;
    }
}

type V = [D; 3];

/// Below this |s| (the sine of the point's elevation over a triangle's plane, as seen along the triangle)
/// the point is too close to the triangle's plane for the closed form's derivative: its terms are 0/0 there
/// and the slope loses about ε/s² of its digits. Differences are exact to O(δ²) there instead, since the
/// coordinates are smooth across the plane away from the triangle.
const PLANE_EPS: f64 = 1e-4;

fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn norm(a: V) -> D {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn constant(p: DVec3) -> V {
    [D::constant(p.x), D::constant(p.y), D::constant(p.z)]
}

/// Per-thread scratch of [`mvc_gradient_into`]: per cage vertex its distance and direction, per edge its
/// angle θ and the sine and cosine of θ/2, all with their slopes.
#[derive(Default)]
pub struct GradientScratch {
    vertices: Vec<(D, V)>,
    edges: Vec<(D, (D, D))>,
}

/// Writes λ (length C) and h·∇λ (`grad[(a, l)]` at `grad[a * C + l]`, three rows of C) for the point x;
/// false where x is on the cage, at a vertex or in the plane of a triangle (nothing written then).
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub fn mvc_gradient_into(cage: &Cage, x: DVec3, h: f64, w: &mut [f64], grad: &mut [f64], scratch: &mut GradientScratch) -> bool {
    let c = cage.vertices.len();
    let eps = 1e-12 * cage.diagonal().max(1e-300);
    let xd: V = std::array::from_fn(|a| {
        let mut d = [0.0; 3];
        d[a] = 1.0;
        D { re: x[a], d }
    });
    let GradientScratch { vertices: vs, edges: es } = scratch;
    vs.clear();
    for p in &cage.vertices {
        let d = sub(constant(*p), xd);
        let dl = norm(d);
        if dl.re < eps {
            return false;
        }
        vs.push((dl, [d[0] / dl, d[1] / dl, d[2] / dl]));
    }
    // One angle per edge (as in `mvc_into`: 2 atan2(|a − b|, |a + b|), and the half angle's sine and
    // cosine as |a ∓ b| over their norm), shared by the triangles on it: dual atan2 and sqrt are costly.
    es.clear();
    for &[a, b] in &cage.sym_edges {
        let (ua, ub) = (vs[a as usize].1, vs[b as usize].1);
        let (lm, lp) = (norm(sub(ua, ub)), norm(add(ua, ub)));
        let n = (lm * lm + lp * lp).sqrt();
        es.push((lm.atan2(lp) * 2.0, (lm / n, lp / n)));
    }
    let mut acc: Vec<D> = vec![D::constant(0.0); c];
    let mut total = D::constant(0.0);
    for ((t, tw), te) in cage.sym_triangles.iter().zip(&cage.sym_triangle_edges) {
        let idx = [t[0] as usize, t[1] as usize, t[2] as usize];
        let d = [vs[idx[0]].0, vs[idx[1]].0, vs[idx[2]].0];
        let u = [vs[idx[0]].1, vs[idx[1]].1, vs[idx[2]].1];
        let e = [es[te[0] as usize], es[te[1] as usize], es[te[2] as usize]];
        let theta = [e[0].0, e[1].0, e[2].0];
        let half = [e[0].1, e[1].1, e[2].1];
        let hh = (theta[0] + theta[1] + theta[2]) * 0.5;
        if PI - hh.re < 1e-14 {
            return false; // on this triangle
        }
        let re = |v: V| DVec3::new(v[0].re, v[1].re, v[2].re);
        let sgn = re(u[0]).dot(re(u[1]).cross(re(u[2]))).signum();
        let mut cc = [D::constant(0.0); 3];
        let mut ss = [D::constant(0.0); 3];
        // The same sines as `mvc_into`, from the half angles (dual sines were the stage's main cost).
        let (sin_t, cos_t, sin_h, cos_h) = half_angle_trig(half);
        for i in 0..3 {
            let sin_h_minus = sin_h * cos_t[i] - cos_h * sin_t[i];
            cc[i] = sin_h * sin_h_minus * 2.0 / (sin_t[(i + 1) % 3] * sin_t[(i + 2) % 3]) - 1.0;
            let one_minus = -(cc[i] * cc[i]) + 1.0;
            if one_minus.re <= PLANE_EPS * PLANE_EPS {
                return false; // in the triangle's plane
            }
            ss[i] = one_minus.sqrt() * sgn;
        }
        for i in 0..3 {
            let (ip, im) = ((i + 1) % 3, (i + 2) % 3);
            let v = (theta[i] - cc[ip] * theta[im] - cc[im] * theta[ip]) * *tw / (d[i] * sin_t[ip] * ss[im]);
            acc[idx[i]] += v;
            total += v;
        }
    }
    for (l, a) in acc.iter().enumerate() {
        let lam = *a / total;
        w[l] = lam.re;
        for ax in 0..3 {
            grad[ax * c + l] = h * lam.d[ax];
        }
    }
    let t = x - cage.centroid;
    project_onto(cage, [t.x, t.y, t.z, 1.0], w);
    for ax in 0..3 {
        let mut e = [0.0; 4];
        e[ax] = h;
        project_onto(cage, e, &mut grad[ax * c..(ax + 1) * c]);
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::mvc::mvc;
    use crate::mesh::validate_cage;

    fn bumpy_cage() -> Cage {
        // An octahedron with uneven vertices: no face lies in a grid plane.
        let v = vec![[1.1, 0.1, 0.05], [-0.9, -0.05, 0.1], [0.07, 1.2, -0.1], [0.03, -1.0, 0.12], [0.1, 0.05, 1.3], [-0.08, 0.1, -0.95]];
        let f = vec![vec![0, 2, 4], vec![2, 1, 4], vec![1, 3, 4], vec![3, 0, 4], vec![2, 0, 5], vec![1, 2, 5], vec![3, 1, 5], vec![0, 3, 5]];
        validate_cage(&v, &f).unwrap()
    }

    #[test]
    fn matches_central_differences_inside_and_outside_and_keeps_the_identities() {
        let cage = bumpy_cage();
        let c = cage.vertices.len();
        let (mut w, mut g, mut s) = (vec![0.0; c], vec![0.0; 3 * c], GradientScratch::default());
        for x in [DVec3::new(0.1, 0.2, 0.05), DVec3::new(-0.3, 0.1, 0.2), DVec3::new(1.4, 0.7, -0.6), DVec3::new(0.2, -1.5, 1.1)] {
            assert!(mvc_gradient_into(&cage, x, 1.0, &mut w, &mut g, &mut s));
            let reference = mvc(&cage, x);
            let delta = 1e-5;
            for l in 0..c {
                assert!((w[l] - reference[l]).abs() < 1e-12, "value {l} at {x}");
                for a in 0..3 {
                    let mut e = DVec3::ZERO;
                    e[a] = delta;
                    let fd = (mvc(&cage, x + e)[l] - mvc(&cage, x - e)[l]) / (2.0 * delta);
                    assert!((g[a * c + l] - fd).abs() < 1e-7, "slope {l},{a} at {x}: {} vs {fd}", g[a * c + l]);
                }
            }
            for a in 0..3 {
                let row = &g[a * c..(a + 1) * c];
                assert!(row.iter().sum::<f64>().abs() < 1e-12);
                for b in 0..3 {
                    let m: f64 = row.iter().zip(&cage.vertices).map(|(gl, p)| gl * p[b]).sum();
                    assert!((m - if a == b { 1.0 } else { 0.0 }).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn declines_on_the_cage_at_a_vertex_and_in_a_face_plane() {
        let cage = bumpy_cage();
        let c = cage.vertices.len();
        let (mut w, mut g, mut s) = (vec![0.0; c], vec![0.0; 3 * c], GradientScratch::default());
        let [a, b, cc] = [0usize, 2, 4].map(|i| cage.vertices[i]);
        assert!(!mvc_gradient_into(&cage, (a + b + cc) / 3.0, 1.0, &mut w, &mut g, &mut s));
        assert!(!mvc_gradient_into(&cage, a, 1.0, &mut w, &mut g, &mut s));
        // In the plane of face (0, 2, 4), outside the face and the cage.
        let out = a + (a - (b + cc) * 0.5) * 0.7;
        assert!(!mvc_gradient_into(&cage, out, 1.0, &mut w, &mut g, &mut s));
    }
}
