//! A rig within a bone budget: at most B bones, each a rotation and a translation per frame, and at most k
//! non-negative skin weights per vertex summing to 1, fitted to the cage deformer's frames: smooth skinning
//! decomposition with rigid bones (Le and Deng 2012, "Smooth Skinning Decomposition with Rigid Bones"; EA's
//! Dem Bones implements the same).
//!
//! ```text
//! min  Σ_f Σ_i |Σ_j s_ij (R_fj p_i + T_fj) − v_fi|²    over rigid (R_fj, T_fj) and s_i ≥ 0, Σ s_i = 1, |supp s_i| ≤ k
//! ```
//!
//! with p_i the rest points and v_fi their deformed positions. Bones start as clusters: k-means of the vertex
//! trajectories (v_fi over all f) seeded at farthest points, each cluster moved by its least-squares rigid
//! motion. Then the two blocks alternate, each solved exactly with the other fixed:
//! - **weights**, vertex by vertex: the simplex least squares of [`super::simplex_lsq`] on the vertex's own
//!   Gram matrix over the `CANDIDATES` bones that fit it best alone, pruned to k ([`super::fit_skinning`]'s
//!   backward elimination), with a tiny ridge towards the current weights;
//! - **transforms**, bone by bone and frame by frame with the other bones fixed: the weighted Procrustes
//!   problem min Σ_i |s_ij (R p_i + T) − r_fi|², r_fi the target less the other bones' share, in closed
//!   form (Kabsch: T = q* − R p*, R from the SVD of Σ_i s_ij (p_i − p*) (r_fi − s_ij q*)ᵀ).
//!
//! An optional static bone (index B − 1, identity in every frame) counts against the budget.
//!
//! Shapes: rest points N x 3, targets F x N x 3 (row-major). Output: indices and weights N x k as in
//! [`super::fit_skinning`], transforms F x B x 12 (R row-major, then T), bone heads B x 3 (where each bone's
//! weight sits at rest: the weighted mean of its vertices).

use super::simplex_lsq::sparse_fit;
use crate::error::Limit;
use crate::{Error, Result};
use crate::progress::Progress;
use faer::Mat;
use rayon::prelude::*;

/// Bones tried per vertex in the weight step: those with the smallest single-bone error. Le and Deng
/// restrict each vertex the same way; beyond 12 the armadillo's fit at B = 32 and 110 did not improve.
const CANDIDATES: usize = 12;
/// Lloyd iterations of the trajectory k-means that seeds the bones.
const KMEANS_ITERATIONS: usize = 12;
/// Rounds of (weights, transforms). The armadillo's error stops falling by 1% a round after about 20.
const ROUNDS: usize = 30;
/// Ridge of the weight step, relative to the Gram matrix's mean diagonal: keeps it positive definite
/// where two bones move alike, far too small to change a fit.
const RIDGE: f64 = 1e-9;

/// A fitted rig: skin weights and per-frame rigid bone transforms.
pub struct RigidFit {
    pub indices: Vec<i32>,
    pub weights: Vec<f64>,
    /// F x B x 12: R (row-major) then T, mapping rest positions to frame f.
    pub transforms: Vec<f64>,
    /// B x 3.
    pub heads: Vec<f64>,
    /// F x N x 3: the skinned positions.
    pub skinned: Vec<f64>,
}

/// Fits `bones` rigid bones (the last one static when `static_bone`) with `k` influences; see the module
/// documentation.
pub fn fit_rigid_bones(
    rest: &[f64],
    targets: &[f64],
    frames: usize,
    bones: usize,
    static_bone: bool,
    k: usize,
    progress: &Progress,
) -> Result<RigidFit> {
    let n = rest.len() / 3;
    let moving = bones - static_bone as usize;
    if moving == 0 || moving > n {
        return Err(Error::OutOfRange(Limit::BoneBudget {
            bones,
            moving,
            vertices: n,
            min: 1 + static_bone as usize,
            max: n + static_bone as usize,
        }));
    }
    let p: Vec<[f64; 3]> = rest.chunks(3).map(|x| [x[0], x[1], x[2]]).collect();
    let cluster = trajectory_kmeans(targets, frames, n, moving);
    // One-hot weights on the clusters, identity transforms: the first transform step is then each
    // cluster's own rigid fit.
    let mut idx = vec![0i32; n * k];
    let mut wts = vec![0.0; n * k];
    for i in 0..n {
        idx[i * k..(i + 1) * k].fill(cluster[i] as i32);
        wts[i * k] = 1.0;
    }
    let mut tr = vec![0.0; frames * bones * 12];
    for f in 0..frames {
        for j in 0..bones {
            tr[(f * bones + j) * 12..(f * bones + j) * 12 + 12].copy_from_slice(&IDENTITY);
        }
    }
    let mut skinned = skin(&p, &idx, &wts, k, &tr, frames, bones);
    fit_transforms(&p, targets, &idx, &wts, k, &mut tr, &mut skinned, bones, moving);
    let mut best = (error2(&skinned, targets), idx.clone(), wts.clone(), tr.clone());
    for round in 0..ROUNDS {
        progress.report(round as f64 / ROUNDS as f64)?;
        fit_weights(&p, targets, &mut idx, &mut wts, k, &tr, frames, bones, static_bone);
        skinned = skin(&p, &idx, &wts, k, &tr, frames, bones);
        fit_transforms(&p, targets, &idx, &wts, k, &mut tr, &mut skinned, bones, moving);
        // Each step is exact on its block (the weight step keeps the current support among its candidates),
        // so the error does not rise; stop once a round gains less than 0.01%.
        let (e, before) = (error2(&skinned, targets), best.0);
        if e < before {
            best = (e, idx.clone(), wts.clone(), tr.clone());
        }
        if round >= 5 && e > before * (1.0 - 1e-4) {
            break;
        }
    }
    let (_, idx, wts, tr) = best;
    let skinned = skin(&p, &idx, &wts, k, &tr, frames, bones);
    let mut heads = vec![0.0; bones * 3];
    let mut mass = vec![0.0; bones];
    for i in 0..n {
        for s in 0..k {
            let (j, w) = (idx[i * k + s] as usize, wts[i * k + s]);
            mass[j] += w;
            (0..3).for_each(|d| heads[j * 3 + d] += w * p[i][d]);
        }
    }
    let centre: [f64; 3] = std::array::from_fn(|d| p.iter().map(|x| x[d]).sum::<f64>() / n as f64);
    for j in 0..bones {
        for d in 0..3 {
            heads[j * 3 + d] = if mass[j] > 0.0 && !(static_bone && j == moving) { heads[j * 3 + d] / mass[j] } else { centre[d] };
        }
    }
    Ok(RigidFit { indices: idx, weights: wts, transforms: tr, heads, skinned })
}

const IDENTITY: [f64; 12] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];

fn apply(t: &[f64], p: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| t[r * 3] * p[0] + t[r * 3 + 1] * p[1] + t[r * 3 + 2] * p[2] + t[9 + r])
}

/// Σ_j s_ij (R_fj p_i + T_fj) for every frame and vertex (F x N x 3).
fn skin(p: &[[f64; 3]], idx: &[i32], wts: &[f64], k: usize, tr: &[f64], frames: usize, bones: usize) -> Vec<f64> {
    let n = p.len();
    let mut out = vec![0.0; frames * n * 3];
    out.par_chunks_mut(n * 3).enumerate().for_each(|(f, frame)| {
        for i in 0..n {
            let mut acc = [0.0; 3];
            for s in 0..k {
                let w = wts[i * k + s];
                if w != 0.0 {
                    let j = idx[i * k + s] as usize;
                    let q = apply(&tr[(f * bones + j) * 12..(f * bones + j) * 12 + 12], &p[i]);
                    (0..3).for_each(|d| acc[d] += w * q[d]);
                }
            }
            frame[i * 3..i * 3 + 3].copy_from_slice(&acc);
        }
    });
    out
}

fn error2(skinned: &[f64], targets: &[f64]) -> f64 {
    skinned.par_iter().zip(targets.par_iter()).map(|(a, b)| (a - b) * (a - b)).sum()
}

/// k-means of the trajectories (each vertex's 3F coordinates over the frames), seeded at farthest points
/// from a vertex farthest from the mean, so the seeds do not depend on a random generator; returns each
/// vertex's cluster.
fn trajectory_kmeans(targets: &[f64], frames: usize, n: usize, clusters: usize) -> Vec<usize> {
    let dim = frames * 3;
    let x = |i: usize, e: usize| targets[(e / 3) * n * 3 + i * 3 + e % 3];
    let dist2 = |i: usize, c: &[f64]| (0..dim).map(|e| (x(i, e) - c[e]).powi(2)).sum::<f64>();
    let mean: Vec<f64> = (0..dim).map(|e| (0..n).map(|i| x(i, e)).sum::<f64>() / n as f64).collect();
    let first = (0..n).max_by(|&a, &b| dist2(a, &mean).total_cmp(&dist2(b, &mean))).unwrap_or(0);
    let mut centres: Vec<Vec<f64>> = vec![(0..dim).map(|e| x(first, e)).collect()];
    let mut nearest: Vec<f64> = (0..n).into_par_iter().map(|i| dist2(i, &centres[0])).collect();
    while centres.len() < clusters {
        let far = (0..n).max_by(|&a, &b| nearest[a].total_cmp(&nearest[b])).unwrap_or(0);
        let c: Vec<f64> = (0..dim).map(|e| x(far, e)).collect();
        nearest.par_iter_mut().enumerate().for_each(|(i, d)| *d = d.min(dist2(i, &c)));
        centres.push(c);
    }
    let mut label = vec![0usize; n];
    for _ in 0..KMEANS_ITERATIONS {
        label.par_iter_mut().enumerate().for_each(|(i, l)| {
            *l = (0..clusters).min_by(|&a, &b| dist2(i, &centres[a]).total_cmp(&dist2(i, &centres[b]))).unwrap_or(0);
        });
        let mut sums = vec![vec![0.0; dim]; clusters];
        let mut counts = vec![0usize; clusters];
        for i in 0..n {
            counts[label[i]] += 1;
            (0..dim).for_each(|e| sums[label[i]][e] += x(i, e));
        }
        for c in 0..clusters {
            if counts[c] > 0 {
                centres[c] = sums[c].iter().map(|s| s / counts[c] as f64).collect();
            }
        }
    }
    // An empty cluster takes the vertex worst served by its own, so every bone has vertices to follow.
    let mut counts = vec![0usize; clusters];
    label.iter().for_each(|&l| counts[l] += 1);
    for c in 0..clusters {
        if counts[c] == 0 {
            let worst = (0..n)
                .filter(|&i| counts[label[i]] > 1)
                .max_by(|&a, &b| dist2(a, &centres[label[a]]).total_cmp(&dist2(b, &centres[label[b]])));
            if let Some(i) = worst {
                counts[label[i]] -= 1;
                label[i] = c;
                counts[c] = 1;
            }
        }
    }
    label
}

/// The weight step: every vertex's simplex fit over its candidate bones, with the transforms fixed.
#[allow(clippy::too_many_arguments)]
fn fit_weights(
    p: &[[f64; 3]],
    targets: &[f64],
    idx: &mut [i32],
    wts: &mut [f64],
    k: usize,
    tr: &[f64],
    frames: usize,
    bones: usize,
    static_bone: bool,
) {
    let n = p.len();
    let m = CANDIDATES.min(bones);
    let dim = frames * 3;
    // Per work item: the vertex's targets, every bone's single-bone error, the candidates' columns.
    let scratch = || (vec![0.0; dim], Vec::with_capacity(bones), Vec::new(), Vec::new());
    idx.par_chunks_mut(k).zip(wts.par_chunks_mut(k)).enumerate().for_each_init(scratch, |(y, fits, cand, cols), (i, (row, wrow))| {
        for f in 0..frames {
            y[f * 3..f * 3 + 3].copy_from_slice(&targets[(f * n + i) * 3..(f * n + i) * 3 + 3]);
        }
        // Where bone j alone would put the vertex in frame f.
        let at = |j: usize, f: usize| apply(&tr[(f * bones + j) * 12..(f * bones + j) * 12 + 12], &p[i]);
        fits.clear();
        fits.extend((0..bones).map(|j| {
            let e: f64 = (0..frames).map(|f| at(j, f).iter().zip(&y[f * 3..f * 3 + 3]).map(|(u, v)| (u - v) * (u - v)).sum::<f64>()).sum();
            (e, j)
        }));
        fits.select_nth_unstable_by(m - 1, |x, y| x.0.total_cmp(&y.0));
        cand.clear();
        cand.extend(fits[..m].iter().map(|x| x.1));
        // The bones the vertex uses now stay candidates, so a round never loses its fit.
        for s in 0..k {
            let j = row[s] as usize;
            if wrow[s] > 0.0 && !cand.contains(&j) {
                cand.push(j);
            }
        }
        if static_bone && !cand.contains(&(bones - 1)) {
            cand.push(bones - 1);
        }
        let mc = cand.len();
        cols.clear();
        for &j in cand.iter() {
            for f in 0..frames {
                cols.extend_from_slice(&at(j, f));
            }
        }
        let col = |u: usize| &cols[u * dim..(u + 1) * dim];
        let mut g = vec![0.0; mc * mc];
        let mut q = vec![0.0; mc];
        for u in 0..mc {
            for v in u..mc {
                let d: f64 = col(u).iter().zip(col(v)).map(|(x, y)| x * y).sum();
                g[u * mc + v] = d;
                g[v * mc + u] = d;
            }
            q[u] = col(u).iter().zip(y.iter()).map(|(x, y)| x * y).sum();
        }
        let ridge = RIDGE * (0..mc).map(|u| g[u * mc + u]).sum::<f64>() / mc as f64 + f64::MIN_POSITIVE;
        let mut prior = vec![0.0; mc];
        for s in 0..k {
            if let Some(u) = cand.iter().position(|&j| j == row[s] as usize) {
                prior[u] += wrow[s];
            }
        }
        for u in 0..mc {
            g[u * mc + u] += ridge;
            q[u] += ridge * prior[u];
        }
        // No swaps: the next round's transforms move the supports anyway, and on the armadillo swaps cost
        // 40% of the fit's time for 0.5% of its RMS.
        let sol = sparse_fit(&g, mc, &q, &prior, k, 0);
        for s in 0..k {
            let (u, v) = sol.get(s).copied().unwrap_or((sol[0].0, 0.0));
            row[s] = cand[u] as i32;
            wrow[s] = v;
        }
    });
}

/// The transform step: each moving bone in turn, every frame in parallel, its least-squares rigid motion
/// with the other bones fixed; `skinned` is kept up to date.
#[allow(clippy::too_many_arguments)]
fn fit_transforms(
    p: &[[f64; 3]],
    targets: &[f64],
    idx: &[i32],
    wts: &[f64],
    k: usize,
    tr: &mut [f64],
    skinned: &mut [f64],
    bones: usize,
    moving: usize,
) {
    let n = p.len();
    // Per bone: the vertices it moves and their weights.
    let mut members: Vec<Vec<(usize, f64)>> = vec![Vec::new(); bones];
    for i in 0..n {
        for s in 0..k {
            if wts[i * k + s] > 0.0 {
                members[idx[i * k + s] as usize].push((i, wts[i * k + s]));
            }
        }
    }
    for (j, mem) in members.iter().enumerate().take(moving) {
        if mem.is_empty() {
            continue;
        }
        tr.par_chunks_mut(bones * 12).zip(skinned.par_chunks_mut(n * 3)).enumerate().for_each(|(f, (tf, sk))| {
            let old: [f64; 12] = tf[j * 12..j * 12 + 12].try_into().expect("12");
            // Σ s², Σ s² p, Σ s r and Σ s p rᵀ, with r the target less the other bones' share.
            let (mut w2, mut sp, mut sr, mut spr) = (0.0, [0.0; 3], [0.0; 3], [[0.0; 3]; 3]);
            for &(i, s) in mem {
                let a = apply(&old, &p[i]);
                let r: [f64; 3] = std::array::from_fn(|d| targets[(f * n + i) * 3 + d] - (sk[i * 3 + d] - s * a[d]));
                w2 += s * s;
                for d in 0..3 {
                    sp[d] += s * s * p[i][d];
                    sr[d] += s * r[d];
                    for e in 0..3 {
                        spr[d][e] += s * p[i][d] * r[e];
                    }
                }
            }
            let ps: [f64; 3] = std::array::from_fn(|d| sp[d] / w2);
            let qs: [f64; 3] = std::array::from_fn(|d| sr[d] / w2);
            let h = Mat::from_fn(3, 3, |d, e| spr[d][e] - w2 * ps[d] * qs[e]);
            let Ok(svd) = h.svd() else { return };
            let (u, v) = (svd.U(), svd.V());
            let det = {
                let m = |a: usize, b: usize| (0..3).map(|c| v[(a, c)] * u[(b, c)]).sum::<f64>();
                m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1)) - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0))
                    + m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0))
            };
            let sign = [1.0, 1.0, if det < 0.0 { -1.0 } else { 1.0 }];
            let mut new = [0.0; 12];
            for a in 0..3 {
                for b in 0..3 {
                    new[a * 3 + b] = (0..3).map(|c| v[(a, c)] * sign[c] * u[(b, c)]).sum();
                }
            }
            for a in 0..3 {
                new[9 + a] = qs[a] - (0..3).map(|b| new[a * 3 + b] * ps[b]).sum::<f64>();
            }
            for &(i, s) in mem {
                let (a0, a1) = (apply(&old, &p[i]), apply(&new, &p[i]));
                (0..3).for_each(|d| sk[i * 3 + d] += s * (a1[d] - a0[d]));
            }
            tf[j * 12..j * 12 + 12].copy_from_slice(&new);
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two rigid pieces (a rotating and a translating block of points) are found exactly by two bones.
    #[test]
    fn two_rigid_pieces_need_two_bones() {
        let mut rest = Vec::new();
        for i in 0..200 {
            let t = i as f64 / 199.0;
            rest.extend_from_slice(&[if i < 100 { -1.0 - t } else { 1.0 + t }, (7.0 * t).sin(), (3.0 * t).cos()]);
        }
        let n = rest.len() / 3;
        let frames = 4;
        let mut targets = Vec::new();
        for f in 0..frames {
            let ang = 0.3 * f as f64;
            for i in 0..n {
                let x = &rest[i * 3..i * 3 + 3];
                if i < 100 {
                    targets.extend_from_slice(&[x[0] * ang.cos() - x[1] * ang.sin(), x[0] * ang.sin() + x[1] * ang.cos(), x[2]]);
                } else {
                    targets.extend_from_slice(&[x[0] + 0.5 * f as f64, x[1], x[2] - 0.2 * f as f64]);
                }
            }
        }
        let fit = fit_rigid_bones(&rest, &targets, frames, 2, false, 2, &Progress::none()).unwrap();
        let worst = fit.skinned.iter().zip(&targets).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-9, "largest error {worst:.2e}");
        // Each transform is a rotation: RᵀR = I, det 1.
        for t in fit.transforms.chunks(12) {
            for a in 0..3 {
                for b in 0..3 {
                    let dot: f64 = (0..3).map(|c| t[c * 3 + a] * t[c * 3 + b]).sum();
                    assert!((dot - if a == b { 1.0 } else { 0.0 }).abs() < 1e-9);
                }
            }
        }
    }
}
