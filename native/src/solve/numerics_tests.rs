//! The discrete scheme against independent computations: exact polynomials, an analytic biharmonic
//! function (convergence order), the matrix itself (symmetry), and the three solvers against each other.

use glam::DVec3;
use crate::base::BoundaryKind;
use crate::boundary::{data_at_nodes, BoundaryData};
use crate::mesh::validate_cage;
use crate::solve::{direct::Direct, jacobi::jacobi, multigrid::Hierarchy, schur, schur_pcg, SchurWorkspace};
use crate::stencil::stokes::{apply_schur, coupled_rhs, coupled_triplets, schur_rhs, schur_rhs_of_data, LineScratch};
use crate::stencil::{dot, zeros, Domain, Row, LANES};
use crate::voxel::{inside_mask, Grid};

/// Domain from an implicit function (negative inside) on a grid over [-1.2, 1.2]^3 with spacing h.
fn implicit_domain(h: f64, f: impl Fn(DVec3) -> f64) -> Domain {
    let n = (2.4 / h).round() as usize + 1;
    let grid = Grid { origin: [-1.2; 3], h, dims: [n; 3] };
    let mask: Vec<bool> = (0..grid.len())
        .map(|b| {
            let [i, j, k] = grid.coords(b);
            f(grid.position(i as i64, j as i64, k as i64)) < 0.0
        })
        .collect();
    Domain::new(grid, &mask)
}

fn node_pos(dom: &Domain, b: u32) -> DVec3 {
    let [i, j, k] = dom.grid.coords(b as usize);
    dom.grid.position(i as i64, j as i64, k as i64)
}

/// Boundary data of one analytic function (value, gradient) in lane 0.
fn analytic_data(dom: &Domain, f: &dyn Fn(DVec3) -> (f64, DVec3)) -> BoundaryData {
    let mut phi = Vec::new();
    let mut grad = Vec::new();
    for &b in &dom.exterior {
        let (v, g) = f(node_pos(dom, b));
        phi.push(v);
        grad.extend([g.x * dom.grid.h, g.y * dom.grid.h, g.z * dom.grid.h]);
    }
    BoundaryData { handles: 1, phi, grad }
}

fn max_error(dom: &Domain, phi: &[Row], f: &dyn Fn(DVec3) -> (f64, DVec3)) -> f64 {
    dom.interior.iter().enumerate().map(|(i, &b)| (phi[i][0] - f(node_pos(dom, b)).0).abs()).fold(0.0, f64::max)
}

fn blob(p: DVec3) -> f64 {
    // An irregular, non-convex mask: a wobbly ellipsoid with a dent.
    (p.x / 0.9).powi(2) + (p.y / 0.6).powi(2) + (p.z / 0.7).powi(2) - 1.0 - 0.25 * (3.0 * p.x).sin() * (2.0 * p.y).cos()
        + 0.6 * (-8.0 * ((p.x - 0.3).powi(2) + (p.y - 0.6).powi(2))).exp()
}

/// φ = x⁴ − 3x²y² + x³ − xyz + y² + 2z − 1, biharmonic (∇⁴ = 24 − 24 = 0), degree 4.
fn quartic(p: DVec3) -> (f64, DVec3) {
    let (x, y, z) = (p.x, p.y, p.z);
    let v = x.powi(4) - 3.0 * x * x * y * y + x.powi(3) - x * y * z + y * y + 2.0 * z - 1.0;
    let g = DVec3::new(
        4.0 * x.powi(3) - 6.0 * x * y * y + 3.0 * x * x - y * z,
        -6.0 * x * x * y - x * z + 2.0 * y,
        -x * y + 2.0,
    );
    (v, g)
}

#[test]
fn quartic_biharmonic_polynomial_is_reproduced_on_an_irregular_mask() {
    let dom = implicit_domain(0.1, blob);
    assert!(dom.n() > 1000, "mask too small: {}", dom.n());
    let bd = analytic_data(&dom, &quartic);
    let (bphi, bg) = coupled_rhs(&dom, &bd, 0);
    let (phi, _) = Direct::factor(&dom).unwrap().solve(&bphi, &bg);
    let err = max_error(&dom, &phi, &quartic);
    // Exact up to round-off amplified by cond(M) ~ 1e4 here.
    assert!(err < 1e-10, "quartic not reproduced: max error {err:.3e}");
    // The multigrid path reaches the same discrete solution.
    let mg = schur::preconditioner(&dom);
    let mut ws = SchurWorkspace::new(&dom, &mg);
    let (phi_mg, st) = schur_pcg(&dom, &mg, &mut ws, &bphi, &bg, 1e-13, 500, |_, _| Ok(())).unwrap();
    assert!(st.rel_residual[0] <= 1e-13);
    assert!(max_error(&dom, &phi_mg, &quartic) < 1e-9);
}

/// r² e^x sin y is biharmonic: Δ²(r² h) = 0 for harmonic h.
fn smooth(p: DVec3) -> (f64, DVec3) {
    let (r2, e, s, c) = (p.length_squared(), p.x.exp(), p.y.sin(), p.y.cos());
    let v = r2 * e * s;
    let g = DVec3::new(2.0 * p.x * e * s + r2 * e * s, 2.0 * p.y * e * s + r2 * e * c, 2.0 * p.z * e * s);
    (v, g)
}

#[test]
fn the_clamped_shift_and_scale_cut_cg_iterations_and_keep_the_solution() {
    // The same system preconditioned by V-cycles of the plain Laplacian and of the shifted one: the same
    // solution to the tolerance, in fewer iterations (the shift is there to make the preconditioner see the
    // clamped rows next to the boundary; were it wrong, CG would need more, not fewer).
    let dom = implicit_domain(0.05, blob);
    let bd = analytic_data(&dom, &smooth);
    let (bphi, bg) = coupled_rhs(&dom, &bd, 0);
    let solve = |mg: &Hierarchy| {
        let mut ws = SchurWorkspace::new(&dom, mg);
        schur_pcg(&dom, mg, &mut ws, &bphi, &bg, 1e-12, 1000, |_, _| Ok(())).unwrap()
    };
    let (plain, sp) = solve(&Hierarchy::new(&dom));
    let (shifted, ss) = solve(&schur::preconditioner(&dom));
    // The shift alone, at the value that is best without the scale between the V-cycles.
    let n = dom.n() as u32;
    let diag: Vec<f64> = dom.faces.iter().map(|f| 6.0 + 0.8 * f.iter().filter(|&&j| j == n).count() as f64).collect();
    let (_, so) = solve(&Hierarchy::with_diagonal(&dom, &diag));
    eprintln!("{} interior nodes: {} iterations plain, {} shift alone, {} shifted and scaled", dom.n(), sp.iterations, so.iterations, ss.iterations);
    assert!(ss.iterations <= so.iterations, "the scale between the V-cycles cost iterations: {} vs {}", ss.iterations, so.iterations);
    assert!(ss.rel_residual[0] <= 1e-12 && sp.rel_residual[0] <= 1e-12);
    assert!(ss.iterations < sp.iterations, "shifted {} vs plain {}", ss.iterations, sp.iterations);
    let scale = plain.iter().map(|r| r[0].abs()).fold(0.0, f64::max);
    let diff = plain.iter().zip(&shifted).map(|(a, b)| (a[0] - b[0]).abs()).fold(0.0, f64::max);
    assert!(diff <= 1e-9 * scale, "solutions differ by {diff:.3e} (scale {scale:.3e})");
}

#[test]
fn errors_fall_about_four_times_per_halving_of_h() {
    let ball = |p: DVec3| p.length() - 0.8;
    let mut errs = Vec::new();
    for h in [0.2, 0.1, 0.05] {
        let dom = implicit_domain(h, ball);
        let bd = analytic_data(&dom, &smooth);
        let (bphi, bg) = coupled_rhs(&dom, &bd, 0);
        let mg = schur::preconditioner(&dom);
        let mut ws = SchurWorkspace::new(&dom, &mg);
        let (phi, _) = schur_pcg(&dom, &mg, &mut ws, &bphi, &bg, 1e-13, 1000, |_, _| Ok(())).unwrap();
        errs.push(max_error(&dom, &phi, &smooth));
    }
    let rates: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    eprintln!("errors {errs:?}, observed orders {rates:?}");
    assert!(rates.iter().all(|&r| r > 1.6), "not second order: errors {errs:?}, orders {rates:?}");
}

#[test]
fn coupled_matrix_and_schur_complement_are_symmetric() {
    let dom = implicit_domain(0.15, blob);
    let mut t = coupled_triplets(&dom);
    let mut tt: Vec<_> = t.iter().map(|&(r, c, v)| (c, r, v)).collect();
    t.sort_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)));
    tt.sort_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)));
    assert_eq!(t, tt, "M is not exactly symmetric");
    // <S x, y> = <x, S y> for pseudo-random x, y (S has T⁻¹ inside, so equality holds to round-off).
    let n = dom.n();
    let rnd = |seed: u64| -> Vec<Row> {
        let mut s = seed;
        let mut v = zeros(n);
        for row in v.iter_mut().take(n) {
            for x in row.iter_mut() {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                *x = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            }
        }
        v
    };
    let (x, y) = (rnd(1), rnd(2));
    let mut ls = LineScratch::new(&dom);
    let (mut sx, mut sy) = (zeros(n), zeros(n));
    apply_schur(&dom, &x, &mut sx, &mut ls);
    apply_schur(&dom, &y, &mut sy, &mut ls);
    let (a, b) = (dot(&sx, &y), dot(&x, &sy));
    let xx = dot(&x, &sx);
    for l in 0..LANES {
        assert!((a[l] - b[l]).abs() <= 1e-12 * a[l].abs().max(1.0), "S not symmetric: {} vs {}", a[l], b[l]);
        assert!(xx[l] > 0.0, "S not positive definite");
    }
}

/// S is the Schur complement of M: if M (φ, g) = (b, 0) (sparse Cholesky), then S φ = b. Checks the
/// matrix-free S x, whose line solves along y and z run as sweeps in node order, against the assembled
/// coupled matrix, on an irregular domain whose runs start and end everywhere.
#[test]
fn schur_product_matches_the_eliminated_coupled_system() {
    let dom = implicit_domain(0.12, blob);
    let n = dom.n();
    let mut b = zeros(n);
    let mut s = 7u64;
    for row in b.iter_mut().take(n) {
        for x in row.iter_mut() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            *x = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        }
    }
    let (phi, _) = Direct::factor(&dom).unwrap().solve(&b, &[zeros(n), zeros(n), zeros(n)]);
    let mut sphi = zeros(n);
    apply_schur(&dom, &phi, &mut sphi, &mut LineScratch::new(&dom));
    let worst = sphi.iter().zip(&b).flat_map(|(p, q)| p.iter().zip(q).map(|(x, y)| (x - y).abs())).fold(0.0, f64::max);
    // b is O(1) and M's condition number at this size is about 1e4: round-off stays far below 1e-9.
    assert!(worst < 1e-9, "S φ differs from b by {worst:.3e} at {n} nodes");
    assert_eq!(sphi[n], [0.0; LANES], "the sentinel row of S x must stay zero");
}

fn cube_domain(res: usize) -> (crate::base::Cage, Domain) {
    let (v, f) = crate::mesh::cage::tests::cube();
    let cage = validate_cage(&v, &f).unwrap();
    let (lo, hi) = cage.bbox();
    let grid = Grid::around(lo, hi, res);
    let mask = inside_mask(&cage, &grid, &|| false).unwrap();
    (cage, Domain::new(grid, &mask))
}

#[test]
fn damped_jacobi_multigrid_and_direct_reach_the_same_solution() {
    let (cage, dom) = cube_domain(8);
    let bd = data_at_nodes(BoundaryKind::Mvc, &cage, &dom.grid, &dom.exterior, &dom.exterior_needs_gradient, &|_| true).unwrap();
    let (bphi, bg) = coupled_rhs(&dom, &bd, 0);
    let (direct, _) = Direct::factor(&dom).unwrap().solve(&bphi, &bg);
    let mg = schur::preconditioner(&dom);
    let mut ws = SchurWorkspace::new(&dom, &mg);
    let (fast, _) = schur_pcg(&dom, &mg, &mut ws, &bphi, &bg, 1e-13, 500, |_, _| Ok(())).unwrap();
    let (jac, _, st) = jacobi(&dom, &bphi, &bg, 0.8, 1e-13, 200_000, |_, _| Ok(())).unwrap();
    assert!(st.rel_residual.iter().all(|&r| r <= 1e-13), "jacobi did not converge: {:?}", st.rel_residual);
    let diff = |a: &[Row], b: &[Row]| {
        a.iter().zip(b).flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs())).fold(0.0, f64::max)
    };
    assert!(diff(&direct, &fast) < 1e-9, "multigrid vs direct {:.3e}", diff(&direct, &fast));
    assert!(diff(&direct, &jac) < 1e-9, "jacobi vs direct {:.3e}", diff(&direct, &jac));
    eprintln!("jacobi sweeps at {} interior nodes: {}", dom.n(), st.iterations);
}

#[test]
fn undamped_jacobi_diverges_as_the_paper_prints_it() {
    let (cage, dom) = cube_domain(8);
    let bd = data_at_nodes(BoundaryKind::Mvc, &cage, &dom.grid, &dom.exterior, &dom.exterior_needs_gradient, &|_| true).unwrap();
    let (bphi, bg) = coupled_rhs(&dom, &bd, 0);
    let (_, _, early) = jacobi(&dom, &bphi, &bg, 1.0, 0.0, 20, |_, _| Ok(())).unwrap();
    let (_, _, late) = jacobi(&dom, &bphi, &bg, 1.0, 0.0, 200, |_, _| Ok(())).unwrap();
    assert!(late.rel_residual[0] > 1e3 * early.rel_residual[0].max(1.0),
        "undamped Jacobi should blow up: residual {:.3e} after 20 sweeps, {:.3e} after 200", early.rel_residual[0], late.rel_residual[0]);
    // Damped, the same iteration converges.
    let (_, _, damped) = jacobi(&dom, &bphi, &bg, 0.8, 0.0, 200, |_, _| Ok(())).unwrap();
    assert!(damped.rel_residual[0] < early.rel_residual[0]);
}

#[test]
fn block_cg_reaches_the_direct_solution_of_every_lane_in_no_more_iterations_than_plain_cg() {
    // Eight lanes of distinct biharmonic data on an irregular mask, one of them a combination of two others
    // (its search directions are dependent from the start) and one zero (the unused lanes of a last
    // block): block CG must still reach the sparse-Cholesky solution of each.
    let dom = implicit_domain(0.05, blob);
    let permuted = |p: DVec3| {
        let (v, g) = smooth(DVec3::new(p.y, p.z, p.x));
        (v, DVec3::new(g.z, g.x, g.y))
    };
    let fields: [&dyn Fn(DVec3) -> (f64, DVec3); LANES] = [
        &smooth,
        &quartic,
        &|p| {
            let ((a, ga), (b, gb)) = (smooth(p), quartic(p));
            (2.0 * a - b, 2.0 * ga - gb)
        },
        &|_| (1.0, DVec3::ZERO),
        &|p| (p.x, DVec3::X),
        &permuted,
        &|_| (0.0, DVec3::ZERO),
        &|p| (p.length_squared(), 2.0 * p),
    ];
    let mut phi = Vec::new();
    let mut grad = Vec::new();
    for &b in &dom.exterior {
        let vals: Vec<(f64, DVec3)> = fields.iter().map(|f| f(node_pos(&dom, b))).collect();
        phi.extend(vals.iter().map(|v| v.0));
        for a in 0..3 {
            grad.extend(vals.iter().map(|v| v.1[a] * dom.grid.h));
        }
    }
    let bd = BoundaryData { handles: LANES, phi, grad };
    let (bphi, bg) = coupled_rhs(&dom, &bd, 0);
    let (exact, _) = Direct::factor(&dom).unwrap().solve(&bphi, &bg);
    let mg = schur::preconditioner(&dom);
    let mut ws = SchurWorkspace::new(&dom, &mg);
    let (block, sb) = schur_pcg(&dom, &mg, &mut ws, &bphi, &bg, 1e-12, 1000, |_, _| Ok(())).unwrap();
    let mut ls = LineScratch::new(&dom);
    let rhs = crate::stencil::stokes::schur_rhs(&dom, &bphi, &bg, &mut ls);
    let mut plain = zeros(dom.n());
    let mut mws = mg.workspace();
    let ls = std::cell::RefCell::new(ls);
    let sp = crate::solve::cg::pcg(&rhs, &mut plain, |p, q| apply_schur(&dom, p, q, &mut ls.borrow_mut()), |r, z| mg.vcycle_twice(r, z, &mut mws), crate::solve::cg::Until { tol: 1e-12, max_iter: 1000, on_iter: |_, _| Ok(()) }).unwrap();
    eprintln!("{} interior nodes: block CG {} iterations, plain CG {}", dom.n(), sb.iterations, sp.iterations);
    assert!(sb.iterations <= sp.iterations, "block CG {} vs plain {}", sb.iterations, sp.iterations);
    for l in 0..LANES {
        let scale = exact.iter().map(|r| r[l].abs()).fold(0.0, f64::max).max(1.0);
        let diff = exact.iter().zip(&block).map(|(a, b)| (a[l] - b[l]).abs()).fold(0.0, f64::max);
        // cond(S) ~ 1e5 here: a 1e-12 residual leaves at most about 1e-7 relative error, far less in practice.
        assert!(diff <= 1e-9 * scale, "lane {l}: block CG differs from the direct solve by {diff:.3e}");
        assert!(sb.rel_residual[l] <= 1e-12, "lane {l}: residual {:e}", sb.rel_residual[l]);
    }
    assert!(block.iter().all(|r| r[6] == 0.0), "the zero lane moved");
}

#[test]
fn the_schur_right_hand_side_from_the_data_is_bitwise_the_one_from_the_coupled_right_hand_sides() {
    // Mean value data of a cage around the blob, 11 handles: a full block and a part-filled one.
    let dom = implicit_domain(0.1, blob);
    let v = [[-1.1, -0.8, -0.9], [1.1, -0.8, -0.9], [-1.1, 0.8, -0.9], [1.1, 0.8, -0.9], [-1.1, -0.8, 0.9], [1.1, -0.8, 0.9], [-1.1, 0.8, 0.9], [1.1, 0.8, 0.9], [0.0, 0.0, -1.15], [0.0, 0.0, 1.15], [1.19, 0.0, 0.0]];
    let f: Vec<Vec<i64>> = vec![
        vec![0, 2, 8], vec![2, 3, 8], vec![3, 1, 8], vec![1, 0, 8], vec![4, 5, 9], vec![5, 7, 9], vec![7, 6, 9], vec![6, 4, 9],
        vec![0, 1, 5], vec![0, 5, 4], vec![2, 6, 7], vec![2, 7, 3], vec![0, 4, 6], vec![0, 6, 2],
        vec![1, 3, 10], vec![3, 7, 10], vec![7, 5, 10], vec![5, 1, 10],
    ];
    let cage = validate_cage(&v, &f).expect("a closed cage");
    let needs = vec![true; dom.exterior.len()];
    let bd = data_at_nodes(BoundaryKind::Mvc, &cage, &dom.grid, &dom.exterior, &needs, &|_| true).unwrap();
    assert_eq!(bd.handles, 11);
    let mut ls = LineScratch::new(&dom);
    for h0 in [0, LANES] {
        let (bphi, bg) = coupled_rhs(&dom, &bd, h0);
        let want = schur_rhs(&dom, &bphi, &bg, &mut ls);
        let got = schur_rhs_of_data(&dom, &bd, h0, &mut ls);
        assert_eq!(want.len(), got.len());
        assert!(want.iter().zip(&got).all(|(a, b)| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())), "block from {h0}");
        // Every lane with a handle has a right-hand side; the lanes past the last handle have none.
        let live = LANES.min(11 - h0);
        assert!((0..live).all(|l| got.iter().any(|r| r[l] != 0.0)) && got.iter().all(|r| r[live..].iter().all(|&x| x == 0.0)));
    }
}
