"""libigl's biharmonic coordinates (Wang et al. 2015, `igl.biharmonic_coordinates`, k = 2) as a peer row of
the comparison: TetGen meshes the cage's interior (its vertices kept as the first nodes), libigl solves for
one weight per cage vertex at every tet node, and each mesh vertex takes the barycentric interpolation of
the tet that holds it (`igl.in_element` over an AABB tree; a vertex in no tet takes its closest node).

Runs in its own venv (`scripts/compare.py` makes `.venv-peers` with the `libigl` and `tetgen` wheels from
PyPI); the product does not depend on either.

    .venv-peers/bin/python scripts/peer_libigl.py MODEL_DIR OUT.npy --nodes 30000   # prints RESULT {...}
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from harness import obj_text


def read_obj(path):
    """Vertices (V, 3) and the faces' fan triangles (T, 3)."""
    v, f = obj_text.read_obj(path)
    tris = [(g[0], g[i], g[i + 1]) for g in f for i in range(1, len(g) - 1)]
    return np.array(v, dtype=np.float64), np.array(tris, dtype=np.int64)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--nodes", type=int, default=30000,
                    help="about how many tet nodes: TetGen's largest tet volume is set from the cage's volume")
    a = ap.parse_args()
    import igl
    import tetgen
    mv, _ = read_obj(a.model / "mesh.obj")
    cv, ct = read_obj(a.model / "cage.obj")
    a_, b_, c_ = cv[ct[:, 0]], cv[ct[:, 1]], cv[ct[:, 2]]
    volume = abs(np.einsum("ij,ij->i", a_, np.cross(b_, c_)).sum()) / 6.0
    # Measured on the armadillo: about 5.3 tets per node, the mean tet about half the largest allowed.
    max_volume = 2.0 * volume / (5.3 * a.nodes)
    t0 = time.perf_counter()
    tg = tetgen.TetGen(cv, ct.astype(np.int32))
    nodes, tets = tg.tetrahedralize(switches=f"pq1.5a{max_volume:.6e}Q")[:2]
    nodes, tets = np.asarray(nodes, dtype=np.float64), np.asarray(tets, dtype=np.int64)
    if not np.allclose(nodes[:len(cv)], cv):
        raise SystemExit("TetGen did not keep the cage vertices as its first nodes")
    t_mesh = time.perf_counter() - t0
    W = igl.biharmonic_coordinates(nodes, tets, [[i] for i in range(len(cv))], 2)
    t_solve = time.perf_counter() - t0 - t_mesh
    tree = igl.AABB()
    tree.init(nodes, tets)
    tet = np.asarray(igl.in_element(nodes, tets, mv, tree)).reshape(-1)
    w = np.zeros((len(mv), len(cv)))
    for i in np.flatnonzero(tet < 0):    # outside every tet: the closest node
        w[i] = W[np.argmin(np.linalg.norm(nodes - mv[i], axis=1))]
    inside = np.flatnonzero(tet >= 0)
    T = tets[tet[inside]]
    X = nodes[T]                                              # (n, 4, 3)
    M = np.concatenate([np.transpose(X, (0, 2, 1)), np.ones((len(inside), 1, 4))], 1)   # (n, 4, 4)
    rhs = np.concatenate([mv[inside], np.ones((len(inside), 1))], 1)[..., None]
    bary = np.linalg.solve(M, rhs)[..., 0]                    # (n, 4)
    w[inside] = np.einsum("nk,nkl->nl", bary, W[T])
    seconds = time.perf_counter() - t0
    np.save(a.out, w)
    print("RESULT " + json.dumps({"bind_s": seconds, "tetgen_s": t_mesh, "solve_s": t_solve, "nodes": len(nodes),
                                  "tets": len(tets), "outside_tets": int((tet < 0).sum())}), flush=True)
