//! Energy minimisation under point constraints, for every handle at once:
//!
//!   U = argmin ½ tr(Uᵀ A U)  subject to  C U = I,
//!
//! A (n x n) symmetric positive semi-definite (the Hessian energy: null space the affine functions), C
//! (K x n) sparse (row l: the trilinear weights of cage vertex l), I the K x K identity. With
//! B = A + ρ CᵀC, positive definite once C pins the null space (ρ changes nothing but conditioning), the
//! KKT system gives U = B⁻¹ Cᵀ S⁻¹ with S = C B⁻¹ Cᵀ: one sparse Cholesky of B (faer), K back-substitutions
//! and a K x K dense solve. Output: Z = B⁻¹ Cᵀ (n x K, column-major) and S⁻¹, so callers sample Z where
//! they need it and multiply by S⁻¹ there.
//!
//! The factor's fill is known only after the symbolic analysis, and it grows like the resolution⁴ (a 6.3 GB
//! peak for the sphere at 64): the caller's `fits` sees its size before a byte of it is allocated, so a bind
//! that would exhaust the machine is refused with a resolution that fits instead of being killed.

use crate::progress::Progress;
use crate::error::FreeBoundaryFailure;
use crate::{Error, Result};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::solvers::DenseSolveCore;
use faer::sparse::linalg::cholesky::factorize_symbolic_cholesky;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, Mat, Side};

/// Scale of CᵀC against A: of the order of A's diagonal (which is about 30), so neither swamps the other.
const RHO: f64 = 10.0;
/// Right-hand sides per back-substitution between cancellation checks.
const CHUNK: usize = 16;

pub struct PointConstrained {
    /// B⁻¹ Cᵀ, n x K.
    pub z: Mat<f64>,
    /// S⁻¹, K x K.
    pub s_inv: Mat<f64>,
}

/// `lower`: A's lower triangle as triplets (duplicates summed); `constraints[l]`: the (node, weight) pairs of
/// row l of C. `progress_span` is the progress bar's (start, end) for this work. `fits(factor, other)` is
/// asked, after the symbolic analysis and before the numeric factorisation, whether the factor's values
/// and the other bytes live with them (A's triplets, B, Z and U = Z S⁻¹, which callers form next) fit; its
/// error is returned as it is.
pub fn solve_point_constrained(
    n: usize,
    lower: &[(usize, usize, f64)],
    constraints: &[Vec<(usize, f64)>],
    progress: &Progress,
    progress_span: (f64, f64),
    fits: &dyn Fn(usize, usize) -> Result<()>,
) -> Result<PointConstrained> {
    let k = constraints.len();
    let mut trip: Vec<Triplet<usize, usize, f64>> = lower.iter().map(|&(r, c, v)| Triplet::new(r, c, v)).collect();
    for row in constraints {
        for &(i, wi) in row {
            for &(j, wj) in row {
                if i >= j {
                    trip.push(Triplet::new(i, j, RHO * wi * wj));
                }
            }
        }
    }
    let b = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip)
        .map_err(|e| Error::Internal(format!("sparse assembly of the Hessian energy failed: {e:?}")))?;
    drop(trip);
    progress.check()?;
    let symbolic = factorize_symbolic_cholesky(b.symbolic(), Side::Lower, Default::default(), Default::default())
        .map_err(|e| Error::Internal(format!("symbolic Cholesky of the free-boundary energy failed: {e:?}")))?;
    let par = faer::get_global_parallelism();
    let f64_bytes = std::mem::size_of::<f64>();
    // Live while the factor is: A's triplets (the caller's), B, the factor's values, then Z and U.
    let held = std::mem::size_of_val(lower) + b.compute_nnz() * (f64_bytes + std::mem::size_of::<usize>());
    fits(symbolic.len_val() * f64_bytes, held + 2 * n * k * f64_bytes)?;
    let out_of_memory = || Error::FreeBoundary(FreeBoundaryFailure::OutOfMemory { factor_bytes: symbolic.len_val() * f64_bytes });
    let mut values: Vec<f64> = Vec::new();
    values.try_reserve_exact(symbolic.len_val()).map_err(|_| out_of_memory())?;
    values.resize(symbolic.len_val(), 0.0);
    let mut scratch = MemBuffer::try_new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()))
        .map_err(|_| out_of_memory())?;
    let llt = symbolic
        .factorize_numeric_llt::<f64>(&mut values, b.as_ref(), Side::Lower, Default::default(), par, MemStack::new(&mut scratch), Default::default())
        .map_err(|_| Error::FreeBoundary(FreeBoundaryFailure::Singular))?;
    drop(scratch);
    drop(b);
    let (p0, p1) = progress_span;
    progress.report(p0 + 0.5 * (p1 - p0))?;
    let mut z = Mat::<f64>::zeros(n, k);
    for l in 0..k {
        for &(i, w) in &constraints[l] {
            z[(i, l)] += RHO * w;
        }
    }
    // B⁻¹ (ρ Cᵀ): the ρ is undone in S, since U = B⁻¹(ρCᵀ) (C B⁻¹ ρCᵀ)⁻¹.
    let mut scratch = MemBuffer::try_new(symbolic.solve_in_place_scratch::<f64>(CHUNK, par)).map_err(|_| out_of_memory())?;
    let mut start = 0;
    while start < k {
        let end = (start + CHUNK).min(k);
        llt.solve_in_place_with_conj(Conj::No, z.as_mut().subcols_mut(start, end - start), par, MemStack::new(&mut scratch));
        start = end;
        progress.report(p0 + (0.5 + 0.5 * start as f64 / k as f64) * (p1 - p0))?;
    }
    let mut s = Mat::<f64>::zeros(k, k);
    for l in 0..k {
        for &(i, w) in &constraints[l] {
            for m in 0..k {
                s[(l, m)] += w * z[(i, m)];
            }
        }
    }
    let lu = s.as_ref().partial_piv_lu();
    let s_inv = lu.inverse();
    if s_inv.col_iter().any(|c| c.iter().any(|v| !v.is_finite())) {
        return Err(Error::FreeBoundary(FreeBoundaryFailure::Unpinned));
    }
    Ok(PointConstrained { z, s_inv })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A path graph with the 1-D second-difference energy (null space: affine in the index), pinned at
    /// two points: the minimiser is the linear interpolant, checked against the closed form.
    #[test]
    fn matches_the_linear_interpolant_on_a_path() {
        let n = 11;
        let mut lower = Vec::new();
        for i in 1..n - 1 {
            let ids = [i - 1, i, i + 1];
            let cs = [1.0, -2.0, 1.0];
            for p in 0..3 {
                for q in 0..3 {
                    if ids[p] >= ids[q] {
                        lower.push((ids[p], ids[q], cs[p] * cs[q]));
                    }
                }
            }
        }
        // Constraint points at 2.5 (between nodes 2 and 3) and at 8.
        let constraints = vec![vec![(2, 0.5), (3, 0.5)], vec![(8, 1.0)]];
        let pc = solve_point_constrained(n, &lower, &constraints, &Progress::none(), (0.0, 1.0), &|_, _| Ok(())).unwrap();
        let u = &pc.z * &pc.s_inv;
        for i in 0..n {
            let x = i as f64;
            let (u0, u1) = ((8.0 - x) / 5.5, (x - 2.5) / 5.5);
            assert!((u[(i, 0)] - u0).abs() < 1e-10 && (u[(i, 1)] - u1).abs() < 1e-10, "node {i}");
        }
    }
}
