//! Generate a cage around any point set (a mesh's vertices: closed or open, one piece or several).
//!
//! 1. f(x) = d(x) − offset on a grid of step h = 0.56·offset (< offset/√3), where d is the distance to
//!    the nearest mesh vertex or point sampled on a face at the grid step (capped a little beyond the
//!    offset). Nodes the offset shell encloses (found by a flood fill from the grid's border) are set
//!    negative, so the inside of a closed mesh is solid.
//! 2. The zero set of the piecewise-linear interpolant of f on the Kuhn subdivision of every cube
//!    (6 tetrahedra, consistent across faces): a closed, oriented 2-manifold. Each mesh vertex lies in
//!    tetrahedra whose corners are all within h·√3 < offset of it, so all negative: it is inside.
//! 3. Quadric edge collapses (Garland and Heckbert 1997) down to the target vertex count. A collapse is
//!    taken only if it keeps the link condition (still a manifold of the same genus), flips no face,
//!    makes no sliver, crosses no other cage face, and neither moves a mesh vertex across the surface
//!    (the change of winding number over the one-ring) nor brings the surface closer than half the
//!    offset to one. Quadrics keep vertices where the shape bends (limbs, ends) and spend few on flat
//!    or gently curved parts.
//!
//! Input: points (N x 3). Output: [`GeneratedCage`]: vertices (C x 3), triangles (F x 3, outward), report.

use crate::error::{Error, Result};
use crate::progress::Progress;
use glam::DVec3;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct CageOptions {
    /// Stop simplifying at this many vertices (8 to 1,000).
    pub target_vertices: usize,
    /// Distance of the cage from the mesh; `None`: 3% of the bounding-box diagonal.
    pub offset: Option<f64>,
    /// Most grid cells along the longest axis (bounds time and memory for tiny offsets).
    pub max_cells: usize,
}

impl Default for CageOptions {
    fn default() -> Self {
        CageOptions { target_vertices: 100, offset: None, max_cells: 160 }
    }
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct CageReport {
    pub vertices: usize,
    pub faces: usize,
    pub components: usize,
    pub genus: i64,
    /// Offset actually used (absolute, and over the diagonal); larger than asked when `max_cells` capped h.
    pub offset: f64,
    pub offset_over_diagonal: f64,
    /// Smallest distance from a mesh vertex to the cage (absolute, and over the diagonal).
    pub clearance: f64,
    pub clearance_over_diagonal: f64,
    pub grid: [usize; 3],
    pub level_set_vertices: usize,
    pub collapses: usize,
    pub seconds: f64,
    /// Distance field, level set, simplification.
    pub stage_seconds: [f64; 3],
    pub warnings: Vec<String>,
}

#[derive(Debug, Clone)]
pub struct GeneratedCage {
    pub vertices: Vec<[f64; 3]>,
    pub faces: Vec<[u32; 3]>,
    pub report: CageReport,
}

/// Builds a cage around `points`; see the module documentation.
///
/// ```
/// use stokes_cage::capture::generate_cage::{generate_cage, CageOptions};
/// let pts: Vec<[f64; 3]> = (0..200).map(|i| { let t = i as f64 * 0.1; [t.cos(), t.sin(), 0.01 * i as f64] }).collect();
/// let cage = generate_cage(&pts, &[], &CageOptions { target_vertices: 40, ..Default::default() }, &stokes_cage::progress::Progress::none()).unwrap();
/// assert!(cage.report.vertices <= 40 && cage.report.genus == 0);
/// ```
pub fn generate_cage(points: &[[f64; 3]], faces: &[Vec<u32>], opt: &CageOptions, progress: &Progress) -> Result<GeneratedCage> {
    let t0 = Instant::now();
    if points.is_empty() {
        return Err(Error::BadInput("generate a cage: the mesh has no vertices".into()));
    }
    if let Some(i) = points.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(Error::NonFinite { what: "mesh vertex", index: i });
    }
    if !(8..=1000).contains(&opt.target_vertices) {
        return Err(Error::BadOption(format!(
            "target vertices {} is out of range: use 8 to 1,000 (100 is a good default)",
            opt.target_vertices
        )));
    }
    let pts: Vec<DVec3> = points.iter().map(|p| DVec3::from_array(*p)).collect();
    let (lo, hi) = crate::mesh::cage::bbox(&pts);
    let diag = (hi - lo).length().max(1e-12);
    let mut offset = opt.offset.unwrap_or(0.03 * diag);
    if !(offset.is_finite() && offset > 0.0) {
        return Err(Error::BadOption(format!("cage offset {offset} must be a positive distance")));
    }
    let mut warnings = Vec::new();
    // h·√3 < offset puts every mesh vertex strictly inside (see step 2); cap the cell count.
    const STEP: f64 = 0.56;
    let mut h = STEP * offset;
    let longest = (hi - lo).max_element() + 2.0 * offset;
    if longest / h > opt.max_cells as f64 {
        h = longest / opt.max_cells as f64;
        let wanted = offset;
        offset = h / STEP;
        warnings.push(format!(
            "offset {wanted:.4} is below 1.8 grid cells at {} cells: used {offset:.4}",
            opt.max_cells
        ));
    }
    if let Some((fi, &i)) = faces.iter().enumerate().find_map(|(fi, f)| f.iter().find(|&&i| i as usize >= pts.len()).map(|i| (fi, i))) {
        return Err(Error::IndexOutOfRange { face: fi, index: i as i64, vertex_count: pts.len() });
    }
    // The offset surface is taken around the faces too (sampled at the grid step), so a mesh with large
    // faces gets a shell without holes between its vertices.
    let mut sources = pts.clone();
    for f in faces {
        for k in 1..f.len().saturating_sub(1) {
            let [a, b, c] = [f[0], f[k], f[k + 1]].map(|i| pts[i as usize]);
            let n = (((b - a).length().max((c - a).length()).max((c - b).length())) / h).ceil() as usize;
            for i in 0..=n {
                for j in 0..=(n - i) {
                    if (i == 0 && j == 0) || i == n || j == n {
                        continue;
                    }
                    sources.push(a + (b - a) * (i as f64 / n as f64) + (c - a) * (j as f64 / n as f64));
                }
            }
        }
    }
    let t_field = Instant::now();
    let field = Field::new(&sources, lo, hi, h, offset, progress)?;
    drop(sources);
    let field_s = t_field.elapsed().as_secs_f64();
    progress.report(0.25)?;
    let t_ls = Instant::now();
    let (mut verts, tris) = field.level_set();
    let level_set_s = t_ls.elapsed().as_secs_f64();
    if tris.is_empty() {
        return Err(Error::Internal("the offset surface came out empty".into()));
    }
    let level_set_vertices = verts.len();
    progress.report(0.35)?;
    let t_simplify = Instant::now();
    let mut dec = Decimator::new(&mut verts, tris, &pts, 0.5 * offset, h);
    let collapses = dec.run(opt.target_vertices, progress)?;
    let (vertices, faces) = dec.compact();
    let simplify_s = t_simplify.elapsed().as_secs_f64();
    let clearance = clearance(&vertices, &faces, &pts);
    let (components, euler) = topology(vertices.len(), &faces);
    let genus = (2 * components as i64 - euler) / 2;
    if vertices.len() > opt.target_vertices {
        warnings.push(format!(
            "stopped at {} vertices (target {}): no further collapse keeps the cage around the mesh; \
             lower the offset or raise the target",
            vertices.len(),
            opt.target_vertices
        ));
    }
    progress.report(1.0)?;
    let report = CageReport {
        vertices: vertices.len(),
        faces: faces.len(),
        components,
        genus,
        offset,
        offset_over_diagonal: offset / diag,
        clearance,
        clearance_over_diagonal: clearance / diag,
        grid: field.n,
        level_set_vertices,
        collapses,
        seconds: t0.elapsed().as_secs_f64(),
        stage_seconds: [field_s, level_set_s, simplify_s],
        warnings,
    };
    Ok(GeneratedCage { vertices: vertices.iter().map(|v| v.to_array()).collect(), faces, report })
}

/// Components and Euler characteristic V − E + F of a closed triangle mesh.
pub fn topology(nv: usize, faces: &[[u32; 3]]) -> (usize, i64) {
    let piece = crate::mesh::pieces::piece_of_vertex(nv, faces);
    let used: std::collections::HashSet<usize> = faces.iter().flatten().map(|&v| v as usize).collect();
    let components: std::collections::HashSet<usize> = used.iter().map(|&v| piece[v]).collect();
    let edges = faces.len() * 3 / 2;
    (components.len(), used.len() as i64 - edges as i64 + faces.len() as i64)
}

/// Smallest distance from any point to the triangles.
pub fn clearance(vertices: &[DVec3], faces: &[[u32; 3]], points: &[DVec3]) -> f64 {
    use rayon::prelude::*;
    points
        .par_iter()
        .map(|&p| {
            faces.iter().fold(f64::INFINITY, |m, f| {
                let [a, b, c] = f.map(|i| vertices[i as usize]);
                m.min(point_triangle_distance(p, a, b, c))
            })
        })
        .reduce(|| f64::INFINITY, f64::min)
}

fn point_triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let w = crate::boundary::hat::closest_barycentric(p, a, b, c);
    (a * w[0] + b * w[1] + c * w[2] - p).length()
}

/// Solid angle of triangle abc seen from p (van Oosterom and Strackee), signed by orientation.
fn solid_angle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (a, b, c) = (a - p, b - p, c - p);
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let det = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * det.atan2(den)
}

// ------------------------------------------------------------------------------------- level set

struct Field {
    lo: DVec3,
    h: f64,
    n: [usize; 3], // cells per axis; nodes are n + 1
    f: Vec<f64>,
}

impl Field {
    fn new(pts: &[DVec3], lo: DVec3, hi: DVec3, h: f64, offset: f64, progress: &Progress) -> Result<Field> {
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
    fn level_set(&self) -> (Vec<DVec3>, Vec<[u32; 3]>) {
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

// ------------------------------------------------------------------------------------ simplification

#[derive(Clone, Copy, Default)]
struct Quadric([f64; 10]); // symmetric 4x4: a² ab ac ad b² bc bd c² cd d²

impl Quadric {
    fn plane(n: DVec3, d: f64, w: f64) -> Quadric {
        let (a, b, c) = (n.x, n.y, n.z);
        Quadric([a * a, a * b, a * c, a * d, b * b, b * c, b * d, c * c, c * d, d * d].map(|x| x * w))
    }
    fn add(&self, o: &Quadric) -> Quadric {
        let mut q = self.0;
        for (x, y) in q.iter_mut().zip(o.0) {
            *x += y;
        }
        Quadric(q)
    }
    fn error(&self, p: DVec3) -> f64 {
        let q = &self.0;
        let (x, y, z) = (p.x, p.y, p.z);
        q[0] * x * x + 2.0 * q[1] * x * y + 2.0 * q[2] * x * z + 2.0 * q[3] * x + q[4] * y * y
            + 2.0 * q[5] * y * z + 2.0 * q[6] * y + q[7] * z * z + 2.0 * q[8] * z + q[9]
    }
    fn optimum(&self) -> Option<DVec3> {
        let q = &self.0;
        let m = glam::DMat3::from_cols(
            DVec3::new(q[0], q[1], q[2]),
            DVec3::new(q[1], q[4], q[5]),
            DVec3::new(q[2], q[5], q[7]),
        );
        let det = m.determinant();
        let scale = (q[0] + q[4] + q[7]).powi(3);
        if det.abs() <= 1e-9 * scale.max(1e-300) {
            return None;
        }
        Some(m.inverse() * -DVec3::new(q[3], q[6], q[8]))
    }
}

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

/// Uniform hash grid of boxes (points or faces), for neighbourhood queries.
struct Buckets {
    cell: f64,
    map: HashMap<(i64, i64, i64), Vec<u32>>,
}

impl Buckets {
    fn new(cell: f64) -> Self {
        Buckets { cell, map: HashMap::new() }
    }
    fn key(&self, p: DVec3) -> (i64, i64, i64) {
        let g = p / self.cell;
        (g.x.floor() as i64, g.y.floor() as i64, g.z.floor() as i64)
    }
    fn insert(&mut self, lo: DVec3, hi: DVec3, id: u32) {
        let (a, b) = (self.key(lo), self.key(hi));
        for i in a.0..=b.0 {
            for j in a.1..=b.1 {
                for k in a.2..=b.2 {
                    self.map.entry((i, j, k)).or_default().push(id);
                }
            }
        }
    }
    fn query(&self, lo: DVec3, hi: DVec3, out: &mut Vec<u32>) {
        let (a, b) = (self.key(lo), self.key(hi));
        for i in a.0..=b.0 {
            for j in a.1..=b.1 {
                for k in a.2..=b.2 {
                    if let Some(v) = self.map.get(&(i, j, k)) {
                        out.extend_from_slice(v);
                    }
                }
            }
        }
    }
}

struct Decimator<'a> {
    pos: &'a mut Vec<DVec3>,
    faces: Vec<[u32; 3]>,
    alive: Vec<bool>,
    vfaces: Vec<Vec<u32>>,
    quadric: Vec<Quadric>,
    stamp: Vec<u32>,
    live_vertices: usize,
    points: &'a [DVec3],
    point_grid: Buckets,
    face_grid: Buckets,
    face_grid_built_at: usize,
    min_clear: f64,
    seen: Vec<u32>,
    seen_mark: u32,
}

impl<'a> Decimator<'a> {
    fn new(pos: &'a mut Vec<DVec3>, faces: Vec<[u32; 3]>, points: &'a [DVec3], min_clear: f64, h: f64) -> Self {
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

    fn face_box(&self, f: usize) -> (DVec3, DVec3) {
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

    fn run(&mut self, target: usize, progress: &Progress) -> Result<usize> {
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

    fn new_face(&self, f: u32, u: u32, v: u32, x: DVec3) -> [DVec3; 3] {
        self.faces[f as usize].map(|i| if i == u || i == v { x } else { self.pos[i as usize] })
    }

    fn admissible(&mut self, u: u32, v: u32, x: DVec3, ring: &[u32], moved: &[u32]) -> bool {
        // No flipped faces, no slivers.
        let mut lo = x;
        let mut hi = x;
        for &f in ring {
            let (a, b) = self.face_box(f as usize);
            lo = lo.min(a);
            hi = hi.max(b);
        }
        let mut new_tris = Vec::with_capacity(moved.len());
        for &f in moved {
            let [a, b, c] = self.new_face(f, u, v, x);
            let [oa, ob, oc] = self.faces[f as usize].map(|i| self.pos[i as usize]);
            let n_new = (b - a).cross(c - a);
            let n_old = (ob - oa).cross(oc - oa);
            let l2 = (b - a).length_squared() + (c - b).length_squared() + (a - c).length_squared();
            let quality = 2.0 * 3f64.sqrt() * n_new.length() / l2.max(1e-300);
            if quality < 0.03 {
                return false;
            }
            if n_old.length() > 1e-14 * l2 && n_new.dot(n_old) < 0.2 * n_new.length() * n_old.length() {
                return false;
            }
            new_tris.push([a, b, c]);
        }
        // Mesh vertices: none may change side, none may come closer than the minimum clearance.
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
        let old_tris: Vec<[DVec3; 3]> = ring.iter().map(|&f| self.faces[f as usize].map(|i| self.pos[i as usize])).collect();
        // Per triangle: its box and area, for cheap bounds below.
        let boxed = |t: &[DVec3; 3]| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]), 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length());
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
                bound += if gap2 > 0.0 { (area / gap2).min(std::f64::consts::TAU) } else { std::f64::consts::TAU };
            }
            for &(tlo, thi, area) in &old_info {
                let gap2 = (tlo - p).max(p - thi).max(DVec3::ZERO).length_squared();
                bound += if gap2 > 0.0 { (area / gap2).min(std::f64::consts::TAU) } else { std::f64::consts::TAU };
            }
            if bound < std::f64::consts::TAU {
                return false;
            }
            let mut delta = 0.0;
            for t in &new_tris {
                delta += solid_angle(p, t[0], t[1], t[2]);
            }
            for t in &old_tris {
                delta -= solid_angle(p, t[0], t[1], t[2]);
            }
            delta.abs() > std::f64::consts::PI
        };
        let bad = if near.len() > 2048 {
            use rayon::prelude::*;
            near.par_iter().any(violates)
        } else {
            near.iter().any(violates)
        };
        if bad {
            return false;
        }
        // No other cage face may cross a new face.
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
            for (&f, t) in moved.iter().zip(&new_tris) {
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

    fn compact(&self) -> (Vec<DVec3>, Vec<[u32; 3]>) {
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

/// Whether two triangles that share no vertex intersect (each one's edges against the other).
pub fn triangles_intersect(a: &[DVec3; 3], b: &[DVec3; 3]) -> bool {
    // Early out: all of one triangle strictly on one side of the other's plane.
    let one_side = |t: &[DVec3; 3], o: &[DVec3; 3]| {
        let n = (t[1] - t[0]).cross(t[2] - t[0]);
        let eps = 1e-12 * n.length() * (o[0] - t[0]).length().max(1e-300);
        let d = o.map(|p| n.dot(p - t[0]));
        d.iter().all(|&x| x > eps) || d.iter().all(|&x| x < -eps)
    };
    if one_side(a, b) || one_side(b, a) {
        return false;
    }
    (0..3).any(|k| segment_hits_triangle(a[k], a[(k + 1) % 3], b)) || (0..3).any(|k| segment_hits_triangle(b[k], b[(k + 1) % 3], a))
}

/// Two triangles sharing exactly one vertex overlap if an edge of one, not through the shared vertex,
/// crosses the other.
fn shared_vertex_overlap(a: &[DVec3; 3], b: &[DVec3; 3], ia: [u32; 3], ib: [u32; 3]) -> bool {
    let sa = (0..3).find(|&k| ib.contains(&ia[k])).unwrap_or(0);
    let sb = (0..3).find(|&k| ia.contains(&ib[k])).unwrap_or(0);
    segment_hits_triangle(a[(sa + 1) % 3], a[(sa + 2) % 3], b) || segment_hits_triangle(b[(sb + 1) % 3], b[(sb + 2) % 3], a)
}

fn segment_hits_triangle(p: DVec3, q: DVec3, t: &[DVec3; 3]) -> bool {
    let d = q - p;
    let e1 = t[1] - t[0];
    let e2 = t[2] - t[0];
    let h = d.cross(e2);
    let det = e1.dot(h);
    let scale = e1.length() * e2.length() * d.length();
    if det.abs() <= 1e-12 * scale {
        return false; // parallel: coplanar overlaps are caught by the other edges or the flip test
    }
    let inv = 1.0 / det;
    let s = p - t[0];
    let bu = s.dot(h) * inv;
    if !(-1e-9..=1.0 + 1e-9).contains(&bu) {
        return false;
    }
    let qv = s.cross(e1);
    let bv = d.dot(qv) * inv;
    if bv < -1e-9 || bu + bv > 1.0 + 1e-9 {
        return false;
    }
    let tt = e2.dot(qv) * inv;
    (-1e-9..=1.0 + 1e-9).contains(&tt)
}
