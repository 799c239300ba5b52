"""Types of the Rust extension module (native/src/python/). The public API is the package's own
functions (``stokes_cage.bind`` and so on), which normalise their inputs and call these."""
from typing import Callable, Literal, Mapping, Optional, TypedDict, Union

import numpy as np
import numpy.typing as npt

Method = Literal["projected_harmonic", "stokes", "harmonic", "mvc", "green", "mean_value", "green_coordinates"]
Boundary = Literal["mvc", "clamped", "free"]
Solver = Literal["multigrid", "mg", "auto", "direct", "cholesky", "jacobi"]
Outside = Literal["deform", "fixed", "refuse"]
Form = Literal["dense", "grid"]
ErrorKind = Literal["bad_input", "non_finite", "index_out_of_range", "too_small", "degenerate_face", "open_edge",
                    "non_manifold_edge", "inconsistent_orientation", "overlapping_pieces", "empty_interior",
                    "all_outside", "points_outside", "no_extension", "too_big", "bad_option", "internal", "io", "parse"]
Progress = Optional[Callable[[float], Optional[bool]]]
F64 = npt.NDArray[np.float64]

MIN_RESOLUTION: int
MAX_RESOLUTION: int
DEFAULT_TOL: float
OPTION_NAMES: dict[str, list[str]]   # per option ("method", "boundary", "solver", "outside"): every name accepted


class MethodInfo(TypedDict):
    """One coordinate method, as native/src/method.rs describes it (the add-on's menu and panel read it)."""
    name: Method                     # the primary name; the add-on's identifier is name.upper()
    aliases: list[str]
    label: str
    description: str
    when: str                        # when to pick it, in a few words (the Bind panel shows it)
    grid: bool                       # solves on the voxel grid (takes `resolution`)
    equation: Optional[Literal["laplace", "biharmonic"]]   # None: closed form
    boundary: Optional[Boundary]     # the data it always uses; None: the `boundary` option chooses
    polish: str                      # "always", "never", or the boundary data with which rows are projected
    face_terms: bool                 # its bindings have face coordinates too (Green coordinates; form="grid" puts both at the nodes)
    options: list[str]               # the bind options that change its weights (names in OPTIONS)


class ChoiceInfo(TypedDict):
    name: str
    label: str
    description: str


class OptionInfo(TypedDict, total=False):
    """One option of bind, as native/src/options.rs describes it: ``type`` "int" or "float" with ``default``,
    ``min``, ``max``; "choice" with ``choices`` (the first is the default); "optional" (unset: the core picks)."""
    name: str
    label: str
    description: str
    type: Literal["int", "float", "choice", "optional"]
    default: Union[int, float]
    min: Union[int, float]
    max: Union[int, float]
    choices: list[ChoiceInfo]


METHODS: list[MethodInfo]            # every method, the default first
OPTIONS: list[OptionInfo]            # every bind option but the method


class Grid(TypedDict):
    origin: list[float]
    h: float
    dims: list[int]


class StageInfo(TypedDict):
    name: str                        # validate, voxelize, boundary, solve, sample; or mvc
    seconds: float
    peak_bytes: int


class BlockInfo(TypedDict):
    first_handle: int
    handles: int
    iterations: int
    rel_residual: float


class BindReport(TypedDict):
    """What bind reports (native/src/bind/report.rs; the tests check these keys both ways)."""
    method: Method
    form: Form
    boundary: Boundary
    solver: Solver
    resolution: int
    tol: float
    grid: Optional[Grid]
    cage_vertices: int
    cage_triangles: int
    points: int
    interior_nodes: int
    exterior_nodes: int
    unknowns: int
    multigrid_levels: int
    blocks: list[BlockInfo]
    iterations_max: int
    rel_residual_max: float
    points_all_corners_inside: int
    points_near_cage: int
    points_outside_grid_interior: int
    points_outside_cage: int
    partition_of_unity_error: float
    points_fixed: int
    estimated_bytes: int
    memory_budget: int
    linear_precision_defect: float
    polish_max_change: float
    polished: bool
    grid_nodes: int                  # nodes the grid form holds weights for (0 in dense form)
    stages: list[StageInfo]
    seconds: float
    peak_bytes: int
    threads: int                     # worker threads: one per CPU the OS gives this process
    warnings: list[str]


class CageReport(TypedDict):
    """What generate_cage reports (native/src/capture/generate_cage/mod.rs)."""
    vertices: int
    faces: int
    components: int
    genus: int
    offset: float
    offset_over_diagonal: float
    clearance: float
    clearance_over_diagonal: float
    grid: list[int]
    level_set_vertices: int
    collapses: int
    seconds: float
    stage_seconds: list[float]       # distance field, level set, simplification
    warnings: list[str]


class FitReport(TypedDict):
    """What fit_cage_sequence reports (native/src/capture/fit_sequence.rs)."""
    frames: int
    mesh_vertices: int
    cage_vertices: int
    reduction: float
    regularization: float
    rms: list[float]
    max: list[float]
    seconds: float


class SkinningReport(TypedDict):
    """What fit_skinning reports (native/src/skinning/fit_skinning.rs)."""
    frames: int
    vertices: int
    bones: int
    max_influences: int
    mean_influences: float
    static_vertices: int
    regularization: float
    diagonal: float
    rms: list[float]
    max: list[float]
    rms_all: float
    max_all: float
    seconds: float


class StokesCageError(ValueError):
    """A bind, deform or fit could not be done; the message says why and what to do. The fields say what it
    points at, so a program can show it without parsing the message."""

    kind: ErrorKind
    edge: Optional[tuple[int, int]]        # a cage edge (vertex indices)
    face: Optional[int]                    # the cage face it is about
    faces: tuple[int, ...]                 # further faces (two faces of opposite orientation)
    vertices: tuple[int, ...]              # cage vertices: a hole's boundary loop, a vertex inside another piece
    point: Optional[int]                   # a mesh vertex: the first NaN one, the first outside the cage
    count: Optional[int]                   # open edges, outside points, faces on a non-manifold edge
    max_resolution: Optional[int]          # over the memory budget: the largest resolution that fits (0: none)


class Cancelled(Exception):
    """The progress callback cancelled the work; nothing was changed."""


class GridWeights:
    """A binding through the grid (``form="grid"``): per point the 8 nodes of its grid cell and their trilinear
    coefficients, per node used its weights and position (and Green's face weights). Built by ``bind``, or
    from stored arrays (any array-likes; converted, not copied where they are C-contiguous of the type)."""
    def __init__(self, corners: npt.ArrayLike, coefficients: npt.ArrayLike, node_weights: npt.ArrayLike,
                 node_positions: npt.ArrayLike, node_face_weights: Optional[npt.ArrayLike] = None) -> None: ...
    @property
    def corners(self) -> npt.NDArray[np.uint32]: ...        # (N, 8): rows of node_weights
    @property
    def coefficients(self) -> F64: ...                      # (N, 8): summing to 1 (0 for a point left fixed)
    @property
    def node_weights(self) -> F64: ...                      # (M, C)
    @property
    def node_positions(self) -> F64: ...                    # (M, 3)
    @property
    def node_face_weights(self) -> Optional[F64]: ...       # (M, T): Green coordinates' face weights
    def dense(self, node_values: Optional[npt.ArrayLike] = None) -> F64: ...   # W (N, C), or node rows (M, K) -> (N, K)
    def gather(self, node_values: npt.ArrayLike) -> F64: ...                   # (M, D) -> (N, D), (F, M, D) -> (F, N, D)
    def deform(self, cage_positions: npt.ArrayLike, rest_points: Optional[npt.ArrayLike] = None,
               rest_cage: Optional[npt.ArrayLike] = None) -> F64: ...          # (C, 3) -> (N, 3), (F, C, 3) -> (F, N, 3)


class FaceTerms:
    """Green coordinates' face part: ψ over the cage's triangles (as the bind oriented them) and the rest
    cage each triangle's stretch is measured against. Through the grid, ``weights`` is interpolated from the
    grid's ``node_face_weights`` on first read."""
    def __init__(self, weights: npt.ArrayLike, triangles: npt.ArrayLike, rest_cage: npt.ArrayLike) -> None: ...
    @property
    def weights(self) -> F64: ...                           # (N, T)
    @property
    def triangles(self) -> npt.NDArray[np.uint32]: ...      # (T, 3)
    @property
    def rest_cage(self) -> F64: ...                         # (C, 3)
    def vectors(self, cage_positions: npt.ArrayLike) -> F64: ...   # s_j n'_j: (C, 3) -> (T, 3), (F, C, 3) -> (F, T, 3)


class Binding:
    """What ``bind`` returns and ``deform``, ``fit_skinning`` and ``fit_cage_sequence`` take: dense or through
    the grid, with Green's face terms, its report and outside flags. Stored with ``to_arrays`` (``np.savez``)
    and ``from_arrays``; it pickles the same way."""
    def __init__(self, weights: Optional[npt.ArrayLike] = None, report: Optional[BindReport] = None,
                 outside: Optional[npt.ArrayLike] = None, grid: Optional[GridWeights] = None,
                 faces: Optional[FaceTerms] = None) -> None: ...
    @property
    def weights(self) -> F64: ...                           # (N, C); through the grid interpolated on first read, kept
    @property
    def has_dense_weights(self) -> bool: ...                # the (N, C) matrix is held (dense form, or weights read)
    @property
    def outside(self) -> npt.NDArray[np.bool_]: ...         # (N,)
    @property
    def report(self) -> BindReport: ...
    @property
    def grid(self) -> Optional[GridWeights]: ...            # form="grid"
    @property
    def faces(self) -> Optional[FaceTerms]: ...             # method="green"
    def deform(self, cage_positions: npt.ArrayLike, rest_points: Optional[npt.ArrayLike] = None,
               rest_cage: Optional[npt.ArrayLike] = None) -> F64: ...          # (C, 3) -> (N, 3), (F, C, 3) -> (F, N, 3)
    def to_arrays(self) -> dict[str, np.ndarray]: ...       # outside, report (JSON, 0-d str), weights or the grid's, faces'
    @staticmethod
    def from_arrays(arrays: Mapping[str, np.ndarray]) -> "Binding": ...


class GridFrame(TypedDict):
    origin: list[float]
    h: float
    dims: list[int]


def grid_frame(cage_vertices: F64, resolution: int) -> GridFrame: ...


def bind(cage_vertices: F64, cage_faces: list[list[int]], points: F64, method: Method, resolution: int,
         boundary: Boundary, solver: Solver, tol: float, max_iterations: Optional[int] = None,
         progress: Progress = None, outside: Outside = "deform",
         memory_budget: Optional[int] = None, form: Form = "dense") -> Binding: ...
def deform(weights: F64, cage: F64) -> F64: ...
def deform_stack(weights: F64, poses: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def deform_offset(weights: F64, rest_points: F64, rest_cage: F64, cage: F64) -> F64: ...
def face_vectors(rest_cage: F64, cage: F64, triangles: npt.NDArray[np.uint32]) -> F64: ...
def load_obj(path: str) -> tuple[F64, list[list[int]]]: ...
def generate_cage(points: F64, faces: list[list[int]], target_vertices: int = 100, offset: Optional[float] = None,
                  progress: Progress = None) -> tuple[F64, npt.NDArray[np.uint32], CageReport]: ...
def fit_cage_sequence(weights: F64, frames: npt.NDArray[np.float64], rest_cage: F64, cage_edges: list[list[int]],
                      regularization: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], FitReport]: ...
def fit_skinning(weights: F64, cage_frames: npt.NDArray[np.float64], rest_cage: F64, max_influences: int,
                 static_bone: bool, regularization: float, rest_points: Optional[F64] = None,
                 progress: Progress = None, max_bones: Optional[int] = None,
                 targets: Optional[npt.NDArray[np.float64]] = None
                 ) -> tuple[npt.NDArray[np.int32], F64, SkinningReport, Optional[tuple[npt.NDArray[np.float64], F64]]]: ...
class SystemMemory(TypedDict):
    """What the OS says about memory, read the way each platform reports it (native/src/memory/system.rs)."""
    physical: Optional[int]          # installed physical memory, bytes (None where the OS would not say)
    available: Optional[int]         # what the OS could hand out now without swapping, bytes
    peak_resident: Optional[int]     # this process's high-water mark of physical memory, bytes
    default_budget: int              # the memory budget a bind gets without memory_budget: half of physical
    source: str                      # which calls were read, e.g. "windows: GlobalMemoryStatusEx, ..."


def system_memory() -> SystemMemory: ...
def _panic_for_test() -> None: ...
