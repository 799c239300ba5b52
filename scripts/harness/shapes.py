"""Generated shapes the demos and benchmarks share: a box cage and its procedural poses (NumPy only)."""
from __future__ import annotations

import numpy as np


def box_cage(lo, hi, segs=(2, 2, 4)) -> tuple[np.ndarray, list[list[int]]]:
    """The surface lattice of a box as outward quads."""
    lo, hi, segs = np.asarray(lo, float), np.asarray(hi, float), np.asarray(segs)
    index: dict[tuple[int, int, int], int] = {}
    verts = []
    for k in range(segs[2] + 1):
        for j in range(segs[1] + 1):
            for i in range(segs[0] + 1):
                ijk = np.array([i, j, k])
                if (ijk == 0).any() or (ijk == segs).any():
                    index[(i, j, k)] = len(verts)
                    verts.append(lo + (hi - lo) * ijk / segs)
    verts = np.array(verts)
    centre = (lo + hi) / 2
    faces = []
    for axis in range(3):
        a, b = [x for x in range(3) if x != axis]
        for side in (0, segs[axis]):
            for s in range(segs[a]):
                for t in range(segs[b]):
                    quad = []
                    for da, db in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        ijk = [0, 0, 0]
                        ijk[axis], ijk[a], ijk[b] = side, s + da, t + db
                        quad.append(index[tuple(ijk)])
                    p = verts[quad]
                    n = np.cross(p[1] - p[0], p[2] - p[0])
                    if np.dot(n, p.mean(0) - centre) < 0:
                        quad.reverse()
                    faces.append(quad)
    return verts, faces


def procedural_poses(cage: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Rest, squash, stretch, bend and twist (both ways) of a cage about its vertical (z) axis, named."""
    lo, hi = cage.min(0), cage.max(0)
    c = (lo + hi) / 2
    t = (cage[:, 2] - lo[2]) / (hi[2] - lo[2])

    def stretch(s):
        p = cage - [c[0], c[1], lo[2]]
        return p * [s ** -0.5, s ** -0.5, s] + [c[0], c[1], lo[2]]

    def bend(deg):
        a = np.radians(deg) * t
        p = cage - [c[0], c[1], lo[2]]
        x = p[:, 0] * np.cos(a) + p[:, 2] * np.sin(a)
        z = -p[:, 0] * np.sin(a) + p[:, 2] * np.cos(a)
        return np.c_[x, p[:, 1], z] + [c[0], c[1], lo[2]]

    def twist(deg):
        a = np.radians(deg) * t
        p = cage - [c[0], c[1], 0]
        return np.c_[p[:, 0] * np.cos(a) - p[:, 1] * np.sin(a), p[:, 0] * np.sin(a) + p[:, 1] * np.cos(a),
                     p[:, 2]] + [c[0], c[1], 0]

    return [("rest", cage.copy()), ("squash", stretch(0.7)), ("stretch", stretch(1.4)), ("bend", bend(40)),
            ("bend_back", bend(-40)), ("twist", twist(70)), ("twist_back", twist(-70))]
