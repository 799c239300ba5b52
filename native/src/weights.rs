//! Weights stage: trilinear sampling of the solved fields at the points (mesh vertices).
//!
//! Each point reads the 8 corners of its grid cell. Interior corners take the solved value; every other
//! corner takes the boundary data, i.e. the boundary function itself (mean value coordinates, or the hat
//! at the closest cage point for clamped data) evaluated at that corner. The grid is treated as extending
//! without end, so points near or outside the cage, even outside the grid box, get well-defined weights
//! that vary continuously and, with mean value data, stay exactly linearly precise. Exterior corners are
//! never dropped and renormalised away: that would break linear precision.

use crate::boundary::BoundaryData;
use crate::grid_form::GridForm;
use crate::kernels::mvc;
use crate::base::Cage;
use crate::stencil::domain::{Domain, EXT, NONE};
use glam::DVec3;
use rayon::prelude::*;
use std::collections::HashMap;

#[derive(Debug, Clone, Copy)]
pub enum Corner {
    Interior(u32),
    Exterior(u32),
    Extra(u32),
}

/// Where each point's 8 corners live, and their trilinear weights.
pub struct SamplePlan {
    pub corners: Vec<[(Corner, f64); 8]>,
    /// Box-free grid coordinates of the corners that are neither interior nor in the exterior layer.
    pub extra: Vec<[i64; 3]>,
    pub all_interior: usize,
    pub none_interior: usize,
}

impl SamplePlan {
    pub fn new(dom: &Domain, points: &[DVec3]) -> SamplePlan {
        let g = &dom.grid;
        // In parallel: each corner's code, or its grid coordinates where it is neither interior nor in the
        // exterior layer (rare: points outside the cage's grid box); those are numbered after, serially.
        let mut corners: Vec<[(Corner, f64); 8]> = points
            .par_iter()
            .map(|p| {
                let mut cs = [(Corner::Extra(u32::MAX), 0.0); 8];
                for (c, (q, w)) in g.cell_corners(*p).into_iter().enumerate() {
                    let code = g.box_index(q).map_or(NONE, |b| dom.code[b]);
                    cs[c] = (
                        if code == NONE {
                            Corner::Extra(u32::MAX)
                        } else if code & EXT != 0 {
                            Corner::Exterior(code & !EXT)
                        } else {
                            Corner::Interior(code)
                        },
                        w,
                    );
                }
                cs
            })
            .collect();
        let mut extra_map: HashMap<[i64; 3], u32> = HashMap::new();
        let mut extra = Vec::new();
        let (mut all_int, mut none_int) = (0, 0);
        for (p, cs) in points.iter().zip(corners.iter_mut()) {
            let n_int = cs.iter().filter(|(c, _)| matches!(c, Corner::Interior(_))).count();
            if cs.iter().any(|(c, _)| matches!(c, Corner::Extra(_))) {
                let cell = g.cell_corners(*p);
                for (c, (corner, _)) in cs.iter_mut().enumerate() {
                    if let Corner::Extra(id) = corner {
                        let q = cell[c].0;
                        let next = extra.len() as u32;
                        *id = *extra_map.entry(q).or_insert_with(|| {
                            extra.push(q);
                            next
                        });
                    }
                }
            }
            if n_int == 8 {
                all_int += 1;
            } else if n_int == 0 {
                none_int += 1;
            }
        }
        SamplePlan { corners, extra, all_interior: all_int, none_interior: none_int }
    }

    /// Every point's weights in one pass over the points (in parallel): each row is the trilinear sum over
    /// its 8 corners of the solved values (interior corners: `interior`, node-major, as `solve::Solved::phi`)
    /// and the boundary values (exterior and extra corners). With `polish` (the cage and the points), each
    /// row is also projected onto Σ w = 1, Σ w c = p as it is written, and the per-row figures [|Σ w − 1|
    /// before it, the linear precision defect |Σ w c − p| over the cage diagonal before it, the largest
    /// change of a weight] come back folded by `max` (NaN as infinity). Returns the points x handles
    /// matrix, row-major.
    ///
    /// Each row is written once, from 8 contiguous corner rows, and never read back: building the
    /// boundary part first and adding each block of lanes after it walked the (points x handles) matrix
    /// once per block (4.6 s of a 1,000,000 point bind at 110 handles), and adding the boundary corners
    /// to a stored row and polishing it after read every row back twice more. The projection
    /// needs the row's moments [Σ w (c − c̄); Σ w]; they are linear in the row, so they are the trilinear
    /// sum of its corners' moments, computed once per node.
    pub fn sample_rows(&self, bd: &BoundaryData, extra: &[f64], interior: &[f64], polish: Option<(&Cage, &[DVec3])>) -> (Vec<f64>, [f64; 3]) {
        let h = bd.handles;
        let sources = Sources { interior, exterior: &bd.phi, extra, h };
        let moments = polish.map(|(cage, _)| CornerMoments::new(cage, &sources));
        let diag = polish.map_or(1.0, |(cage, _)| cage.diagonal());
        let mut w = crate::memory::populated_zeros(self.corners.len() * h);
        let stats = w
            .par_chunks_mut(h.max(1))
            .zip(self.corners.par_iter())
            .enumerate()
            .map(|(p, (row, cs))| match (polish, &moments) {
                (Some((cage, points)), Some(m)) => {
                    let (res, figures) = m.residuals(cage, cs, points[p], diag);
                    let change = sample_row(row, cs, &sources, Some((cage, res)));
                    [figures[0], figures[1], change].map(nan_as_infinity)
                }
                _ => {
                    sample_row(row, cs, &sources, None);
                    [0.0; 3]
                }
            })
            .reduce(|| [0.0; 3], max3);
        (w, stats)
    }
}

impl SamplePlan {
    /// The grid form (see `grid_form.rs`) instead of the rows: the nodes the points' cells use, numbered
    /// in the order the points first reach them, each with its row of solved values or boundary data
    /// (as [`SamplePlan::sample_rows`] reads them) and its position.
    pub fn grid_form(&self, dom: &Domain, bd: &BoundaryData, extra: &[f64], interior: &[f64]) -> GridForm {
        let h = bd.handles;
        let sources = Sources { interior, exterior: &bd.phi, extra, h };
        let mut ids = [vec![u32::MAX; dom.n()], vec![u32::MAX; dom.exterior.len()], vec![u32::MAX; self.extra.len()]];
        let mut nodes: Vec<Corner> = Vec::new();
        let mut corners = Vec::with_capacity(self.corners.len());
        let mut coefficients = Vec::with_capacity(self.corners.len());
        for cs in &self.corners {
            let mut js = [0u32; 8];
            for (j, &(c, _)) in js.iter_mut().zip(cs) {
                let slot = match c {
                    Corner::Interior(i) => &mut ids[0][i as usize],
                    Corner::Exterior(e) => &mut ids[1][e as usize],
                    Corner::Extra(x) => &mut ids[2][x as usize],
                };
                if *slot == u32::MAX {
                    *slot = nodes.len() as u32;
                    nodes.push(c);
                }
                *j = *slot;
            }
            corners.push(js);
            coefficients.push(std::array::from_fn(|k| cs[k].1));
        }
        drop(ids);
        let mut node_weights = ndarray::Array2::zeros((nodes.len(), h));
        node_weights
            .as_slice_mut()
            .expect("row-major")
            .par_chunks_mut(h.max(1))
            .zip(nodes.par_iter())
            .for_each(|(row, &c)| row.copy_from_slice(sources.row(c)));
        let g = &dom.grid;
        let at_box = |b: u32| {
            let [i, j, k] = g.coords(b as usize);
            g.position(i as i64, j as i64, k as i64).to_array()
        };
        let node_positions = nodes
            .iter()
            .map(|&c| match c {
                Corner::Interior(i) => at_box(dom.interior[i as usize]),
                Corner::Exterior(e) => at_box(dom.exterior[e as usize]),
                Corner::Extra(x) => {
                    let q = self.extra[x as usize];
                    g.position(q[0], q[1], q[2]).to_array()
                }
            })
            .collect();
        GridForm { corners, coefficients, node_weights, node_positions }
    }
}

/// Where each kind of corner finds its row of `h` values.
struct Sources<'a> {
    interior: &'a [f64],
    exterior: &'a [f64],
    extra: &'a [f64],
    h: usize,
}

impl Sources<'_> {
    #[inline]
    fn row(&self, c: Corner) -> &[f64] {
        let (values, i) = match c {
            Corner::Interior(i) => (self.interior, i),
            Corner::Exterior(e) => (self.exterior, e),
            Corner::Extra(e) => (self.extra, e),
        };
        &values[i as usize * self.h..(i as usize + 1) * self.h]
    }
}

/// Per node, [Σ_l φ_l (c_l − c̄); Σ_l φ_l] of the row a corner there contributes.
struct CornerMoments {
    interior: Vec<[f64; 4]>,
    exterior: Vec<[f64; 4]>,
    extra: Vec<[f64; 4]>,
}

impl CornerMoments {
    fn new(cage: &Cage, s: &Sources) -> Self {
        let rows = |values: &[f64]| -> Vec<[f64; 4]> { values.par_chunks(s.h.max(1)).map(|r| mvc::moments(cage, r)).collect() };
        CornerMoments { interior: rows(s.interior), exterior: rows(s.exterior), extra: rows(s.extra) }
    }

    /// The polish's residuals of one point's row from its corners' moments ([`polish_residuals`]),
    /// before the row exists.
    fn residuals(&self, cage: &Cage, cs: &[(Corner, f64); 8], p: DVec3, diag: f64) -> ([f64; 4], [f64; 2]) {
        let mut m = [0.0; 4];
        for &(c, t) in cs {
            let mc = match c {
                Corner::Interior(i) => &self.interior[i as usize],
                Corner::Exterior(e) => &self.exterior[e as usize],
                Corner::Extra(e) => &self.extra[e as usize],
            };
            for a in 0..4 {
                m[a] += t * mc[a];
            }
        }
        polish_residuals(cage, m, p, diag)
    }
}

/// From a row's moments m = [Σ w (c − c̄); Σ w] at the point p: the residuals of the identities Σ w c = p,
/// Σ w = 1 that `mvc::correct` removes, and the row's [|Σ w − 1|, linear precision defect |Σ w c − p| over
/// the cage diagonal `diag`, passed in: it is a pass over the cage]. Shared by the polish folded into sampling and the one over finished rows.
pub(crate) fn polish_residuals(cage: &Cage, m: [f64; 4], p: DVec3, diag: f64) -> ([f64; 4], [f64; 2]) {
    let t = p - cage.centroid;
    let res = [m[0] - t.x, m[1] - t.y, m[2] - t.z, m[3] - 1.0];
    // Σ w c − p = Σ w (c − c̄) − (p − c̄) + (Σ w − 1) c̄ = res[0..3] + res[3] c̄.
    let defect = (DVec3::new(res[0], res[1], res[2]) + cage.centroid * res[3]).length() / diag;
    (res, [res[3].abs(), defect])
}

pub(crate) fn nan_as_infinity(v: f64) -> f64 {
    if v.is_nan() { f64::INFINITY } else { v }
}

/// Per-row figures folded by maximum (the sampling pass and the free stage's polish both reduce with it).
pub(crate) fn max3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])]
}

/// One point's row: w_l = Σ_k t_k r_k,l over its 8 corner rows, then, where `polish` gives the cage and
/// the row's residuals, the least-norm correction `mvc::correct` removes them with. Returns the largest
/// change the correction made.
#[inline(never)]
fn sample_row(row: &mut [f64], cs: &[(Corner, f64); 8], s: &Sources, polish: Option<(&Cage, [f64; 4])>) -> f64 {
    let r: [&[f64]; 8] = std::array::from_fn(|k| s.row(cs[k].0));
    let t: [f64; 8] = std::array::from_fn(|k| cs[k].1);
    sum_corners(row, r, t);
    polish.map_or(0.0, |(cage, res)| mvc::correct(cage, res, row))
}

/// row = Σ_k t_k r_k (the AVX2 copy where the CPU has it): one pass per corner, each a plain loop that
/// vectorises, the row staying in L1 between them (880 bytes at 110 handles); a sum over the 8 corners
/// inside one loop over the entries stayed scalar.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn sum_corners(row: &mut [f64], r: [&[f64]; 8], t: [f64; 8]) {
    let h = row.len();
    let r = r.map(|x| &x[..h]);
    for (w, &a) in row.iter_mut().zip(r[0]) {
        *w = t[0] * a;
    }
    for k in 1..8 {
        let tk = t[k];
        for (w, &a) in row.iter_mut().zip(r[k]) {
            *w += tk * a;
        }
    }
}
