"""Stokes coordinates for cage-based deformation.

    >>> import numpy as np, stokes_cage as sc
    >>> cage_v, cage_f = sc.load_obj("cage.obj")
    >>> mesh_v, _ = sc.load_obj("mesh.obj")
    >>> b = sc.bind(cage_v, cage_f, mesh_v, resolution=64)
    >>> posed = sc.deform(b.weights, cage_v * [1.0, 1.0, 1.3])   # (N, 3)

The heavy lifting is in the Rust extension ``stokes_cage._native``; this module only normalises inputs.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from . import _native
from ._inputs import faces as _faces, points3 as _points
from ._native import (Cancelled, StokesCageError, MIN_RESOLUTION, MAX_RESOLUTION, DEFAULT_TOL, METHODS,  # noqa: F401
                      OPTIONS, system_memory)

if TYPE_CHECKING:  # the option names as Literal types, the reports as TypedDicts (_native.pyi)
    from ._native import BindReport, Boundary, Form, Method, Outside, Solver

from .capture import (SequenceFit, exaggerate, fit_cage_sequence, generate_cage, mesh_volume,  # noqa: E402
                      rebuild_frames, smooth_trajectory, squash_stretch)
from .skinning import SkinningFit, fit_skinning, skin, skin_bones  # noqa: E402

__all__ = ["bind", "deform", "load_obj", "Binding", "GridWeights", "FaceTerms", "StokesCageError", "Cancelled",
           "MIN_RESOLUTION", "MAX_RESOLUTION", "DEFAULT_TOL", "METHODS", "OPTIONS", "system_memory", "generate_cage", "fit_cage_sequence", "SequenceFit",
           "rebuild_frames", "squash_stretch", "exaggerate", "smooth_trajectory", "mesh_volume",
           "fit_skinning", "skin", "skin_bones", "SkinningFit"]


@dataclass
class GridWeights:
    """A binding through the grid (``bind(..., form="grid")``): per point the 8 nodes of its grid cell
    (``corners`` (N, 8) uint32, rows of ``node_weights``) and their trilinear ``coefficients`` (N, 8), summing
    to 1 (all 0 for a point left fixed); per node used, its weights ``node_weights`` (M, C), each row summing
    to 1 and reproducing the node's position (``node_positions`` (M, 3)) where the method is exact. The dense
    weights are the interpolation W = sum_k t_k U[j_k]; they are never needed to deform. Green coordinates
    add their face coordinates at the nodes, ``node_face_weights`` (M, T)."""

    corners: np.ndarray
    coefficients: np.ndarray
    node_weights: np.ndarray
    node_positions: np.ndarray
    node_face_weights: Optional[np.ndarray] = None

    def dense(self, node_values=None) -> np.ndarray:
        """W (N, C): each row the trilinear sum of its corners' rows (one corner at a time: never N x 8 x C);
        or the same interpolation of other per-node rows (M, K), such as ``node_face_weights``."""
        u = self.node_weights if node_values is None else node_values
        w = np.zeros((len(self.corners), u.shape[1]))
        for k in range(self.corners.shape[1]):
            w += self.coefficients[:, k, None] * u[self.corners[:, k]]
        return w

    def gather(self, node_values) -> np.ndarray:
        """sum_k t_k y[j_k] per point of per-node vectors y (M, 3) -> (N, 3), or (F, M, 3) -> (F, N, 3)."""
        y = np.asarray(node_values)
        return np.einsum("nk,...nkd->...nd", self.coefficients, y[..., self.corners, :])

    def deform(self, cage_positions, rest_points=None, rest_cage=None) -> np.ndarray:
        """p' = sum_k t_k (U c')[j_k] for one pose (C, 3) -> (N, 3) or a stack (F, C, 3) -> (F, N, 3): a pass
        over the nodes, then 8 per point. With ``rest_points`` and ``rest_cage``, the offset form."""
        c = np.asarray(cage_positions, dtype=np.float64)
        moved = c - np.asarray(rest_cage, dtype=np.float64) if rest_cage is not None else c
        out = self.gather(np.einsum("mc,...cd->...md", self.node_weights, moved))
        return out + np.asarray(rest_points, dtype=np.float64) if rest_points is not None else out


@dataclass
class FaceTerms:
    """The face part of Green coordinates (``method="green"``): ``weights`` psi (N, T) over the cage's
    ``triangles`` (T, 3) uint32, fanned and oriented outward as the bind did it, and the ``rest_cage`` (C, 3)
    each triangle's stretch is measured against. A pose c' moves a point to
    sum_i phi_i c'_i + sum_j psi_j s_j n'_j (n'_j the deformed triangle's unit normal, s_j its stretch)."""

    weights: np.ndarray
    triangles: np.ndarray
    rest_cage: np.ndarray

    def vectors(self, cage_positions) -> np.ndarray:
        """s_j n'_j (T, 3) for one pose (C, 3), or (F, T, 3) for a stack (F, C, 3); at rest, the unit normals."""
        c = np.asarray(cage_positions, dtype=np.float64)
        if c.ndim == 3:
            return np.stack([self.vectors(pose) for pose in c])
        return _native.face_vectors(self.rest_cage, _points(c, "cage_positions"), self.triangles)


class Binding:
    """Result of :func:`bind`: ``weights`` (points x cage vertices, rows sum to 1), ``outside`` (per point:
    outside the cage), ``report`` (a dict; its keys are ``_native.BindReport``'s), with ``form="grid"``
    ``grid`` (:class:`GridWeights`), from which ``weights`` is interpolated on first use, and with
    ``method="green"`` ``faces`` (:class:`FaceTerms`): then ``weights`` are the vertex coordinates phi, and
    :func:`deform` adds the face terms."""

    def __init__(self, weights=None, report=None, outside=None, grid: Optional[GridWeights] = None,
                 faces: Optional[FaceTerms] = None):
        self._weights, self.grid, self._faces = weights, grid, faces
        self.report: "BindReport" = report if report is not None else {}  # type: ignore[assignment]
        self.outside = np.zeros(0, dtype=bool) if outside is None else outside

    @property
    def weights(self) -> np.ndarray:
        if self._weights is None and self.grid is not None:
            self._weights = self.grid.dense()
        return self._weights

    @weights.setter
    def weights(self, value) -> None:
        self._weights = value

    @property
    def faces(self) -> Optional[FaceTerms]:
        """Green coordinates' face terms (None for the other methods); through the grid, their per-point
        ``weights`` are interpolated from ``grid.node_face_weights`` on first use."""
        f = self._faces
        if f is not None and f.weights is None and self.grid is not None:
            f.weights = self.grid.dense(self.grid.node_face_weights)
        return f

    @faces.setter
    def faces(self, value) -> None:
        self._faces = value

    def __repr__(self) -> str:
        form = ("green, grid" if self.grid is not None else "green") if self._faces is not None else \
            "grid" if self.grid is not None else "dense"
        n = len(self.outside)
        return f"Binding({n} points, {self.report.get('cage_vertices', '?')} cage vertices, {form})"


def bind(cage_vertices, cage_faces, points, *, method: "Method" = "projected_harmonic", resolution: int = 64,
         boundary: "Boundary" = "mvc", solver: "Solver" = "multigrid", tol: float = DEFAULT_TOL,
         max_iterations: Optional[int] = None,
         progress: Optional[Callable[[float], Optional[bool]]] = None,
         outside: "Outside" = "deform", memory_budget: Optional[int] = None, form: "Form" = "dense") -> Binding:
    """Binds ``points`` (N, 3) to the cage (C vertices, polygon faces) and returns a :class:`Binding`.

    method: "projected_harmonic" (default: harmonic coordinates projected onto sum(w) = 1, sum(w c) = p, exact
    and the smoothest measured), "stokes" (biharmonic, the paper's), "harmonic" (like Blender's Mesh Deform)
    or "mvc" (no grid).
    resolution: grid cells along the cage's longest axis (16 to 256).
    boundary (Stokes only): "mvc" (mean value slopes: exactly linearly precise), "clamped" (zero slope) or
    "free" (only the cage vertices constrained, exact from the energy; one sparse factorisation).
    method "green": Green coordinates in closed form, vertex and face coordinates (``faces``);
    detail-preserving, not affine. Points outside the cage: outside="fixed" or "refuse" ("deform" raises
    when any point is outside: they have no extension past the cage here). With form="grid" they are
    computed at the grid nodes of the points' cells (``resolution``) and interpolated: exact at rest and
    under Σφ = 1, but Green coordinates are not trilinear (scripts/green_grid.py measures how far it strays).
    solver: "multigrid" (fast, default), "direct" (sparse Cholesky, small grids), "jacobi" (reference).
    tol: relative residual of every handle's solve (DEFAULT_TOL, 1e-8: every weight within 1.5e-7 of a
    tol=1e-13 solve on the shipped models at 64 and 128).
    progress: called with a fraction in [0, 1] from a worker thread; return False to cancel
    (raises :class:`Cancelled`).
    outside: points outside the cage get weights extended from the boundary data ("deform"), zero rows
    so the offset form leaves them in place ("fixed"), or the bind is refused ("refuse").
    memory_budget: bytes; a bind estimated above it is refused before allocating (default: half the RAM).
    form: "dense" (the (N, C) weights) or "grid" (the grid methods and "green": weights at the grid nodes the points'
    cells use, interpolated per point, :class:`GridWeights`; the (N, C) matrix is never formed, and
    ``weights`` interpolates it on first use). The grid form's interpolation equals the dense weights to
    round-off.
    """
    cage = _points(cage_vertices, "cage_vertices")
    w, out, report, grid, faces = _native.bind(cage, _faces(cage_faces), _points(points, "points"), method,
                                               int(resolution), boundary, solver, float(tol), max_iterations,
                                               progress, outside, memory_budget, form)
    if faces is not None and grid is not None:   # Green coordinates through the grid: psi is per node
        return Binding(report=report, outside=np.asarray(out, dtype=bool),
                       grid=GridWeights(*(np.asarray(a) for a in grid), node_face_weights=np.asarray(faces[0])),
                       faces=FaceTerms(None, np.asarray(faces[1]), np.array(cage, dtype=np.float64)))
    if faces is not None:
        return Binding(weights=w, report=report, outside=np.asarray(out, dtype=bool),
                       faces=FaceTerms(np.asarray(faces[0]), np.asarray(faces[1]), np.array(cage, dtype=np.float64)))
    if grid is not None:
        return Binding(report=report, outside=np.asarray(out, dtype=bool),
                       grid=GridWeights(*(np.asarray(a) for a in grid)))
    return Binding(weights=w, report=report, outside=np.asarray(out, dtype=bool))


def deform(weights, cage_positions, *, rest_points=None, rest_cage=None) -> np.ndarray:
    """p' = W c'. ``weights`` is the (N, C) matrix or a :class:`Binding` (of either form: a grid form
    deforms through its nodes, never forming W). ``cage_positions`` is one pose (C, 3) -> (N, 3) or a
    stack (F, C, 3) -> (F, N, 3).

    With ``rest_points`` and ``rest_cage`` the offset form p' = p + W (c' - c) is used (rest pose exact).
    A Green coordinates binding adds its face terms: p' = W c' + Psi F(c') with F the triangles' stretched
    normals (:meth:`FaceTerms.vectors`), or p + W (c' - c) + Psi (F(c') - F(c)) in the offset form.
    """
    if isinstance(weights, Binding) and weights._faces is not None:
        return _deform_green(weights, cage_positions, rest_points, rest_cage)
    if isinstance(weights, Binding):
        if weights.grid is not None:
            if (rest_points is None) != (rest_cage is None):
                raise StokesCageError("the offset form needs both rest_points and rest_cage")
            c = np.asarray(cage_positions, dtype=np.float64)
            if c.ndim not in (2, 3) or c.shape[-1] != 3:
                raise StokesCageError(f"cage_positions must have shape (C, 3) or (F, C, 3); got {c.shape}")
            return weights.grid.deform(c, rest_points, rest_cage)
        weights = weights.weights
    w = np.ascontiguousarray(weights, dtype=np.float64)
    c = np.ascontiguousarray(cage_positions, dtype=np.float64)
    if (rest_points is None) != (rest_cage is None):
        raise StokesCageError("the offset form needs both rest_points and rest_cage")
    if c.ndim == 3:
        if rest_points is not None:
            rp = np.ascontiguousarray(rest_points, dtype=np.float64)
            rc = np.ascontiguousarray(rest_cage, dtype=np.float64)
            return _native.deform_stack(w, np.ascontiguousarray(c - rc[None])) + rp[None]
        return _native.deform_stack(w, c)
    if c.ndim != 2:
        raise StokesCageError(f"cage_positions must have shape (C, 3) or (F, C, 3); got {c.shape}")
    if rest_points is not None:
        return _native.deform_offset(w, _points(rest_points, "rest_points"),
                                     np.ascontiguousarray(rest_cage, dtype=np.float64), c)
    return _native.deform(w, c)


def _deform_green(b: Binding, cage_positions, rest_points, rest_cage) -> np.ndarray:
    if (rest_points is None) != (rest_cage is None):
        raise StokesCageError("the offset form needs both rest_points and rest_cage")
    c = np.asarray(cage_positions, dtype=np.float64)
    if c.ndim not in (2, 3) or c.shape[-1] != 3 or c.shape[-2] != b.faces.rest_cage.shape[0]:
        raise StokesCageError(f"cage_positions must have shape (C, 3) or (F, C, 3) with C = "
                              f"{b.faces.rest_cage.shape[0]}; got {c.shape}")
    terms = b._faces
    rc = None if rest_cage is None else np.asarray(rest_cage, dtype=np.float64)
    if b.grid is not None:   # through the nodes: y = U c' + Psi F(c') per node, then 8 per point
        g = b.grid
        moved, faces = (c, terms.vectors(c)) if rc is None else (c - rc, terms.vectors(c) - terms.vectors(rc))
        y = np.einsum("mc,...cd->...md", g.node_weights, moved) + np.einsum("mt,...td->...md", g.node_face_weights, faces)
        out = g.gather(y)
        return out if rest_points is None else out + np.asarray(rest_points, dtype=np.float64)
    psi, w = terms.weights, b.weights
    face = np.einsum("nt,...td->...nd", psi, terms.vectors(c))
    if rest_points is None:
        return np.einsum("nc,...cd->...nd", w, c) + face
    rest_face = psi @ terms.vectors(rc)
    return np.asarray(rest_points, dtype=np.float64) + np.einsum("nc,...cd->...nd", w, c - rc) + face - rest_face


def load_obj(path) -> tuple[np.ndarray, list[list[int]]]:
    """Reads an OBJ file: (vertices (N, 3) float64, faces as lists of 0-based indices)."""
    return _native.load_obj(str(path))
