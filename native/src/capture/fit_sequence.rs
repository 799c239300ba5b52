//! Cage poses fitted to a captured mesh sequence (the paper's cage-based encoding of a performance).
//!
//! Given weights W (N x C) binding the template to its cage, frames P_f (N x 3) of the same mesh and the
//! rest cage C_0 (C x 3), each cage pose solves
//!
//! ```text
//! min_{C_f}  |W C_f − P_f|²  +  λ |L (C_f − C_0)|²,      λ = regularization · tr(WᵀW) / tr(LᵀL),
//! ```
//!
//! with L the uniform graph Laplacian of the cage's edges (each cage vertex minus the mean of its
//! neighbours), or the identity without edges. The regularizer keeps a cage vertex that no mesh vertex
//! pins down (small weights everywhere) near the shape the rest cage gives it instead of wandering off;
//! being relative to tr(WᵀW) it is independent of the mesh's size and units. All frames share one
//! factorization of the C x C system (WᵀW + λ LᵀL); the right-hand sides are one matrix product (faer,
//! parallel over rayon's threads).
//! The residuals R_f = P_f − W C_f are returned so that W C_f + R_f reproduces every frame exactly.
//!
//! Shapes: weights N x C, frames F x N x 3 (flat, frame-major), rest cage C x 3. Outputs: cages F x C x 3,
//! residuals F x N x 3, per-frame error over the diagonal (RMS and max of |R_f|).

use crate::error::{Limit, Mismatch};
use crate::{Error, Result};
use faer::linalg::solvers::Solve;
use faer::Mat;

#[derive(Debug, Clone, serde::Serialize)]
pub struct FitReport {
    pub frames: usize,
    pub mesh_vertices: usize,
    pub cage_vertices: usize,
    /// Cage vertices over mesh vertices (the paper's model reduction is 1 minus this).
    pub reduction: f64,
    pub regularization: f64,
    /// Per frame: RMS and max of |P_f − W C_f| over the bounding-box diagonal of the first frame.
    pub rms: Vec<f64>,
    pub max: Vec<f64>,
    pub seconds: f64,
}

pub struct SequenceFit {
    pub cages: Vec<f64>,
    pub residuals: Vec<f64>,
    pub report: FitReport,
}

/// Fits cage poses to `frames`; see the module documentation.
///
/// ```
/// use stokes_cage::fit_cage_sequence;
/// // Two points, two handles with identity weights: the fit returns the frames themselves.
/// let w = [1.0, 0.0, 0.0, 1.0];
/// let rest = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
/// let frames = [0.0, 1.0, 0.0, 1.0, 1.0, 0.0];
/// let fit = fit_cage_sequence(&w, 2, 2, &frames, &rest, &[[0, 1]], 1e-12).unwrap();
/// assert!((fit.cages[1] - 1.0).abs() < 1e-9 && fit.residuals.iter().all(|r| r.abs() < 1e-9));
/// ```
pub fn fit_cage_sequence(
    weights: &[f64],
    n: usize,
    c: usize,
    frames: &[f64],
    rest_cage: &[f64],
    cage_edges: &[[u32; 2]],
    regularization: f64,
) -> Result<SequenceFit> {
    let t0 = std::time::Instant::now();
    if n == 0 || c == 0 || weights.len() != n * c {
        return Err(Error::Mismatch(Mismatch::Weights { values: weights.len(), vertices: n, cage_vertices: c }));
    }
    if frames.is_empty() || frames.len() % (n * 3) != 0 {
        return Err(Error::Mismatch(Mismatch::Frames { values: frames.len(), vertices: n }));
    }
    if rest_cage.len() != c * 3 {
        return Err(Error::Mismatch(Mismatch::RestCage { values: rest_cage.len(), cage_vertices: c }));
    }
    if !(regularization.is_finite() && regularization >= 0.0) {
        return Err(Error::OutOfRange(Limit::SequenceRegularization { value: regularization }));
    }
    if let Some(i) = frames.iter().position(|x| !x.is_finite()) {
        return Err(Error::NonFinite { what: "frame coordinate", index: i });
    }
    if let Some(&[a, b]) = cage_edges.iter().find(|e| e[0] as usize >= c || e[1] as usize >= c) {
        return Err(Error::EdgeOutOfRange { a, b, cage_vertices: c });
    }
    let nf = frames.len() / (n * 3);
    let w = Mat::<f64>::from_fn(n, c, |i, j| weights[i * c + j]);
    // Frames side by side: N x 3F.
    let p = Mat::<f64>::from_fn(n, 3 * nf, |i, k| frames[(k / 3) * n * 3 + i * 3 + k % 3]);
    let wtw = w.transpose() * &w;
    let mut rhs = w.transpose() * &p;
    let lap = laplacian(c, cage_edges);
    let ltl = lap.transpose() * &lap;
    let tr_w: f64 = (0..c).map(|i| wtw[(i, i)]).sum();
    let tr_l: f64 = (0..c).map(|i| ltl[(i, i)]).sum::<f64>().max(1e-300);
    let lambda = regularization * tr_w / tr_l;
    let mut a = wtw.clone();
    for i in 0..c {
        for j in 0..c {
            a[(i, j)] += lambda * ltl[(i, j)];
        }
    }
    let c0 = Mat::<f64>::from_fn(c, 3, |i, d| rest_cage[i * 3 + d]);
    let pull = &ltl * &c0 * faer::Scale(lambda);
    for k in 0..3 * nf {
        for i in 0..c {
            rhs[(i, k)] += pull[(i, k % 3)];
        }
    }
    let chol = a.llt(faer::Side::Lower).map_err(|_| Error::SingularFit)?;
    let x = chol.solve(&rhs); // C x 3F
    let fitted = &w * &x; // N x 3F
    let mut cages = vec![0.0; nf * c * 3];
    let mut residuals = vec![0.0; nf * n * 3];
    for f in 0..nf {
        for i in 0..c {
            for d in 0..3 {
                cages[(f * c + i) * 3 + d] = x[(i, 3 * f + d)];
            }
        }
        for i in 0..n {
            for d in 0..3 {
                residuals[(f * n + i) * 3 + d] = p[(i, 3 * f + d)] - fitted[(i, 3 * f + d)];
            }
        }
    }
    let diag = {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for i in 0..n {
            for d in 0..3 {
                lo[d] = lo[d].min(frames[i * 3 + d]);
                hi[d] = hi[d].max(frames[i * 3 + d]);
            }
        }
        (0..3).map(|d| (hi[d] - lo[d]).powi(2)).sum::<f64>().sqrt().max(1e-300)
    };
    let (mut rms, mut max) = (Vec::with_capacity(nf), Vec::with_capacity(nf));
    for f in 0..nf {
        let e: Vec<f64> = (0..n)
            .map(|i| (0..3).map(|d| residuals[(f * n + i) * 3 + d].powi(2)).sum::<f64>().sqrt())
            .collect();
        rms.push((e.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt() / diag);
        max.push(e.iter().copied().fold(0.0, f64::max) / diag);
    }
    let report = FitReport {
        frames: nf,
        mesh_vertices: n,
        cage_vertices: c,
        reduction: c as f64 / n as f64,
        regularization,
        rms,
        max,
        seconds: t0.elapsed().as_secs_f64(),
    };
    Ok(SequenceFit { cages, residuals, report })
}

/// Uniform graph Laplacian (row i: vertex i minus the mean of its neighbours); identity without edges.
fn laplacian(c: usize, edges: &[[u32; 2]]) -> Mat<f64> {
    let mut nb = vec![Vec::new(); c];
    for &[a, b] in edges {
        if a != b {
            nb[a as usize].push(b as usize);
            nb[b as usize].push(a as usize);
        }
    }
    for v in &mut nb {
        v.sort_unstable();
        v.dedup();
    }
    Mat::from_fn(c, c, |i, j| {
        if nb[i].is_empty() {
            return if i == j { 1.0 } else { 0.0 };
        }
        if i == j {
            1.0
        } else if nb[i].binary_search(&j).is_ok() {
            -1.0 / nb[i].len() as f64
        } else {
            0.0
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Synthetic weights with linear precision: points inside a cube, trilinear weights on its corners.
    fn cube_case(noise: f64) -> (Vec<f64>, usize, Vec<f64>, Vec<[u32; 2]>, Vec<f64>, Vec<f64>) {
        let corners: Vec<[f64; 3]> = (0..8).map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, (i >> 2) as f64]).collect();
        let mut rng = 12345u64;
        let mut rand = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng % 1_000_000) as f64 / 1e6
        };
        let n = 300;
        let pts: Vec<[f64; 3]> = (0..n).map(|_| [rand(), rand(), rand()]).collect();
        let mut w = vec![0.0; n * 8];
        for (i, p) in pts.iter().enumerate() {
            for (l, c) in corners.iter().enumerate() {
                w[i * 8 + l] = (0..3).map(|d| if c[d] == 1.0 { p[d] } else { 1.0 - p[d] }).product();
            }
        }
        let edges: Vec<[u32; 2]> = (0..8u32).flat_map(|a| (0..3).map(move |d| [a, a ^ (1 << d)])).filter(|e| e[0] < e[1]).collect();
        let rest: Vec<f64> = corners.iter().flatten().copied().collect();
        // Two frames: a shear and a stretch of the cage; the frames are W C_true (+ noise).
        let mut truth = Vec::new();
        for f in 0..2 {
            for c in &corners {
                let q = if f == 0 { [c[0] + 0.3 * c[2], c[1], c[2]] } else { [c[0], 1.5 * c[1], c[2] * 0.8] };
                truth.extend_from_slice(&q);
            }
        }
        let mut frames = vec![0.0; 2 * n * 3];
        for f in 0..2 {
            for i in 0..n {
                for d in 0..3 {
                    frames[(f * n + i) * 3 + d] =
                        (0..8).map(|l| w[i * 8 + l] * truth[(f * 8 + l) * 3 + d]).sum::<f64>() + noise * (rand() - 0.5);
                }
            }
        }
        (w, n, rest, edges, frames, truth)
    }

    #[test]
    fn recovers_exact_cage_poses_and_reproduces_frames() {
        let (w, n, rest, edges, frames, truth) = cube_case(0.0);
        let fit = fit_cage_sequence(&w, n, 8, &frames, &rest, &edges, 1e-10).unwrap();
        let err = fit.cages.iter().zip(&truth).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(err < 1e-6, "cage error {err}");
        assert!(fit.report.max.iter().all(|&m| m < 1e-6));
        // W C_f + R_f is the frame, to round-off.
        for f in 0..2 {
            for i in 0..n {
                for d in 0..3 {
                    let wc: f64 = (0..8).map(|l| w[i * 8 + l] * fit.cages[(f * 8 + l) * 3 + d]).sum();
                    assert!((wc + fit.residuals[(f * n + i) * 3 + d] - frames[(f * n + i) * 3 + d]).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn noise_averages_out_and_regularization_pulls_towards_rest() {
        let (w, n, rest, edges, frames, truth) = cube_case(0.01);
        let fit = fit_cage_sequence(&w, n, 8, &frames, &rest, &edges, 1e-8).unwrap();
        let err = fit.cages.iter().zip(&truth).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(err < 0.01, "cage error {err} against noise 0.01");
        let stiff = fit_cage_sequence(&w, n, 8, &frames, &rest, &edges, 1e6).unwrap();
        // A huge λ keeps L(C_f − C_0) ≈ 0: the cage moves (nearly) by a translation only.
        let shift: Vec<f64> = (0..3).map(|d| stiff.cages[d] - rest[d]).collect();
        for l in 0..8 {
            for d in 0..3 {
                assert!((stiff.cages[l * 3 + d] - rest[l * 3 + d] - shift[d]).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn refuses_mismatched_shapes_clearly() {
        let (w, n, rest, edges, frames, _) = cube_case(0.0);
        let e = fit_cage_sequence(&w, n, 8, &frames[..frames.len() - 3], &rest, &edges, 1e-4).err().unwrap();
        assert!(e.to_string().contains("frames must be"), "{e}");
        let e = fit_cage_sequence(&w, n, 8, &frames, &rest[..21], &edges, 1e-4).err().unwrap();
        assert!(e.to_string().contains("rest cage"), "{e}");
    }
}
