//! The grid form of a binding (`form = Grid`) against the dense one: unpolished methods give the same
//! rows (the grid form holds exactly the values the dense sampling reads); polished ones are exact at every
//! point from node rows polished at their nodes, and equal to the per-point polish (it is affine); points outside stay exact and continuous (mean value data
//! there) or fixed; and deforming through the nodes equals W C'.

mod common;

use common::{blob_in_cage, linear_precision_error};
use stokes_cage::Progress;
use stokes_cage::{bind, BoundaryKind, Error, Form, Method, Options, Outside};

#[global_allocator]
static ALLOC: stokes_cage::Counting = stokes_cage::Counting;

fn both(method: Method, boundary: BoundaryKind, cv: &[[f64; 3]], cf: &[Vec<i64>], pts: &[[f64; 3]], outside: Outside) -> (stokes_cage::Binding, stokes_cage::Binding) {
    let o = Options { method, boundary, resolution: 24, outside, ..Options::default() };
    let dense = bind(cv, cf, pts, &o, &Progress::none()).unwrap();
    let grid = bind(cv, cf, pts, &Options { form: Form::Grid, ..o }, &Progress::none()).unwrap();
    (dense, grid)
}

fn max_abs_diff(a: &ndarray::Array2<f64>, b: &ndarray::Array2<f64>) -> f64 {
    assert_eq!(a.dim(), b.dim());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Some points of the blob pushed outside the cage (1.6 times as far from the centre), so every kind of
/// corner (interior, exterior layer, beyond it) is read.
fn points_with_some_outside(mv: &[[f64; 3]]) -> Vec<[f64; 3]> {
    mv.iter().enumerate().map(|(i, p)| if i % 9 == 0 { p.map(|x| 1.6 * x) } else { *p }).collect()
}

#[test]
fn unpolished_methods_give_the_dense_rows() {
    let (cv, cf, mv) = blob_in_cage(3);
    let pts = points_with_some_outside(&mv);
    for (method, boundary) in [(Method::Harmonic, BoundaryKind::Mvc), (Method::Stokes, BoundaryKind::Clamped)] {
        let (dense, grid) = both(method, boundary, &cv, &cf, &pts, Outside::Deform);
        assert!(grid.report.points_outside_cage > 0);
        let g = grid.grid.as_ref().expect("grid form asked for");
        assert_eq!(grid.weights.nrows(), 0, "no dense matrix is formed");
        assert!(!grid.report.polished && grid.report.grid_nodes == g.node_weights.nrows());
        // The same 8 rows summed in the same order: equal to round-off of one multiply-add per corner.
        let d = max_abs_diff(&g.dense(), &dense.weights);
        assert!(d < 1e-15, "{method:?}/{boundary:?}: grid form differs from the dense rows by {d:.2e}");
    }
}

#[test]
fn polished_methods_are_exact_at_every_point_and_close_to_the_per_point_polish() {
    let (cv, cf, mv) = blob_in_cage(3);
    let pts = points_with_some_outside(&mv);
    for (method, boundary) in [(Method::ProjectedHarmonic, BoundaryKind::Mvc), (Method::Stokes, BoundaryKind::Mvc), (Method::Stokes, BoundaryKind::Free)] {
        let (dense, grid) = both(method, boundary, &cv, &cf, &pts, Outside::Deform);
        let g = grid.grid.as_ref().unwrap();
        assert!(grid.report.polished);
        let w = g.dense();
        // Node rows exact at their nodes give rows exact everywhere (trilinear interpolation reproduces
        // affine maps): both identities to round-off.
        let pou = w.rows().into_iter().map(|r| (r.sum() - 1.0).abs()).fold(0.0, f64::max);
        let lp = linear_precision_error(&w, &cv, &pts);
        assert!(pou < 1e-12 && lp < 1e-12, "{method:?}/{boundary:?}: pou {pou:.2e}, linear precision {lp:.2e}");
        // And they are the per-point polish itself: the projection P(w) = w − A⁺(A w − [x; 1]) is affine in
        // (w, x) with A fixed by the cage, so with Σ t_k = 1 and Σ t_k x_k = p it commutes with trilinear
        // interpolation. Round-off of a few operations per weight remains.
        let d = max_abs_diff(&w, &dense.weights);
        assert!(d < 1e-13, "{method:?}/{boundary:?}: node polish and point polish differ by {d:.2e}");
    }
}

#[test]
fn deforming_through_the_nodes_is_w_times_the_cage_and_fixed_points_stay() {
    let (cv, cf, mv) = blob_in_cage(3);
    let pts = points_with_some_outside(&mv);
    let (dense, grid) = both(Method::ProjectedHarmonic, BoundaryKind::Mvc, &cv, &cf, &pts, Outside::Fixed);
    let g = grid.grid.as_ref().unwrap();
    let cage = ndarray::Array2::from_shape_fn((cv.len(), 3), |(i, a)| cv[i][a] * (1.0 + 0.3 * a as f64) + 0.1 * (i % 3) as f64);
    let rest_cage = ndarray::Array2::from_shape_fn((cv.len(), 3), |(i, a)| cv[i][a]);
    let rest = ndarray::Array2::from_shape_fn((pts.len(), 3), |(i, a)| pts[i][a]);
    let w = g.dense();
    let d = max_abs_diff(&g.deform(cage.view(), None), &w.dot(&cage));
    assert!(d < 1e-12, "deform through the nodes differs from W C' by {d:.2e}");
    let moved = g.deform(cage.view(), Some((rest.view(), rest_cage.view())));
    for (i, &out) in grid.outside.iter().enumerate() {
        if out {
            assert!(w.row(i).iter().all(|&x| x == 0.0) && dense.weights.row(i).iter().all(|&x| x == 0.0));
            assert_eq!(moved.row(i), rest.row(i), "a fixed point moved");
        }
    }
    assert!(grid.outside.iter().any(|&o| o));
}

#[test]
fn the_closed_form_has_no_grid_form() {
    let (cv, cf, mv) = blob_in_cage(2);
    let o = Options { method: Method::Mvc, form: Form::Grid, ..Options::default() };
    let e = bind(&cv, &cf, &mv, &o, &Progress::none()).unwrap_err();
    assert!(matches!(e, Error::NoGridForm { method: "mvc" }) && e.to_string().contains("form=\"dense\""), "{e}");
}
