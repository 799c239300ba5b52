//! Weights stage: trilinear sampling of the solved fields at the points (mesh vertices).
//!
//! Each point reads the 8 corners of its grid cell. Interior corners take the solved value; every other
//! corner takes the boundary data, i.e. the boundary function itself (mean value coordinates, or the hat
//! at the closest cage point for clamped data) evaluated at that corner. The grid is treated as extending
//! without end, so points near or outside the cage, even outside the grid box, get well-defined weights
//! that vary continuously and, with mean value data, stay exactly linearly precise. Exterior corners are
//! never dropped and renormalised away: that would break linear precision.

use crate::boundary::{values_into, BoundaryData, BoundaryKind};
use crate::mesh::Cage;
use crate::stencil::domain::{Domain, EXT, NONE};
use crate::stencil::Row;
use crate::stencil::LANES;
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

    /// Boundary values at the extra corners (φ only), for all handles.
    pub fn extra_values(&self, kind: BoundaryKind, cage: &Cage, dom: &Domain) -> Vec<f64> {
        let h = cage.vertices.len();
        let mut out = vec![0.0; self.extra.len() * h];
        out.par_chunks_mut(h.max(1)).zip(self.extra.par_iter()).for_each_init(
            || vec![(0.0, DVec3::ZERO); h],
            |s, (row, q)| values_into(kind, cage, dom.grid.position(q[0], q[1], q[2]), row, s),
        );
        out
    }

    /// Every point's weights in one pass over the points (in parallel): each row is the trilinear sum over
    /// its 8 corners of the solved values (interior corners, from every block) and the boundary values
    /// (exterior and extra corners); then `finish_row(point, row)` runs on the finished row (the polish) and
    /// its results are folded with `max` per component. Returns the points x handles matrix, row-major.
    ///
    /// One pass writes each row once, while it is in cache: building the boundary part first and adding each
    /// block of lanes after it walked the (points x handles) matrix once per block, 4.6 s of a 1,000,000
    /// point bind at 110 handles.
    pub fn sample_rows<F>(&self, bd: &BoundaryData, extra: &[f64], blocks: &[&[Row]], finish_row: F) -> (Vec<f64>, [f64; 3])
    where
        F: Fn(usize, &mut [f64]) -> [f64; 3] + Sync,
    {
        let h = bd.handles;
        let mut w = vec![0.0; self.corners.len() * h];
        let stats = w
            .par_chunks_mut(h.max(1))
            .zip(self.corners.par_iter())
            .enumerate()
            .map(|(p, (row, cs))| {
                sample_row(row, cs, bd, extra, blocks);
                finish_row(p, row)
            })
            .reduce(|| [0.0; 3], max3);
        (w, stats)
    }
}

/// Per-row figures folded by maximum (the sampling pass and the free stage's polish both reduce with it).
pub(crate) fn max3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])]
}

/// One point's row: the interior corners from every solved block, then the boundary corners.
#[inline(never)]
fn sample_row(row: &mut [f64], cs: &[(Corner, f64); 8], bd: &BoundaryData, extra: &[f64], blocks: &[&[Row]]) {
    let h = bd.handles;
    let mut inner = [(0usize, 0.0); 8];
    let mut k = 0;
    for &(c, t) in cs {
        if let Corner::Interior(i) = c {
            inner[k] = (i as usize, t);
            k += 1;
        }
    }
    // Block by block, the interior corners summed in registers and stored, not added: the
    // blocks cover the row, and a fresh row must be written before it is read (a first read
    // maps the shared zero page, and the write after it is a copy-on-write fault that
    // flushes every core's TLB: a third of this stage's time at a million points).
    for (b, phi) in blocks.iter().enumerate() {
        let mut acc = [0.0; LANES];
        for &(i, t) in &inner[..k] {
            let v = &phi[i];
            for l in 0..LANES {
                acc[l] += t * v[l];
            }
        }
        if (b + 1) * LANES <= h {
            // A full block: a fixed-size store the compiler keeps in registers (a slice of
            // run-time length went through memmove, 7% of the stage).
            let dst: &mut [f64; LANES] = (&mut row[b * LANES..(b + 1) * LANES]).try_into().expect("LANES entries");
            *dst = acc;
        } else {
            let dst = &mut row[b * LANES..];
            let n = dst.len();
            dst.copy_from_slice(&acc[..n]);
        }
    }
    if blocks.len() * LANES < h {
        row[blocks.len() * LANES..].fill(0.0);
    }
    for &(c, t) in cs {
        match c {
            Corner::Exterior(e) => axpy(row, t, &bd.phi[e as usize * h..(e as usize + 1) * h]),
            Corner::Extra(e) => axpy(row, t, &extra[e as usize * h..(e as usize + 1) * h]),
            Corner::Interior(_) => {}
        }
    }
}

#[inline]
fn axpy(y: &mut [f64], t: f64, x: &[f64]) {
    for (a, b) in y.iter_mut().zip(x) {
        *a += t * b;
    }
}
