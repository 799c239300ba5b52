//! The details some [`Error`](super::Error) variants carry: which arrays disagree, which limit a value
//! broke, what failed in the free boundary's factorisation; each with the words its message uses.

use std::fmt;

/// Which arrays of an [`Error::Mismatch`](super::Error::Mismatch) disagree, with the sizes each has and must have. `values` is how
/// many numbers a flat array holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Mismatch {
    /// A deform's weights have `columns` columns (cage vertices), but the cage pose has shape `pose`.
    PoseColumns { columns: usize, pose: (usize, usize) },
    /// The offset deform's rest points (shape `rest_points`) or rest cage (`rest_cage`) do not match the
    /// weights' `points` rows or the pose's shape `pose`.
    OffsetRest { points: usize, pose: (usize, usize), rest_points: (usize, usize), rest_cage: (usize, usize) },
    /// A fit's weights are not `vertices` x `cage_vertices`.
    Weights { values: usize, vertices: usize, cage_vertices: usize },
    /// A cage sequence fit's mesh frames are not (frames, `vertices`, 3).
    Frames { values: usize, vertices: usize },
    /// A cage sequence fit's rest cage is not (`cage_vertices`, 3).
    RestCage { values: usize, cage_vertices: usize },
    /// A skinning fit's rest cage is not (`cage_vertices`, 3), one row per weight column.
    SkinningRestCage { values: usize, cage_vertices: usize },
    /// A skinning fit's cage frames are not (frames, `cage_vertices`, 3).
    CageFrames { values: usize, cage_vertices: usize },
    /// A skinning fit's targets are not (`frames`, `vertices`, 3).
    Targets { values: usize, frames: usize, vertices: usize },
    /// A skinning fit's rest points are not (`vertices`, 3).
    RestPoints { values: usize, vertices: usize },
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use Mismatch::*;
        match self {
            PoseColumns { columns, pose: (rows, cols) } => write!(
                f,
                "weights have {columns} columns (cage vertices) but the cage pose has shape ({rows}, {cols}); \
                 pass the cage positions as an array of shape ({columns}, 3)"
            ),
            OffsetRest { points, pose, rest_points, rest_cage } => write!(
                f,
                "offset deform needs rest points ({points}, 3) and a rest cage of the pose's shape {pose:?}; got \
                 {rest_points:?} and {rest_cage:?}"
            ),
            Weights { values, vertices, cage_vertices } => write!(
                f,
                "weights must be mesh vertices x cage vertices, got {values} values for {vertices} x {cage_vertices}"
            ),
            Frames { values, vertices } => write!(
                f,
                "frames must be (frames, {vertices}, 3), matching the {vertices} mesh vertices the weights were bound \
                 for; got {values} values"
            ),
            RestCage { values, cage_vertices: c } => {
                write!(f, "the rest cage must be ({c}, 3) to match the weights; got {values} values")
            }
            SkinningRestCage { values, cage_vertices: c } => {
                write!(f, "the rest cage must be ({c}, 3) to match the {c} weight columns; got {values} values")
            }
            CageFrames { values, cage_vertices: c } => {
                write!(f, "cage frames must be (frames, {c}, 3) for a {c}-vertex cage; got {values} values")
            }
            Targets { values, frames, vertices } => write!(
                f,
                "targets must be ({frames}, {vertices}, 3): an offset per frame and mesh vertex; got {values} values"
            ),
            RestPoints { values, vertices } => write!(f, "rest points must be ({vertices}, 3); got {values} values"),
        }
    }
}

/// What an [`Error::EmptyMesh`](super::Error::EmptyMesh) was asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    /// Bind the mesh to a cage.
    Bind,
    /// Generate a cage around the mesh.
    GenerateCage,
}

/// How an [`Error::NoVolume`](super::Error::NoVolume) cage is flat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flatness {
    /// Every vertex at one position.
    Point,
    /// Every vertex in one plane.
    Plane,
}

/// Why an [`Error::FreeBoundary`](super::Error::FreeBoundary) solve failed; each is cured by a finer grid or the mean value boundary.
#[derive(Debug, Clone, PartialEq)]
pub enum FreeBoundaryFailure {
    /// The sparse Cholesky factor (`factor_bytes`) could not be allocated.
    OutOfMemory { factor_bytes: usize },
    /// The energy is singular: some interior nodes are cut off from every cage vertex.
    Singular,
    /// The cage vertices' constraints are dependent (coplanar, or several in one grid cell).
    Unpinned,
    /// The polished weights miss linear precision by `defect` of the cage size.
    Imprecise { defect: f64 },
}

impl fmt::Display for FreeBoundaryFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use FreeBoundaryFailure::*;
        match self {
            OutOfMemory { factor_bytes } => write!(
                f,
                "the free-boundary factorisation ran out of memory ({:.2} GB for its factor); lower the resolution or \
                 use boundary=\"mvc\"",
                *factor_bytes as f64 / 1e9
            ),
            Singular => write!(
                f,
                "the free-boundary energy is singular: part of the cage's interior is cut off from the cage's vertices \
                 at this resolution (a thin part the grid does not resolve); raise the resolution or use boundary=\"mvc\""
            ),
            Unpinned => write!(
                f,
                "the cage's vertices do not pin the free-boundary weights (they lie in one plane, or several share a \
                 grid cell); raise the resolution or use boundary=\"mvc\""
            ),
            Imprecise { defect } => write!(
                f,
                "the free-boundary weights miss linear precision by {defect:.1e} of the cage size: the energy is nearly \
                 singular at this resolution (a thin part of the cage the grid does not resolve); raise the resolution \
                 or use boundary=\"mvc\""
            ),
        }
    }
}

/// Which numeric option an [`Error::OutOfRange`](super::Error::OutOfRange) is about: the value given and, where the message names
/// them, the bounds and the default.
#[derive(Debug, Clone, PartialEq)]
pub enum Limit {
    /// A grid's resolution (cells along the cage's longest axis) outside `min..=max`.
    Resolution { value: usize, min: usize, max: usize, default: usize },
    /// The solver tolerance, which must lie strictly between 0 and 1.
    Tol { value: f64, default: f64 },
    /// Generate Cage's target vertex count outside `min..=max`.
    TargetVertices { value: usize, min: usize, max: usize, default: usize },
    /// Generate Cage's offset, which must be a positive distance.
    Offset { value: f64 },
    /// The skinning fit's regularization, which must be positive.
    Regularization { value: f64, default: f64 },
    /// The cage sequence fit's regularization, which must be zero or positive.
    SequenceRegularization { value: f64 },
    /// A skinning fit with `max_bones = 0`.
    NoBones,
    /// A skinning fit with `max_influences = 0`.
    NoInfluences,
    /// A rigid-bone budget that leaves `moving` moving bones for `vertices` vertices (none, or more bones
    /// than vertices); `min..=max` counts the static bone where there is one.
    BoneBudget { bones: usize, moving: usize, vertices: usize, min: usize, max: usize },
}

impl fmt::Display for Limit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use Limit::*;
        match self {
            Resolution { value, min, max, default } => write!(
                f,
                "resolution {value} is out of range; use {min} to {max} cells along the cage's longest axis \
                 ({default} is a good default)"
            ),
            Tol { value, default } => write!(f, "tol {value} must be between 0 and 1 ({default:e} is the default)"),
            TargetVertices { value, min, max, default } => write!(
                f,
                "target vertices {value} is out of range: use {} to {} ({} is a good default)",
                grouped(*min),
                grouped(*max),
                grouped(*default)
            ),
            Offset { value } => write!(f, "cage offset {value} must be a positive distance"),
            Regularization { value, default } => write!(
                f,
                "regularization {value} must be positive ({default} is the default; larger values stay nearer the \
                 dense weights)"
            ),
            SequenceRegularization { value } => write!(f, "regularization {value} must be zero or positive"),
            NoBones => write!(f, "max_bones must be at least 1 (engines budget 50 to 150 per mesh)"),
            NoInfluences => write!(f, "max_influences must be at least 1 (engines take 4 or 8)"),
            BoneBudget { bones, moving, vertices, min, max } => write!(
                f,
                "max_bones {bones} leaves {moving} moving bones for {vertices} vertices: use {min} to {max} bones"
            ),
        }
    }
}

/// `n` with its thousands grouped by commas, as the messages write counts a person reads ("1,000").
pub(super) fn grouped(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, d) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(d);
    }
    out
}
