//! What an edge collapse must keep, checked in order of cost: the new faces are well shaped (no flip, no
//! sliver); every mesh vertex stays inside and at least the minimum clearance away; no other cage face
//! crosses a new face.
//!
//! Input: the collapse of edge (u, v) into u at position x, its one-ring `ring` (faces around u and v) and
//! the faces of the ring that survive it (`moved`). Output: whether the collapse keeps the cage valid.

use super::decimate::Decimator;
use crate::base::geometry::{point_triangle_distance, shared_vertex_overlap, solid_angle, triangles_intersect};
use glam::DVec3;
use std::f64::consts::{PI, TAU};

/// Smallest quality 2√3·area/Σ edge² of a new face (1 for an equilateral triangle): below it, a sliver.
const MIN_QUALITY: f64 = 0.03;
/// Smallest cosine between a face's normal before and after the collapse: below it, the face flipped or
/// folded (about 78°).
const MIN_NORMAL_COSINE: f64 = 0.2;
/// Mesh vertices near a collapse are checked in parallel above this many (below it threads cost more).
const PARALLEL_POINTS: usize = 2048;

type Tri = [DVec3; 3];

impl Decimator<'_> {
    pub(super) fn admissible(&mut self, u: u32, v: u32, x: DVec3, ring: &[u32], moved: &[u32]) -> bool {
        let Some(new_tris) = self.well_shaped(u, v, x, moved) else { return false };
        let (lo, hi) = self.ring_box(x, ring);
        self.keeps_mesh_inside(x, ring, &new_tris, lo, hi) && self.crosses_no_face(u, v, ring, moved, &new_tris, lo, hi)
    }

    /// The bounding box of the ring and the new position.
    fn ring_box(&self, x: DVec3, ring: &[u32]) -> (DVec3, DVec3) {
        let (mut lo, mut hi) = (x, x);
        for &f in ring {
            let (a, b) = self.face_box(f as usize);
            lo = lo.min(a);
            hi = hi.max(b);
        }
        (lo, hi)
    }

    /// The surviving faces at their new position, or None if one flips or becomes a sliver.
    fn well_shaped(&self, u: u32, v: u32, x: DVec3, moved: &[u32]) -> Option<Vec<Tri>> {
        let mut new_tris = Vec::with_capacity(moved.len());
        for &f in moved {
            let [a, b, c] = self.new_face(f, u, v, x);
            let [oa, ob, oc] = self.faces[f as usize].map(|i| self.pos[i as usize]);
            let n_new = (b - a).cross(c - a);
            let n_old = (ob - oa).cross(oc - oa);
            let l2 = (b - a).length_squared() + (c - b).length_squared() + (a - c).length_squared();
            let quality = 2.0 * 3f64.sqrt() * n_new.length() / l2.max(1e-300);
            if quality < MIN_QUALITY {
                return None;
            }
            if n_old.length() > 1e-14 * l2 && n_new.dot(n_old) < MIN_NORMAL_COSINE * n_new.length() * n_old.length() {
                return None;
            }
            new_tris.push([a, b, c]);
        }
        Some(new_tris)
    }

    /// No mesh vertex changes side (the winding number of the patch swap) or comes closer than the
    /// minimum clearance to a new face.
    fn keeps_mesh_inside(&self, x: DVec3, ring: &[u32], new_tris: &[Tri], lo: DVec3, hi: DVec3) -> bool {
        let pad = DVec3::splat(self.min_clear);
        let mut near = Vec::new();
        self.point_grid.query(lo - pad, hi + pad, &mut near);
        // Both patches, and so everything between them, lie in this ball; points beyond it (by more than
        // the clearance) can neither change side nor come too close.
        let centre = (lo + hi) * 0.5;
        let mut radius2: f64 = (x - centre).length_squared();
        for &f in ring {
            for &i in &self.faces[f as usize] {
                radius2 = radius2.max((self.pos[i as usize] - centre).length_squared());
            }
        }
        let reach = radius2.sqrt() + self.min_clear;
        let old_tris: Vec<Tri> = ring.iter().map(|&f| self.faces[f as usize].map(|i| self.pos[i as usize])).collect();
        // Per triangle: its box and area, for cheap bounds below.
        let boxed = |t: &Tri| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]), 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length());
        let new_info: Vec<_> = new_tris.iter().map(boxed).collect();
        let old_info: Vec<_> = old_tris.iter().map(boxed).collect();
        let points = self.points;
        let min_clear = self.min_clear;
        let violates = |&pi: &u32| -> bool {
            let p = points[pi as usize];
            if (p - centre).length_squared() > reach * reach {
                return false;
            }
            // A triangle's solid angle is at most min(2π, area / distance²), and the distance to its box
            // bounds the distance to it from below. The winding number changes by 0 or ±1 (4π), so when
            // the bound over both patches stays under 2π the side cannot have changed.
            let mut bound = 0.0;
            for (t, &(tlo, thi, area)) in new_tris.iter().zip(&new_info) {
                let gap2 = (tlo - p).max(p - thi).max(DVec3::ZERO).length_squared();
                if gap2 < min_clear * min_clear && point_triangle_distance(p, t[0], t[1], t[2]) < min_clear {
                    return true;
                }
                bound += if gap2 > 0.0 { (area / gap2).min(TAU) } else { TAU };
            }
            for &(tlo, thi, area) in &old_info {
                let gap2 = (tlo - p).max(p - thi).max(DVec3::ZERO).length_squared();
                bound += if gap2 > 0.0 { (area / gap2).min(TAU) } else { TAU };
            }
            if bound < TAU {
                return false;
            }
            let mut delta = 0.0;
            for t in new_tris {
                delta += solid_angle(p, t[0], t[1], t[2]);
            }
            for t in &old_tris {
                delta -= solid_angle(p, t[0], t[1], t[2]);
            }
            delta.abs() > PI
        };
        let bad = if near.len() > PARALLEL_POINTS {
            use rayon::prelude::*;
            near.par_iter().any(violates)
        } else {
            near.iter().any(violates)
        };
        !bad
    }

    /// No other live cage face crosses a new face (faces sharing a vertex with it: only away from it).
    #[allow(clippy::too_many_arguments)]
    fn crosses_no_face(&mut self, u: u32, v: u32, ring: &[u32], moved: &[u32], new_tris: &[Tri], lo: DVec3, hi: DVec3) -> bool {
        let mut cand = Vec::new();
        self.face_grid.query(lo, hi, &mut cand);
        self.seen_mark = self.seen_mark.wrapping_add(1);
        if self.seen_mark == 0 {
            self.seen.iter_mut().for_each(|s| *s = 0);
            self.seen_mark = 1;
        }
        for &g in &cand {
            let gi = g as usize;
            if !self.alive[gi] || self.seen[gi] == self.seen_mark {
                continue;
            }
            self.seen[gi] = self.seen_mark;
            let gf = self.faces[gi];
            if ring.contains(&g) {
                continue;
            }
            let (glo, ghi) = self.face_box(gi);
            if glo.cmpgt(hi).any() || ghi.cmplt(lo).any() {
                continue;
            }
            let gt = gf.map(|i| self.pos[i as usize]);
            for (&f, t) in moved.iter().zip(new_tris) {
                let (tlo, thi) = (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]));
                if glo.cmpgt(thi).any() || ghi.cmplt(tlo).any() {
                    continue;
                }
                let fv = self.faces[f as usize].map(|i| if i == v { u } else { i });
                let shares = gf.iter().filter(|i| fv.contains(i)).count();
                if shares == 0 && triangles_intersect(t, &gt) {
                    return false;
                }
                if shares == 1 && shared_vertex_overlap(t, &gt, fv, gf) {
                    return false;
                }
            }
        }
        true
    }
}
