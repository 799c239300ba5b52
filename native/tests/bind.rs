//! The whole bind on generated cages (a cube, a blob in an icosphere cage) and on the shipped models
//! (../shared/data): partition of unity, linear precision, symmetry, the mean value reference, and what the
//! report says. Each property that does not depend on a shipped model runs on a generated one everywhere;
//! the checks of the shipped models' own figures are `#[ignore = "needs ../shared/data"]`, which
//! scripts/test.sh runs when the data are there.

mod common;

use common::{blob_in_cage, cube, data_dir, linear_precision_error, load};
use stokes_cage::BoundaryKind;
use stokes_cage::Progress;
use stokes_cage::SolverKind;
use stokes_cage::{bind, Error, Limit, Method, Options, DEFAULT_TOL};

// The report's peaks need the counting allocator, which the library leaves to the program (here, the test).
#[global_allocator]
static ALLOC: stokes_cage::Counting = stokes_cage::Counting;

fn opts(resolution: usize) -> Options {
    Options { method: Method::Stokes, resolution, ..Options::default() }
}

#[test]
fn cube_centre_gets_equal_weights() {
    let (v, f) = cube();
    for method in [Method::Stokes, Method::Harmonic, Method::ProjectedHarmonic, Method::Mvc] {
        let o = Options { method, tol: 1e-12, ..opts(16) };
        let b = bind(&v, &f, &[[0.5, 0.5, 0.5]], &o, &Progress::none()).unwrap();
        for w in b.weights.iter() {
            assert!((w - 0.125).abs() < 1e-10, "{method:?}: weight {w} at the centre, expected 1/8");
        }
    }
    let free = bind(&v, &f, &[[0.5, 0.5, 0.5]], &Options { boundary: BoundaryKind::Free, ..opts(16) }, &Progress::none()).unwrap();
    assert!(free.weights.iter().all(|w| (w - 0.125).abs() < 1e-10), "free boundary: {:?}", free.weights);
}

#[test]
fn partition_of_unity_and_linear_precision_on_a_generated_blob() {
    let (cv, cf, mv) = blob_in_cage(3);
    // Exact solve: partition of unity to round-off.
    let exact = bind(&cv, &cf, &mv, &Options { solver: SolverKind::Direct, ..opts(16) }, &Progress::none()).unwrap();
    assert!(exact.report.partition_of_unity_error < 1e-10, "{}", exact.report.partition_of_unity_error);
    assert!(linear_precision_error(&exact.weights, &cv, &mv) < 1e-8);
    // The solved weights themselves, before the polish that projects them onto the identities.
    assert!(exact.report.polished && exact.report.linear_precision_defect < 1e-10, "{}", exact.report.linear_precision_defect);
    // Default multigrid solve, tighter tolerance: same weights.
    let fast = bind(&cv, &cf, &mv, &Options { tol: 1e-12, ..opts(16) }, &Progress::none()).unwrap();
    assert!(fast.report.partition_of_unity_error < 1e-10, "{}", fast.report.partition_of_unity_error);
    let diff = (&fast.weights - &exact.weights).mapv(f64::abs).fold(0.0, |a: f64, &b| a.max(b));
    assert!(diff < 1e-9, "multigrid vs direct weights differ by {diff:.3e}");
    // Default tolerance, default resolution.
    let b = bind(&cv, &cf, &mv, &opts(64), &Progress::none()).unwrap();
    let lp = linear_precision_error(&b.weights, &cv, &mv);
    assert!(lp < 1e-8, "linear precision {lp:.3e}");
    // As solved (before the polish) each weight is off by a few times the tolerance.
    assert!(b.report.linear_precision_defect < 100.0 * DEFAULT_TOL, "solved defect {:.3e}", b.report.linear_precision_defect);
    assert!(b.report.rel_residual_max <= DEFAULT_TOL);
    assert_eq!(b.weights.dim(), (mv.len(), cv.len()));
}

#[test]
fn clamped_data_keep_partition_of_unity_but_not_linear_precision() {
    let (cv, cf, mv) = blob_in_cage(3);
    let b = bind(&cv, &cf, &mv, &Options { boundary: BoundaryKind::Clamped, tol: 1e-12, ..opts(32) }, &Progress::none())
        .unwrap();
    assert!(b.report.partition_of_unity_error < 1e-10);
    let lp = linear_precision_error(&b.weights, &cv, &mv);
    assert!(lp > 1e-4, "clamped data should not be linearly precise (got {lp:.3e})");
}

#[test]
#[ignore = "needs ../shared/data"]
fn armadillo_is_linearly_precise_with_mean_value_data() {
    let d = data_dir();
    let (cv, cf) = load(&d.join("armadillo"), "cage.obj");
    let (mv, _) = load(&d.join("armadillo"), "mesh.obj");
    let b = bind(&cv, &cf, &mv, &opts(32), &Progress::none()).unwrap();
    let lp = linear_precision_error(&b.weights, &cv, &mv);
    assert!(lp < 1e-8, "linear precision {lp:.3e}");
    assert!(b.report.polished);
    assert!(b.report.linear_precision_defect < 1e-8, "solved defect {:.3e}", b.report.linear_precision_defect);
    // Before the polish, each handle's solve is off by a few times the tolerance, summed over 110 handles.
    assert!(b.report.partition_of_unity_error < 100.0 * DEFAULT_TOL, "{:.3e}", b.report.partition_of_unity_error);
    let r = &b.report;
    assert_eq!((r.cage_vertices, r.points), (110, 15002));
    assert_eq!(r.unknowns, 4 * r.interior_nodes);
    assert_eq!(r.blocks.len(), 110usize.div_ceil(8));
    assert!(r.blocks.iter().all(|b| b.rel_residual <= DEFAULT_TOL && b.iterations > 0));
    assert_eq!(r.points_outside_cage, 0);
    let names: Vec<_> = r.stages.iter().map(|s| s.name).collect();
    assert_eq!(names, ["validate", "voxelize", "boundary", "solve", "sample"]);
}

#[test]
#[ignore = "needs ../shared/data"]
fn mean_value_coordinates_match_the_arm_reference() {
    let d = data_dir();
    let (cv, cf) = load(&d.join("arm"), "cage.obj");
    let (mv, _) = load(&d.join("arm"), "mesh.obj");
    let b = bind(&cv, &cf, &mv, &Options { method: Method::Mvc, ..Options::default() }, &Progress::none()).unwrap();
    let text = std::fs::read_to_string(d.join("arm/arm_cage_cageWeights.txt")).unwrap();
    let mut seen = 0;
    let mut worst: f64 = 0.0;
    for line in text.lines() {
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.len() != 3 {
            continue;
        }
        let (c, p, w): (usize, usize, f64) = (t[0].parse().unwrap(), t[1].parse().unwrap(), t[2].parse().unwrap());
        worst = worst.max((b.weights[(p, c)] - w).abs());
        seen += 1;
    }
    assert_eq!(seen, cv.len() * mv.len());
    // The reference has 6 decimals (rounding 5e-7) and was itself verified to 2.2e-6.
    assert!(worst < 1e-5, "max deviation from the reference {worst:.3e}");
}

#[test]
fn harmonic_coordinates_are_a_partition_of_unity_but_only_approximately_linear() {
    let (cv, cf, mv) = blob_in_cage(3);
    let b = bind(&cv, &cf, &mv, &Options { method: Method::Harmonic, tol: 1e-12, ..opts(32) }, &Progress::none()).unwrap();
    assert!(b.report.partition_of_unity_error < 1e-10);
    let lp = linear_precision_error(&b.weights, &cv, &mv);
    assert!(lp > 1e-5 && lp < 5e-2, "harmonic linear precision error {lp:.3e}");
    assert!(b.weights.iter().all(|&w| w >= -1e-12), "harmonic weights must be non-negative");
}

/// Projected harmonic = harmonic weights moved, row by row, to the nearest point (least squares) of
/// {Σw = 1, Σw c = p}; checked against that projection done here with a dense 4 x 4 solve.
#[test]
fn projected_harmonic_is_the_least_norm_projection_of_harmonic() {
    let (v, f) = cube();
    let pts: Vec<[f64; 3]> = (0..40).map(|i| {
        let t = i as f64 / 40.0;
        [0.1 + 0.8 * t, 0.2 + 0.5 * (7.0 * t).sin().abs(), 0.15 + 0.7 * t * t]
    }).collect();
    let h = bind(&v, &f, &pts, &Options { method: Method::Harmonic, tol: 1e-12, ..opts(16) }, &Progress::none()).unwrap();
    let p = bind(&v, &f, &pts, &Options { method: Method::ProjectedHarmonic, tol: 1e-12, ..opts(16) }, &Progress::none()).unwrap();
    assert!(linear_precision_error(&h.weights, &v, &pts) > 1e-4, "harmonic alone is not exact here");
    assert!(linear_precision_error(&p.weights, &v, &pts) < 1e-12);
    assert!(p.report.polished && p.report.polish_max_change > 1e-5);
    // A = [c_x; c_y; c_z; 1] (4 x C); w' = w − Aᵀ (A Aᵀ)⁻¹ (A w − [p; 1]).
    let a = nalgebra::DMatrix::from_fn(4, v.len(), |r, l| if r < 3 { v[l][r] } else { 1.0 });
    let aat_inv = (&a * a.transpose()).try_inverse().unwrap();
    for (i, x) in pts.iter().enumerate() {
        let w = nalgebra::DVector::from_iterator(v.len(), h.weights.row(i).iter().copied());
        let t = nalgebra::DVector::from_vec(vec![x[0], x[1], x[2], 1.0]);
        let expected = &w - a.transpose() * (&aat_inv * (&a * &w - t));
        for l in 0..v.len() {
            assert!((expected[l] - p.weights[(i, l)]).abs() < 1e-12, "point {i}, handle {l}");
        }
    }
}

#[test]
fn bad_options_and_inputs_are_clear_errors() {
    let (v, f) = cube();
    let p = [[0.5, 0.5, 0.5]];
    let e = bind(&v, &f, &p, &opts(8), &Progress::none()).unwrap_err();
    assert!(matches!(e, Error::OutOfRange(Limit::Resolution { value: 8, .. })) && e.to_string().contains("16 to 256"), "{e}");
    let e = bind(&v, &f, &[], &opts(16), &Progress::none()).unwrap_err();
    assert!(e.to_string().contains("no points"), "{e}");
    let e = bind(&v, &f, &[[f64::NAN, 0.0, 0.0]], &opts(16), &Progress::none()).unwrap_err();
    assert!(matches!(e, Error::NonFinite { index: 0, .. }), "{e}");
    let e = bind(&v, &f[..5], &p, &opts(16), &Progress::none()).unwrap_err();
    assert!(matches!(e, Error::OpenEdge { .. }), "{e}");
}

#[test]
fn cancelling_stops_the_bind() {
    let (v, f) = cube();
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let cb = |_f: f64| calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst) < 1;
    let p = Progress::new(Some(&cb));
    let e = bind(&v, &f, &[[0.5, 0.5, 0.5]], &opts(32), &p).unwrap_err();
    assert_eq!(e, Error::Cancelled);
}

#[test]
fn points_outside_the_cage_get_finite_weights_that_sum_to_one() {
    let (v, f) = cube();
    let pts = [[0.5, 0.5, 1.02], [2.0, -1.0, 0.5], [0.999, 0.5, 0.5]];
    let b = bind(&v, &f, &pts, &Options { tol: 1e-12, ..opts(16) }, &Progress::none()).unwrap();
    assert_eq!(b.report.points_outside_cage, 2);
    for r in b.weights.rows() {
        assert!(r.iter().all(|w| w.is_finite()));
        assert!((r.sum() - 1.0).abs() < 1e-10);
    }
    // With mean value data the extension stays linearly precise outside as well.
    assert!(linear_precision_error(&b.weights, &v, &pts) < 1e-9);
    assert!(b.report.warnings.iter().any(|w| w.contains("2 of 3 points lie outside")));
}

#[test]
fn welded_duplicates_share_their_weight() {
    let (mut v, mut f) = cube();
    v.push(v[7]); // an exact duplicate of vertex 7, used by one face
    f[1] = vec![4, 5, 8, 6];
    let o = Options { tol: 1e-12, ..opts(16) };
    let b = bind(&v, &f, &[[0.5, 0.5, 0.5], [0.8, 0.9, 0.7]], &o, &Progress::none()).unwrap();
    assert_eq!(b.weights.ncols(), 9);
    for r in b.weights.rows() {
        assert!((r[7] - r[8]).abs() < 1e-15 && r[7] > 0.0);
        assert!((r.sum() - 1.0).abs() < 1e-10);
    }
    assert!((b.weights[(0, 7)] * 2.0 - 0.125).abs() < 1e-10, "the pair shares the centre's 1/8");
    assert!(b.report.warnings.iter().any(|w| w.contains("welded")));
}

#[test]
fn quads_ngons_and_inward_normals_bind() {
    // A hexagonal prism: two hexagon caps (n-gons) and six quads, all facing inward.
    let mut v = Vec::new();
    for z in [0.0, 1.0] {
        for i in 0..6 {
            let t = i as f64 * std::f64::consts::PI / 3.0;
            v.push([t.cos(), t.sin(), z]);
        }
    }
    let mut f: Vec<Vec<i64>> = vec![(0..6).collect(), (6..12).rev().collect()];
    for i in 0..6 {
        let j = (i + 1) % 6;
        f.push(vec![i, i + 6, j + 6, j]);
    }
    let inward: Vec<Vec<i64>> = f.iter().map(|p| p.iter().rev().copied().collect()).collect();
    let pts = [[0.0, 0.0, 0.5], [0.5, 0.2, 0.3]];
    let a = bind(&v, &f, &pts, &Options { tol: 1e-12, ..opts(24) }, &Progress::none()).unwrap();
    let b = bind(&v, &inward, &pts, &Options { tol: 1e-12, ..opts(24) }, &Progress::none()).unwrap();
    let flipped = |r: &stokes_cage::Report| r.warnings.iter().any(|w| w.contains("pointed inward"));
    assert!(flipped(&a.report) != flipped(&b.report), "exactly one orientation is inward");
    assert!((&a.weights - &b.weights).iter().all(|d| d.abs() < 1e-12));
    assert!(linear_precision_error(&a.weights, &v, &pts) < 1e-9);
}

#[test]
fn outside_rules_deform_fix_or_refuse() {
    use stokes_cage::Outside;
    let (v, f) = cube();
    let pts = [[0.5, 0.5, 0.5], [0.5, 0.5, 1.3], [1.6, 0.5, 0.5]];
    let fixed = bind(&v, &f, &pts, &Options { outside: Outside::Fixed, ..opts(16) }, &Progress::none()).unwrap();
    assert_eq!(fixed.outside, vec![false, true, true]);
    assert_eq!(fixed.report.points_fixed, 2);
    assert!(fixed.weights.row(1).iter().all(|&w| w == 0.0) && fixed.weights.row(2).iter().all(|&w| w == 0.0));
    assert!((fixed.weights.row(0).sum() - 1.0).abs() < 1e-9);
    let e = bind(&v, &f, &pts, &Options { outside: Outside::Refuse, ..opts(16) }, &Progress::none()).unwrap_err();
    assert_eq!(e, Error::PointsOutside { count: 2, total: 3, first: 1 });
    assert!(e.to_string().contains("2 of 3 mesh vertices lie outside the cage (the first is vertex 1)"));
    let e = bind(&v, &f, &[[2.0, 2.0, 2.0], [-1.0, 0.5, 0.5]], &opts(16), &Progress::none()).unwrap_err();
    assert_eq!(e, Error::AllOutside { points: 2 });
}

#[test]
fn binds_are_bit_identical_across_runs_and_thread_counts() {
    let (cv, cf, mv) = blob_in_cage(4);
    let a = bind(&cv, &cf, &mv, &opts(24), &Progress::none()).unwrap();
    let b = bind(&cv, &cf, &mv, &opts(24), &Progress::none()).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let c = pool.install(|| bind(&cv, &cf, &mv, &opts(24), &Progress::none()).unwrap());
    assert!(a.weights.iter().zip(b.weights.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(a.weights.iter().zip(c.weights.iter()).all(|(x, y)| x.to_bits() == y.to_bits()), "1 thread differs");
}

#[test]
fn weights_move_continuously_across_the_cage_surface() {
    // Points on a segment from inside the cube to outside through its face x = 1, 2001 steps.
    let (v, f) = cube();
    let pts: Vec<[f64; 3]> = (0..=2000).map(|i| [0.8 + 0.4 * i as f64 / 2000.0, 0.43, 0.57]).collect();
    let variants = [(Method::Stokes, BoundaryKind::Mvc), (Method::Harmonic, BoundaryKind::Mvc),
                    (Method::ProjectedHarmonic, BoundaryKind::Mvc), (Method::Stokes, BoundaryKind::Free)];
    for (method, boundary) in variants {
        let b = bind(&v, &f, &pts, &Options { method, boundary, tol: 1e-12, ..opts(16) }, &Progress::none()).unwrap();
        assert_eq!(b.report.points_outside_cage, 1000);
        let mut worst: f64 = 0.0;
        for i in 1..pts.len() {
            let d = (&b.weights.row(i) - &b.weights.row(i - 1)).mapv(f64::abs).fold(0.0, |a: f64, &x| a.max(x));
            worst = worst.max(d);
        }
        // Step 2e-4 of the cage size; a jump would be of the order of the weights themselves (~0.1).
        assert!(worst < 2e-3, "{method:?}: weights jump by {worst:.2e} between neighbouring points");
    }
}

/// A cage perturbed by 1e-8 of its diagonal (every vertex, random directions) moves every weight by at most
/// 1e-5: the boundary data are smooth in the cage (exact slopes of mean value coordinates, never
/// differences across the surface), so nothing in the bind jumps. Returns the largest change.
fn largest_change_under_a_tiny_cage_motion(cv: &[[f64; 3]], cf: &[Vec<i64>], mv: &[[f64; 3]], res: usize, seed: u64) -> f64 {
    let diag = common::diag(cv);
    // A small deterministic generator (splitmix64): uniform directions, length 1e-8 of the diagonal.
    let mut state = 0x9E37_79B9_7F4A_7C15u64.wrapping_mul(seed + 1);
    let mut next = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let moved: Vec<[f64; 3]> = cv
        .iter()
        .map(|p| {
            let r = [next(), next(), next()];
            let n = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt().max(1e-12);
            std::array::from_fn(|a| p[a] + 1e-8 * diag * r[a] / n)
        })
        .collect();
    let base = bind(cv, cf, mv, &opts(res), &Progress::none()).unwrap();
    let b = bind(&moved, cf, mv, &opts(res), &Progress::none()).unwrap();
    base.weights.iter().zip(b.weights.iter()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn weights_move_continuously_with_the_cage() {
    let (cv, cf, mv) = blob_in_cage(3);
    for (res, seed) in [(32, 0), (48, 1)] {
        let change = largest_change_under_a_tiny_cage_motion(&cv, &cf, &mv, res, seed);
        println!("blob resolution {res} seed {seed}: largest weight change {change:.2e}");
        assert!(change <= 1e-5, "blob at resolution {res}, seed {seed}: a weight moved by {change:.2e}");
    }
}

#[test]
#[ignore = "needs ../shared/data"]
fn weights_move_continuously_with_the_cage_on_every_shipped_model() {
    let d = data_dir();
    let cases: &[(&str, &[usize], u64)] =
        &[("armadillo", &[48, 64], 2), ("arm", &[48], 1), ("botijo", &[48], 1), ("cactus", &[48], 1), ("sphere", &[48, 64], 1)];
    for &(model, resolutions, seeds) in cases {
        let (cv, cf) = load(&d.join(model), "cage.obj");
        let (mv, _) = load(&d.join(model), "mesh.obj");
        for &res in resolutions {
            for seed in 0..seeds {
                let change = largest_change_under_a_tiny_cage_motion(&cv, &cf, &mv, res, seed);
                println!("{model} resolution {res} seed {seed}: largest weight change {change:.2e}");
                assert!(change <= 1e-5, "{model} at resolution {res}, seed {seed}: a weight moved by {change:.2e}");
            }
        }
    }
}

/// The default tolerance is matched to what the weights need: every weight within 1e-6 (measured: 7e-8 at
/// most) of a tol = 1e-13 solve, for every iterative method. Returns the largest difference.
fn default_against_tight(v: &[[f64; 3]], f: &[Vec<i64>], pts: &[[f64; 3]], o: Options) -> f64 {
    let loose = bind(v, f, pts, &o, &Progress::none()).unwrap();
    let tight = bind(v, f, pts, &Options { tol: 1e-13, ..o }, &Progress::none()).unwrap();
    assert!(loose.report.iterations_max < tight.report.iterations_max, "the default tolerance saved no iteration");
    (&loose.weights - &tight.weights).mapv(f64::abs).fold(0.0, |a: f64, &b| a.max(b))
}

#[test]
fn the_default_tolerance_keeps_every_weight_within_1e6_of_a_tight_solve() {
    let (v, f) = cube();
    let at = |k: usize| (k as f64 + 0.5) / 5.0;
    let pts: Vec<[f64; 3]> = (0..125).map(|i| [at(i % 5), at(i / 5 % 5), at(i / 25)]).collect();
    let (bv, bf, bm) = blob_in_cage(3);
    for method in [Method::Stokes, Method::ProjectedHarmonic, Method::Harmonic] {
        let d = default_against_tight(&v, &f, &pts, Options { method, ..opts(32) });
        assert!(d < 1e-6, "{method:?} on the cube: {d:.3e}");
        let d = default_against_tight(&bv, &bf, &bm, Options { method, ..opts(48) });
        assert!(d < 1e-6, "{method:?} on the blob at 48: {d:.3e}");
    }
}

#[test]
#[ignore = "needs ../shared/data"]
fn the_default_tolerance_keeps_every_armadillo_weight_within_1e6_of_a_tight_solve() {
    let dir = data_dir();
    let (cv, cf) = load(&dir.join("armadillo"), "cage.obj");
    let (mv, _) = load(&dir.join("armadillo"), "mesh.obj");
    let d = default_against_tight(&cv, &cf, &mv, opts(48));
    assert!(d < 1e-6, "Stokes on the armadillo at 48: {d:.3e}");
}
