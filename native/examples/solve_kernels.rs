//! Times the Stokes solve's kernels on one real cage, single-threaded, so a change to a kernel can be
//! weighed without the noise of a whole bind (the per-kernel figures are per call, best of several):
//!
//!     cargo run --release --example solve_kernels -- ../../shared/data/armadillo/cage.obj 64
//!
//! (The example is a thin `main` over [`print`]: the kernels are internal to the crate.)
//!
//! Prints the multigrid level sizes, the cost of one V-cycle, one Schur product S x, and one block's solve
//! (its iterations) by block CG, the default, and by plain CG, side by side.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).expect("usage: solve_kernels CAGE.obj [RESOLUTION]");
    let res: usize = args.get(2).map(|s| s.parse().expect("resolution")).unwrap_or(64);
    if let Err(e) = stokes_cage::kernel_timings::print(std::path::Path::new(path), res) {
        eprintln!("solve_kernels: {e}");
        std::process::exit(1);
    }
}
