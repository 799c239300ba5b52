//! Connected pieces of a polygon mesh: union-find over the vertices its faces join.
//!
//! Input: the vertex count and faces (index lists). Output: per vertex, the id of its piece (the
//! union-find root, so ids are vertex indices, equal exactly for vertices of the same piece).

/// Piece id of every vertex; vertices no face uses are pieces of their own.
///
/// ```
/// let piece = stokes_cage::piece_of_vertex(5, &[[0u32, 1, 2], [3, 4, 3]]);
/// assert!(piece[0] == piece[2] && piece[3] == piece[4] && piece[0] != piece[3]);
/// ```
pub fn piece_of_vertex<F: AsRef<[u32]>>(vertex_count: usize, faces: &[F]) -> Vec<usize> {
    let mut parent: Vec<usize> = (0..vertex_count).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for f in faces {
        for w in f.as_ref().windows(2) {
            let (a, b) = (find(&mut parent, w[0] as usize), find(&mut parent, w[1] as usize));
            parent[a] = b;
        }
    }
    (0..vertex_count).map(|v| find(&mut parent, v)).collect()
}
