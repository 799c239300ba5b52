//! Steps 1 and 2 of Generate Cage: the offset distance field f(x) = d(x) − offset on a grid of step h,
//! solid inside the offset shell, and its zero set on the Kuhn subdivision of every cube (6 tetrahedra,
//! consistent across faces): a closed, oriented 2-manifold around every source point.

use crate::Result;
use crate::progress::Progress;
use glam::DVec3;
use std::collections::HashMap;

pub(super) struct Field {
    lo: DVec3,
    h: f64,
    pub(super) n: [usize; 3], // cells per axis; nodes are n + 1
    f: Vec<f64>,
}

impl Field {
    pub(super) fn new(pts: &[DVec3], lo: DVec3, hi: DVec3, h: f64, offset: f64, progress: &Progress) -> Result<Field> {
        let margin = offset + 3.0 * h;
        let lo = lo - DVec3::splat(margin);
        let ext = hi + DVec3::splat(margin) - lo;
        let n = [0, 1, 2].map(|a| ((ext[a] / h).ceil() as usize).max(2));
        let (nx, ny, nz) = (n[0] + 1, n[1] + 1, n[2] + 1);
        let cap = offset + 2.0 * h;
        let mut d = vec![cap; nx * ny * nz];
        let r = (cap / h).ceil() as i64;
        for (k, p) in pts.iter().enumerate() {
            if k % 4096 == 0 {
                progress.report(0.25 * k as f64 / pts.len() as f64)?;
            }
            let g = (*p - lo) / h;
            let (ci, cj, ck) = (g.x.round() as i64, g.y.round() as i64, g.z.round() as i64);
            for kk in (ck - r).max(0)..=(ck + r).min(nz as i64 - 1) {
                for jj in (cj - r).max(0)..=(cj + r).min(ny as i64 - 1) {
                    let row = (kk as usize * ny + jj as usize) * nx;
                    for ii in (ci - r).max(0)..=(ci + r).min(nx as i64 - 1) {
                        let q = lo + DVec3::new(ii as f64, jj as f64, kk as f64) * h;
                        let dist = (q - *p).length();
                        let cell = &mut d[row + ii as usize];
                        if dist < *cell {
                            *cell = dist;
                        }
                    }
                }
            }
        }
        // Level offset, nudged off zero so that no level-set vertex sits on a node.
        let mut f: Vec<f64> = d.iter().map(|&x| x - offset).collect();
        for v in &mut f {
            if v.abs() < 0.01 * h {
                *v = 0.01 * h;
            }
        }
        // Flood the outside from the border through positive nodes; what it cannot reach is inside.
        let mut outside = vec![false; f.len()];
        let mut stack = Vec::new();
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    if i == 0 || j == 0 || k == 0 || i == nx - 1 || j == ny - 1 || k == nz - 1 {
                        let id = (k * ny + j) * nx + i;
                        outside[id] = true;
                        stack.push(id);
                    }
                }
            }
        }
        while let Some(id) = stack.pop() {
            let (i, j, k) = (id % nx, (id / nx) % ny, id / (nx * ny));
            let mut visit = |nid: usize| {
                if !outside[nid] && f[nid] > 0.0 {
                    outside[nid] = true;
                    stack.push(nid);
                }
            };
            if i > 0 { visit(id - 1) }
            if i + 1 < nx { visit(id + 1) }
            if j > 0 { visit(id - nx) }
            if j + 1 < ny { visit(id + nx) }
            if k > 0 { visit(id - nx * ny) }
            if k + 1 < nz { visit(id + nx * ny) }
        }
        for (v, &o) in f.iter_mut().zip(&outside) {
            if !o && *v > 0.0 {
                *v = -h;
            }
        }
        Ok(Field { lo, h, n, f })
    }

    fn node(&self, i: usize, j: usize, k: usize) -> usize {
        (k * (self.n[1] + 1) + j) * (self.n[0] + 1) + i
    }

    fn pos(&self, id: usize) -> DVec3 {
        let (nx, ny) = (self.n[0] + 1, self.n[1] + 1);
        let (i, j, k) = (id % nx, (id / nx) % ny, id / (nx * ny));
        self.lo + DVec3::new(i as f64, j as f64, k as f64) * self.h
    }

    /// Marching tetrahedra on the Kuhn subdivision; triangles oriented from negative to positive.
    pub(super) fn level_set(&self) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        const PERMS: [[usize; 3]; 6] = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
        let mut verts = Vec::new();
        let mut on_edge: HashMap<(usize, usize), u32> = HashMap::new();
        let mut tris = Vec::new();
        let mut vertex = |a: usize, b: usize, verts: &mut Vec<DVec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *on_edge.entry(key).or_insert_with(|| {
                let (fa, fb) = (self.f[key.0], self.f[key.1]);
                let t = fa / (fa - fb);
                verts.push(self.pos(key.0).lerp(self.pos(key.1), t));
                (verts.len() - 1) as u32
            })
        };
        for k in 0..self.n[2] {
            for j in 0..self.n[1] {
                for i in 0..self.n[0] {
                    let corner = |o: [usize; 3]| self.node(i + o[0], j + o[1], k + o[2]);
                    let c0 = corner([0, 0, 0]);
                    let c7 = corner([1, 1, 1]);
                    let (mut any_neg, mut any_pos) = (false, false);
                    for o in 0..8 {
                        let v = self.f[corner([o & 1, (o >> 1) & 1, o >> 2])];
                        any_neg |= v < 0.0;
                        any_pos |= v > 0.0;
                    }
                    if !(any_neg && any_pos) {
                        continue;
                    }
                    for p in PERMS {
                        let mut o = [0usize; 3];
                        o[p[0]] = 1;
                        let c1 = corner(o);
                        o[p[1]] = 1;
                        let c2 = corner(o);
                        let tet = [c0, c1, c2, c7];
                        let neg: Vec<usize> = tet.iter().copied().filter(|&v| self.f[v] < 0.0).collect();
                        let pos: Vec<usize> = tet.iter().copied().filter(|&v| self.f[v] > 0.0).collect();
                        let outward = self.centroid(&pos) - self.centroid(&neg);
                        match neg.len() {
                            1 | 3 => {
                                let (one, three) = if neg.len() == 1 { (neg[0], &pos) } else { (pos[0], &neg) };
                                let t = [0, 1, 2].map(|m| vertex(one, three[m], &mut verts));
                                push_oriented(&mut tris, &verts, t, outward);
                            }
                            2 => {
                                // A quad with corners on edges n0p0, n0p1, n1p1, n1p0, split along one diagonal.
                                let q = [
                                    vertex(neg[0], pos[0], &mut verts),
                                    vertex(neg[0], pos[1], &mut verts),
                                    vertex(neg[1], pos[1], &mut verts),
                                    vertex(neg[1], pos[0], &mut verts),
                                ];
                                push_oriented(&mut tris, &verts, [q[0], q[1], q[2]], outward);
                                push_oriented(&mut tris, &verts, [q[0], q[2], q[3]], outward);
                            }
                            _ => {}
                        }
                    }
                }
            }
        }
        (verts, tris)
    }

    fn centroid(&self, ids: &[usize]) -> DVec3 {
        ids.iter().map(|&i| self.pos(i)).sum::<DVec3>() / ids.len() as f64
    }
}

fn push_oriented(tris: &mut Vec<[u32; 3]>, verts: &[DVec3], t: [u32; 3], outward: DVec3) {
    let [a, b, c] = t.map(|i| verts[i as usize]);
    if (b - a).cross(c - a).dot(outward) >= 0.0 {
        tris.push(t);
    } else {
        tris.push([t[0], t[2], t[1]]);
    }
}

