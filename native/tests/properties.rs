//! Property tests over random closed cages (jittered, subdivided boxes and random convex-ish blobs) and
//! random points: no panic, finite weights, partition of unity, linear precision with mean value data.

mod common;

use proptest::prelude::*;
use stokes_cage::Progress;
use stokes_cage::{bind, Error, Method, Options, SolverKind};

/// A box surface lattice (segs per axis) as quads, radially jittered, scaled per axis.
fn jittered_box(segs: [usize; 3], jitter: &[f64], scale: [f64; 3]) -> (Vec<[f64; 3]>, Vec<Vec<i64>>) {
    let mut index = std::collections::HashMap::new();
    let mut v = Vec::new();
    for k in 0..=segs[2] {
        for j in 0..=segs[1] {
            for i in 0..=segs[0] {
                let ijk = [i, j, k];
                if (0..3).any(|a| ijk[a] == 0 || ijk[a] == segs[a]) {
                    index.insert(ijk, v.len() as i64);
                    let p: [f64; 3] = std::array::from_fn(|a| (ijk[a] as f64 / segs[a] as f64 - 0.5) * scale[a]);
                    v.push(p);
                }
            }
        }
    }
    // Radial jitter keeps the surface star-shaped about the centre, so it cannot fold over itself.
    for (n, p) in v.iter_mut().enumerate() {
        let s = 1.0 + jitter[n % jitter.len()];
        *p = p.map(|c| c * s);
    }
    let mut f = Vec::new();
    for axis in 0..3 {
        let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
        for side in [0, segs[axis]] {
            for s in 0..segs[a] {
                for t in 0..segs[b] {
                    let mut quad: Vec<i64> = [(0, 0), (1, 0), (1, 1), (0, 1)]
                        .iter()
                        .map(|&(da, db)| {
                            let mut ijk = [0; 3];
                            ijk[axis] = side;
                            ijk[a] = s + da;
                            ijk[b] = t + db;
                            index[&ijk]
                        })
                        .collect();
                    if side == 0 {
                        quad.reverse();
                    }
                    f.push(quad);
                }
            }
        }
    }
    (v, f)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn random_cages_give_finite_linear_partitions_of_unity(
        segs in prop::array::uniform3(1usize..4),
        jitter in prop::collection::vec(-0.15f64..0.15, 5..17),
        scale in prop::array::uniform3(0.5f64..3.0),
        raw in prop::collection::vec(prop::array::uniform3(-0.3f64..0.3), 1..40),
        method in prop::sample::select(vec![Method::Stokes, Method::Harmonic, Method::ProjectedHarmonic, Method::Mvc]),
    ) {
        let (v, f) = jittered_box(segs, &jitter, scale);
        // Points well inside: the box shrunk by the largest jitter.
        let pts: Vec<[f64; 3]> = raw.iter().map(|p| std::array::from_fn(|a| p[a] * scale[a])).collect();
        let o = Options { method, resolution: 16, tol: 1e-12, ..Options::default() };
        let b = bind(&v, &f, &pts, &o, &Progress::none()).unwrap();
        prop_assert!(b.weights.iter().all(|w| w.is_finite()));
        for r in b.weights.rows() {
            prop_assert!((r.sum() - 1.0).abs() < 1e-9);
        }
        if method != Method::Harmonic {
            let lp = common::linear_precision_error(&b.weights, &v, &pts);
            prop_assert!(lp < 1e-8 || pts.len() < 2, "linear precision {lp:e}");
            // Projected harmonic reports the harmonic weights' own defect, which its projection removes.
            prop_assert!(method == Method::ProjectedHarmonic || b.report.linear_precision_defect < 1e-6,
                "defect {:e}, iterations {}, residual {:e}, warnings {:?}",
                b.report.linear_precision_defect, b.report.iterations_max, b.report.rel_residual_max, b.report.warnings);
        }
    }

    #[test]
    fn obj_parser_never_panics(text in "[vf0-9 ./\\-\\n#a-z]{0,300}") {
        let _ = stokes_cage::parse_obj(&text);
    }
}


/// A case the property test found (CI, 2026-12-18): at resolution 16 this jittered box's Schur complement
/// is ill-conditioned enough that the iterative Stokes solve met tol 1e-12 with weights off partition of
/// unity by 3e-6 (2e-4 at 1e-10), which the bind refused as a bug. Small grids now take the exact solve
/// instead, and say so; the weights must then be exact.
/// The same failure with solver Jacobi, which a user picks by name (it is the paper's): a clear error that
/// names the remedy, never "internal error ... this is a bug" (this icosphere cage at 16 and tol 1e-8 missed
/// partition of unity by 4.2e-5; Jacobi takes some 20 s for it, the smallest case found).
#[test]
fn jacobi_off_partition_of_unity_is_a_clear_error_not_a_bug() {
    let (v, f) = common::icosphere(1, 1.0, [0.0; 3]);
    let pts: Vec<[f64; 3]> = (0..200)
        .map(|i| {
            let t = i as f64;
            [0.45 * (1.7 * t).sin(), 0.45 * (2.3 * t + 1.0).sin(), 0.45 * (3.1 * t + 2.0).sin()]
        })
        .collect();
    let o = Options { method: Method::Stokes, resolution: 16, tol: 1e-8, solver: SolverKind::Jacobi, ..Options::default() };
    match bind(&v, &f, &pts, &o, &Progress::none()) {
        Err(e @ Error::InexactSolve { .. }) => {
            let text = e.to_string();
            assert!(text.contains("partition of unity") && text.contains("solver=\"direct\""), "{text}");
        }
        Ok(_) => panic!("Jacobi met partition of unity here: this case no longer shows the failure"),
        Err(other) => panic!("expected InexactSolve, got {other:?}: {other}"),
    }
}

#[test]
fn an_ill_conditioned_small_grid_falls_back_to_the_exact_solve() {
    let (v, f) = jittered_box([3, 3, 3], &[-0.09064590144233146, 0.0987976787756975, -0.021108530504167708, 0.13168577502509288, 0.022255952066351274, -0.05461088355719895, -0.05934788412320105, 0.07982196974738662, 0.06937723201749715, -0.052754677927661794, -0.11902455776475923, -0.14460331107827662, -0.02941544857839608, -0.04652194995717067, -0.07617097767959512], [2.0915752931323266, 1.3526245697538521, 2.7635177825289117]);
    let scale = [2.0915752931323266, 1.3526245697538521, 2.7635177825289117];
    let raw: [[f64; 3]; 10] = [
        [-0.27997180841477376, 0.13209444882297275, -0.27708426750028814],
        [0.05951812440948536, -0.25481993562879823, 0.1416308625115231],
        [-0.1419767843306905, 0.03436616476527637, 0.20027726715901203],
        [-0.13568010445444406, -0.23420327674993072, -0.2402055292452204],
        [0.016011455944953814, 0.012478435390884873, -0.29013235167474044],
        [-0.06505998274728575, 0.27774545593923466, 0.25170764125688017],
        [-0.2813140544096435, 0.027759415004372495, 0.11091559406804802],
        [0.04657858118647334, 0.060042433525147, -0.24566381926773045],
        [0.13563573724867836, 0.05950841120341599, 0.26241857159423165],
        [-0.25559031563061557, 0.03601284010269354, 0.2885196958845604],
    ];
    let pts: Vec<[f64; 3]> = raw.iter().map(|p| std::array::from_fn(|a| p[a] * scale[a])).collect();
    for tol in [1e-12, 1e-10] {
        let o = Options { method: Method::Stokes, resolution: 16, tol, ..Options::default() };
        let b = bind(&v, &f, &pts, &o, &Progress::none()).unwrap();
        assert!(b.report.warnings.iter().any(|w| w.contains("solved exactly")), "{:?}", b.report.warnings);
        for r in b.weights.rows() {
            assert!((r.sum() - 1.0).abs() < 1e-9);
        }
        assert!(common::linear_precision_error(&b.weights, &v, &pts) < 1e-8);
    }
}
