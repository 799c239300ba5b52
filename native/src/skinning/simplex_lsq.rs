//! Least squares on the probability simplex: the convex quadratic program
//!
//! ```text
//! min_s  ½ sᵀ Q s − qᵀ s     subject to   s ≥ 0,   Σ s = 1,   s_j = 0 for j outside `allowed`,
//! ```
//!
//! with Q symmetric positive definite (B x B, row-major). A primal active-set method (Lawson and Hanson's
//! NNLS with the sum constraint kept in every subproblem): the passive set P grows by the index whose
//! gradient most violates the KKT conditions, each subproblem min ½ zᵀ Q_PP z − q_Pᵀ z, 1ᵀ z = 1 is solved
//! exactly (z = Q_PP⁻¹ (q_P − ν 1), ν from the constraint), and a step that would make a weight negative is
//! cut at the boundary, dropping that index. The solution is exact up to round-off, and sparse: at most
//! rank(Q − λI) + 1 weights are non-zero when Q is a rank-deficient Gram matrix plus a small λI.
//!
//! Shapes: Q is B x B, q has B entries, `allowed` lists distinct indices below B. The result lists the
//! non-zero weights as (index, weight), largest first; they are non-negative and sum to 1.

use faer::linalg::solvers::Solve;
use faer::Mat;

/// Relative size below which a weight counts as zero (the step that zeroes it leaves round-off).
const ZERO_WEIGHT: f64 = 1e-13;
/// KKT tolerance on the gradient, relative to Q's largest diagonal entry.
const KKT_TOLERANCE: f64 = 1e-12;

/// Solves the program above; see the module documentation.
///
/// ```
/// use stokes_cage::simplex_lsq;
/// // Q = I, q = (0.9, 0.4, −1): the projection of q onto the simplex is (0.75, 0.25, 0).
/// let q_mat = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
/// let s = simplex_lsq(&q_mat, 3, &[0.9, 0.4, -1.0], &[0, 1, 2]);
/// assert_eq!(s.len(), 2);
/// assert!((s[0].1 - 0.75).abs() < 1e-12 && (s[1].1 - 0.25).abs() < 1e-12);
/// ```
pub fn simplex_lsq(q_mat: &[f64], b: usize, q: &[f64], allowed: &[usize]) -> Vec<(usize, f64)> {
    debug_assert_eq!(q_mat.len(), b * b);
    // Start at the best single vertex of the simplex: objective ½ Q_jj − q_j.
    let Some(&first) = allowed
        .iter()
        .min_by(|&&i, &&j| (0.5 * q_mat[i * b + i] - q[i]).total_cmp(&(0.5 * q_mat[j * b + j] - q[j])))
    else {
        return Vec::new();
    };
    simplex_lsq_from(q_mat, b, q, allowed, &[(first, 1.0)])
}

/// The same program, warm-started from a feasible point `start` (non-negative weights summing to 1 on
/// indices in `allowed`): a nearby solution, such as the previous one with an index removed, is reached in
/// one or two subproblem solves instead of a whole sweep.
pub fn simplex_lsq_from(q_mat: &[f64], b: usize, q: &[f64], allowed: &[usize], start: &[(usize, f64)]) -> Vec<(usize, f64)> {
    let qq = |i: usize, j: usize| q_mat[i * b + j];
    let scale = allowed.iter().map(|&i| qq(i, i)).fold(f64::MIN_POSITIVE, f64::max);
    let (mut passive, mut s): (Vec<usize>, Vec<f64>) = start.iter().copied().unzip();
    if passive.is_empty() {
        return Vec::new();
    }
    // Solve on the starting support first; it is often the answer already.
    descend(&qq, q, &mut passive, &mut s, usize::MAX);
    // Each index enters at most a few times in practice; the cap only guards against cycling on round-off.
    for _ in 0..4 * allowed.len() + 8 {
        // Gradient Q s − q at the allowed indices outside P, against the common value on P.
        let grad = |i: usize| passive.iter().zip(&s).map(|(&p, &w)| qq(i, p) * w).sum::<f64>() - q[i];
        let level = passive.iter().map(|&p| grad(p)).sum::<f64>() / passive.len() as f64;
        let entering = allowed
            .iter()
            .filter(|i| !passive.contains(i))
            .map(|&i| (i, grad(i) - level))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((j, violation)) = entering else { break };
        if violation >= -KKT_TOLERANCE * scale {
            break;
        }
        passive.push(j);
        s.push(0.0);
        if !descend(&qq, q, &mut passive, &mut s, j) {
            break; // the entering index left at once: no progress possible beyond round-off
        }
    }
    let mut out: Vec<(usize, f64)> = passive.into_iter().zip(s).filter(|&(_, w)| w > 0.0).collect();
    let total: f64 = out.iter().map(|x| x.1).sum();
    for x in &mut out {
        x.1 /= total;
    }
    out.sort_by(|a, b| b.1.total_cmp(&a.1));
    out
}

/// Inner loop: moves s towards the subproblem's solution on P, cutting steps at the boundary and dropping
/// the indices that reach zero. False if `entering` was dropped without moving (no descent possible).
fn descend(qq: &impl Fn(usize, usize) -> f64, q: &[f64], passive: &mut Vec<usize>, s: &mut Vec<f64>, entering: usize) -> bool {
    loop {
        let z = subproblem(qq, q, passive);
        if z.iter().all(|&x| x > ZERO_WEIGHT) {
            s.copy_from_slice(&z);
            return true;
        }
        // Largest step along z − s that keeps every weight non-negative.
        let mut alpha = 1.0f64;
        for (&zk, &sk) in z.iter().zip(s.iter()) {
            if zk <= ZERO_WEIGHT && sk - zk > 0.0 {
                alpha = alpha.min(sk / (sk - zk));
            }
        }
        for (sk, &zk) in s.iter_mut().zip(&z) {
            *sk += alpha * (zk - *sk);
        }
        let before = passive.len();
        let mut k = 0;
        while k < passive.len() {
            if s[k] <= ZERO_WEIGHT {
                if passive[k] == entering && alpha <= ZERO_WEIGHT {
                    passive.remove(k);
                    s.remove(k);
                    return false;
                }
                passive.remove(k);
                s.remove(k);
            } else {
                k += 1;
            }
        }
        if passive.len() == before || passive.is_empty() {
            // Round-off kept every index: take the feasible point reached and stop the inner loop.
            return !passive.is_empty();
        }
    }
}

/// The equality-constrained subproblem on P: z = Q_PP⁻¹ (q_P − ν 1) with 1ᵀ z = 1.
fn subproblem(qq: &impl Fn(usize, usize) -> f64, q: &[f64], passive: &[usize]) -> Vec<f64> {
    let m = passive.len();
    if m == 1 {
        return vec![1.0];
    }
    let a = Mat::<f64>::from_fn(m, m, |i, j| qq(passive[i], passive[j]));
    let rhs = Mat::<f64>::from_fn(m, 2, |i, c| if c == 0 { q[passive[i]] } else { 1.0 });
    let x = match a.llt(faer::Side::Lower) {
        Ok(chol) => chol.solve(&rhs),
        // Q_PP singular to working precision (no regularization): a pivoted LU still gives a solution.
        Err(_) => a.full_piv_lu().solve(&rhs),
    };
    let (sum_x, sum_y): (f64, f64) = (0..m).fold((0.0, 0.0), |(a, b), i| (a + x[(i, 0)], b + x[(i, 1)]));
    let nu = if sum_y.abs() > 0.0 { (sum_x - 1.0) / sum_y } else { 0.0 };
    (0..m).map(|i| x[(i, 0)] - nu * x[(i, 1)]).collect()
}

/// Swap candidates per kept bone in [`sparse_fit`]: the strongest bones the unlimited fit used and the
/// support left out.
const SWAP_CANDIDATES: usize = 6;

/// The simplex fit without a limit, then backward elimination down to `k` non-zeros; if the fit on the
/// `k` largest prior weights (the support truncation would keep) is better, that one, so the result is
/// never worse than truncating the dense weights; then `swap_rounds` rounds of best-improvement swaps.
pub(crate) fn sparse_fit(q_mat: &[f64], b: usize, q: &[f64], prior: &[f64], k: usize, swap_rounds: usize) -> Vec<(usize, f64)> {
    let all: Vec<usize> = (0..b).collect();
    let unlimited = simplex_lsq(q_mat, b, q, &all);
    if unlimited.len() <= k {
        return unlimited;
    }
    let mut sol = unlimited.clone();
    let mut largest = all.clone();
    largest.sort_by(|&i, &j| prior[j].total_cmp(&prior[i]));
    largest.truncate(k);
    let truncated = simplex_lsq(q_mat, b, q, &largest);
    while sol.len() > k {
        // The solution is sorted largest first: drop the smallest and fit again on the rest, starting
        // from what is left of the previous solution (renormalised, so still feasible).
        sol.pop();
        let total: f64 = sol.iter().map(|x| x.1).sum();
        sol.iter_mut().for_each(|x| x.1 /= total);
        let keep: Vec<usize> = sol.iter().map(|x| x.0).collect();
        sol = simplex_lsq_from(q_mat, b, q, &keep, &sol);
    }
    let value = |s: &[(usize, f64)]| {
        let quad: f64 = s.iter().map(|&(i, x)| s.iter().map(|&(j, y)| x * q_mat[i * b + j] * y).sum::<f64>()).sum();
        0.5 * quad - s.iter().map(|&(i, x)| q[i] * x).sum::<f64>()
    };
    let mut sol = if value(&truncated) < value(&sol) { truncated } else { sol };
    // Swaps: elimination is greedy, so try trading each kept bone for one the unlimited fit used.
    let mut best = value(&sol);
    for _ in 0..swap_rounds {
        let kept: Vec<usize> = sol.iter().map(|x| x.0).collect();
        let mut improved = None;
        for &out in &kept {
            // The unlimited fit is sorted largest first: its strongest bones left out are the likely trades.
            for &(inn, _) in unlimited.iter().filter(|x| !kept.contains(&x.0)).take(SWAP_CANDIDATES) {
                let support: Vec<usize> = kept.iter().map(|&j| if j == out { inn } else { j }).collect();
                // Warm start: the current weights with the outgoing bone's share handed to the incoming one.
                let start: Vec<(usize, f64)> = sol.iter().map(|&(j, x)| (if j == out { inn } else { j }, x)).collect();
                let trial = simplex_lsq_from(q_mat, b, q, &support, &start);
                let v = value(&trial);
                if v < best - 1e-12 * best.abs().max(f64::MIN_POSITIVE) {
                    best = v;
                    improved = Some(trial);
                }
            }
        }
        match improved {
            Some(s) => sol = s,
            None => break,
        }
    }
    sol
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force over every support: the best feasible point of each subproblem, checked by KKT.
    fn brute_force(q_mat: &[f64], b: usize, q: &[f64]) -> f64 {
        let obj = |s: &[f64]| {
            let mut v = 0.0;
            for i in 0..b {
                for j in 0..b {
                    v += 0.5 * s[i] * q_mat[i * b + j] * s[j];
                }
                v -= q[i] * s[i];
            }
            v
        };
        let mut best = f64::INFINITY;
        for mask in 1u32..(1 << b) {
            let passive: Vec<usize> = (0..b).filter(|i| mask & (1 << i) != 0).collect();
            let z = subproblem(&|i, j| q_mat[i * b + j], q, &passive);
            if z.iter().all(|&x| x >= 0.0) {
                let mut s = vec![0.0; b];
                for (&p, &w) in passive.iter().zip(&z) {
                    s[p] = w;
                }
                best = best.min(obj(&s));
            }
        }
        best
    }

    #[test]
    fn matches_brute_force_on_random_programs() {
        let mut seed = 7u64;
        let mut rand = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _case in 0..200 {
            let b = 6;
            // Q = AᵀA + 1e-3 I with A 4 x 6: rank-deficient Gram plus a small ridge, as in the skinning fit.
            let a: Vec<f64> = (0..24).map(|_| rand()).collect();
            let mut q_mat = vec![0.0; 36];
            for i in 0..b {
                for j in 0..b {
                    q_mat[i * b + j] = (0..4).map(|r| a[r * b + i] * a[r * b + j]).sum::<f64>() + if i == j { 1e-3 } else { 0.0 };
                }
            }
            let q: Vec<f64> = (0..b).map(|_| rand()).collect();
            let all: Vec<usize> = (0..b).collect();
            let s = simplex_lsq(&q_mat, b, &q, &all);
            assert!(s.iter().all(|x| x.1 > 0.0));
            assert!((s.iter().map(|x| x.1).sum::<f64>() - 1.0).abs() < 1e-12);
            let mut dense = vec![0.0; b];
            for &(i, w) in &s {
                dense[i] = w;
            }
            let mut value = 0.0;
            for i in 0..b {
                for j in 0..b {
                    value += 0.5 * dense[i] * q_mat[i * b + j] * dense[j];
                }
                value -= q[i] * dense[i];
            }
            let best = brute_force(&q_mat, b, &q);
            assert!(value <= best + 1e-10 * (1.0 + best.abs()), "active set {value} against brute force {best}");
        }
    }

    #[test]
    fn respects_the_allowed_set() {
        let q_mat = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let s = simplex_lsq(&q_mat, 3, &[0.9, 0.4, -1.0], &[1, 2]);
        // On the edge between vertices 1 and 2: the projection of (0.4, −1) onto it is (1, 0).
        assert_eq!(s, vec![(1, 1.0)]);
    }
}
