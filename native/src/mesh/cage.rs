//! Cage validation: a polygon cage (triangles, quads, n-gons) becomes a closed, edge-manifold,
//! consistently and outward-oriented triangle cage, or a clear error naming the first offending edge/face.
//!
//! Input: vertices (C x 3), faces (index lists, any length >= 3). Output: [`Cage`] with the same vertices
//! (so handle l of the weights is cage vertex l) and a fan triangulation of every face.

pub use crate::base::{bbox, Cage};
use crate::base::winding_number;
use crate::error::Flatness;
use crate::{Error, Result};
use glam::DVec3;
use std::collections::HashMap;

/// Validates a polygon cage and triangulates it.
///
/// ```
/// use stokes_cage::validate_cage;
/// let v = [[0.,0.,0.],[1.,0.,0.],[0.,1.,0.],[0.,0.,1.]];
/// let f = vec![vec![0,2,1], vec![0,1,3], vec![0,3,2], vec![1,2,3]];
/// let cage = validate_cage(&v, &f).unwrap();
/// assert!(cage.signed_volume() > 0.0);
/// ```
pub fn validate_cage(vertices: &[[f64; 3]], faces: &[Vec<i64>]) -> Result<Cage> {
    if vertices.len() < 4 || faces.len() < 4 {
        return Err(Error::TooSmall { vertices: vertices.len(), faces: faces.len() });
    }
    if let Some(i) = vertices.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
        return Err(Error::NonFinite { what: "cage vertex", index: i });
    }
    let verts: Vec<DVec3> = vertices.iter().map(|p| DVec3::from_array(*p)).collect();
    let (lo, hi) = bbox(&verts);
    let diag = (hi - lo).length();
    if diag <= 0.0 {
        return Err(Error::NoVolume { flat: Flatness::Point });
    }

    let mut warnings = Vec::new();
    let (weld, weld_groups) = weld_map(&verts, WELD_TOLERANCE * diag);
    if !weld_groups.is_empty() {
        let n: usize = weld_groups.iter().map(|g| g.len() - 1).sum();
        warnings.push(format!(
            "{n} cage vertices coincided with others (within {WELD_TOLERANCE:e} of the cage size) and were welded \
             for the bind; welded vertices share their weight"
        ));
    }

    let mut polys: Vec<Vec<u32>> = Vec::with_capacity(faces.len());
    let mut face_ids: Vec<usize> = Vec::with_capacity(faces.len());
    let (mut collapsed, mut zero_area) = (0, 0);
    for (fi, f) in faces.iter().enumerate() {
        if f.len() < 3 {
            return Err(Error::DegenerateFace { face: fi, reason: "fewer than 3 corners" });
        }
        let mut poly: Vec<u32> = Vec::with_capacity(f.len());
        for &i in f {
            if i < 0 || i as usize >= verts.len() {
                return Err(Error::IndexOutOfRange { face: fi, index: i, vertex_count: verts.len() });
            }
            let w = weld[i as usize];
            if poly.last() != Some(&w) {
                poly.push(w);
            }
        }
        while poly.len() > 1 && poly.first() == poly.last() {
            poly.pop();
        }
        if poly.len() < 3 {
            collapsed += 1; // welded into an edge or a point: nothing left to keep
            continue;
        }
        let mut sorted = poly.clone();
        sorted.sort_unstable();
        sorted.dedup();
        if sorted.len() != poly.len() {
            return Err(Error::DegenerateFace { face: fi, reason: "a vertex is used twice in the face" });
        }
        // Newell's area vector works for non-planar n-gons too.
        let mut n = DVec3::ZERO;
        for k in 0..poly.len() {
            let a = verts[poly[k] as usize];
            let b = verts[poly[(k + 1) % poly.len()] as usize];
            n += a.cross(b);
        }
        if 0.5 * n.length() <= 1e-14 * diag * diag {
            zero_area += 1;
            continue;
        }
        polys.push(poly);
        face_ids.push(fi);
    }
    if collapsed + zero_area > 0 {
        warnings.push(format!(
            "{} degenerate cage faces were left out of the bind ({collapsed} collapsed by welding, {zero_area} of zero area)",
            collapsed + zero_area
        ));
    }
    if polys.len() < 4 {
        return Err(Error::TooSmall { vertices: vertices.len(), faces: polys.len() });
    }

    let flipped = check_and_orient(&mut polys, &face_ids)?;
    if flipped > 0 {
        warnings.push(format!(
            "{flipped} cage faces were oriented against their neighbours and were flipped for the bind (the cage object is unchanged)"
        ));
    }

    let mut triangles = Vec::with_capacity(polys.iter().map(|p| p.len() - 2).sum());
    let mut sym_triangles = Vec::new();
    for p in &polys {
        for k in 1..p.len() - 1 {
            triangles.push([p[0], p[k], p[k + 1]]);
        }
        let fans = if p.len() == 3 { 1 } else { p.len() };
        for s in 0..fans {
            for k in 1..p.len() - 1 {
                let at = |q: usize| p[(s + q) % p.len()];
                sym_triangles.push(([at(0), at(k), at(k + 1)], 1.0 / fans as f64));
            }
        }
    }
    let centroid = verts.iter().copied().sum::<DVec3>() / verts.len() as f64;
    let mut gram = glam::DMat4::ZERO;
    for v in &verts {
        let a = (*v - centroid).extend(1.0);
        gram += glam::DMat4::from_cols(a * a.x, a * a.y, a * a.z, a * a.w);
    }
    if gram.determinant().abs() <= 1e-300 {
        return Err(Error::NoVolume { flat: Flatness::Plane });
    }
    let gi = gram.inverse();
    let gram_inverse = std::array::from_fn(|r| std::array::from_fn(|c| gi.col(c)[r]));
    let centered = std::array::from_fn(|a| verts.iter().map(|v| v[a] - centroid[a]).collect());
    let mut cage = Cage {
        vertices: verts,
        triangles,
        sym_triangles,
        sym_edges: Vec::new(),
        sym_triangle_edges: Vec::new(),
        warnings,
        weld_groups,
        centroid,
        gram_inverse,
        centered,
    };
    check_pieces(&cage, &polys)?;
    let vol = cage.signed_volume();
    if vol < 0.0 {
        for t in cage.triangles.iter_mut() {
            t.swap(1, 2);
        }
        for (t, _) in cage.sym_triangles.iter_mut() {
            t.swap(1, 2);
        }
        cage.warnings.push(
            "the cage's normals pointed inward; all faces were flipped for the bind (the cage object is unchanged)"
                .into(),
        );
    }
    (cage.sym_edges, cage.sym_triangle_edges) = edges_of(&cage.sym_triangles);
    Ok(cage)
}

/// Each edge of the triangles once, and per triangle the edge opposite each corner.
fn edges_of(tris: &[([u32; 3], f64)]) -> (Vec<[u32; 2]>, Vec<[u32; 3]>) {
    let mut ids = std::collections::HashMap::new();
    let mut edges = Vec::new();
    let per_tri = tris
        .iter()
        .map(|(t, _)| {
            std::array::from_fn(|i| {
                let (a, b) = (t[(i + 1) % 3], t[(i + 2) % 3]);
                let key = (a.min(b), a.max(b));
                *ids.entry(key).or_insert_with(|| {
                    edges.push([key.0, key.1]);
                    edges.len() as u32 - 1
                })
            })
        })
        .collect();
    (edges, per_tri)
}

/// Vertices closer than this fraction of the cage diagonal are welded.
pub const WELD_TOLERANCE: f64 = 1e-6;

/// Maps every vertex to the first vertex within `tol` of it (a uniform hash grid of cell `tol`).
fn weld_map(verts: &[DVec3], tol: f64) -> (Vec<u32>, Vec<Vec<u32>>) {
    let mut map: Vec<u32> = (0..verts.len() as u32).collect();
    let mut cells: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    let key = |p: DVec3| [(p.x / tol).floor() as i64, (p.y / tol).floor() as i64, (p.z / tol).floor() as i64];
    for (i, p) in verts.iter().enumerate() {
        let k = key(*p);
        let mut found = None;
        'search: for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(list) = cells.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                        for &j in list {
                            if (verts[j as usize] - *p).length() <= tol {
                                found = Some(j);
                                break 'search;
                            }
                        }
                    }
                }
            }
        }
        match found {
            Some(j) => map[i] = map[j as usize],
            None => cells.entry(k).or_default().push(i as u32),
        }
    }
    let mut groups: HashMap<u32, Vec<u32>> = HashMap::new();
    for (i, &r) in map.iter().enumerate() {
        if r as usize != i {
            groups.entry(r).or_insert_with(|| vec![r]).push(i as u32);
        }
    }
    let mut groups: Vec<Vec<u32>> = groups.into_values().collect();
    groups.sort();
    (map, groups)
}

/// Every undirected edge must be used by exactly two faces. Faces are then oriented consistently by
/// walking across shared edges (flipping the smaller side of each piece); returns how many were flipped.
fn check_and_orient(polys: &mut [Vec<u32>], face_ids: &[usize]) -> Result<usize> {
    let mut edges: HashMap<(u32, u32), Vec<(usize, bool)>> = HashMap::new();
    let mut order: Vec<(u32, u32)> = Vec::new();
    for (fi, p) in polys.iter().enumerate() {
        for k in 0..p.len() {
            let (a, b) = (p[k], p[(k + 1) % p.len()]);
            let key = (a.min(b), a.max(b));
            let e = edges.entry(key).or_default();
            if e.is_empty() {
                order.push(key);
            }
            e.push((fi, a < b));
        }
    }
    let open: Vec<(u32, u32)> = order.iter().copied().filter(|k| edges[k].len() == 1).collect();
    if let Some(&key) = open.first() {
        let (fi, fwd) = edges[&key][0];
        let (a, b) = if fwd { key } else { (key.1, key.0) };
        return Err(Error::OpenEdge {
            a,
            b,
            face: face_ids[fi],
            boundary_edges: open.len(),
            loop_vertices: boundary_loop(&open, a, b),
        });
    }
    if let Some(key) = order.iter().find(|k| edges[k].len() > 2) {
        return Err(Error::NonManifoldEdge { a: key.0, b: key.1, faces: edges[key].len() });
    }
    // Orientation by connectivity: flip[f] so that neighbours run along shared edges in opposite ways.
    let mut adj: Vec<Vec<(usize, bool, (u32, u32))>> = vec![Vec::new(); polys.len()];
    for (key, uses) in &edges {
        let ((f, df), (g, dg)) = (uses[0], uses[1]);
        let same = df == dg; // same direction: exactly one of the two must flip
        adj[f].push((g, same, *key));
        adj[g].push((f, same, *key));
    }
    let mut flip: Vec<Option<bool>> = vec![None; polys.len()];
    let mut total = 0;
    for start in 0..polys.len() {
        if flip[start].is_some() {
            continue;
        }
        flip[start] = Some(false);
        let mut piece = vec![start];
        let mut stack = vec![start];
        while let Some(f) = stack.pop() {
            let ff = flip[f].unwrap();
            for &(g, same, key) in &adj[f] {
                let want = ff ^ same;
                match flip[g] {
                    None => {
                        flip[g] = Some(want);
                        piece.push(g);
                        stack.push(g);
                    }
                    Some(v) if v != want => {
                        return Err(Error::InconsistentOrientation {
                            a: key.0,
                            b: key.1,
                            face1: face_ids[f],
                            face2: face_ids[g],
                        })
                    }
                    _ => {}
                }
            }
        }
        // Keep the majority's orientation: the few odd faces are the ones that get flipped.
        let flipped = piece.iter().filter(|&&f| flip[f] == Some(true)).count();
        let invert = flipped * 2 > piece.len();
        for &f in &piece {
            if flip[f] == Some(!invert) {
                polys[f].reverse();
                total += 1;
            }
        }
    }
    Ok(total)
}

/// The boundary loop through the open edge a -> b, as vertices in order.
fn boundary_loop(open: &[(u32, u32)], a: u32, b: u32) -> Vec<u32> {
    let mut next: HashMap<u32, Vec<u32>> = HashMap::new();
    for &(u, v) in open {
        next.entry(u).or_default().push(v);
        next.entry(v).or_default().push(u);
    }
    let mut out = vec![a, b];
    let (mut prev, mut cur) = (a, b);
    while out.len() <= open.len() {
        let Some(n) = next.get(&cur).and_then(|ns| ns.iter().copied().find(|&x| x != prev)) else { break };
        if n == a {
            break;
        }
        out.push(n);
        prev = cur;
        cur = n;
    }
    out
}

/// Separate pieces are fine (several cages at once) but must not overlap each other.
fn check_pieces(cage: &Cage, polys: &[Vec<u32>]) -> Result<()> {
    let piece = super::pieces::piece_of_vertex(cage.vertices.len(), polys);
    let mut piece_of_root: HashMap<usize, usize> = HashMap::new();
    let mut piece_tris: Vec<Vec<[u32; 3]>> = Vec::new();
    for t in &cage.triangles {
        let r = piece[t[0] as usize];
        let id = *piece_of_root.entry(r).or_insert_with(|| {
            piece_tris.push(Vec::new());
            piece_tris.len() - 1
        });
        piece_tris[id].push(*t);
    }
    if piece_tris.len() < 2 {
        return Ok(());
    }
    for (i, ti) in piece_tris.iter().enumerate() {
        for (j, tj) in piece_tris.iter().enumerate() {
            if i == j {
                continue;
            }
            let sub = Cage { triangles: tj.clone(), sym_triangles: Vec::new(), ..cage.clone() };
            let v = ti[0][0];
            if winding_number(&sub, cage.vertices[v as usize]).abs() >= 0.5 {
                return Err(Error::OverlappingPieces { first: i, second: j, vertex: v });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Unit cube [0,1]^3 as 6 outward quads.
    pub fn cube() -> (Vec<[f64; 3]>, Vec<Vec<i64>>) {
        let v = (0..8).map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64]).collect();
        let f = vec![
            vec![0, 2, 3, 1],
            vec![4, 5, 7, 6],
            vec![0, 1, 5, 4],
            vec![2, 6, 7, 3],
            vec![0, 4, 6, 2],
            vec![1, 3, 7, 5],
        ];
        (v, f)
    }

    #[test]
    fn cube_quads_are_triangulated_outward() {
        let (v, f) = cube();
        let c = validate_cage(&v, &f).unwrap();
        assert_eq!(c.triangles.len(), 12);
        assert!((c.signed_volume() - 1.0).abs() < 1e-12);
        assert!(c.warnings.is_empty());
    }

    #[test]
    fn flipped_cage_is_fixed_and_reported() {
        let (v, mut f) = cube();
        for p in f.iter_mut() {
            p.reverse();
        }
        let c = validate_cage(&v, &f).unwrap();
        assert!((c.signed_volume() - 1.0).abs() < 1e-12);
        assert_eq!(c.warnings.len(), 1);
    }

    #[test]
    fn inconsistently_oriented_faces_are_flipped_by_connectivity() {
        let (v, mut f) = cube();
        f[2].reverse();
        f[4].reverse();
        let c = validate_cage(&v, &f).unwrap();
        assert!((c.signed_volume() - 1.0).abs() < 1e-12);
        assert!(c.warnings.iter().any(|w| w.starts_with("2 cage faces were oriented against")), "{:?}", c.warnings);
    }

    #[test]
    fn duplicate_vertices_are_welded_and_collapsed_faces_dropped() {
        let (mut v, mut f) = cube();
        // Vertex 8 duplicates vertex 7 (within round-off); face 1 uses it.
        v.push([1.0, 1.0, 1.0 + 1e-12]);
        f[1] = vec![4, 5, 8, 6];
        // A sliver triangle 3-7-8 collapses to an edge once 8 is welded to 7.
        f.push(vec![3, 7, 8]);
        let c = validate_cage(&v, &f).unwrap();
        assert_eq!(c.weld_groups, vec![vec![7, 8]]);
        assert!((c.signed_volume() - 1.0).abs() < 1e-9);
        assert!(c.warnings.iter().any(|w| w.contains("welded")));
        assert!(c.warnings.iter().any(|w| w.contains("1 collapsed by welding")), "{:?}", c.warnings);
    }

    #[test]
    fn zero_area_faces_are_dropped_with_a_warning() {
        let (mut v, mut f) = cube();
        // Split edge 0-1 at its midpoint (vertex 8) and add a zero-area triangle along it.
        v.push([0.5, 0.0, 0.0]);
        f[0] = vec![0, 2, 3, 1, 8];
        f[2] = vec![0, 8, 1, 5, 4];
        f.push(vec![0, 8, 1]);
        f.push(vec![0, 1, 8]);
        let e = validate_cage(&v, &f);
        // Two opposite zero-area slivers on an edge would be non-manifold if kept; dropped, the cage is fine.
        let c = e.unwrap();
        assert!(c.warnings.iter().any(|w| w.contains("2 of zero area")), "{:?}", c.warnings);
    }

    #[test]
    fn overlapping_pieces_are_refused_and_separate_ones_accepted() {
        let (v, f) = cube();
        let mut v2 = v.clone();
        let mut f2 = f.clone();
        for p in &v {
            v2.push([p[0] * 0.5 + 0.25, p[1] * 0.5 + 0.25, p[2] * 0.5 + 0.25]); // inside the first
        }
        for p in &f {
            f2.push(p.iter().map(|i| i + 8).collect());
        }
        assert!(matches!(validate_cage(&v2, &f2).unwrap_err(), Error::OverlappingPieces { .. }));
        for p in v2.iter_mut().skip(8) {
            p[0] += 3.0; // now beside it
        }
        assert!(validate_cage(&v2, &f2).is_ok());
    }

    #[test]
    fn every_validation_error_is_produced() {
        let (v, f) = cube();
        // open: drop a face
        let e = validate_cage(&v, &f[1..]).unwrap_err();
        assert!(matches!(&e, Error::OpenEdge { boundary_edges: 4, loop_vertices, .. } if loop_vertices.len() == 4), "{e}");
        assert!(e.to_string().contains("not closed") && e.to_string().contains("loop has 4 edges"), "{e}");
        // non-manifold: a duplicated face shares its edges three or more times
        let mut g = f.clone();
        g.push(f[0].clone());
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::NonManifoldEdge { faces: 3, .. }));
        // one-sided: a 4x4 quad grid glued into a Klein bottle cannot be oriented
        let (n, m) = (4usize, 4usize);
        let kv: Vec<[f64; 3]> = (0..n * m)
            .map(|q| {
                let (i, j) = ((q / m) as f64, (q % m) as f64);
                let (a, b) = (i * std::f64::consts::TAU / n as f64, j * std::f64::consts::TAU / m as f64);
                [(2.0 + b.cos()) * a.cos(), (2.0 + b.cos()) * a.sin(), b.sin()]
            })
            .collect();
        let at = |i: usize, j: usize| -> i64 {
            let (i, j) = if i == n { (0, (m - j % m) % m) } else { (i, j % m) };
            (i * m + j) as i64
        };
        let kf: Vec<Vec<i64>> = (0..n)
            .flat_map(|i| (0..m).map(move |j| (i, j)))
            .map(|(i, j)| vec![at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)])
            .collect();
        assert!(matches!(validate_cage(&kv, &kf).unwrap_err(), Error::InconsistentOrientation { .. }));
        // a vertex used twice, not next to itself
        let mut g = f.clone();
        g[0] = vec![0, 2, 1, 2];
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::DegenerateFace { face: 0, .. }));
        // index out of range and negative
        let mut g = f.clone();
        g[0][0] = 8;
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::IndexOutOfRange { index: 8, .. }));
        g[0][0] = -1;
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::IndexOutOfRange { index: -1, .. }));
        // non-finite
        let mut w = v.clone();
        w[5][1] = f64::NAN;
        assert!(matches!(validate_cage(&w, &f).unwrap_err(), Error::NonFinite { index: 5, .. }));
        // too small
        assert!(matches!(validate_cage(&v[..3], &f).unwrap_err(), Error::TooSmall { .. }));
        // fewer than 3 corners
        let mut g = f.clone();
        g[0] = vec![0, 1];
        assert!(matches!(validate_cage(&v, &g).unwrap_err(), Error::DegenerateFace { .. }));
        // all vertices at one spot
        let w = vec![[1.0, 1.0, 1.0]; 8];
        assert!(matches!(validate_cage(&w, &f).unwrap_err(), Error::NoVolume { flat: Flatness::Point }));
    }
}
