"""Stokes coordinates with a free boundary against an independent computation: the node set, the Hessian
energy and the point constraints rebuilt here in NumPy from the grid the report describes, the KKT system
solved densely, and the trilinear samples compared with the native bind. Also the identities it must hold
exactly (partition of unity, linear precision) on a cage that is not a box."""
import itertools

import numpy as np

import stokes_cage as sc


def cube():
    v = np.array([[(i & 1), (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)
    f = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    return v, f


def cell(origin, h, x):
    t = (x - origin) / h
    base = np.floor(t).astype(int)
    fr = t - base
    out = []
    for o in itertools.product((0, 1), repeat=3):
        o = np.array(o)
        out.append((tuple(base + o), float(np.prod(np.where(o == 1, fr, 1 - fr)))))
    return out


def dense_free_weights(cv, pts, grid, box):
    origin, h, dims = np.array(grid["origin"]), grid["h"], grid["dims"]
    idx = np.stack(np.meshgrid(*[np.arange(d) for d in dims], indexing="ij"), -1).reshape(-1, 3)
    pos = origin + h * idx
    inside = np.all((pos > 0) & (pos < box), axis=1).reshape(dims)
    nodes = set(map(tuple, idx[inside.reshape(-1)]))
    # The exterior layer: outside nodes with an inside node among their 26 neighbours.
    for n in list(nodes):
        for d in itertools.product((-1, 0, 1), repeat=3):
            nodes.add(tuple(np.add(n, d)))
    for x in list(cv) + list(pts):
        nodes.update(c for c, _ in cell(origin, h, x))
    ids = {n: i for i, n in enumerate(sorted(nodes))}
    terms = []
    for n in ids:
        for a in range(3):
            e = np.eye(3, dtype=int)[a]
            lo, hi = tuple(np.subtract(n, e)), tuple(np.add(n, e))
            if lo in ids and hi in ids:
                terms.append(([ids[lo], ids[n], ids[hi]], [1.0, -2.0, 1.0], 1.0))
        for a, b in ((0, 1), (0, 2), (1, 2)):
            ea, eb = np.eye(3, dtype=int)[a], np.eye(3, dtype=int)[b]
            q = [n, tuple(np.add(n, ea)), tuple(np.add(n, eb)), tuple(np.add(np.add(n, ea), eb))]
            if all(x in ids for x in q):
                terms.append(([ids[x] for x in q], [1.0, -1.0, -1.0, 1.0], 2.0))
    m = len(ids)
    A = np.zeros((m, m))
    for nn, cs, w in terms:
        for i, ci in zip(nn, cs):
            for j, cj in zip(nn, cs):
                A[i, j] += w * ci * cj
    C = np.zeros((len(cv), m))
    for l, x in enumerate(cv):
        for c, t in cell(origin, h, x):
            C[l, ids[c]] += t
    k = len(cv)
    kkt = np.block([[A, C.T], [C, np.zeros((k, k))]])
    U = np.linalg.solve(kkt, np.vstack([np.zeros((m, k)), np.eye(k)]))[:m]
    W = np.zeros((len(pts), k))
    for p, x in enumerate(pts):
        for c, t in cell(origin, h, x):
            W[p] += t * U[ids[c]]
    return W


def test_free_boundary_matches_a_dense_kkt_solve_of_the_same_energy():
    # A flat box keeps the dense system small (about 2,000 nodes at the smallest resolution).
    box = np.array([1.0, 0.8, 0.3])
    cv, cf = cube()
    cv = cv * box
    rng = np.random.default_rng(3)
    pts = rng.uniform(0.05, 0.95, size=(25, 3)) * box
    b = sc.bind(cv, cf, pts, method="stokes", boundary="free", resolution=16)
    assert b.report["boundary"] == "free"
    expected = dense_free_weights(cv, pts, b.report["grid"], box)
    # Both solve the same symmetric system exactly (Cholesky against dense LU); condition number ~1e6.
    assert np.abs(b.weights - expected).max() < 1e-8
    # And the weights are not some other coordinates: they differ from harmonic ones.
    h = sc.bind(cv, cf, pts, method="harmonic", resolution=16)
    assert np.abs(b.weights - h.weights).max() > 1e-3


def test_free_boundary_is_exact_on_a_cage_that_is_not_a_box():
    # An octahedron-like cage: a cube with its top face's vertices pulled in and up.
    cv, cf = cube()
    cv = cv.copy()
    cv[4:] = [[0.2, 0.1, 1.3], [0.9, 0.2, 1.2], [0.1, 0.8, 1.1], [0.8, 0.9, 1.4]]
    rng = np.random.default_rng(5)
    pts = rng.uniform(0.25, 0.75, size=(200, 3))
    b = sc.bind(cv, cf, pts, method="stokes", boundary="free", resolution=24)
    w = b.weights
    assert np.abs(w.sum(1) - 1).max() < 1e-12
    assert np.abs(w @ cv - pts).max() < 1e-12
    # The solve itself (before the polish that removes round-off) was already exact to round-off.
    assert b.report["linear_precision_defect"] < 1e-9
    # A pose: the offset form and the raw form agree (both exact).
    moved = cv + rng.normal(scale=0.05, size=cv.shape)
    assert np.allclose(sc.deform(w, moved), sc.deform(w, moved, rest_points=pts, rest_cage=cv), atol=1e-12)
