//! One error type for the whole pipeline. Every `Display` says what is wrong *and* what to do about it,
//! because these strings reach artists verbatim (Python exceptions, Blender reports).

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// An input array has the wrong shape or is empty.
    BadInput(String),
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
    /// A resolution outside the supported range.
    BadOption(String),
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
            BadInput(_) => "bad_input",
            Shape { .. } | OffsetNeedsBoth | Layout { .. } | NoWeights | MissingArray { .. } => "bad_input",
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
            BadOption(_) => "bad_option",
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
            BadInput(m) => write!(f, "{m}"),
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
            BadOption(m) => write!(f, "{m}"),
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
