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
//!
//! Files: `level_set.rs` (steps 1 and 2), `quadric.rs` and `decimate.rs` (step 3: the error quadrics, the
//! collapse queue), `admissible.rs` (what a collapse must keep), `buckets.rs` (the neighbourhood grid).

mod admissible;
mod buckets;
mod decimate;
mod level_set;
mod quadric;

use crate::error::{Limit, Task};
use crate::{Error, Result};
use crate::base::geometry::point_triangle_distance;
use crate::progress::Progress;
use decimate::Decimator;
use glam::DVec3;
use level_set::Field;
use std::time::Instant;

pub use crate::base::geometry::triangles_intersect;

/// Default offset from the mesh, as a fraction of its bounding-box diagonal.
const DEFAULT_OFFSET: f64 = 0.03;
/// The range of `CageOptions::target_vertices`, and its default.
const MIN_TARGET_VERTICES: usize = 8;
const MAX_TARGET_VERTICES: usize = 1000;
const DEFAULT_TARGET_VERTICES: usize = 100;
/// Grid step over the offset: h·√3 < offset puts every mesh vertex strictly inside (see step 2).
const STEP: f64 = 0.56;
/// The decimation keeps the surface at least this fraction of the offset away from every mesh vertex.
const MIN_CLEARANCE: f64 = 0.5;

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
        CageOptions { target_vertices: DEFAULT_TARGET_VERTICES, offset: None, max_cells: 160 }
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
/// use stokes_cage::{generate_cage, CageOptions};
/// let pts: Vec<[f64; 3]> = (0..200).map(|i| { let t = i as f64 * 0.1; [t.cos(), t.sin(), 0.01 * i as f64] }).collect();
/// let cage = generate_cage(&pts, &[], &CageOptions { target_vertices: 40, ..Default::default() }, &stokes_cage::Progress::none()).unwrap();
/// assert!(cage.report.vertices <= 40 && cage.report.genus == 0);
/// ```
pub fn generate_cage(points: &[[f64; 3]], faces: &[Vec<u32>], opt: &CageOptions, progress: &Progress) -> Result<GeneratedCage> {
    let t0 = Instant::now();
    if points.is_empty() {
        return Err(Error::EmptyMesh { task: Task::GenerateCage });
    }
    if let Some(i) = points.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(Error::NonFinite { what: "mesh vertex", index: i });
    }
    if !(MIN_TARGET_VERTICES..=MAX_TARGET_VERTICES).contains(&opt.target_vertices) {
        return Err(Error::OutOfRange(Limit::TargetVertices {
            value: opt.target_vertices,
            min: MIN_TARGET_VERTICES,
            max: MAX_TARGET_VERTICES,
            default: DEFAULT_TARGET_VERTICES,
        }));
    }
    let pts: Vec<DVec3> = points.iter().map(|p| DVec3::from_array(*p)).collect();
    let (lo, hi) = crate::mesh::cage::bbox(&pts);
    let diag = (hi - lo).length().max(1e-12);
    let mut offset = opt.offset.unwrap_or(DEFAULT_OFFSET * diag);
    if !(offset.is_finite() && offset > 0.0) {
        return Err(Error::OutOfRange(Limit::Offset { value: offset }));
    }
    let mut warnings = Vec::new();
    // Cap the cell count.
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
    let mut dec = Decimator::new(&mut verts, tris, &pts, MIN_CLEARANCE * offset, h);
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
