"""Skinning for game engines: linear blend skinning weights that reproduce the cage deformer with one
translation-only bone per cage vertex (glTF, FBX, Unreal, Unity and Godot take at most 4 or 8 non-negative
weights per vertex).

    >>> b = sc.bind(cage_v, cage_f, mesh_v)
    >>> idx, s, report = sc.fit_skinning(b.weights, poses, cage_v, max_influences=4)   # poses (F, C, 3)
    >>> frames = sc.skin(mesh_v, idx, s, poses, cage_v)                                # (F, N, 3)
    >>> report["rms_all"], report["max_all"]                                           # over the diagonal
"""
from __future__ import annotations

import json
from typing import Callable, Optional

import numpy as np

from . import _native
from ._inputs import points3
from ._native import StokesCageError


def _frames(cage_frames, c: int) -> np.ndarray:
    f = np.asarray(cage_frames, dtype=np.float64)
    if f.ndim == 2:
        f = f[None]
    if f.ndim != 3 or f.shape[1:] != (c, 3):
        raise StokesCageError(f"cage_frames must have shape (F, {c}, 3), one pose of the {c}-vertex cage per "
                              f"frame; got {f.shape}")
    return np.ascontiguousarray(f)


def fit_skinning(weights, cage_frames, rest_cage, *, max_influences: int = 4, static_bone: bool = False,
                 regularization: float = 0.03, rest_points=None,
                 progress: Optional[Callable[[float], Optional[bool]]] = None):
    """Fits at most ``max_influences`` non-negative weights per vertex, summing to 1, to bones that translate
    with the cage vertices: min over s of sum_f |sum_j s_j (c'_fj - c_j) - (W (c'_f - c))_i|^2 per vertex, over
    the given frames (include poses the rig must hold; the rest pose adds nothing).

    ``weights`` (N, C) from :func:`bind` (rows may sum to less than 1 with ``static_bone``: a mask or a
    strength); ``cage_frames`` (F, C, 3); ``rest_cage`` (C, 3). ``static_bone=True`` adds bone C, which never
    moves and takes the weight 1 - sum(w). ``regularization`` pulls the fit towards the dense weights
    (relative to the motion's size), so poses outside the fitted frames deform sensibly too: on the armadillo,
    fitted to 5 poses and measured on 5 others, 0.03 keeps the unseen error at 5.1e-3 of the diagonal where
    1e-6 overfits to 7.4e-3; 0 is not allowed (the fit would be singular). ``rest_points``
    (N, 3) only sets the diagonal the errors are measured against (default: W times the rest cage).

    Returns ``(indices (N, k) int32, skin_weights (N, k) float64, report)``; rows are sorted largest first and
    unused slots repeat the first index with weight 0. The report has the error per frame (``rms``, ``max``) and
    overall (``rms_all``, ``max_all``) as fractions of the diagonal, and the time in ``seconds``.
    """
    w = np.ascontiguousarray(weights, dtype=np.float64)
    if w.ndim != 2:
        raise StokesCageError(f"weights must have shape (N, C); got {w.shape}")
    rc = points3(rest_cage, "rest_cage")
    if rc.shape[0] != w.shape[1]:
        raise StokesCageError(f"rest_cage has {rc.shape[0]} vertices but the weights have {w.shape[1]} columns")
    rp = None if rest_points is None else points3(rest_points, "rest_points")
    idx, s, rep = _native.fit_skinning(w, _frames(cage_frames, rc.shape[0]), rc, int(max_influences),
                                       bool(static_bone), float(regularization), rp, progress)
    return np.asarray(idx), np.asarray(s), json.loads(rep)


def skin(rest_points, indices, skin_weights, cage_frames, rest_cage) -> np.ndarray:
    """Linear blend skinning with translation-only bones: p_i + sum_k s_ik (c'_f,idx_ik - c_idx_ik) for each frame,
    (F, N, 3). An index equal to the cage size is the static bone (no motion)."""
    rc = points3(rest_cage, "rest_cage")
    t = _frames(cage_frames, rc.shape[0]) - rc[None]
    t = np.concatenate([t, np.zeros((t.shape[0], 1, 3))], axis=1)  # the static bone
    p = points3(rest_points, "rest_points")
    idx = np.asarray(indices, dtype=np.int64)
    s = np.asarray(skin_weights, dtype=np.float64)
    return p[None] + np.einsum("nk,fnkd->fnd", s, t[:, idx])
