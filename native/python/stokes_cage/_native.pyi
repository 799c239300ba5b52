"""Types of the Rust extension module (native/src/python.rs). The public API is the package's own
functions (``stokes_cage.bind`` and so on), which normalise their inputs and call these."""
from typing import Callable, Literal, Optional

import numpy as np
import numpy.typing as npt

Method = Literal["projected_harmonic", "stokes", "harmonic", "mvc", "mean_value"]
Boundary = Literal["mvc", "clamped", "free"]
Solver = Literal["multigrid", "mg", "auto", "direct", "cholesky", "jacobi"]
Outside = Literal["deform", "fixed", "refuse"]
ErrorKind = Literal["bad_input", "non_finite", "index_out_of_range", "too_small", "degenerate_face", "open_edge",
                    "non_manifold_edge", "inconsistent_orientation", "overlapping_pieces", "empty_interior",
                    "all_outside", "points_outside", "too_big", "bad_option", "internal", "io", "parse"]
Progress = Optional[Callable[[float], Optional[bool]]]
F64 = npt.NDArray[np.float64]

MIN_RESOLUTION: int
MAX_RESOLUTION: int
DEFAULT_TOL: float
OPTION_NAMES: dict[str, list[str]]   # per option ("method", "boundary", "solver", "outside"): every name accepted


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


def bind(cage_vertices: F64, cage_faces: list[list[int]], points: F64, method: Method, resolution: int,
         boundary: Boundary, solver: Solver, tol: float, max_iterations: Optional[int] = None,
         progress: Progress = None, outside: Outside = "deform",
         memory_budget: Optional[int] = None) -> tuple[F64, list[bool], str]: ...
def deform(weights: F64, cage: F64) -> F64: ...
def deform_stack(weights: F64, poses: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def deform_offset(weights: F64, rest_points: F64, rest_cage: F64, cage: F64) -> F64: ...
def load_obj(path: str) -> tuple[F64, list[list[int]]]: ...
def generate_cage(points: F64, faces: list[list[int]], target_vertices: int = 100, offset: Optional[float] = None,
                  progress: Progress = None) -> tuple[F64, npt.NDArray[np.uint32], str]: ...
def fit_cage_sequence(weights: F64, frames: npt.NDArray[np.float64], rest_cage: F64, cage_edges: list[list[int]],
                      regularization: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], str]: ...
def fit_skinning(weights: F64, cage_frames: npt.NDArray[np.float64], rest_cage: F64, max_influences: int,
                 static_bone: bool, regularization: float, rest_points: Optional[F64] = None,
                 progress: Progress = None, max_bones: Optional[int] = None
                 ) -> tuple[npt.NDArray[np.int32], F64, str, Optional[tuple[npt.NDArray[np.float64], F64]]]: ...
def _panic_for_test() -> None: ...
