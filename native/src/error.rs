//! One error type for the whole pipeline. Every `Display` says what is wrong *and* what to do about it,
//! because these strings reach artists verbatim (Python exceptions, Blender reports).

use std::fmt;

mod detail;
pub use detail::{Flatness, FreeBoundaryFailure, Limit, Mismatch, Task};

#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// An array has the wrong shape for what it is passed with (`got` as Python writes a shape).
    Shape { what: &'static str, expected: String, got: String },
    /// The offset form was asked for with only one of the rest points and the rest cage.
    OffsetNeedsBoth,
    /// A `Binding` was made with neither its dense weights nor a grid.
    NoWeights,
    /// `Binding.from_arrays` lacks an array the others need.
    MissingArray { name: &'static str },
    /// An array is not laid out as the core reads it without a copy.
    Layout { what: &'static str, layout: &'static str },
    /// A coordinate is NaN or infinite.
    NonFinite { what: &'static str, index: usize },
    /// A face refers to a vertex that does not exist.
    IndexOutOfRange { face: usize, index: i64, vertex_count: usize },
    /// The cage has fewer than 4 vertices or faces: it cannot enclose a volume.
    TooSmall { vertices: usize, faces: usize },
    /// A face has fewer than 3 distinct corners or (numerically) zero area.
    DegenerateFace { face: usize, reason: &'static str },
    /// An edge is used by a single face: the cage has a hole. `loop_vertices` walks the hole's boundary.
    OpenEdge { a: u32, b: u32, face: usize, boundary_edges: usize, loop_vertices: Vec<u32> },
    /// An edge is used by more than two faces.
    NonManifoldEdge { a: u32, b: u32, faces: usize },
    /// The faces cannot be oriented consistently (a Möbius-like surface).
    InconsistentOrientation { a: u32, b: u32, face1: usize, face2: usize },
    /// Two separate pieces of the cage overlap (one inside the other, or intersecting).
    OverlappingPieces { first: usize, second: usize, vertex: u32 },
    /// The grid would have no interior node.
    EmptyInterior { resolution: usize },
    /// Every point lies outside the cage.
    AllOutside { points: usize },
    /// Points outside the cage with `outside = refuse`.
    PointsOutside { count: usize, total: usize, first: usize },
    /// Points outside the cage with `outside = deform` for a method that has no extension past the cage.
    NoExtension { method: &'static str, count: usize, total: usize, first: usize },
    /// The grid would need more memory than the budget allows.
    TooBig { resolution: usize, estimated: usize, budget: usize, max_resolution: usize },
    /// Arrays passed together whose sizes do not agree (the weights and the cage pose, a fit's frames and
    /// its weights); the [`Mismatch`] says which and what each must be.
    Mismatch(Mismatch),
    /// A cage edge passed to a fit names a vertex index the cage does not have.
    EdgeOutOfRange { a: u32, b: u32, cage_vertices: usize },
    /// The mesh has no vertices: there is nothing to bind or to wrap in a cage.
    EmptyMesh { task: Task },
    /// The cage's vertices all lie at one point or in one plane: it encloses no volume.
    NoVolume { flat: Flatness },
    /// The free-boundary solve (`boundary="free"`) cannot be done, or not well, at this resolution.
    FreeBoundary(FreeBoundaryFailure),
    /// The iterative Stokes solve met its tolerance but its weights miss partition of unity, on a grid too
    /// large to fall back to the exact solve; `why` is what the check measured.
    InexactSolve { why: String },
    /// A cage sequence fit's normal equations are singular (a cage vertex weighs on no mesh vertex).
    SingularFit,
    /// An option given by name (method, boundary data, solver, outside rule, form) names none the parser
    /// knows; `allowed` lists those it does, each with what it is.
    UnknownChoice { option: &'static str, value: String, allowed: String },
    /// A numeric option outside the values it can take; the [`Limit`] says which and its range.
    OutOfRange(Limit),
    /// `form="grid"` for a method that has no grid to hold its weights.
    NoGridForm { method: &'static str },
    /// The progress callback asked to stop.
    Cancelled,
    /// An internal invariant failed: a bug, not a user error.
    Internal(String),
    /// Reading a file failed.
    Io(String),
    /// An OBJ file could not be parsed.
    Parse { line: usize, message: String },
}

pub type Result<T> = std::result::Result<T, Error>;

/// What an error points at, as data, so a front end can show it (select the open edge, the face) without
/// reading the message. Empty where the error names nothing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Location {
    /// A cage edge (vertex indices).
    pub edge: Option<(u32, u32)>,
    /// The cage face the error is about.
    pub face: Option<usize>,
    /// Further faces it names (the two faces that meet with opposite orientation).
    pub faces: Vec<usize>,
    /// Cage vertices it names: the boundary loop of a hole, or the vertex of one piece inside another.
    pub vertices: Vec<u32>,
    /// A mesh vertex (point) it names: the first NaN one, the first outside the cage.
    pub point: Option<usize>,
    /// How many things are wrong (open edges, outside points, faces on a non-manifold edge).
    pub count: Option<usize>,
    /// For a bind over the memory budget: the largest resolution that fits (0: none does).
    pub max_resolution: Option<usize>,
}

impl Error {
    /// A stable name for the kind of error (snake case), for programs that branch on it.
    pub fn kind(&self) -> &'static str {
        use Error::*;
        match self {
            Shape { .. } | OffsetNeedsBoth | Layout { .. } | NoWeights | MissingArray { .. } => "bad_input",
            Mismatch(_) | EdgeOutOfRange { .. } | EmptyMesh { .. } | NoVolume { .. } => "bad_input",
            FreeBoundary(_) | InexactSolve { .. } | SingularFit => "bad_input",
            NonFinite { .. } => "non_finite",
            IndexOutOfRange { .. } => "index_out_of_range",
            TooSmall { .. } => "too_small",
            DegenerateFace { .. } => "degenerate_face",
            OpenEdge { .. } => "open_edge",
            NonManifoldEdge { .. } => "non_manifold_edge",
            InconsistentOrientation { .. } => "inconsistent_orientation",
            OverlappingPieces { .. } => "overlapping_pieces",
            EmptyInterior { .. } => "empty_interior",
            AllOutside { .. } => "all_outside",
            PointsOutside { .. } => "points_outside",
            NoExtension { .. } => "no_extension",
            TooBig { .. } => "too_big",
            UnknownChoice { .. } | OutOfRange(_) | NoGridForm { .. } => "bad_option",
            Cancelled => "cancelled",
            Internal(_) => "internal",
            Io(_) => "io",
            Parse { .. } => "parse",
        }
    }

    /// The edge, faces, vertices or points the error names.
    pub fn location(&self) -> Location {
        use Error::*;
        let mut at = Location::default();
        match self {
            NonFinite { what: "cage vertex", index } => at.vertices = vec![*index as u32],
            NonFinite { index, .. } => at.point = Some(*index),
            IndexOutOfRange { face, .. } | DegenerateFace { face, .. } => at.face = Some(*face),
            OpenEdge { a, b, face, boundary_edges, loop_vertices } => {
                at.edge = Some((*a, *b));
                at.face = Some(*face);
                at.vertices = loop_vertices.clone();
                at.count = Some(*boundary_edges);
            }
            NonManifoldEdge { a, b, faces } => {
                at.edge = Some((*a, *b));
                at.count = Some(*faces);
            }
            InconsistentOrientation { a, b, face1, face2 } => {
                at.edge = Some((*a, *b));
                at.face = Some(*face1);
                at.faces = vec![*face1, *face2];
            }
            OverlappingPieces { vertex, .. } => at.vertices = vec![*vertex],
            AllOutside { points } => at.count = Some(*points),
            PointsOutside { count, first, .. } | NoExtension { count, first, .. } => {
                at.count = Some(*count);
                at.point = Some(*first);
            }
            TooBig { max_resolution, .. } => at.max_resolution = Some(*max_resolution),
            _ => {}
        }
        at
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use Error::*;
        match self {
            Shape { what, expected, got } => write!(f, "{what} must have shape {expected}; got {got}"),
            OffsetNeedsBoth => write!(
                f,
                "the offset form needs both rest_points and rest_cage; pass both (the rest pose's points and cage) or neither"
            ),
            NoWeights => write!(f, "a Binding needs its weights (N, C) or a grid (GridWeights); pass one of them"),
            MissingArray { name } => write!(
                f,
                "the arrays have no '{name}', which the others need; pass everything Binding.to_arrays() gave"
            ),
            Layout { what, layout } => write!(f, "{what} must be {layout}; pass np.ascontiguousarray({what}, dtype=...)"),
            NonFinite { what, index } => write!(
                f,
                "{what} {index} has a NaN or infinite coordinate; fix or delete that vertex and bind again"
            ),
            IndexOutOfRange { face, index, vertex_count } => write!(
                f,
                "cage face {face} refers to vertex {index}, but the cage has only {vertex_count} vertices \
                 (valid indices are 0..{}); re-export the cage",
                vertex_count.saturating_sub(1)
            ),
            TooSmall { vertices, faces } => write!(
                f,
                "the cage has {vertices} vertices and {faces} faces; a cage must be a closed surface with at \
                 least 4 vertices and 4 faces (a tetrahedron)"
            ),
            DegenerateFace { face, reason } => write!(
                f,
                "cage face {face} is degenerate ({reason}); merge or dissolve it (Mesh > Clean Up > Degenerate \
                 Dissolve in Blender) and bind again"
            ),
            OpenEdge { a, b, face, boundary_edges, loop_vertices } => {
                let shown: Vec<String> = loop_vertices.iter().take(12).map(|v| v.to_string()).collect();
                let more = if loop_vertices.len() > 12 { ", ..." } else { "" };
                write!(
                    f,
                    "the cage is not closed: edge ({a}, {b}) of face {face} belongs to only one face; its \
                     boundary loop has {} edges (through vertices {}{more}), {boundary_edges} open edges in all; \
                     fill the hole (select the boundary loop, then Face > Fill in Blender) so the cage encloses \
                     a volume",
                    loop_vertices.len(),
                    shown.join(", ")
                )
            }
            NonManifoldEdge { a, b, faces } => write!(
                f,
                "the cage is not manifold: edge ({a}, {b}) is shared by {faces} faces (at most 2 allowed); \
                 remove the extra faces (Select > Select All by Trait > Non Manifold in Blender)"
            ),
            InconsistentOrientation { a, b, face1, face2 } => write!(
                f,
                "the cage's faces cannot be oriented consistently (it is one-sided, like a Möbius strip): faces \
                 {face1} and {face2} meet at edge ({a}, {b}); rebuild that part of the cage as a closed, \
                 two-sided surface"
            ),
            OverlappingPieces { first, second, vertex } => write!(
                f,
                "the cage has separate pieces that overlap: vertex {vertex} of piece {first} lies inside piece \
                 {second}; join them into one closed surface or move them apart"
            ),
            EmptyInterior { resolution } => write!(
                f,
                "at resolution {resolution} no grid node lies inside the cage; raise the resolution or check that \
                 the cage is a closed volume rather than a flat sheet"
            ),
            AllOutside { points } => write!(
                f,
                "all {points} mesh vertices lie outside the cage; move the cage over the mesh (or the mesh into \
                 the cage) and bind again"
            ),
            PointsOutside { count, total, first } => write!(
                f,
                "{count} of {total} mesh vertices lie outside the cage (the first is vertex {first}); enlarge the \
                 cage to enclose them, or bind with outside=\"deform\" or \"fixed\""
            ),
            NoExtension { method, count, total, first } => write!(
                f,
                "{count} of {total} mesh vertices lie outside the cage (the first is vertex {first}), and {method} \
                 coordinates do not extend past it; enlarge the cage to enclose them, or bind with \
                 outside=\"fixed\" (they stay where they are)"
            ),
            TooBig { resolution, estimated, budget, max_resolution } if *max_resolution > 0 => write!(
                f,
                "resolution {resolution} would need about {:.2} GB, over the memory budget of {:.2} GB; use \
                 resolution {max_resolution} or lower, or raise the budget",
                *estimated as f64 / 1e9,
                *budget as f64 / 1e9
            ),
            TooBig { resolution, estimated, budget, .. } => write!(
                f,
                "resolution {resolution} would need about {:.2} GB, over the memory budget of {:.2} GB, and even \
                 the lowest resolution would not fit (the weights of this many vertices alone need most of it); \
                 raise the budget",
                *estimated as f64 / 1e9,
                *budget as f64 / 1e9
            ),
            Mismatch(m) => write!(f, "{m}"),
            EdgeOutOfRange { a, b, cage_vertices } => {
                write!(f, "cage edge ({a}, {b}) names a vertex beyond the {cage_vertices} cage vertices")
            }
            EmptyMesh { task: Task::Bind } => write!(f, "no points to bind: the mesh has no vertices"),
            EmptyMesh { task: Task::GenerateCage } => write!(f, "generate a cage: the mesh has no vertices"),
            NoVolume { flat: Flatness::Point } => {
                write!(f, "all cage vertices are at one position; the cage encloses no volume")
            }
            NoVolume { flat: Flatness::Plane } => write!(f, "all cage vertices lie in one plane; the cage encloses no volume"),
            FreeBoundary(m) => write!(f, "{m}"),
            InexactSolve { why } => write!(
                f,
                "the iterative solve met its tolerance but its weights miss partition of unity ({why}): the grid barely \
                 resolves part of the cage; raise the resolution, or use solver=\"direct\" (exact, slower)"
            ),
            SingularFit => write!(
                f,
                "the fit is singular: some cage vertex has no weight on any mesh vertex; pass a positive \
                 regularization (1e-4 is a good start)"
            ),
            UnknownChoice { option, value, allowed } => write!(f, "unknown {option} '{value}'; use {allowed}"),
            OutOfRange(m) => write!(f, "{m}"),
            NoGridForm { method } => write!(
                f,
                "method \"{method}\" has no grid to hold its weights; use form=\"dense\", a grid method, or \"green\" \
                 (it has a grid form)"
            ),
            Cancelled => write!(f, "the bind was cancelled; nothing was changed"),
            Internal(m) => write!(
                f,
                "internal error in stokes_cage: {m}. This is a bug; please report it with the cage and mesh"
            ),
            Io(m) => write!(f, "{m}"),
            Parse { line, message } => write!(f, "OBJ line {line}: {message}"),
        }
    }
}

impl std::error::Error for Error {}

#[cfg(test)]
mod tests {
    use super::detail::grouped;
    use super::*;

    /// Each structured variant reads exactly as the message it replaced (Python's tests and the other
    /// platforms' comparison match these strings) and keeps the kind Python branches on.
    #[test]
    fn structured_variants_read_as_before() {
        let cases: Vec<(Error, &str, &str)> = vec![
            (
                Error::Mismatch(Mismatch::PoseColumns { columns: 8, pose: (7, 3) }),
                "bad_input",
                "weights have 8 columns (cage vertices) but the cage pose has shape (7, 3); pass the cage positions as \
                 an array of shape (8, 3)",
            ),
            (
                Error::Mismatch(Mismatch::OffsetRest { points: 5, pose: (8, 3), rest_points: (4, 3), rest_cage: (8, 3) }),
                "bad_input",
                "offset deform needs rest points (5, 3) and a rest cage of the pose's shape (8, 3); got (4, 3) and (8, 3)",
            ),
            (
                Error::Mismatch(Mismatch::Weights { values: 10, vertices: 3, cage_vertices: 4 }),
                "bad_input",
                "weights must be mesh vertices x cage vertices, got 10 values for 3 x 4",
            ),
            (
                Error::Mismatch(Mismatch::Frames { values: 7, vertices: 3 }),
                "bad_input",
                "frames must be (frames, 3, 3), matching the 3 mesh vertices the weights were bound for; got 7 values",
            ),
            (
                Error::Mismatch(Mismatch::RestCage { values: 11, cage_vertices: 4 }),
                "bad_input",
                "the rest cage must be (4, 3) to match the weights; got 11 values",
            ),
            (
                Error::Mismatch(Mismatch::SkinningRestCage { values: 11, cage_vertices: 4 }),
                "bad_input",
                "the rest cage must be (4, 3) to match the 4 weight columns; got 11 values",
            ),
            (
                Error::Mismatch(Mismatch::CageFrames { values: 13, cage_vertices: 4 }),
                "bad_input",
                "cage frames must be (frames, 4, 3) for a 4-vertex cage; got 13 values",
            ),
            (
                Error::Mismatch(Mismatch::Targets { values: 17, frames: 2, vertices: 3 }),
                "bad_input",
                "targets must be (2, 3, 3): an offset per frame and mesh vertex; got 17 values",
            ),
            (
                Error::Mismatch(Mismatch::RestPoints { values: 8, vertices: 3 }),
                "bad_input",
                "rest points must be (3, 3); got 8 values",
            ),
            (
                Error::EdgeOutOfRange { a: 2, b: 9, cage_vertices: 8 },
                "bad_input",
                "cage edge (2, 9) names a vertex beyond the 8 cage vertices",
            ),
            (Error::EmptyMesh { task: Task::Bind }, "bad_input", "no points to bind: the mesh has no vertices"),
            (Error::EmptyMesh { task: Task::GenerateCage }, "bad_input", "generate a cage: the mesh has no vertices"),
            (
                Error::NoVolume { flat: Flatness::Point },
                "bad_input",
                "all cage vertices are at one position; the cage encloses no volume",
            ),
            (
                Error::NoVolume { flat: Flatness::Plane },
                "bad_input",
                "all cage vertices lie in one plane; the cage encloses no volume",
            ),
            (
                Error::FreeBoundary(FreeBoundaryFailure::OutOfMemory { factor_bytes: 1_234_567_890 }),
                "bad_input",
                "the free-boundary factorisation ran out of memory (1.23 GB for its factor); lower the resolution or \
                 use boundary=\"mvc\"",
            ),
            (
                Error::FreeBoundary(FreeBoundaryFailure::Singular),
                "bad_input",
                "the free-boundary energy is singular: part of the cage's interior is cut off from the cage's vertices \
                 at this resolution (a thin part the grid does not resolve); raise the resolution or use boundary=\"mvc\"",
            ),
            (
                Error::FreeBoundary(FreeBoundaryFailure::Unpinned),
                "bad_input",
                "the cage's vertices do not pin the free-boundary weights (they lie in one plane, or several share a \
                 grid cell); raise the resolution or use boundary=\"mvc\"",
            ),
            (
                Error::FreeBoundary(FreeBoundaryFailure::Imprecise { defect: 0.00123 }),
                "bad_input",
                "the free-boundary weights miss linear precision by 1.2e-3 of the cage size: the energy is nearly \
                 singular at this resolution (a thin part of the cage the grid does not resolve); raise the resolution \
                 or use boundary=\"mvc\"",
            ),
            (
                Error::InexactSolve { why: "row 3 sums to 0.99".into() },
                "bad_input",
                "the iterative solve met its tolerance but its weights miss partition of unity (row 3 sums to 0.99): \
                 the grid barely resolves part of the cage; raise the resolution, or use solver=\"direct\" (exact, \
                 slower)",
            ),
            (
                Error::SingularFit,
                "bad_input",
                "the fit is singular: some cage vertex has no weight on any mesh vertex; pass a positive \
                 regularization (1e-4 is a good start)",
            ),
            (
                Error::UnknownChoice { option: "solver", value: "cg".into(), allowed: "\"multigrid\" or \"direct\"".into() },
                "bad_option",
                "unknown solver 'cg'; use \"multigrid\" or \"direct\"",
            ),
            (
                Error::NoGridForm { method: "mvc" },
                "bad_option",
                "method \"mvc\" has no grid to hold its weights; use form=\"dense\", a grid method, or \"green\" (it \
                 has a grid form)",
            ),
            (
                Error::OutOfRange(Limit::Resolution { value: 8, min: 16, max: 256, default: 64 }),
                "bad_option",
                "resolution 8 is out of range; use 16 to 256 cells along the cage's longest axis (64 is a good default)",
            ),
            (
                Error::OutOfRange(Limit::Tol { value: 2.0, default: 1e-8 }),
                "bad_option",
                "tol 2 must be between 0 and 1 (1e-8 is the default)",
            ),
            (
                Error::OutOfRange(Limit::TargetVertices { value: 5, min: 8, max: 1000, default: 100 }),
                "bad_option",
                "target vertices 5 is out of range: use 8 to 1,000 (100 is a good default)",
            ),
            (Error::OutOfRange(Limit::Offset { value: -0.5 }), "bad_option", "cage offset -0.5 must be a positive distance"),
            (
                Error::OutOfRange(Limit::Regularization { value: 0.0, default: 0.03 }),
                "bad_option",
                "regularization 0 must be positive (0.03 is the default; larger values stay nearer the dense weights)",
            ),
            (
                Error::OutOfRange(Limit::SequenceRegularization { value: -1.0 }),
                "bad_option",
                "regularization -1 must be zero or positive",
            ),
            (
                Error::OutOfRange(Limit::NoBones),
                "bad_option",
                "max_bones must be at least 1 (engines budget 50 to 150 per mesh)",
            ),
            (Error::OutOfRange(Limit::NoInfluences), "bad_option", "max_influences must be at least 1 (engines take 4 or 8)"),
            (
                Error::OutOfRange(Limit::BoneBudget { bones: 12, moving: 11, vertices: 10, min: 2, max: 11 }),
                "bad_option",
                "max_bones 12 leaves 11 moving bones for 10 vertices: use 2 to 11 bones",
            ),
        ];
        for (e, kind, message) in &cases {
            assert_eq!(e.to_string(), *message);
            assert_eq!(e.kind(), *kind, "{message}");
            // They name no edge, face or point: what Python sees of them is their kind and message.
            assert_eq!(e.location(), Location::default(), "{message}");
        }
    }

    #[test]
    fn counts_are_grouped_by_thousands() {
        let shown: Vec<String> = [0, 8, 999, 1000, 12_345, 1_000_000].into_iter().map(grouped).collect();
        assert_eq!(shown, ["0", "8", "999", "1,000", "12,345", "1,000,000"]);
    }
}
