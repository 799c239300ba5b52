//! Hat (fall-off) functions of the cage vertices evaluated at the closest cage point: the barycentric
//! coordinates of the closest point on the closest triangle (Ericson, Real-Time Collision Detection 5.1.5).

use crate::mesh::Cage;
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

/// Hat values of all cage vertices at the cage point closest to x. Where several (weighted) triangles
/// tie for closest (a quad's two triangulations, a shared edge) their barycentric values are averaged.
pub fn closest_hat_into(cage: &Cage, x: DVec3, out: &mut [f64]) {
    let tie = 1e-9 * cage.diagonal();
    let mut best = f64::INFINITY;
    let dists: Vec<(f64, [f64; 3])> = cage
        .sym_triangles
        .iter()
        .map(|(t, _)| {
            let [a, b, c] = t.map(|i| cage.vertices[i as usize]);
            let bc = closest_barycentric(x, a, b, c);
            let d = (a * bc[0] + b * bc[1] + c * bc[2] - x).length();
            best = best.min(d);
            (d, bc)
        })
        .collect();
    out.iter_mut().for_each(|v| *v = 0.0);
    let mut total = 0.0;
    for ((t, tw), (d, bc)) in cage.sym_triangles.iter().zip(&dists) {
        if *d <= best + tie {
            for i in 0..3 {
                out[t[i] as usize] += tw * bc[i];
            }
            total += tw;
        }
    }
    out.iter_mut().for_each(|v| *v /= total);
}
