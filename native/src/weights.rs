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
        let mut extra_map: HashMap<[i64; 3], u32> = HashMap::new();
        let mut extra = Vec::new();
        let mut corners = Vec::with_capacity(points.len());
        let (mut all_int, mut none_int) = (0, 0);
        for p in points {
            let mut cs = [(Corner::Extra(0), 0.0); 8];
            let mut n_int = 0;
            for (c, (q, w)) in g.cell_corners(*p).into_iter().enumerate() {
                let code = g.box_index(q).map_or(NONE, |b| dom.code[b]);
                let corner = if code == NONE {
                    let next = extra.len() as u32;
                    let id = *extra_map.entry(q).or_insert_with(|| {
                        extra.push(q);
                        next
                    });
                    Corner::Extra(id)
                } else if code & EXT != 0 {
                    Corner::Exterior(code & !EXT)
                } else {
                    n_int += 1;
                    Corner::Interior(code)
                };
                cs[c] = (corner, w);
            }
            if n_int == 8 {
                all_int += 1;
            } else if n_int == 0 {
                none_int += 1;
            }
            corners.push(cs);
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

    /// Contribution of all non-interior corners: points x handles, row-major.
    pub fn boundary_part(&self, bd: &BoundaryData, extra: &[f64]) -> Vec<f64> {
        let h = bd.handles;
        let mut w = vec![0.0; self.corners.len() * h];
        w.par_chunks_mut(h).zip(self.corners.par_iter()).for_each(|(row, cs)| {
            for &(c, t) in cs {
                match c {
                    Corner::Exterior(e) => {
                        let src = &bd.phi[e as usize * h..(e as usize + 1) * h];
                        row.iter_mut().zip(src).for_each(|(r, s)| *r += t * s);
                    }
                    Corner::Extra(e) => {
                        let src = &extra[e as usize * h..(e as usize + 1) * h];
                        row.iter_mut().zip(src).for_each(|(r, s)| *r += t * s);
                    }
                    Corner::Interior(_) => {}
                }
            }
        });
        w
    }

    /// Interior contribution of one solved block: points x LANES.
    pub fn interior_part(&self, phi: &[Row]) -> Vec<Row> {
        self.corners
            .iter()
            .map(|cs| {
                let mut acc = [0.0; LANES];
                for &(c, t) in cs {
                    if let Corner::Interior(i) = c {
                        let v = &phi[i as usize];
                        for l in 0..LANES {
                            acc[l] += t * v[l];
                        }
                    }
                }
                acc
            })
            .collect()
    }
}
