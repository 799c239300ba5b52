//! Linear blend skinning weights that reproduce a cage deformer, for game engines and glTF/FBX.
//!
//! One translation-only bone per cage vertex j, moved by t_fj = c'_fj − c_j in frame f, makes linear blend
//! skinning with weights s give p + Σ_j s_j t_fj: the offset form p + W (c'_f − c) of the cage deformer
//! when s is the dense weight row. Engines take at most k non-negative weights per vertex, so for every
//! mesh vertex i the fit solves
//!
//! ```text
//! min_s  Σ_f |Σ_j s_j t_fj − d_fi|²  +  λ |s − w_i|²     subject to   s ≥ 0,  Σ s = 1,  |supp s| ≤ k,
//! ```
//!
//! over the given frames, with d_fi = (W t_f)_i. With A the 3F x B matrix of bone trajectories the data term is
//! (s − ·)ᵀ G (s − ·) with G = AᵀA shared by every vertex, so each vertex is one small simplex-constrained
//! least-squares problem ([`super::simplex_lsq`]) on G + λI: solved exactly without the cardinality limit
//! (the solution is sparse already: at most rank(G) + 1 non-zeros), then pruned to k by backward
//! elimination (drop the smallest weight, re-solve on the rest), or, where it does better, solved on the
//! k largest dense weights, so the fit never loses to truncation. λ = `regularization` · tr(G)/B keeps
//! every subproblem positive definite and, among fits the frames cannot tell apart, prefers the one
//! nearest the true weights, so poses outside the fitted set deform sensibly too. An optional static
//! bone (index C, never moving) serves rows that sum to less than 1 (weights scaled by a mask or a
//! Strength below 1, zero rows of vertices left fixed outside the cage): it takes the missing 1 − Σ w_i,
//! in the fit's pull too, so such a vertex rests on it instead of on a mix that merely cancels.
//!
//! With `max_bones` the fit is a rig within that budget instead, rigid bones fitted to the deformed points
//! ([`super::rigid_bones`]); the report is the same, against the same targets.
//!
//! Shapes: weights N x C (row-major), cage frames F x C x 3, rest cage C x 3, rest points
//! N x 3 (only for the diagonal the errors are measured against; default W times the rest cage). Output:
//! indices and weights N x k (largest first; unused slots repeat the first index with weight 0) and a
//! report with the error of every frame.

use super::simplex_lsq::sparse_fit;
use crate::error::{Limit, Mismatch};
use crate::{Error, Result};
use crate::progress::Progress;
use rayon::prelude::*;

/// λ over tr(G)/B. Fitting the armadillo's rest and first 5 poses and measuring the other 5 (k = 4):
/// 1e-6 gives RMS 1.6e-3 on the fitted poses but 7.4e-3 (max 7.5e-2) on the unseen ones, worse than
/// truncation; 0.03 gives 2.0e-3 fitted and 5.1e-3 (max 4.0e-2) unseen. `scripts/bench_skinning.py`.
pub const DEFAULT_REGULARIZATION: f64 = 0.03;
/// Rounds of best-improvement swaps after the elimination, each trying k x `SWAP_CANDIDATES` supports:
/// on the armadillo's poses two rounds of six recover most of what an exhaustive swap search gains
/// (RMS 2.8e-3 -> 2.4e-3 at k = 4) for a fraction of its time.
const SWAP_ROUNDS: usize = 2;
/// Vertices per parallel work item: large enough to amortise scheduling, small enough to cancel quickly.
const CHUNK: usize = 256;

#[derive(Debug, Clone)]
pub struct SkinningOptions {
    /// Non-zero weights per vertex (engines: 4, sometimes 8).
    pub max_influences: usize,
    /// Adds bone C, which never moves.
    pub static_bone: bool,
    /// λ over tr(G)/B: a gentle pull towards the dense weights, so unseen poses deform sensibly; positive.
    pub regularization: f64,
    /// A bone budget: at most this many bones (the static bone included), each a rotation and a
    /// translation per frame ([`super::rigid_bones`]). None: one translation-only bone per cage vertex.
    pub max_bones: Option<usize>,
}

impl Default for SkinningOptions {
    fn default() -> Self {
        SkinningOptions { max_influences: 4, static_bone: false, regularization: DEFAULT_REGULARIZATION, max_bones: None }
    }
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct SkinningReport {
    pub frames: usize,
    pub vertices: usize,
    pub bones: usize,
    pub max_influences: usize,
    /// Mean number of non-zero weights per vertex (at most `max_influences`).
    pub mean_influences: f64,
    /// Vertices with weight on the static bone.
    pub static_vertices: usize,
    pub regularization: f64,
    /// Bounding-box diagonal of the rest points; every error below is a fraction of it.
    pub diagonal: f64,
    /// Per frame: RMS and max over the vertices of |skinned offset − target offset|.
    pub rms: Vec<f64>,
    pub max: Vec<f64>,
    /// RMS over every frame and vertex, and the largest error anywhere.
    pub rms_all: f64,
    pub max_all: f64,
    pub seconds: f64,
}

pub struct Skinning {
    /// N x k bone indices (int32 for engines); index C is the static bone when enabled.
    pub indices: Vec<i32>,
    /// N x k weights, non-negative, each row summing to 1.
    pub weights: Vec<f64>,
    pub influences: usize,
    pub report: SkinningReport,
    /// With a bone budget: F x B x 12 per-frame bone transforms (R row-major, then T) and B x 3 bone heads.
    pub bones: Option<(Vec<f64>, Vec<f64>)>,
}

/// What to fit: the dense weights and the cage motion.
pub struct SkinningInput<'a> {
    pub weights: &'a [f64],
    pub vertices: usize,
    pub cage_vertices: usize,
    pub cage_frames: &'a [f64],
    pub rest_cage: &'a [f64],
    pub rest_points: Option<&'a [f64]>,
    /// The offsets the rig must reproduce, F x N x 3 (frame-major): d_fi of a deformer that is not linear
    /// in the cage (Green coordinates' face terms). None: (W t_f)_i.
    pub targets: Option<&'a [f64]>,
}

/// Fits skinning weights; see the module documentation.
///
/// ```
/// use stokes_cage::Progress;
/// use stokes_cage::{fit_skinning, SkinningInput, SkinningOptions};
/// // One point halfway between two handles; the handles move apart: weights (½, ½) reproduce it.
/// let (weights, rest) = ([0.5, 0.5], [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
/// let frames = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 2.0, 0.0, 0.0];
/// let input = SkinningInput { weights: &weights, vertices: 1, cage_vertices: 2, cage_frames: &frames,
///                             rest_cage: &rest, rest_points: None, targets: None };
/// let fit = fit_skinning(&input, &SkinningOptions::default(), &Progress::none()).unwrap();
/// assert!((fit.weights[0] - 0.5).abs() < 1e-6 && fit.report.max_all < 1e-6);
/// ```
pub fn fit_skinning(input: &SkinningInput, opts: &SkinningOptions, progress: &Progress) -> Result<Skinning> {
    let t0 = std::time::Instant::now();
    let (n, c) = (input.vertices, input.cage_vertices);
    let nf = check(input, opts)?;
    if let Some(budget) = opts.max_bones {
        return fit_with_budget(input, opts, budget, nf, t0, progress);
    }
    let b = c + opts.static_bone as usize;
    let k = opts.max_influences.min(b);
    // Bone translations t_fj (F x B x 3); the static bone's stay zero.
    let mut t = vec![0.0; nf * b * 3];
    for f in 0..nf {
        for j in 0..c {
            for d in 0..3 {
                t[(f * b + j) * 3 + d] = input.cage_frames[(f * c + j) * 3 + d] - input.rest_cage[j * 3 + d];
            }
        }
    }
    let mut q_mat = vec![0.0; b * b];
    for f in 0..nf {
        for i in 0..b {
            let ti = &t[(f * b + i) * 3..(f * b + i) * 3 + 3];
            for j in 0..b {
                let tj = &t[(f * b + j) * 3..(f * b + j) * 3 + 3];
                q_mat[i * b + j] += ti[0] * tj[0] + ti[1] * tj[1] + ti[2] * tj[2];
            }
        }
    }
    let trace: f64 = (0..b).map(|i| q_mat[i * b + i]).sum();
    // A cage that never moves leaves λ alone to decide: the weights are then projected onto the simplex.
    let lambda = opts.regularization * if trace > 0.0 { trace / b as f64 } else { 1.0 };
    for i in 0..b {
        q_mat[i * b + i] += lambda;
    }

    let mut indices = vec![0i32; n * k];
    let mut weights = vec![0.0; n * k];
    let mut sq_err = vec![0.0; n * nf];
    let mut max_err = vec![0.0; n * nf];
    let mut counts = vec![(0usize, false); n];
    let done = std::sync::atomic::AtomicUsize::new(0);
    indices
        .par_chunks_mut(CHUNK * k)
        .zip(weights.par_chunks_mut(CHUNK * k))
        .zip(sq_err.par_chunks_mut(CHUNK * nf).zip(max_err.par_chunks_mut(CHUNK * nf)))
        .zip(counts.par_chunks_mut(CHUNK))
        .enumerate()
        .try_for_each(|(chunk, (((idx, wts), (sq, mx)), cnt))| -> Result<()> {
            progress.check()?;
            let mut target = vec![0.0; nf * 3];
            let mut q = vec![0.0; b];
            let mut prior = vec![0.0; b];
            for local in 0..cnt.len() {
                let i = chunk * CHUNK + local;
                let w = &input.weights[i * c..(i + 1) * c];
                for f in 0..nf {
                    for d in 0..3 {
                        target[f * 3 + d] = match input.targets {
                            Some(tg) => tg[(f * n + i) * 3 + d],
                            None => (0..c).map(|j| w[j] * t[(f * b + j) * 3 + d]).sum(),
                        };
                    }
                }
                // The pull's target: the dense row, and what it leaves at rest for the static bone.
                prior[..c].copy_from_slice(w);
                if b > c {
                    prior[c] = 1.0 - w.iter().sum::<f64>();
                }
                for (j, qj) in q.iter_mut().enumerate() {
                    let data: f64 = (0..nf).map(|f| (0..3).map(|d| t[(f * b + j) * 3 + d] * target[f * 3 + d]).sum::<f64>()).sum();
                    *qj = data + lambda * prior[j];
                }
                let sol = sparse_fit(&q_mat, b, &q, &prior, k, SWAP_ROUNDS);
                let row = &mut idx[local * k..(local + 1) * k];
                let wrow = &mut wts[local * k..(local + 1) * k];
                for s in 0..k {
                    let (j, v) = sol.get(s).copied().unwrap_or((sol[0].0, 0.0));
                    row[s] = j as i32;
                    wrow[s] = v;
                }
                cnt[local] = (sol.len(), opts.static_bone && sol.iter().any(|&(j, _)| j == c));
                for f in 0..nf {
                    let e2: f64 = (0..3)
                        .map(|d| (sol.iter().map(|&(j, v)| v * t[(f * b + j) * 3 + d]).sum::<f64>() - target[f * 3 + d]).powi(2))
                        .sum();
                    sq[local * nf + f] = e2;
                    mx[local * nf + f] = e2.sqrt();
                }
            }
            let finished = done.fetch_add(cnt.len(), std::sync::atomic::Ordering::Relaxed) + cnt.len();
            progress.report(finished as f64 / n as f64)
        })?;

    let report = report(input, opts, b, k, &sq_err, &max_err, &counts, nf, t0);
    Ok(Skinning { indices, weights, influences: k, report, bones: None })
}

/// The rigid fit under a bone budget: targets p_i + (W t_f)_i, with p the rest points (given, or W c).
fn fit_with_budget(input: &SkinningInput, opts: &SkinningOptions, budget: usize, nf: usize, t0: std::time::Instant,
                   progress: &Progress) -> Result<Skinning> {
    let (n, c) = (input.vertices, input.cage_vertices);
    let k = opts.max_influences.min(budget);
    let rest: Vec<f64> = match input.rest_points {
        Some(p) => p.to_vec(),
        None => (0..n * 3).map(|e| (0..c).map(|j| input.weights[(e / 3) * c + j] * input.rest_cage[j * 3 + e % 3]).sum()).collect(),
    };
    let mut targets = vec![0.0; nf * n * 3];
    targets.par_chunks_mut(n * 3).enumerate().for_each(|(f, frame)| {
        for i in 0..n {
            let w = &input.weights[i * c..(i + 1) * c];
            for d in 0..3 {
                let offset: f64 = match input.targets {
                    Some(tg) => tg[(f * n + i) * 3 + d],
                    None => (0..c).map(|j| w[j] * (input.cage_frames[(f * c + j) * 3 + d] - input.rest_cage[j * 3 + d])).sum(),
                };
                frame[i * 3 + d] = rest[i * 3 + d] + offset;
            }
        }
    });
    let fit = super::rigid_bones::fit_rigid_bones(&rest, &targets, nf, budget, opts.static_bone, k, progress)?;
    let (mut sq_err, mut max_err) = (vec![0.0; n * nf], vec![0.0; n * nf]);
    for f in 0..nf {
        for i in 0..n {
            let e2: f64 = (0..3).map(|d| (fit.skinned[(f * n + i) * 3 + d] - targets[(f * n + i) * 3 + d]).powi(2)).sum();
            sq_err[i * nf + f] = e2;
            max_err[i * nf + f] = e2.sqrt();
        }
    }
    let counts: Vec<(usize, bool)> = (0..n)
        .map(|i| {
            let row = &fit.weights[i * k..(i + 1) * k];
            let used = row.iter().filter(|&&w| w > 0.0).count();
            let on_static = opts.static_bone && (0..k).any(|s| row[s] > 0.0 && fit.indices[i * k + s] as usize == budget - 1);
            (used, on_static)
        })
        .collect();
    let report = report(input, opts, budget, k, &sq_err, &max_err, &counts, nf, t0);
    Ok(Skinning { indices: fit.indices, weights: fit.weights, influences: k, report, bones: Some((fit.transforms, fit.heads)) })
}

/// The report from each vertex's squared and largest error per frame (N x F) and its influence counts.
#[allow(clippy::too_many_arguments)]
fn report(input: &SkinningInput, opts: &SkinningOptions, bones: usize, k: usize, sq_err: &[f64], max_err: &[f64],
          counts: &[(usize, bool)], nf: usize, t0: std::time::Instant) -> SkinningReport {
    let n = input.vertices;
    let diagonal = diagonal(input);
    let mut rms = vec![0.0; nf];
    let mut max = vec![0.0f64; nf];
    for i in 0..n {
        for f in 0..nf {
            rms[f] += sq_err[i * nf + f];
            max[f] = max[f].max(max_err[i * nf + f]);
        }
    }
    let rms_all = (rms.iter().sum::<f64>() / (n * nf) as f64).sqrt() / diagonal;
    for f in 0..nf {
        rms[f] = (rms[f] / n as f64).sqrt() / diagonal;
        max[f] /= diagonal;
    }
    SkinningReport {
        frames: nf,
        vertices: n,
        bones,
        max_influences: k,
        mean_influences: counts.iter().map(|x| x.0 as f64).sum::<f64>() / n as f64,
        static_vertices: counts.iter().filter(|x| x.1).count(),
        regularization: opts.regularization,
        diagonal,
        max_all: max.iter().copied().fold(0.0, f64::max),
        rms,
        max,
        rms_all,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

/// Checks shapes, values and options; returns the number of frames.
fn check(input: &SkinningInput, opts: &SkinningOptions) -> Result<usize> {
    let (n, c) = (input.vertices, input.cage_vertices);
    if n == 0 || c == 0 || input.weights.len() != n * c {
        return Err(Error::Mismatch(Mismatch::Weights { values: input.weights.len(), vertices: n, cage_vertices: c }));
    }
    if input.rest_cage.len() != c * 3 {
        return Err(Error::Mismatch(Mismatch::SkinningRestCage { values: input.rest_cage.len(), cage_vertices: c }));
    }
    if input.cage_frames.is_empty() || input.cage_frames.len() % (c * 3) != 0 {
        return Err(Error::Mismatch(Mismatch::CageFrames { values: input.cage_frames.len(), cage_vertices: c }));
    }
    let nf = input.cage_frames.len() / (c * 3);
    if let Some(tg) = input.targets {
        if tg.len() != nf * n * 3 {
            return Err(Error::Mismatch(Mismatch::Targets { values: tg.len(), frames: nf, vertices: n }));
        }
    }
    if let Some(p) = input.rest_points {
        if p.len() != n * 3 {
            return Err(Error::Mismatch(Mismatch::RestPoints { values: p.len(), vertices: n }));
        }
    }
    for (what, values) in [("weight", input.weights), ("cage frame coordinate", input.cage_frames), ("rest cage coordinate", input.rest_cage)]
    {
        if let Some(i) = values.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFinite { what, index: i });
        }
    }
    if opts.max_bones == Some(0) {
        return Err(Error::OutOfRange(Limit::NoBones));
    }
    if opts.max_influences == 0 {
        return Err(Error::OutOfRange(Limit::NoInfluences));
    }
    if !(opts.regularization.is_finite() && opts.regularization > 0.0) {
        return Err(Error::OutOfRange(Limit::Regularization { value: opts.regularization, default: DEFAULT_REGULARIZATION }));
    }
    Ok(nf)
}

/// Bounding-box diagonal of the rest points (given, or W times the rest cage over rows that sum to 1).
fn diagonal(input: &SkinningInput) -> f64 {
    let (n, c) = (input.vertices, input.cage_vertices);
    let points: Vec<[f64; 3]> = match input.rest_points {
        Some(p) => p.chunks(3).map(|x| [x[0], x[1], x[2]]).collect(),
        // A row left fixed (zero) says nothing about where its point is.
        None => input
            .weights
            .chunks(c)
            .filter(|w| (w.iter().sum::<f64>() - 1.0).abs() <= 1e-3)
            .map(|w| std::array::from_fn(|d| (0..c).map(|j| w[j] * input.rest_cage[j * 3 + d]).sum()))
            .collect(),
    };
    let points = if points.is_empty() { input.rest_cage.chunks(3).map(|x| [x[0], x[1], x[2]]).collect() } else { points };
    debug_assert!(input.rest_points.is_none() || points.len() == n);
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in &points {
        for d in 0..3 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    (0..3).map(|d| (hi[d] - lo[d]).powi(2)).sum::<f64>().sqrt().max(f64::MIN_POSITIVE)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Trilinear weights of points in the unit cube on its 8 corners (non-negative, linearly precise).
    fn cube() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let corners: Vec<f64> = (0..8).flat_map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, (i >> 2) as f64]).collect();
        let mut w = Vec::new();
        let mut p = Vec::new();
        for a in 0..4 {
            for bb in 0..4 {
                for cc in 0..4 {
                    let x = [0.1 + 0.25 * a as f64, 0.15 + 0.25 * bb as f64, 0.05 + 0.3 * cc as f64];
                    p.extend_from_slice(&x);
                    for i in 0..8 {
                        let s = |bit: usize, v: f64| if (i >> bit) & 1 == 1 { v } else { 1.0 - v };
                        w.push(s(0, x[0]) * s(1, x[1]) * s(2, x[2]));
                    }
                }
            }
        }
        (w, corners, p)
    }

    fn stretch_frames(corners: &[f64]) -> Vec<f64> {
        let mut frames = corners.to_vec();
        for s in [1.3, 0.7, 1.1] {
            frames.extend(corners.chunks(3).flat_map(|v| [v[0] * s, v[1] + 0.2 * v[0] * v[2], v[2] / s]));
        }
        frames
    }

    #[test]
    fn unlimited_influences_reproduce_nonnegative_weights() {
        let (w, corners, p) = cube();
        let frames = stretch_frames(&corners);
        let input = SkinningInput { weights: &w, vertices: 64, cage_vertices: 8, cage_frames: &frames, rest_cage: &corners, rest_points: Some(&p), targets: None };
        let fit = fit_skinning(&input, &SkinningOptions { max_influences: 8, ..Default::default() }, &Progress::none()).unwrap();
        assert!(fit.report.max_all < 1e-6, "{:?}", fit.report);
        for row in fit.weights.chunks(8) {
            assert!(row.iter().all(|&x| x >= 0.0) && (row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn four_influences_fit_better_than_truncation() {
        let (w, corners, p) = cube();
        let frames = stretch_frames(&corners);
        let input = SkinningInput { weights: &w, vertices: 64, cage_vertices: 8, cage_frames: &frames, rest_cage: &corners, rest_points: Some(&p), targets: None };
        let fit = fit_skinning(&input, &SkinningOptions { max_influences: 2, ..Default::default() }, &Progress::none()).unwrap();
        // Truncation to the two largest weights, renormalised, measured the same way.
        let nf = frames.len() / 24;
        let mut sq = 0.0;
        for i in 0..64 {
            let row = &w[i * 8..(i + 1) * 8];
            let mut order: Vec<usize> = (0..8).collect();
            order.sort_by(|&a, &b| row[b].total_cmp(&row[a]));
            let total = row[order[0]] + row[order[1]];
            for f in 0..nf {
                for d in 0..3 {
                    let t = |j: usize| frames[(f * 8 + j) * 3 + d] - corners[j * 3 + d];
                    let exact: f64 = (0..8).map(|j| row[j] * t(j)).sum();
                    let trunc: f64 = order[..2].iter().map(|&j| row[j] / total * t(j)).sum();
                    sq += (exact - trunc).powi(2);
                }
            }
        }
        let trunc_rms = (sq / (64 * nf) as f64).sqrt() / fit.report.diagonal;
        assert!(fit.report.rms_all < 0.8 * trunc_rms, "fit {} against truncation {trunc_rms}", fit.report.rms_all);
        assert!(fit.indices.chunks(2).zip(fit.weights.chunks(2)).all(|(i, s)| i.iter().all(|&j| (0..8).contains(&j)) && s[0] >= s[1]));
    }

    #[test]
    fn static_bone_holds_still_vertices() {
        let (mut w, corners, p) = cube();
        let frames = stretch_frames(&corners);
        // A mask: the first 32 rows halved, the rest zero (vertices that must not move).
        for (i, x) in w.iter_mut().enumerate() {
            *x *= if i / 8 < 32 { 0.5 } else { 0.0 };
        }
        let input = SkinningInput { weights: &w, vertices: 64, cage_vertices: 8, cage_frames: &frames, rest_cage: &corners, rest_points: Some(&p), targets: None };
        let opts = SkinningOptions { max_influences: 9, static_bone: true, ..Default::default() };
        let fit = fit_skinning(&input, &opts, &Progress::none()).unwrap();
        assert!(fit.report.max_all < 1e-6, "{:?}", fit.report);
        assert_eq!(fit.report.static_vertices, 64);
        for i in 32..64 {
            assert_eq!((fit.indices[i * 9], fit.weights[i * 9]), (8, 1.0), "vertex {i} should rest on the static bone");
        }
    }

    #[test]
    fn bad_input_is_named() {
        let input = SkinningInput { weights: &[1.0], vertices: 1, cage_vertices: 1, cage_frames: &[0.0; 4], rest_cage: &[0.0; 3], rest_points: None, targets: None };
        let e = fit_skinning(&input, &SkinningOptions::default(), &Progress::none()).err().unwrap();
        assert!(e.to_string().contains("cage frames must be (frames, 1, 3)"), "{e}");
        let input = SkinningInput { cage_frames: &[0.0; 3], ..input };
        let e = fit_skinning(&input, &SkinningOptions { max_influences: 0, ..Default::default() }, &Progress::none()).err().unwrap();
        assert!(e.to_string().contains("max_influences"), "{e}");
    }
}
