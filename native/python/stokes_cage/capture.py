"""Performance-capture reuse: generate a cage, fit cage poses to a captured sequence, edit the cage motion
(squash and stretch, exaggeration, smoothing) and rebuild the frames P'_f = W C'_f + R_f.

    >>> cage_v, cage_f = sc.generate_cage(template_v, template_f, target_vertices=100)
    >>> b = sc.bind(cage_v, cage_f, template_v)
    >>> fit = sc.fit_cage_sequence(b.weights, frames, rest_cage=cage_v, cage_faces=cage_f)
    >>> cages, residuals = fit                       # (F, C, 3), (F, N, 3); fit.report: errors per frame
    >>> edited = sc.squash_stretch(cages, stretch=1.4, axis=2, pivot=cages.mean((0, 1)))
    >>> new_frames = sc.rebuild_frames(b.weights, edited, residuals)
"""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from . import _native
from ._inputs import faces as index_lists, points3
from ._native import Binding, StokesCageError


class SequenceFit(tuple):
    """``(cages (F, C, 3), residuals (F, N, 3))`` with ``.report``: per-frame RMS and max of the encoding
    error over the diagonal (the paper's Table 1 measure), the model reduction and the time."""

    def __new__(cls, cages, residuals, report):
        t = super().__new__(cls, (cages, residuals))
        t.report = report
        return t

    @property
    def cages(self):
        return self[0]

    @property
    def residuals(self):
        return self[1]


def generate_cage(vertices, faces=None, target_vertices: int = 100, offset: Optional[float] = None,
                  progress: Optional[Callable[[float], bool]] = None, report: bool = False):
    """A closed, outward-oriented, 2-manifold triangle cage without self-intersections around every vertex.

    ``faces`` (index lists, or None for a point cloud) make the shell follow large faces too; open meshes,
    several pieces and loose vertices all work, and every vertex ends up inside. ``target_vertices``: 8 to 1,000. ``offset``: distance of the cage from the mesh
    (default 3% of the bounding-box diagonal). Returns ``(cage_vertices (C, 3), cage_faces (F, 3))``, and the
    report (vertices, faces, genus, components, clearance, seconds, warnings) third with ``report=True``.
    """
    v = points3(vertices, "vertices", allow_empty=True)   # the core says "no vertices" in its own words
    fl = [] if faces is None else index_lists(faces, "faces")
    cv, cf, rep = _native.generate_cage(v, fl, int(target_vertices), None if offset is None else float(offset), progress)
    out = (np.asarray(cv), np.asarray(cf, dtype=np.int64))
    return out + (rep,) if report else out


def cage_edges(cage_faces) -> list:
    edges = set()
    for f in cage_faces:
        f = [int(i) for i in f]
        for a, b in zip(f, f[1:] + f[:1]):
            edges.add((min(a, b), max(a, b)))
    return sorted(edges)


def _weights(weights):
    """The (N, C) weights of a :class:`Binding`, or the matrix itself. A Green coordinates binding is
    refused: its face terms are not linear in the cage, so a least-squares fit of cage poses through its
    vertex terms alone would fit the wrong deformer without a word."""
    if isinstance(weights, Binding):
        if weights.faces is not None:
            raise StokesCageError("a Green coordinates binding cannot fit cage poses (its face terms are not "
                                  "linear in the cage); bind with method=\"projected_harmonic\" for the fit")
        return weights.weights
    return weights


def fit_cage_sequence(weights, frames, *, rest_cage, cage_faces=None, regularization: float = 1e-4) -> SequenceFit:
    """Cage poses C_f minimizing |W C_f - P_f|^2 + lambda |L (C_f - C_rest)|^2 for every frame at once.

    ``weights`` (N, C), or the :class:`Binding` from :func:`bind`; ``frames`` (F, N, 3), the captured positions of the same N vertices;
    ``rest_cage`` (C, 3). ``L`` is the uniform Laplacian of the cage's edges (from ``cage_faces``; without
    faces, the identity), ``lambda = regularization * tr(W^T W) / tr(L^T L)``, so the default 1e-4 is the same
    gentle pull for any mesh size or unit. Returns :class:`SequenceFit` ``(cages, residuals)``; with the
    residuals R_f = P_f - W C_f, ``rebuild_frames(weights, cages, residuals)`` gives the frames back exactly.
    """
    w = np.ascontiguousarray(_weights(weights), dtype=np.float64)
    p = np.ascontiguousarray(frames, dtype=np.float64)
    if p.ndim == 2:
        p = p[None]
    if w.ndim != 2 or p.ndim != 3 or p.shape[1:] != (w.shape[0], 3):
        raise StokesCageError(f"frames must have shape (F, {w.shape[0]}, 3) to match the weights {w.shape}; "
                              f"got {p.shape}")
    rc = np.ascontiguousarray(rest_cage, dtype=np.float64)
    edges = cage_edges(cage_faces) if cage_faces is not None else []
    cages, res, rep = _native.fit_cage_sequence(w, p, rc, [list(e) for e in edges], float(regularization))
    return SequenceFit(np.asarray(cages), np.asarray(res), rep)


def rebuild_frames(weights, cages, residuals) -> np.ndarray:
    """P'_f = W C'_f + R_f for an edited cage animation (F, C, 3): (F, N, 3)."""
    w = np.ascontiguousarray(_weights(weights), dtype=np.float64)
    return np.einsum("nc,fcd->fnd", w, np.asarray(cages, dtype=np.float64)) + np.asarray(residuals)


def _per_frame(value, frames: int) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    return np.full(frames, float(v)) if v.ndim == 0 else v.reshape(frames)


def squash_stretch(cages, stretch, axis=2, pivot=None) -> np.ndarray:
    """Volume-preserving squash and stretch of a cage animation (F, C, 3): scale ``stretch`` along ``axis``
    (0/1/2 or a vector) and 1/sqrt(stretch) across it, about ``pivot`` (default: each frame's cage centroid).
    ``stretch`` is one number or one per frame (keyframed values); the map's determinant is 1."""
    c = np.asarray(cages, dtype=np.float64)
    F = c.shape[0]
    s = _per_frame(stretch, F)
    if np.any(s <= 0):
        raise StokesCageError("stretch must be positive (1 leaves the cage as it is, 2 doubles its length)")
    a = np.eye(3)[axis] if np.ndim(axis) == 0 else np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    piv = c.mean(axis=1) if pivot is None else np.broadcast_to(np.asarray(pivot, dtype=np.float64), (F, 3))
    d = c - piv[:, None]
    along = (d @ a)[..., None] * a
    return piv[:, None] + s[:, None, None] * along + (d - along) / np.sqrt(s)[:, None, None]


def exaggerate(cages, factor) -> np.ndarray:
    """Scales the cage motion about its temporal average: C'_f = mean + factor (C_f - mean)."""
    c = np.asarray(cages, dtype=np.float64)
    mean = c.mean(axis=0, keepdims=True)
    return mean + _per_frame(factor, c.shape[0])[:, None, None] * (c - mean)


def smooth_trajectory(cages, sigma: float = 1.5) -> np.ndarray:
    """Gaussian smoothing of every cage vertex's trajectory over time (sigma in frames). The ends are
    extended by odd reflection through the first and last pose, so a still cage stays still and a motion
    linear in time is kept exactly, ends included."""
    c = np.asarray(cages, dtype=np.float64)
    if sigma <= 0 or c.shape[0] < 2:
        return c.copy()
    r = max(1, int(np.ceil(3 * sigma)))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    # Odd reflection through the end poses: a still cage stays still, a linear motion stays linear.
    idx = np.arange(-r, c.shape[0] + r)
    inner = np.clip(idx, 0, c.shape[0] - 1)
    mirror = np.clip(np.where(idx < 0, -idx, np.where(idx >= c.shape[0], 2 * (c.shape[0] - 1) - idx, idx)), 0, c.shape[0] - 1)
    end = np.where(idx < 0, 0, np.where(idx >= c.shape[0], c.shape[0] - 1, idx))
    padded = np.where(((idx < 0) | (idx >= c.shape[0]))[:, None, None], 2 * c[end] - c[mirror], c[inner])
    out = np.zeros_like(c)
    for i, kk in enumerate(k):
        out += kk * padded[i:i + c.shape[0]]
    return out


def mesh_volume(vertices, faces) -> np.ndarray:
    """Signed volume of a closed mesh (faces fan-triangulated); vertices (N, 3) or (F, N, 3)."""
    v = np.asarray(vertices, dtype=np.float64)
    tris = np.array([(f[0], f[i], f[i + 1]) for f in faces for i in range(1, len(f) - 1)])
    a, b, c = v[..., tris[:, 0], :], v[..., tris[:, 1], :], v[..., tris[:, 2], :]
    return np.einsum("...i,...i->...", a, np.cross(b, c)).sum(-1) / 6.0
