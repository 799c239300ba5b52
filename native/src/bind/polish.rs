//! The polish: each row of W projected orthogonally onto Σ_l w_l = 1, Σ_l w_l c_l = p, and the checks
//! that hold a bind to partition of unity; then welded cage duplicates share their weight.
//!
//! The exact discrete solution with mean value data (and the free boundary's minimiser) satisfies both
//! identities at every point, since the scheme reproduces linear functions and the data are linear-exact.
//! The iterative solution misses them slightly (6e-10 of the diagonal at resolution 128 with tol 1e-10,
//! 2e-5 before the preconditioner's clamped shift). Projecting onto that affine set can only bring a row
//! closer to the exact discrete solution (the exact one lies in the set), so it is done, and the defect it
//! removed is reported. Projected harmonic coordinates are harmonic ones made exact the same way.

use crate::kernels::mvc;
use crate::base::Cage;
use crate::weights::{max3, nan_as_infinity, polish_residuals};
use crate::{Error, Result};
use glam::DVec3;
use ndarray::Array2;
use rayon::prelude::*;

/// Largest deviation from Σw = 1 a converged solve may show, at least 1e-6 and [`POU_PER_TOL`] × tol:
/// above it something is wrong (a bug), since the exact discrete solution reproduces constants and each
/// weight's solve is off by a few times tol at most. The deviation sums those errors over the handles:
/// 3e-7 at tol 1e-8 on the shipped models (botijo at 64), against a limit of 1e-5.
const POU_TOLERANCE: f64 = 1e-6;
const POU_PER_TOL: f64 = 1e3;

/// The partition-of-unity limit for solves to relative residual `tol` ([`POU_TOLERANCE`]).
pub(super) fn pou_limit(tol: f64) -> f64 {
    POU_TOLERANCE.max(POU_PER_TOL * tol)
}

/// What the polish found: the solved rows' largest |Σw − 1|, their largest linear-precision defect
/// |Σw c − p| over the cage diagonal, and the largest change it made to one weight.
#[derive(Debug, Clone, Copy)]
pub(super) struct Polished {
    pub pou: f64,
    pub defect: f64,
    pub change: f64,
}

/// Projects every row of `w` (in parallel) and checks what the solved rows were.
pub(super) fn polish(cage: &Cage, pts: &[DVec3], w: &mut Array2<f64>, tol: f64) -> Result<Polished> {
    let diag = cage.diagonal();
    let stats = w
        .axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .zip(pts.par_iter())
        .map(|(mut row, p)| polish_row(cage, *p, row.as_slice_mut().expect("weights are row-major"), diag))
        .reduce(|| [0.0; 3], max3);
    checked(stats, tol)
}

/// Projects one row onto Σ w = 1, Σ w c = p (`mvc::correct`, with the residuals it reads also giving
/// the row's errors); returns [|Σ w − 1|, the defect |Σ w c − p| over the diagonal, the largest change of
/// a weight], NaN as infinity so that folding by `max` keeps it.
fn polish_row(cage: &Cage, p: DVec3, row: &mut [f64], diag: f64) -> [f64; 3] {
    let (res, [pou, defect]) = polish_residuals(cage, mvc::moments(cage, row), p, diag);
    let change = mvc::correct(cage, res, row);
    [pou, defect, change].map(nan_as_infinity)
}

/// The polish's figures [partition-of-unity error of the solved rows, defect, largest change], folded by
/// max over the rows; solved rows that do not sum to one are a bug, so an error.
pub(super) fn checked([pou, defect, change]: [f64; 3], tol: f64) -> Result<Polished> {
    if !pou.is_finite() || pou > pou_limit(tol) {
        return Err(Error::Internal(format!("solved weights do not sum to one (max deviation {pou:.3e})")));
    }
    Ok(Polished { pou, defect, change })
}

/// The largest |Σ_l w_l − 1| over the rows, in parallel (a serial pass over a million points' weights
/// took 0.15 s), NaN as infinity so that folding by `max` keeps it.
pub(super) fn partition_of_unity_error(w: &Array2<f64>, skip: Option<&[bool]>) -> f64 {
    w.axis_iter(ndarray::Axis(0))
        .into_par_iter()
        .enumerate()
        .filter(|(i, _)| !skip.is_some_and(|s| s[*i]))
        .map(|(_, r)| nan_as_infinity((r.sum() - 1.0).abs()))
        .reduce(|| 0.0, f64::max)
}

/// Welded duplicates carry no faces, so their weight went to the vertex the faces use: share it equally,
/// so moving all copies together moves the mesh exactly as one vertex would.
pub(super) fn share_welded(cage: &Cage, w: &mut Array2<f64>) {
    for g in &cage.weld_groups {
        for mut row in w.rows_mut() {
            let total: f64 = g.iter().map(|&i| row[i as usize]).sum();
            for &i in g {
                row[i as usize] = total / g.len() as f64;
            }
        }
    }
}
