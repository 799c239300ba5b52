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

use crate::grid_form::GridForm;
use crate::kernels::mvc;
use crate::base::Cage;
use crate::progress::Progress;
use crate::solve::point_constrained::solve_point_constrained;
use crate::stencil::domain::NONE;
use crate::stencil::hessian::hessian_triplets;
use crate::stencil::Domain;
use crate::voxel::Grid;
use crate::Result;
use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;

/// What the free bind computed besides the weights, for the report.
pub struct FreeReport {
    /// Nodes carrying unknowns.
    pub nodes: usize,
    /// Points whose cell has a corner outside the node set (outside the cage): those corners take mean
    /// value coordinates.
    pub points_mvc: usize,
}

/// The 8 (box index, trilinear weight) corners of the cell holding x, or `None` where the cell leaves the box.
fn cell(grid: &Grid, x: DVec3) -> Option<[(usize, f64); 8]> {
    let mut out = [(0, 0.0); 8];
    for (o, (q, w)) in out.iter_mut().zip(grid.cell_corners(x)) {
        *o = (grid.box_index(q)?, w);
    }
    Some(out)
}

/// Weights of every point (see the module header), dense: points x handles, row-major.
pub fn stokes_free_weights(free: &FreeBind) -> Result<(Vec<f64>, FreeReport)> {
    let (solved, n) = solve_free(free)?;
    let FreeBind { cage, pts, dom, .. } = *free;
    let FreeSolved { code, handles, u } = &solved;
    let (grid, hcount) = (&dom.grid, cage.vertices.len());
    let mut w = vec![0.0; pts.len() * hcount];
    let points_mvc = w
        .par_chunks_mut(hcount)
        .zip(pts.par_iter())
        .map_init(
            || (vec![(0.0, DVec3::ZERO); hcount], vec![0.0; hcount]),
            |(scratch, at_corner), (row, p)| {
                let mut off_set = 0;
                for (q, tw) in grid.cell_corners(*p) {
                    let id = grid.box_index(q).map_or(NONE, |b| code[b]);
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

/// The same weights in grid form (`grid_form.rs`): the nodes the points' cells use, each with its solved
/// row, or mean value coordinates where the node is off the node set.
pub fn stokes_free_grid_form(free: &FreeBind) -> Result<(GridForm, FreeReport)> {
    let (solved, n) = solve_free(free)?;
    let FreeBind { cage, pts, dom, .. } = *free;
    let FreeSolved { code, handles, u } = &solved;
    let (grid, hcount) = (&dom.grid, cage.vertices.len());
    #[derive(Clone, Copy)]
    enum Node {
        Solved(u32),
        Off([i64; 3]),
    }
    let mut ids: HashMap<[i64; 3], u32> = HashMap::new();
    let mut nodes: Vec<Node> = Vec::new();
    let mut corners = Vec::with_capacity(pts.len());
    let mut coefficients = Vec::with_capacity(pts.len());
    let mut points_mvc = 0;
    for p in pts {
        let (mut js, mut ts, mut off_set) = ([0u32; 8], [0.0; 8], false);
        for (k, (q, tw)) in grid.cell_corners(*p).into_iter().enumerate() {
            let id = grid.box_index(q).map_or(NONE, |b| code[b]);
            off_set |= id == NONE;
            js[k] = *ids.entry(q).or_insert_with(|| {
                nodes.push(if id != NONE { Node::Solved(id) } else { Node::Off(q) });
                nodes.len() as u32 - 1
            });
            ts[k] = tw;
        }
        points_mvc += off_set as usize;
        corners.push(js);
        coefficients.push(ts);
    }
    let mut node_weights = ndarray::Array2::zeros((nodes.len(), hcount));
    node_weights.as_slice_mut().expect("row-major").par_chunks_mut(hcount.max(1)).zip(nodes.par_iter()).for_each_init(
        || vec![(0.0, DVec3::ZERO); hcount],
        |scratch, (row, node)| match *node {
            Node::Solved(id) => handles.iter().enumerate().for_each(|(j, &l)| row[l] = u[(id as usize, j)]),
            Node::Off(q) => mvc::mvc_into(cage, grid.position(q[0], q[1], q[2]), row, scratch),
        },
    );
    let mut box_of = vec![0usize; n];
    for (b, &c) in code.iter().enumerate().filter(|(_, &c)| c != NONE) {
        box_of[c as usize] = b;
    }
    let node_positions = nodes
        .iter()
        .map(|node| match *node {
            Node::Solved(id) => {
                let [i, j, k] = grid.coords(box_of[id as usize]);
                grid.position(i as i64, j as i64, k as i64).to_array()
            }
            Node::Off(q) => grid.position(q[0], q[1], q[2]).to_array(),
        })
        .collect();
    Ok((GridForm { corners, coefficients, node_weights, node_positions }, FreeReport { nodes: n, points_mvc }))
}

/// What the free bind works from: the cage, the points and which lie outside it, the voxel domain, the
/// progress (and the span of the bar it fills), and `fits`, which judges the factorisation's memory
/// before it is allocated (see `solve_point_constrained`).
#[derive(Clone, Copy)]
pub struct FreeBind<'a> {
    pub cage: &'a Cage,
    pub pts: &'a [DVec3],
    pub outside: &'a [bool],
    pub dom: &'a Domain,
    pub progress: &'a Progress<'a>,
    pub progress_span: (f64, f64),
    pub fits: &'a dyn Fn(usize, usize) -> Result<()>,
}

/// The solve both forms share: the node set (`code`: box index → node, NONE off the set), the handles
/// that carry a constraint, and U (nodes x those handles); with the number of nodes.
struct FreeSolved {
    code: Vec<u32>,
    handles: Vec<usize>,
    u: faer::Mat<f64>,
}

fn solve_free(free: &FreeBind) -> Result<(FreeSolved, usize)> {
    let FreeBind { cage, pts, outside, dom, progress, progress_span, fits } = *free;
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
    for (p, _) in pts.iter().zip(outside).filter(|(_, &out)| !out) {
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
    let pc = solve_point_constrained(n, &lower, &constraints, progress, progress_span, fits)?;
    drop(lower);
    // U = Z S⁻¹: every handle's field at every node.
    let u = &pc.z * &pc.s_inv;
    drop(pc);
    Ok((FreeSolved { code, handles, u }, n))
}
