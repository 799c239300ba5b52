//! Mean value coordinates for closed triangle meshes (Ju, Schaefer & Warren 2005), closed form.
//!
//! Input: a cage (C vertices, T triangles) and a point x. Output: C weights with Σ w = 1 and Σ w c = x
//! (exact linear precision), smooth off the cage and equal to the piecewise-linear hat functions on it.
//! Valid outside the cage too (weights may be negative there). Cost O(T) per point.

use crate::base::math;
use crate::base::Cage;
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

const SKIP_EPS: f64 = 1e-14;

/// Writes the mean value coordinates of `x` into `w` (length C). `scratch` needs length C.
pub fn mvc_into(cage: &Cage, x: DVec3, w: &mut [f64], scratch: &mut [(f64, DVec3)]) {
    let eps = 1e-12 * cage.diagonal().max(1e-300);
    w.iter_mut().for_each(|v| *v = 0.0);
    for (j, c) in cage.vertices.iter().enumerate() {
        let d = *c - x;
        let dl = d.length();
        if dl < eps {
            w[j] = 1.0;
            return;
        }
        scratch[j] = (dl, d / dl);
    }
    let mut total = 0.0;
    // Barycentric weights of the triangles x lies on, if any (then MVC equal the hat functions).
    let mut on = 0.0;
    for (t, tw) in &cage.sym_triangles {
        let idx = [t[0] as usize, t[1] as usize, t[2] as usize];
        let (d, u): ([f64; 3], [DVec3; 3]) = (idx.map(|i| scratch[i].0), idx.map(|i| scratch[i].1));
        let mut theta = [0.0; 3];
        // Sine and cosine of each half angle φ_i = θ_i/2: |a − b| and |a + b| are 2 sin φ and 2 cos φ for
        // unit a, b, so no sine is ever evaluated (see `half_angle_trig`).
        let mut half = [(0.0, 0.0); 3];
        for i in 0..3 {
            // 2 atan2(|a − b|, |a + b|) is the angle between unit vectors a and b, accurate all the way
            // to π (2 asin(|a − b|/2) loses half the digits there, next to an edge seen edge-on).
            let (a, b) = (u[(i + 1) % 3], u[(i + 2) % 3]);
            let (lm, lp) = ((a - b).length(), (a + b).length());
            theta[i] = 2.0 * math::atan2(lm, lp);
            let n = (lm * lm + lp * lp).sqrt();
            half[i] = (lm / n, lp / n);
        }
        let hh = 0.5 * (theta[0] + theta[1] + theta[2]);
        let (sin_t, cos_t, sin_h, cos_h) = half_angle_trig(half);
        // (π − h) falls like the square of the distance to the triangle, so this only catches points
        // within ~1e-7 of its size; a looser test snapped points 1e-5 away onto it.
        if PI - hh < 1e-14 {
            // x lies on this triangle: barycentric interpolation, exactly the hat functions.
            if on == 0.0 {
                w.iter_mut().for_each(|v| *v = 0.0);
            }
            let b: [f64; 3] = std::array::from_fn(|i| sin_t[i] * d[(i + 2) % 3] * d[(i + 1) % 3]);
            let s = b[0] + b[1] + b[2];
            for i in 0..3 {
                w[idx[i]] += tw * b[i] / s;
            }
            on += tw;
            continue;
        }
        if on > 0.0 {
            continue;
        }
        let sgn = u[0].dot(u[1].cross(u[2])).signum();
        let mut cc = [0.0; 3];
        let mut ss = [0.0; 3];
        let mut skip = false;
        for i in 0..3 {
            // sin(h − θ_i) = sin h cos θ_i − cos h sin θ_i
            let sin_h_minus = sin_h * cos_t[i] - cos_h * sin_t[i];
            cc[i] = 2.0 * sin_h * sin_h_minus / (sin_t[(i + 1) % 3] * sin_t[(i + 2) % 3]) - 1.0;
            ss[i] = sgn * (1.0 - cc[i] * cc[i]).max(0.0).sqrt();
            if ss[i].abs() <= SKIP_EPS {
                skip = true; // x is in the triangle's plane, outside it: no contribution
            }
        }
        if skip {
            continue;
        }
        for i in 0..3 {
            let (ip, im) = ((i + 1) % 3, (i + 2) % 3);
            let v = tw * (theta[i] - cc[ip] * theta[im] - cc[im] * theta[ip]) / (d[i] * sin_t[ip] * ss[im]);
            w[idx[i]] += v;
            total += v;
        }
    }
    if on > 0.0 {
        w.iter_mut().for_each(|v| *v /= on);
        project_linear(cage, x, w);
        return;
    }
    w.iter_mut().for_each(|v| *v /= total);
    project_linear(cage, x, w);
}

/// From the sines and cosines (s_i, c_i) of a triangle's three half angles φ_i = θ_i/2, by the double-angle
/// and angle-sum formulas: (sin θ_i, cos θ_i, sin h, cos h) with h = φ₀ + φ₁ + φ₂. The closed form needs
/// these ten values per triangle; as products of ratios they cost no transcendental call (the sines were
/// most of the boundary stage), and they agree with sin and cos of the angles to round-off. Generic so the
/// dual-number gradient (`mvc_gradient`) takes the same path.
#[inline(always)]
pub(crate) fn half_angle_trig<T>(half: [(T, T); 3]) -> ([T; 3], [T; 3], T, T)
where
    T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Mul<Output = T>,
{
    let [(s0, c0), (s1, c1), (s2, c2)] = half;
    // Written out: `map` over arrays of dual numbers was not inlined.
    let sin_t = [s0 * c0 + s0 * c0, s1 * c1 + s1 * c1, s2 * c2 + s2 * c2];
    let cos_t = [c0 * c0 - s0 * s0, c1 * c1 - s1 * s1, c2 * c2 - s2 * s2];
    let (s01, c01) = (s0 * c1 + c0 * s1, c0 * c1 - s0 * s1);
    (sin_t, cos_t, s01 * c2 + c01 * s2, c01 * c2 - s01 * s2)
}

/// Removes round-off from the two identities MVC satisfy exactly in exact arithmetic, Σ w = 1 and
/// Σ w c = x, by the least-norm correction w ← w − Aᵀ (A Aᵀ)⁻¹ (A w − t) with A = [c − c̄; 1]ᵀ and
/// t = [x − c̄; 1]. Near an edge seen edge-on the closed form loses up to ~1e-9 of the cage size; the
/// slopes taken from it by finite differences would amplify that, so the identities are restored here.
pub(crate) fn project_linear(cage: &Cage, x: DVec3, w: &mut [f64]) -> f64 {
    let t = x - cage.centroid;
    project_onto(cage, [t.x, t.y, t.z, 1.0], w)
}

/// The least-norm correction of w onto Σ_l w_l (c_l − c̄) = t[0..3], Σ_l w_l = t[3]: the identities of
/// coordinates (t = [x − c̄; 1]) or of their slopes along an axis (t = [e_a; 0]). Returns the largest
/// change of an entry.
pub(crate) fn project_onto(cage: &Cage, t: [f64; 4], w: &mut [f64]) -> f64 {
    let m = moments(cage, w);
    correct(cage, std::array::from_fn(|a| m[a] - t[a]), w)
}

/// [Σ_l w_l (c_l − c̄); Σ_l w_l]: what the identities constrain, in one pass.
pub(crate) fn moments(cage: &Cage, w: &[f64]) -> [f64; 4] {
    let [dx, dy, dz] = &cage.centered;
    let mut r = [0.0; 4];
    for (l, &wl) in w.iter().enumerate() {
        r[0] += wl * dx[l];
        r[1] += wl * dy[l];
        r[2] += wl * dz[l];
        r[3] += wl;
    }
    r
}

/// w −= the least-norm correction for the residuals r of [Σ w (c − c̄); Σ w]; returns the largest change.
/// AVX2 copy chosen at run time: it runs once per weight of every sampled row.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub(crate) fn correct(cage: &Cage, r: [f64; 4], w: &mut [f64]) -> f64 {
    let ginv = &cage.gram_inverse;
    let mut y = [0.0; 4];
    for a in 0..4 {
        for b in 0..4 {
            y[a] += ginv[a][b] * r[b];
        }
    }
    let [dx, dy, dz] = &cage.centered;
    // Four running maxima with a select (not f64::max, whose NaN rule keeps the loop scalar), four
    // entries at a time so the loop vectorises.
    let mut m = [0.0f64; 4];
    let mut step = |wl: &mut f64, d: f64, j: usize| {
        *wl -= d;
        let a = d.abs();
        m[j] = if a > m[j] { a } else { m[j] };
    };
    let n4 = w.len() / 4 * 4;
    let (head, tail) = w.split_at_mut(n4);
    for (q, wc) in head.chunks_exact_mut(4).enumerate() {
        let (x, yy, z) = (&dx[4 * q..4 * q + 4], &dy[4 * q..4 * q + 4], &dz[4 * q..4 * q + 4]);
        for j in 0..4 {
            step(&mut wc[j], x[j] * y[0] + yy[j] * y[1] + z[j] * y[2] + y[3], j);
        }
    }
    for (j, wl) in tail.iter_mut().enumerate() {
        let l = n4 + j;
        step(wl, dx[l] * y[0] + dy[l] * y[1] + dz[l] * y[2] + y[3], j);
    }
    m[0].max(m[1]).max(m[2]).max(m[3])
}

/// Mean value coordinates of one point (the tests' reference; the stages fill rows with [`mvc_into`]).
#[cfg(test)]
pub(crate) fn mvc(cage: &Cage, x: DVec3) -> Vec<f64> {
    let mut w = vec![0.0; cage.vertices.len()];
    let mut s = vec![(0.0, DVec3::ZERO); cage.vertices.len()];
    mvc_into(cage, x, &mut w, &mut s);
    w
}

/// Weight matrix (points x cage vertices, row-major) for many points, in parallel.
pub fn mvc_matrix(cage: &Cage, points: &[DVec3]) -> Vec<f64> {
    let c = cage.vertices.len();
    let mut out = vec![0.0; points.len() * c];
    out.par_chunks_mut(c).zip(points.par_iter()).for_each_init(
        || vec![(0.0, DVec3::ZERO); c],
        |s, (row, p)| mvc_into(cage, *p, row, s),
    );
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn mvc_at_a_cube_centre_is_one_eighth_each() {
        let (v, f) = crate::mesh::cage::tests::cube();
        let w = super::mvc(&crate::mesh::validate_cage(&v, &f).unwrap(), glam::DVec3::splat(0.5));
        assert!(w.iter().all(|x| (x - 0.125).abs() < 1e-12));
    }
}
