//! The memory budget: a bind whose estimate exceeds it is refused before the large allocations, with a
//! resolution that fits. In a test binary of its own because the report's heap peak is one counter for the
//! whole process: a large bind in a test of another file, run in parallel, would show in these.

mod common;

use common::{blob_in_cage, cube, data_dir, load};
use stokes_cage::BoundaryKind;
use stokes_cage::Progress;
use stokes_cage::{bind, Error, Method, Options};

// The report's peaks need the counting allocator, which the library leaves to the program (here, the test).
#[global_allocator]
static ALLOC: stokes_cage::Counting = stokes_cage::Counting;

/// The tests below run one at a time, for the same reason.
static ALONE: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn opts(resolution: usize) -> Options {
    Options { method: Method::Stokes, resolution, ..Options::default() }
}

/// Refused at 128 under `budget`, with a resolution that fits; that resolution binds within the budget, and
/// the estimate is the right size against the measured peak.
fn refused_then_fits(cv: &[[f64; 3]], cf: &[Vec<i64>], mv: &[[f64; 3]], budget: usize) {
    let o = Options { memory_budget: Some(budget), ..opts(128) };
    let e = bind(cv, cf, mv, &o, &Progress::none()).unwrap_err();
    let Error::TooBig { estimated, max_resolution, .. } = e else { panic!("expected TooBig, got {e}") };
    assert!(estimated > budget && (16..128).contains(&max_resolution), "{estimated} {max_resolution}");
    assert!(e.to_string().contains(&format!("use resolution {max_resolution} or lower")));
    // The report's peak counts every live Rust allocation of the process, also what an earlier bind left
    // cached: after the first free-boundary factorisation, about 225 MB stay live here, the same after
    // every later one (per-thread buffers of the dense kernels faer calls; our crate holds no statics).
    // Measure from here.
    let base = stokes_cage::heap_current() as f64;
    let b = bind(cv, cf, mv, &Options { memory_budget: Some(budget), ..opts(max_resolution) }, &Progress::none()).unwrap();
    let (est, peak) = (b.report.estimated_bytes as f64, b.report.peak_bytes as f64 - base);
    assert!(est <= budget as f64 && est > 0.8 * peak && est < 3.0 * peak, "estimate {est:.3e} vs peak {peak:.3e}");
}

#[test]
fn a_grid_over_the_memory_budget_is_refused_before_allocating() {
    let _alone = ALONE.lock().unwrap_or_else(|e| e.into_inner());
    let (cv, cf, mv) = blob_in_cage(4);
    refused_then_fits(&cv, &cf, &mv, 60 << 20);
}

#[test]
#[ignore = "needs ../shared/data"]
fn the_armadillo_over_the_memory_budget_is_refused_before_allocating() {
    let d = data_dir();
    let _alone = ALONE.lock().unwrap_or_else(|e| e.into_inner());
    let (cv, cf) = load(&d.join("armadillo"), "cage.obj");
    let (mv, _) = load(&d.join("armadillo"), "mesh.obj");
    refused_then_fits(&cv, &cf, &mv, 120 << 20);
}

#[test]
fn a_free_boundary_factor_over_the_memory_budget_is_refused_with_a_resolution_that_fits() {
    // The free boundary's sparse Cholesky fills like the resolution⁴, which the grid-sized estimate of the
    // voxelize stage cannot see: the factor is judged from its symbolic analysis, before it is allocated.
    let _alone = ALONE.lock().unwrap_or_else(|e| e.into_inner());
    let (cv, cf) = cube();
    let pts: Vec<[f64; 3]> = (0..50).map(|i| { let t = 0.1 + 0.016 * i as f64; [t, 0.5, 1.0 - t] }).collect();
    let free = |resolution: usize, budget: usize| Options {
        boundary: BoundaryKind::Free,
        memory_budget: Some(budget),
        ..opts(resolution)
    };
    let roomy = bind(&cv, &cf, &pts, &free(24, 1 << 40), &Progress::none()).unwrap();
    let estimate = roomy.report.estimated_bytes;
    let budget = estimate / 2;
    let e = bind(&cv, &cf, &pts, &free(24, budget), &Progress::none()).unwrap_err();
    let Error::TooBig { estimated, max_resolution, .. } = e else { panic!("expected TooBig, got {e}") };
    eprintln!("free boundary at 24: estimate {estimate}, refused at a budget of {budget} with resolution {max_resolution}");
    assert!(estimated > budget && (16..24).contains(&max_resolution), "{estimated} {max_resolution}");
    assert!(e.to_string().contains(&format!("use resolution {max_resolution} or lower")), "{e}");
    let fitted = bind(&cv, &cf, &pts, &free(max_resolution, budget), &Progress::none()).unwrap();
    assert!(fitted.report.estimated_bytes <= budget);
    // Same weights as without a budget at that resolution: the check changes nothing it lets through.
    let unbounded = bind(&cv, &cf, &pts, &free(max_resolution, 1 << 40), &Progress::none()).unwrap();
    assert_eq!(fitted.weights, unbounded.weights);

}
