//! Stokes coordinates with a free boundary (`method="stokes", boundary="free"`): per cage vertex l, the
//! grid function of least Hessian energy (see `stencil/hessian.rs`) whose trilinear interpolant is 1 at
//! cage vertex l and 0 at the others. Nothing is imposed on the cage faces, as in libigl's
//! `biharmonic_coordinates` (Wang et al. 2015), and exactness comes from the energy: its null space is
//! the affine functions, so for any affine f the minimiser with data f(c_l) is f itself, i.e.
//! Σ_l w_l = 1 and Σ_l w_l c_l = p hold at every point.
//!
//! Node set: the interior nodes, the exterior layer (their 26 neighbours), and the corners of every cell
//! that holds a cage vertex or a point inside the cage, so every such cell is sampled from solved values.
//! Points outside the cage may have corners off the set: those corners take mean value coordinates at
//! the node, which keeps the interpolant continuous, summing to one and exactly linear.
//! Input: cage (C vertices), points (N x 3), the voxel domain. Output: W (N x C, row-major).

use crate::coords::mvc;
use crate::mesh::Cage;
use crate::progress::Progress;
use crate::solve::point_constrained::solve_point_constrained;
use crate::stencil::domain::NONE;
use crate::stencil::hessian::hessian_triplets;
use crate::stencil::Domain;
use crate::voxel::Grid;
use crate::Result;
use glam::DVec3;
use rayon::prelude::*;

/// What the free bind computed besides the weights, for the report.
pub struct FreeReport {
    /// Nodes carrying unknowns.
    pub nodes: usize,
    /// Points whose cell has a corner outside the node set (outside the cage): those corners take mean
    /// value coordinates.
    pub points_mvc: usize,
}

/// The cell of x and its 8 (box index, trilinear weight) corners, or `None` outside the box.
fn cell(grid: &Grid, x: DVec3) -> Option<[(usize, f64); 8]> {
    let t = [0, 1, 2].map(|a| (x[a] - grid.origin[a]) / grid.h);
    let base = t.map(|v| v.floor() as i64);
    if (0..3).any(|a| base[a] < 0 || base[a] + 1 >= grid.dims[a] as i64) {
        return None;
    }
    let fr = [0, 1, 2].map(|a| t[a] - base[a] as f64);
    Some(std::array::from_fn(|c| {
        let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
        let w: f64 = (0..3).map(|a| if o[a] == 1 { fr[a] } else { 1.0 - fr[a] }).product();
        (grid.index(base[0] as usize + o[0], base[1] as usize + o[1], base[2] as usize + o[2]), w)
    }))
}

/// Weights of every point (see the module header). `inside[p]`: point p lies inside the cage.
pub fn stokes_free_weights(
    cage: &Cage,
    pts: &[DVec3],
    inside: &[bool],
    dom: &Domain,
    progress: &Progress,
    progress_span: (f64, f64),
) -> Result<(Vec<f64>, FreeReport)> {
    let grid = &dom.grid;
    let hcount = cage.vertices.len();
    let mut code = vec![NONE; grid.len()];
    let mut nodes = 0u32;
    let mut add = |b: usize, code: &mut Vec<u32>| {
        if code[b] == NONE {
            code[b] = nodes;
            nodes += 1;
        }
    };
    for &b in dom.interior.iter().chain(&dom.exterior) {
        add(b as usize, &mut code);
    }
    // Handles: the vertices the faces use (a welded duplicate would repeat its twin's constraint).
    let mut used = vec![false; hcount];
    for t in &cage.triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    let vertex_cells: Vec<Option<[(usize, f64); 8]>> =
        cage.vertices.iter().zip(&used).map(|(c, &u)| if u { cell(grid, *c) } else { None }).collect();
    for cs in vertex_cells.iter().flatten() {
        cs.iter().for_each(|&(b, _)| add(b, &mut code));
    }
    for (p, _) in pts.iter().zip(inside).filter(|(_, &ins)| ins) {
        if let Some(cs) = cell(grid, *p) {
            cs.iter().for_each(|&(b, _)| add(b, &mut code));
        }
    }
    let n = nodes as usize;
    progress.check()?;
    let lower = hessian_triplets(grid, &code);
    // Constraint rows in handle order; unused vertices get no row and a zero column.
    let handles: Vec<usize> = (0..hcount).filter(|&l| vertex_cells[l].is_some()).collect();
    let constraints: Vec<Vec<(usize, f64)>> = handles
        .iter()
        .map(|&l| vertex_cells[l].expect("filtered").iter().map(|&(b, w)| (code[b] as usize, w)).collect())
        .collect();
    let pc = solve_point_constrained(n, &lower, &constraints, progress, progress_span)?;
    drop(lower);
    // U = Z S⁻¹: every handle's field at every node.
    let u = &pc.z * &pc.s_inv;
    drop(pc);
    let mut w = vec![0.0; pts.len() * hcount];
    let points_mvc = w
        .par_chunks_mut(hcount)
        .zip(pts.par_iter())
        .map_init(
            || (vec![(0.0, DVec3::ZERO); hcount], vec![0.0; hcount]),
            |(scratch, at_corner), (row, p)| {
                let t = [0, 1, 2].map(|a| (p[a] - grid.origin[a]) / grid.h);
                let base = t.map(|v| v.floor() as i64);
                let mut off_set = 0;
                for c in 0..8 {
                    let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1].map(|v| v as i64);
                    let q = [0, 1, 2].map(|a| base[a] + o[a]);
                    let tw: f64 = (0..3).map(|a| if o[a] == 1 { t[a] - base[a] as f64 } else { 1.0 - t[a] + base[a] as f64 }).product();
                    let in_box = (0..3).all(|a| q[a] >= 0 && (q[a] as usize) < grid.dims[a]);
                    let id = if in_box { code[grid.index(q[0] as usize, q[1] as usize, q[2] as usize)] } else { NONE };
                    if id != NONE {
                        for (j, &l) in handles.iter().enumerate() {
                            row[l] += tw * u[(id as usize, j)];
                        }
                    } else {
                        // Off the node set (outside the cage): mean value coordinates at the corner, so the
                        // interpolant stays continuous and exact (both node functions reproduce affine maps).
                        mvc::mvc_into(cage, grid.position(q[0], q[1], q[2]), at_corner, scratch);
                        row.iter_mut().zip(at_corner.iter()).for_each(|(r, m)| *r += tw * m);
                        off_set = 1;
                    }
                }
                off_set
            },
        )
        .sum();
    Ok((w, FreeReport { nodes: n, points_mvc }))
}
