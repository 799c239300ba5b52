//! Step 3 of Generate Cage: quadric edge collapses down to the target vertex count, cheapest first, each
//! taken only if `admissible.rs` accepts it.

use super::buckets::Buckets;
use super::quadric::Quadric;
use crate::Result;
use crate::progress::Progress;
use glam::DVec3;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

#[derive(PartialEq)]
struct Candidate {
    cost: f64,
    u: u32,
    v: u32,
    stamp: (u32, u32),
}
impl Eq for Candidate {}
impl Ord for Candidate {
    fn cmp(&self, o: &Self) -> Ordering {
        o.cost.total_cmp(&self.cost) // min-heap
    }
}
impl PartialOrd for Candidate {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}


pub(super) struct Decimator<'a> {
    pub(super) pos: &'a mut Vec<DVec3>,
    pub(super) faces: Vec<[u32; 3]>,
    pub(super) alive: Vec<bool>,
    pub(super) vfaces: Vec<Vec<u32>>,
    pub(super) quadric: Vec<Quadric>,
    pub(super) stamp: Vec<u32>,
    pub(super) live_vertices: usize,
    pub(super) points: &'a [DVec3],
    pub(super) point_grid: Buckets,
    pub(super) face_grid: Buckets,
    pub(super) face_grid_built_at: usize,
    pub(super) min_clear: f64,
    pub(super) seen: Vec<u32>,
    pub(super) seen_mark: u32,
}

impl<'a> Decimator<'a> {
    pub(super) fn new(pos: &'a mut Vec<DVec3>, faces: Vec<[u32; 3]>, points: &'a [DVec3], min_clear: f64, h: f64) -> Self {
        let nv = pos.len();
        let mut vfaces = vec![Vec::new(); nv];
        let mut quadric = vec![Quadric::default(); nv];
        for (fi, f) in faces.iter().enumerate() {
            for &v in f {
                vfaces[v as usize].push(fi as u32);
            }
            let [a, b, c] = f.map(|i| pos[i as usize]);
            let n = (b - a).cross(c - a);
            let area = 0.5 * n.length();
            if area > 0.0 {
                let n = n.normalize();
                let q = Quadric::plane(n, -n.dot(a), area);
                for &v in f {
                    quadric[v as usize] = quadric[v as usize].add(&q);
                }
            }
        }
        let mut point_grid = Buckets::new(2.0 * h);
        for (i, p) in points.iter().enumerate() {
            point_grid.insert(*p, *p, i as u32);
        }
        let nf = faces.len();
        let mut d = Decimator {
            pos,
            faces,
            alive: vec![true; nf],
            vfaces,
            quadric,
            stamp: vec![0; nv],
            live_vertices: nv,
            points,
            point_grid,
            face_grid: Buckets::new(h),
            face_grid_built_at: 0,
            min_clear,
            seen: vec![0; nf],
            seen_mark: 0,
        };
        d.rebuild_face_grid();
        d
    }

    pub(super) fn face_box(&self, f: usize) -> (DVec3, DVec3) {
        let [a, b, c] = self.faces[f].map(|i| self.pos[i as usize]);
        (a.min(b).min(c), a.max(b).max(c))
    }

    fn rebuild_face_grid(&mut self) {
        let live: Vec<usize> = (0..self.faces.len()).filter(|&f| self.alive[f]).collect();
        let mean_edge = live
            .iter()
            .map(|&f| {
                let [a, b, c] = self.faces[f].map(|i| self.pos[i as usize]);
                ((a - b).length() + (b - c).length() + (c - a).length()) / 3.0
            })
            .sum::<f64>()
            / live.len().max(1) as f64;
        self.face_grid = Buckets::new((2.0 * mean_edge).max(1e-12));
        for &f in &live {
            let (lo, hi) = self.face_box(f);
            self.face_grid.insert(lo, hi, f as u32);
        }
        self.face_grid_built_at = live.len();
    }

    fn edges_of(&self, v: u32) -> Vec<u32> {
        let mut out: Vec<u32> = self.vfaces[v as usize]
            .iter()
            .flat_map(|&f| self.faces[f as usize])
            .filter(|&w| w != v)
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    fn push(&self, heap: &mut BinaryHeap<Candidate>, u: u32, v: u32) {
        let q = self.quadric[u as usize].add(&self.quadric[v as usize]);
        let (pu, pv) = (self.pos[u as usize], self.pos[v as usize]);
        let best = q
            .optimum()
            .into_iter()
            .chain([pu, pv, (pu + pv) * 0.5])
            .map(|p| q.error(p))
            .fold(f64::INFINITY, f64::min);
        // Ties (flat regions) go to the shorter edge.
        let cost = best.max(0.0) + 1e-12 * (pu - pv).length_squared();
        heap.push(Candidate { cost, u, v, stamp: (self.stamp[u as usize], self.stamp[v as usize]) });
    }

    pub(super) fn run(&mut self, target: usize, progress: &Progress) -> Result<usize> {
        let start = self.live_vertices;
        let mut collapses = 0;
        // A collapse refused now may become possible once its neighbourhood has changed: when the queue
        // runs dry, queue every edge again, as long as the last round collapsed something.
        let mut last_round = usize::MAX;
        while self.live_vertices > target && collapses != last_round {
            last_round = collapses;
            let mut heap = BinaryHeap::new();
            for v in 0..self.pos.len() as u32 {
                if self.vfaces[v as usize].is_empty() {
                    continue;
                }
                for w in self.edges_of(v) {
                    if v < w {
                        self.push(&mut heap, v, w);
                    }
                }
            }
            while self.live_vertices > target {
                let Some(c) = heap.pop() else { break };
                if c.stamp != (self.stamp[c.u as usize], self.stamp[c.v as usize])
                    || self.vfaces[c.u as usize].is_empty()
                    || self.vfaces[c.v as usize].is_empty()
                {
                    continue;
                }
                if collapses % 64 == 0 {
                    let done = (start - self.live_vertices) as f64 / (start - target).max(1) as f64;
                    progress.report(0.35 + 0.6 * done)?;
                }
                if self.try_collapse(c.u, c.v) {
                    collapses += 1;
                    if self.live_faces_estimate() * 2 < self.face_grid_built_at {
                        self.rebuild_face_grid();
                    }
                    for w in self.edges_of(c.u) {
                        self.push(&mut heap, c.u, w);
                    }
                }
            }
        }
        Ok(collapses)
    }

    fn live_faces_estimate(&self) -> usize {
        // Closed triangle mesh: F = 2V − 4 + 4g; the vertex count tracks it closely enough.
        2 * self.live_vertices
    }

    /// Collapses edge (u, v) into u at the best admissible position; false if none is admissible.
    fn try_collapse(&mut self, u: u32, v: u32) -> bool {
        let (nu, nv) = (self.edges_of(u), self.edges_of(v));
        let common: Vec<u32> = nu.iter().copied().filter(|w| nv.binary_search(w).is_ok()).collect();
        let shared: Vec<u32> = self.vfaces[u as usize]
            .iter()
            .copied()
            .filter(|&f| self.faces[f as usize].contains(&v))
            .collect();
        // Link condition: the only common neighbours are the apexes of the two faces on the edge; and
        // never collapse a tetrahedron-sized piece.
        if shared.len() != 2 || common.len() != 2 || nu.len() + nv.len() <= 6 {
            return false;
        }
        let ring: Vec<u32> = {
            let mut r: Vec<u32> = self.vfaces[u as usize].iter().chain(&self.vfaces[v as usize]).copied().collect();
            r.sort_unstable();
            r.dedup();
            r
        };
        let moved: Vec<u32> = ring.iter().copied().filter(|f| !shared.contains(f)).collect();
        let q = self.quadric[u as usize].add(&self.quadric[v as usize]);
        let (pu, pv) = (self.pos[u as usize], self.pos[v as usize]);
        let mut options: Vec<DVec3> = q.optimum().into_iter().chain([(pu + pv) * 0.5, pu, pv]).collect();
        options.sort_by(|a, b| q.error(*a).total_cmp(&q.error(*b)));
        // Where the surface is convex every one of those moves it inwards, towards the mesh; also try the
        // midpoint pushed out along the ring's normal, so coarse cages can still form around round parts.
        let normal: DVec3 = ring
            .iter()
            .map(|&f| {
                let [a, b, c] = self.faces[f as usize].map(|i| self.pos[i as usize]);
                (b - a).cross(c - a)
            })
            .sum::<DVec3>()
            .normalize_or_zero();
        if normal != DVec3::ZERO {
            let len = (pu - pv).length();
            for k in [0.25, 0.5, 1.0] {
                options.push((pu + pv) * 0.5 + normal * (k * len));
            }
        }
        for x in options {
            if self.admissible(u, v, x, &ring, &moved) {
                self.apply(u, v, x, &shared, &moved, q);
                return true;
            }
        }
        false
    }

    pub(super) fn new_face(&self, f: u32, u: u32, v: u32, x: DVec3) -> [DVec3; 3] {
        self.faces[f as usize].map(|i| if i == u || i == v { x } else { self.pos[i as usize] })
    }


    fn apply(&mut self, u: u32, v: u32, x: DVec3, shared: &[u32], moved: &[u32], q: Quadric) {
        for &f in shared {
            self.alive[f as usize] = false;
            for &w in &self.faces[f as usize] {
                self.vfaces[w as usize].retain(|&g| g != f);
            }
        }
        for &f in moved {
            for i in self.faces[f as usize].iter_mut() {
                if *i == v {
                    *i = u;
                }
            }
        }
        let vf = std::mem::take(&mut self.vfaces[v as usize]);
        for f in vf {
            if self.alive[f as usize] && !self.vfaces[u as usize].contains(&f) {
                self.vfaces[u as usize].push(f);
            }
        }
        self.pos[u as usize] = x;
        self.quadric[u as usize] = q;
        self.live_vertices -= 1;
        self.stamp[u as usize] += 1;
        self.stamp[v as usize] += 1;
        for &f in moved {
            let (lo, hi) = self.face_box(f as usize);
            self.face_grid.insert(lo, hi, f);
        }
    }

    pub(super) fn compact(&self) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut map = vec![u32::MAX; self.pos.len()];
        let mut verts = Vec::new();
        let mut faces = Vec::new();
        for (f, t) in self.faces.iter().enumerate() {
            if !self.alive[f] {
                continue;
            }
            faces.push(t.map(|i| {
                if map[i as usize] == u32::MAX {
                    map[i as usize] = verts.len() as u32;
                    verts.push(self.pos[i as usize]);
                }
                map[i as usize]
            }));
        }
        (verts, faces)
    }
}

