//! Hessian energy on the voxel grid, counted only where its stencil lies in the node set (natural
//! boundary conditions, after Stein et al. 2018, "Natural boundary conditions for smoothing in geometry
//! processing"):
//!
//!   E(u) = Σ_a Σ_{x_i} (u_{i−e_a} − 2u_i + u_{i+e_a})²  +  2 Σ_{a<b} Σ_{squares} (u_{i+e_a+e_b} − u_{i+e_a} − u_{i+e_b} + u_i)²
//!
//! a pure second-difference term per node and axis (all three nodes in the set) and a mixed term per grid
//! square (all four corners in the set), i.e. h⁴‖Hess u‖²_F summed over the set (h³ per node, the h
//! powers dropped: only the minimiser matters). Every term vanishes on affine functions, and on a
//! connected set only on them, so the energy's null space is exactly the affine functions: nothing is
//! imposed on the cage faces.
//!
//! Input: the node set as a box-indexed code (node id or `NONE`). Output: the lower triangle of the SPD-but-
//! for-affine matrix A with E(u) = uᵀ A u, as (row, column, value) triplets with duplicates to be summed.

use crate::stencil::domain::NONE;
use crate::voxel::Grid;

/// The terms' node ids and coefficients.
fn terms(grid: &Grid, code: &[u32], mut each: impl FnMut(&[u32], &[f64], f64)) {
    let [nx, ny, nz] = grid.dims;
    let s = grid.strides();
    let at = |b: usize, d: isize| code[(b as isize + d) as usize];
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let b = grid.index(i, j, k);
                if code[b] == NONE {
                    continue;
                }
                let ijk = [i, j, k];
                let dims = [nx, ny, nz];
                for a in 0..3 {
                    if ijk[a] == 0 || ijk[a] + 1 >= dims[a] {
                        continue;
                    }
                    let (lo, hi) = (at(b, -s[a]), at(b, s[a]));
                    if lo != NONE && hi != NONE {
                        each(&[lo, code[b], hi], &[1.0, -2.0, 1.0], 1.0);
                    }
                }
                // The square spanned by +e_a and +e_b from this node.
                for (a, c) in [(0, 1), (0, 2), (1, 2)] {
                    if ijk[a] + 1 >= dims[a] || ijk[c] + 1 >= dims[c] {
                        continue;
                    }
                    let q = [code[b], at(b, s[a]), at(b, s[c]), at(b, s[a] + s[c])];
                    if q.iter().all(|&v| v != NONE) {
                        each(&q, &[1.0, -1.0, -1.0, 1.0], 2.0);
                    }
                }
            }
        }
    }
}

/// Lower triangle of A (E(u) = uᵀ A u).
pub fn hessian_triplets(grid: &Grid, code: &[u32]) -> Vec<(usize, usize, f64)> {
    let mut t = Vec::new();
    terms(grid, code, |ids, cs, weight| {
        for (p, &r) in ids.iter().enumerate() {
            for (q, &c) in ids.iter().enumerate() {
                if r >= c {
                    t.push((r as usize, c as usize, weight * cs[p] * cs[q]));
                }
            }
        }
    });
    t
}

/// E(u) itself, summed term by term (the tests check the matrix against it).
#[cfg(test)]
pub fn hessian_energy(grid: &Grid, code: &[u32], u: &[f64]) -> f64 {
    let mut e = 0.0;
    terms(grid, code, |ids, cs, weight| {
        let d: f64 = ids.iter().zip(cs).map(|(&i, c)| u[i as usize] * c).sum();
        e += weight * d * d;
    });
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// A ball of nodes in a box.
    fn ball() -> (Grid, Vec<u32>, Vec<[f64; 3]>) {
        let grid = Grid::around(DVec3::splat(-1.0), DVec3::splat(1.0), 10);
        let mut code = vec![NONE; grid.len()];
        let mut pos = Vec::new();
        for b in 0..grid.len() {
            let [i, j, k] = grid.coords(b);
            let p = grid.position(i as i64, j as i64, k as i64);
            if p.length() < 1.0 {
                code[b] = pos.len() as u32;
                pos.push(p.to_array());
            }
        }
        (grid, code, pos)
    }

    fn apply(t: &[(usize, usize, f64)], u: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; u.len()];
        for &(r, c, v) in t {
            y[r] += v * u[c];
            if r != c {
                y[c] += v * u[r];
            }
        }
        y
    }

    #[test]
    fn affine_functions_cost_nothing_and_quadratics_their_hessian() {
        let (grid, code, pos) = ball();
        let t = hessian_triplets(&grid, &code);
        let affine: Vec<f64> = pos.iter().map(|p| 0.3 + 2.0 * p[0] - p[1] + 0.5 * p[2]).collect();
        let y = apply(&t, &affine);
        assert!(y.iter().all(|v| v.abs() < 1e-12), "A annihilates affine functions");
        // u = x y: Hess has two off-diagonal entries 1, so each square term is (h²)², weighted 2.
        let quad: Vec<f64> = pos.iter().map(|p| p[0] * p[1]).collect();
        let e = hessian_energy(&grid, &code, &quad);
        let uau: f64 = quad.iter().zip(apply(&t, &quad)).map(|(a, b)| a * b).sum();
        assert!((e - uau).abs() < 1e-12 * e.max(1.0), "the matrix is the energy: {e} vs {uau}");
        let mut squares_xy = 0;
        terms(&grid, &code, |ids, _, w| squares_xy += (ids.len() == 4 && w == 2.0) as usize);
        assert!(e > 0.0 && squares_xy > 0);
    }

    #[test]
    fn only_affine_functions_are_free_on_a_connected_set() {
        // The null space of A on the ball, from a dense eigen-decomposition, has dimension 4.
        let (grid, code, pos) = ball();
        let n = pos.len();
        let t = hessian_triplets(&grid, &code);
        let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
        for &(r, c, v) in &t {
            a[(r, c)] += v;
            if r != c {
                a[(c, r)] += v;
            }
        }
        let eig = a.symmetric_eigen();
        let zero = eig.eigenvalues.iter().filter(|&&l| l.abs() < 1e-9).count();
        assert_eq!(zero, 4, "null space = constants and the three linear functions");
    }
}
