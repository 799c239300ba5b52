//! The hierarchy and the V-cycle against their definitions: Galerkin products, symmetry, and the
//! pipelined cycle bitwise equal to its stages run one by one.

use super::*;
use crate::voxel::Grid;

/// A lumpy ball on a 23³ grid: irregular planes, runs that start and end everywhere.
fn lumpy_domain() -> Domain {
    let grid = Grid { origin: [-1.1; 3], h: 0.1, dims: [23; 3] };
    let mask: Vec<bool> = (0..grid.len())
        .map(|b| {
            let [i, j, k] = grid.coords(b);
            let p = grid.position(i as i64, j as i64, k as i64);
            p.length_squared() + 0.3 * (4.0 * p.x).sin() * (3.0 * p.z).cos() < 0.8
        })
        .collect();
    Domain::new(grid, &mask)
}

fn random_rows(n: usize, seed: u64) -> Vec<Row> {
    let mut s = seed;
    let mut v = vec![[0.0; LANES]; n + 1];
    for row in v.iter_mut().take(n) {
        for x in row.iter_mut() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            *x = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        }
    }
    v
}

#[test]
fn the_plane_pipeline_gives_bitwise_the_v_cycle_of_its_stages_run_one_after_the_other() {
    let dom = lumpy_domain();
    let n = dom.n();
    let piped = Hierarchy::new(&dom);
    assert!(piped.levels.len() >= 3, "want a real hierarchy, got {:?}", piped.level_sizes());
    let mut whole = Hierarchy::new(&dom);
    // One "plane" per colour: every stage then runs over the whole level before the next starts.
    let Op::Seven { red, planes, .. } = &mut whole.levels[0].op else { unreachable!() };
    assert!(planes.len() > 10, "the domain should span many planes");
    *planes = vec![[0, *red as u32], [*red as u32, n as u32]];
    let r = random_rows(n, 3);
    let (mut a, mut b): (Vec<Row>, Vec<Row>) = (vec![[0.0; LANES]; n + 1], vec![[0.0; LANES]; n + 1]);
    let (mut wa, mut wb) = (piped.workspace(), whole.workspace());
    piped.vcycle_twice(&r, &mut a, &mut wa);
    whole.vcycle_twice(&r, &mut b, &mut wb);
    assert!(a.iter().zip(&b).all(|(x, y)| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits())));
    assert!(a[..n].iter().any(|row| row[0] != 0.0));
}

#[test]
fn conversions_folded_into_the_pipeline_give_bitwise_those_done_as_passes_of_their_own() {
    let dom = lumpy_domain();
    let n = dom.n();
    // A scale between the V-cycles that differs from node to node, as the preconditioner's does.
    let w: Vec<f64> = (0..n).map(|i| 0.6 + 0.4 * ((i * 7919) % 13) as f64 / 13.0).collect();
    let h = Hierarchy::new(&dom).with_scale_between(&w);
    let r = random_rows(n, 11);
    let mut ws = h.workspace();
    for times in [1, 2] {
        let (mut a, mut b) = (zeros32(n), zeros32(n));
        h.vcycles(times, &r, &mut a, &mut ws);
        h.vcycles_unfused(times, &r, &mut b, &mut ws);
        assert!(a.iter().zip(&b).all(|(x, y)| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits())), "{times} V-cycles");
        assert!(a[..n].iter().all(|row| row.iter().all(|v| v.is_finite())) && a[..n].iter().any(|row| row[0] != 0.0));
        // The double-precision destination holds the same values.
        let mut c: Vec<Row> = vec![[1.0; LANES]; n + 1];
        h.vcycles(times, &r, &mut c, &mut ws);
        assert!(a.iter().zip(&c).all(|(x, y)| x.iter().zip(y).all(|(p, q)| *p as f64 == *q)));
    }
}

/// Level l's operator as rows of (column, value), diagonal included.
fn sparse_rows(lev: &Level) -> Vec<Vec<(usize, f64)>> {
    (0..lev.n)
        .map(|i| match &lev.op {
            Op::Seven { nbr, diag, .. } => std::iter::once((i, diag[i] as f64))
                .chain(nbr[i].iter().filter(|&&j| (j as usize) < lev.n).map(|&j| (j as usize, -1.0)))
                .collect(),
            Op::Full { nbr, off, diag, .. } => std::iter::once((i, diag[i] as f64))
                .chain((0..27).filter(|&q| (nbr[i][q] as usize) < lev.n).map(|q| (nbr[i][q] as usize, off[i][q] as f64)))
                .collect(),
        })
        .collect()
}

#[test]
fn every_coarse_operator_is_the_galerkin_product_of_the_one_above() {
    // Against Pᵀ A P formed densely from the stored fine operator and the prolongation's parents.
    let dom = lumpy_domain();
    let h = Hierarchy::with_diagonal(&dom, &(0..dom.n()).map(|i| 6.0 + (i % 3) as f64 * 0.75).collect::<Vec<_>>());
    assert!(h.levels.len() >= 3);
    for l in 0..h.levels.len() - 1 {
        let (fine, coarse) = (&h.levels[l], &h.levels[l + 1]);
        let (n, nc) = (fine.n, coarse.n);
        let prolong: Vec<Vec<(usize, f64)>> = (0..n)
            .map(|i| fine.parents[i][..fine.counts[i] as usize].iter().map(|&c| (c as usize, 1.0 / fine.counts[i] as f64)).collect())
            .collect();
        let mut ap = vec![0.0; n * nc];
        for (i, row) in sparse_rows(fine).iter().enumerate() {
            for &(j, a) in row {
                for &(c, w) in &prolong[j] {
                    ap[i * nc + c] += a * w;
                }
            }
        }
        let mut want = vec![0.0; nc * nc];
        for i in 0..n {
            for &(c, w) in &prolong[i] {
                for d in 0..nc {
                    want[c * nc + d] += w * ap[i * nc + d];
                }
            }
        }
        let mut got = vec![0.0; nc * nc];
        for (c, row) in sparse_rows(coarse).iter().enumerate() {
            for &(d, a) in row {
                got[c * nc + d] += a;
            }
        }
        let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = want.iter().zip(&got).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        // Stored in f32: a relative rounding of 6e-8 per entry.
        assert!(worst <= 1e-6 * scale, "level {}: off by {worst} of {scale}", l + 1);
    }
}

#[test]
fn a_v_cycle_is_symmetric_and_positive() {
    // CG needs a fixed SPD preconditioner: the sweeps after the coarse correction must be the adjoint
    // of those before it. In single precision, symmetric to a few ulps of the products.
    let dom = lumpy_domain();
    let n = dom.n();
    let h = Hierarchy::new(&dom);
    let (x, y) = (random_rows(n, 5), random_rows(n, 6));
    let (mut vx, mut vy): (Vec<Row>, Vec<Row>) = (vec![[0.0; LANES]; n + 1], vec![[0.0; LANES]; n + 1]);
    let mut ws = h.workspace();
    h.vcycle(&x, &mut vx, &mut ws);
    h.vcycle(&y, &mut vy, &mut ws);
    let dot = |a: &[Row], b: &[Row]| -> Row { std::array::from_fn(|l| a.iter().zip(b).map(|(p, q)| p[l] * q[l]).sum()) };
    let (xvy, yvx, xvx) = (dot(&x, &vy), dot(&y, &vx), dot(&x, &vx));
    for l in 0..LANES {
        assert!((xvy[l] - yvx[l]).abs() <= 1e-5 * xvx[l], "lane {l}: {} vs {}", xvy[l], yvx[l]);
        assert!(xvx[l] > 0.0);
    }
}
