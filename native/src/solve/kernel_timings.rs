//! Times the Stokes solve's kernels on one real cage, single-threaded, so a change to a kernel can be
//! weighed without the noise of a whole bind (the per-kernel figures are per call, best of several):
//!
//! ```text
//! cargo run --release --example solve_kernels -- ../../shared/data/armadillo/cage.obj 64
//! ```
//!
//! (The example is a thin `main` over [`print`]: the kernels are internal to the crate.)
//!
//! Prints the multigrid level sizes, the cost of one V-cycle, one Schur product S x, and one block's solve
//! (its iterations) by block CG, the default, and by plain CG, side by side.
use super::{cg, schur, schur_pcg, SchurWorkspace};
use crate::base::BoundaryKind;
use crate::boundary::data_at_nodes;
use crate::mesh::{obj::read_obj, validate_cage};
use crate::stencil::stokes::{apply_schur, coupled_rhs, schur_rhs, LineScratch};
use crate::stencil::{zeros, Domain};
use crate::voxel::{inside_mask, Grid};
use std::time::Instant;

fn best<F: FnMut()>(reps: usize, mut f: F) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Prints the figures the module header names for the cage in `path` at `res` cells along its longest
/// axis (the `solve_kernels` example's body).
pub fn print(path: &std::path::Path, res: usize) -> crate::Result<()> {
    let obj = read_obj(path)?;
    let faces: Vec<Vec<i64>> = obj.faces.iter().map(|f| f.iter().map(|&i| i as i64).collect()).collect();
    let cage = validate_cage(&obj.vertices, &faces)?;
    let (lo, hi) = cage.bbox();
    let grid = Grid::around(lo, hi, res);
    let mask = inside_mask(&cage, &grid, &|| false)?;
    let dom = Domain::new(grid, &mask);
    let t = Instant::now();
    let bd = data_at_nodes(BoundaryKind::Mvc, &cage, &dom.grid, &dom.exterior, &dom.exterior_needs_gradient, &|_| true)?;
    let t_bd = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mg = schur::preconditioner(&dom);
    let t_mg = t.elapsed().as_secs_f64();
    println!("resolution {res}: {} interior, {} exterior nodes; levels {:?}", dom.n(), dom.exterior.len(), mg.level_sizes());
    println!("boundary data {t_bd:.3} s (all threads), hierarchy {t_mg:.3} s");
    let (bphi, bg) = coupled_rhs(&dom, &bd, 0);
    let mut ws = SchurWorkspace::new(&dom, &mg);
    let mut mws = mg.workspace();
    let mut ls = LineScratch::new(&dom);
    let r = schur_rhs(&dom, &bphi, &bg, &mut ls);
    let mut z = zeros(dom.n());
    let t_v = best(20, || mg.vcycle(&r, &mut z, &mut mws));
    let t_s = best(20, || apply_schur(&dom, &r, &mut z, &mut ls));
    let mut its = 0;
    let t_cg = best(3, || {
        let (_, st) = schur_pcg(&dom, &mg, &mut ws, &bphi, &bg, 1e-10, 1000, |_, _| Ok(())).unwrap();
        its = st.iterations;
    });
    let mut plain_its = 0;
    let t_plain = best(3, || {
        let mut x = zeros(dom.n());
        let ls = std::cell::RefCell::new(&mut ls);
        let st = cg::pcg(&r, &mut x, |p, q| apply_schur(&dom, p, q, &mut ls.borrow_mut()), |a, b| mg.vcycle_twice(a, b, &mut mws), cg::Until { tol: 1e-10, max_iter: 1000, on_iter: |_, _| Ok(()) }).unwrap();
        plain_its = st.iterations;
    });
    println!("V-cycle {:.2} ms, S x {:.2} ms", t_v * 1e3, t_s * 1e3);
    println!("block CG solve {:.1} ms ({its} iterations, {:.2} ms each)", t_cg * 1e3, t_cg * 1e3 / its as f64);
    println!("plain CG solve {:.1} ms ({plain_its} iterations, {:.2} ms each)", t_plain * 1e3, t_plain * 1e3 / plain_its as f64);
    Ok(())
}
