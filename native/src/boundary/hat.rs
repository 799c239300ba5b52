//! Hat (fall-off) functions of the cage vertices evaluated at the closest cage point: the barycentric
//! coordinates of the closest point on the closest triangle (Ericson, Real-Time Collision Detection 5.1.5).

use crate::base::Cage;
use glam::DVec3;

pub use crate::base::geometry::closest_barycentric;

/// Triangles whose distances differ by less than this fraction of the cage's diagonal tie for closest.
const TIE: f64 = 1e-9;

/// Hat values of all cage vertices at the cage point closest to x. Where several (weighted) triangles
/// tie for closest (a quad's two triangulations, a shared edge) their barycentric values are averaged.
pub fn closest_hat_into(cage: &Cage, x: DVec3, out: &mut [f64]) {
    let tie = TIE * cage.diagonal();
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
