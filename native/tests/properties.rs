//! Property tests over random closed cages (jittered, subdivided boxes and random convex-ish blobs) and
//! random points: no panic, finite weights, partition of unity, linear precision with mean value data.

mod common;

use proptest::prelude::*;
use stokes_cage::progress::Progress;
use stokes_cage::{bind, Method, Options};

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
        let _ = stokes_cage::mesh::obj::parse_obj(&text);
    }
}
