"""Skinning for game engines: linear blend skinning weights that reproduce the cage deformer, with one
translation-only bone per cage vertex or, within a bone budget, rigid bones (glTF, FBX, Unreal, Unity and
Godot take at most 4 or 8 non-negative weights per vertex, and budget tens of bones per mesh).

    >>> b = sc.bind(cage_v, cage_f, mesh_v)
    >>> idx, s, report = sc.fit_skinning(b, poses, cage_v, max_influences=4)           # poses (F, C, 3)
    >>> frames = sc.skin(mesh_v, idx, s, poses, cage_v)                                # (F, N, 3)
    >>> report["rms_all"], report["max_all"]                                           # over the diagonal
    >>> fit = sc.fit_skinning(b.weights, poses, cage_v, max_bones=32, rest_points=mesh_v)
    >>> frames = sc.skin_bones(mesh_v, *fit[:2], fit.transforms)                      # 32 rigid bones
"""
from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from . import _native
from ._inputs import points3
from ._native import Binding, StokesCageError


def _frames(cage_frames, c: int) -> np.ndarray:
    f = np.asarray(cage_frames, dtype=np.float64)
    if f.ndim == 2:
        f = f[None]
    if f.ndim != 3 or f.shape[1:] != (c, 3):
        raise StokesCageError(f"cage_frames must have shape (F, {c}, 3), one pose of the {c}-vertex cage per "
                              f"frame; got {f.shape}")
    return np.ascontiguousarray(f)


class SkinningFit(tuple):
    """``(indices (N, k) int32, skin_weights (N, k), report)`` from :func:`fit_skinning`, with
    ``.transforms`` (F, B, 4, 3) and ``.heads`` (B, 3) when it fitted a bone budget (else None): bone j maps a
    rest point x to ``x @ transforms[f, j, :3].T + transforms[f, j, 3]`` in frame f, and ``heads[j]`` is where
    its weight sits at rest (a rig's bone position)."""

    def __new__(cls, indices, weights, report, transforms=None, heads=None):
        t = super().__new__(cls, (indices, weights, report))
        t.transforms, t.heads = transforms, heads
        return t

    @property
    def report(self) -> dict:
        return self[2]


def fit_skinning(weights, cage_frames, rest_cage, *, max_influences: int = 4, static_bone: bool = False,
                 regularization: float = 0.03, rest_points=None, max_bones: Optional[int] = None,
                 progress: Optional[Callable[[float], Optional[bool]]] = None, targets=None) -> SkinningFit:
    """Fits at most ``max_influences`` non-negative weights per vertex, summing to 1, to bones that translate
    with the cage vertices: min over s of sum_f |sum_j s_j (c'_fj - c_j) - (W (c'_f - c))_i|^2 per vertex, over
    the given frames (include poses the rig must hold; the rest pose adds nothing).

    ``weights``: the :class:`Binding` from :func:`bind`, or its (N, C) weights (rows may sum to less than 1 with ``static_bone``: a mask or a
    strength); ``cage_frames`` (F, C, 3); ``rest_cage`` (C, 3). ``static_bone=True`` adds bone C, which never
    moves and takes the weight 1 - sum(w). ``regularization`` pulls the fit towards the dense weights
    (relative to the motion's size), so poses outside the fitted frames deform sensibly too: on the armadillo,
    fitted to 5 poses and measured on 5 others, 0.03 keeps the unseen error at 5.1e-3 of the diagonal where
    1e-6 overfits to 7.4e-3; 0 is not allowed (the fit would be singular). ``rest_points``
    (N, 3) only sets the diagonal the errors are measured against (default: W times the rest cage).

    ``max_bones=B``: a rig within a bone budget instead: at most B bones (the static bone among them), each a
    rotation and a translation per frame, fitted to the deformed points p_i + (W (c'_f - c))_i by smooth
    skinning decomposition with rigid bones (Le and Deng 2012; EA's Dem Bones); ``rest_points`` are then the
    rest positions p (default W times the rest cage) and ``regularization`` does not apply. The result's
    ``transforms`` and ``heads`` give the bones.

    ``targets`` (F, N, 3): the offsets the rig must reproduce in each frame, for a deformer that is not linear
    in the cage (Green coordinates: ``deform(b, frames, rest_points=p, rest_cage=c) - p``); ``weights`` then
    only set the fit's pull (Green's vertex terms). Default: W (c'_f - c), or for a :class:`Binding` with face
    terms (Green coordinates) its own offsets, ``b.deform(frames, rest_points=0, rest_cage=rest_cage)``.

    Returns a :class:`SkinningFit`, ``(indices (N, k) int32, skin_weights (N, k) float64, report)``; rows are
    sorted largest first and unused slots repeat the first index with weight 0. The report has the error per
    frame (``rms``, ``max``) and overall (``rms_all``, ``max_all``) as fractions of the diagonal, ``bones``,
    and the time in ``seconds``.
    """
    binding = weights if isinstance(weights, Binding) else None
    w = np.ascontiguousarray(binding.weights if binding is not None else weights, dtype=np.float64)
    if w.ndim != 2:
        raise StokesCageError(f"weights must have shape (N, C); got {w.shape}")
    rc = points3(rest_cage, "rest_cage")
    if rc.shape[0] != w.shape[1]:
        raise StokesCageError(f"rest_cage has {rc.shape[0]} vertices but the weights have {w.shape[1]} columns")
    rp = None if rest_points is None else points3(rest_points, "rest_points")
    if max_bones is not None and int(max_bones) < 1:
        raise StokesCageError(f"max_bones must be at least 1 (engines budget 50 to 150 per mesh); got {max_bones}")
    frames = _frames(cage_frames, rc.shape[0])
    tg = None
    if targets is None and binding is not None and binding.faces is not None:   # not linear in the cage
        targets = binding.deform(frames, np.zeros((w.shape[0], 3)), rc)
    if targets is not None:
        tg = np.ascontiguousarray(targets, dtype=np.float64)
        if tg.shape != (frames.shape[0], w.shape[0], 3):
            raise StokesCageError(f"targets must have shape ({frames.shape[0]}, {w.shape[0]}, 3): an offset per frame "
                                  f"and vertex; got {tg.shape}")
    idx, s, rep, bones = _native.fit_skinning(w, frames, rc, int(max_influences), bool(static_bone),
                                              float(regularization), rp, progress,
                                              None if max_bones is None else int(max_bones), tg)
    transforms, heads = (None, None) if bones is None else (np.asarray(bones[0]), np.asarray(bones[1]))
    return SkinningFit(np.asarray(idx), np.asarray(s), rep, transforms, heads)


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


def skin_bones(rest_points, indices, skin_weights, transforms) -> np.ndarray:
    """Linear blend skinning with rigid bones: sum_k s_ik (R_f,idx_ik p_i + T_f,idx_ik) for each frame, (F, N, 3);
    ``transforms`` (F, B, 4, 3) as :func:`fit_skinning` returns them with a bone budget."""
    p = points3(rest_points, "rest_points")
    t = np.asarray(transforms, dtype=np.float64)
    if t.ndim != 4 or t.shape[2:] != (4, 3):
        raise StokesCageError(f"transforms must have shape (F, B, 4, 3); got {t.shape}")
    idx = np.asarray(indices, dtype=np.int64)
    s = np.asarray(skin_weights, dtype=np.float64)
    out = np.zeros((t.shape[0], len(p), 3))
    for k in range(idx.shape[1]):
        tk = t[:, idx[:, k]]                                    # (F, N, 4, 3)
        out += s[None, :, k, None] * (np.einsum("nd,fned->fne", p, tk[:, :, :3]) + tk[:, :, 3])
    return out
