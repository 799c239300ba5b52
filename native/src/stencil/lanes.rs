//! Blocks of handles: every vector of the solve holds `LANES` handles per node, laid innermost
//! ([node][lane]), so one stencil pass serves the whole block and every neighbour gather is one cache line.
//! Vectors have n + 1 rows: row n is the zero row that neighbour indices outside the domain point to.

/// Handles solved together in one block.
pub const LANES: usize = 8;

/// The values of one node for every lane of a block.
pub type Row = [f64; LANES];

/// A block vector of n nodes plus the zero sentinel row.
#[inline]
pub fn zeros(n: usize) -> Vec<Row> {
    vec![[0.0; LANES]; n + 1]
}

/// Per-lane dot product over the rows.
#[inline]
pub fn dot(a: &[Row], b: &[Row]) -> Row {
    let mut s = [0.0; LANES];
    for (x, y) in a.iter().zip(b) {
        for l in 0..LANES {
            s[l] += x[l] * y[l];
        }
    }
    s
}

/// One node's values in single precision: the V-cycle's vectors, and block CG's preconditioned residual
/// Z, which is their output (`solve::block_cg`).
pub type Row32 = [f32; LANES];

/// A block vector of single-precision rows, n nodes plus the zero sentinel row.
#[inline]
pub fn zeros32(n: usize) -> Vec<Row32> {
    vec![[0.0; LANES]; n + 1]
}
