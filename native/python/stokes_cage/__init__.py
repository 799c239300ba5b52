"""Stokes coordinates for cage-based deformation.

    >>> import numpy as np, stokes_cage as sc
    >>> cage_v, cage_f = sc.load_obj("cage.obj")
    >>> mesh_v, _ = sc.load_obj("mesh.obj")
    >>> b = sc.bind(cage_v, cage_f, mesh_v, resolution=64)
    >>> posed = b.deform(cage_v * [1.0, 1.0, 1.3])                # (N, 3); sc.deform(b, ...) alike
    >>> np.savez("b.npz", **b.to_arrays()); b = sc.Binding.from_arrays(np.load("b.npz"))

The heavy lifting is in the Rust extension ``stokes_cage._native``, whose :class:`Binding`,
:class:`GridWeights` and :class:`FaceTerms` this module hands out as they are; it only normalises inputs.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from . import _native
from ._inputs import faces as _faces, points3 as _points
from ._native import (Binding, Cancelled, FaceTerms, GridWeights, StokesCageError, MIN_RESOLUTION,  # noqa: F401
                      MAX_RESOLUTION, DEFAULT_TOL, METHODS, OPTIONS, system_memory)

if TYPE_CHECKING:  # the option names as Literal types, the reports as TypedDicts (_native.pyi)
    from ._native import BindReport, Boundary, Form, Method, Outside, Solver

from .capture import (SequenceFit, exaggerate, fit_cage_sequence, generate_cage, mesh_volume,  # noqa: E402
                      rebuild_frames, smooth_trajectory, squash_stretch)
from .skinning import SkinningFit, fit_skinning, skin, skin_bones  # noqa: E402

__all__ = ["bind", "grid_frame", "deform", "load_obj", "Binding", "GridWeights", "FaceTerms", "StokesCageError", "Cancelled",
           "MIN_RESOLUTION", "MAX_RESOLUTION", "DEFAULT_TOL", "METHODS", "OPTIONS", "system_memory", "generate_cage", "fit_cage_sequence", "SequenceFit",
           "rebuild_frames", "squash_stretch", "exaggerate", "smooth_trajectory", "mesh_volume",
           "fit_skinning", "skin", "skin_bones", "SkinningFit"]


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
    return _native.bind(_points(cage_vertices, "cage_vertices"), _faces(cage_faces), _points(points, "points"),
                        method, int(resolution), boundary, solver, float(tol), max_iterations, progress, outside,
                        memory_budget, form)


def grid_frame(cage_vertices, resolution: int = 64) -> dict:
    """The grid the grid methods bind this cage on at ``resolution``: ``{"origin": [x, y, z], "h": cell size,
    "dims": [nx, ny, nz]}`` (node (i, j, k) at origin + h (i, j, k); a point x lies in the cell whose first
    corner is floor((x - origin) / h)). The same as a bind's ``report["grid"]``, before binding.

    >>> f = sc.grid_frame(cage_v, 64)
    >>> cell = np.floor((mesh_v - f["origin"]) / f["h"]).astype(int)
    """
    return _native.grid_frame(_points(cage_vertices, "cage_vertices"), int(resolution))


def deform(weights, cage_positions, *, rest_points=None, rest_cage=None) -> np.ndarray:
    """p' = W c'. ``weights`` is the (N, C) matrix or a :class:`Binding` (then :meth:`Binding.deform`, of
    either form: a grid form deforms through its nodes, never forming W). ``cage_positions`` is one pose (C, 3) -> (N, 3) or a
    stack (F, C, 3) -> (F, N, 3).

    With ``rest_points`` and ``rest_cage`` the offset form p' = p + W (c' - c) is used (rest pose exact).
    A Green coordinates binding adds its face terms: p' = W c' + Psi F(c') with F the triangles' stretched
    normals (:meth:`FaceTerms.vectors`), or p + W (c' - c) + Psi (F(c') - F(c)) in the offset form.
    """
    if isinstance(weights, Binding):
        return weights.deform(cage_positions, rest_points, rest_cage)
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


def load_obj(path) -> tuple[np.ndarray, list[list[int]]]:
    """Reads an OBJ file: (vertices (N, 3) float64, faces as lists of 0-based indices)."""
    return _native.load_obj(str(path))
