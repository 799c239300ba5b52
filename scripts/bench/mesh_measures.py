"""What the comparison measures on a mesh and its deformations (NumPy only), shared by bench/compare.py,
which fills its tables with them, and bench/compare_pictures.py, which colours the meshes by them."""
import numpy as np

R_AFFINE = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) * 1.3   # the affine test's map


def diagonal(v):
    return float(np.linalg.norm(v.max(0) - v.min(0)))


def stats(err):
    return {"rms": float(np.sqrt((err ** 2).mean())), "min": float(err.min()), "max": float(err.max())}


def triangles(faces):
    return np.array([(f[0], f[i], f[i + 1]) for f in faces for i in range(1, len(f) - 1)], dtype=np.int64)


def dihedral_angles(v, tris, edges):
    """Angle (degrees) between the normals of the two triangles on each interior edge."""
    n = np.cross(v[tris[:, 1]] - v[tris[:, 0]], v[tris[:, 2]] - v[tris[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    c = np.clip((n[edges[:, 0]] * n[edges[:, 1]]).sum(1), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def interior_edges(tris):
    """Pairs of triangles sharing an edge (edges with exactly two triangles)."""
    e = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    t = np.tile(np.arange(len(tris)), 3)
    key = e[:, 0] * (tris.max() + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, t = key[order], t[order]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    count = np.diff(np.r_[start, len(key)])
    two = start[count == 2]
    return np.stack([t[two], t[two + 1]], axis=1)


def conformal_distortion(rest, deformed, tris):
    """Per triangle, sigma1 / sigma2 - 1 of the deformation gradient in the triangle's own plane: the map from
    the rest triangle (in an orthonormal frame of its plane) to the deformed one is a 3x2 matrix F; its
    singular values are equal exactly when the triangle is only rotated and scaled (conformal)."""
    def frame(v):
        e1, e2 = v[tris[:, 1]] - v[tris[:, 0]], v[tris[:, 2]] - v[tris[:, 0]]
        return e1, e2
    r1, r2 = frame(rest)
    d1, d2 = frame(deformed)
    u = r1 / np.maximum(np.linalg.norm(r1, axis=1, keepdims=True), 1e-300)
    n = np.cross(r1, r2)
    w = np.cross(n, u)
    w /= np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-300)
    # Rest edges in 2-D: columns (e1, e2) of R (2x2); deformed edges: columns of D (3x2); F = D R^-1.
    R = np.stack([np.stack([(r1 * u).sum(1), (r2 * u).sum(1)], 1), np.stack([(r1 * w).sum(1), (r2 * w).sum(1)], 1)], 1)
    D = np.stack([d1, d2], 2)
    ok = np.abs(np.linalg.det(R)) > 1e-14 * np.einsum("ijk,ijk->i", R, R)   # zero-area rest triangles have no F
    s = np.linalg.svd(D[ok] @ np.linalg.inv(R[ok]), compute_uv=False)
    out = np.zeros(len(tris))      # one value per triangle (0 where the rest triangle has no area)
    out[ok] = s[:, 0] / np.maximum(s[:, 1], 1e-300) - 1.0
    return out


def pose_metrics(rest, deformed, tris, edges, diag):
    finite = bool(np.isfinite(deformed).all())
    if not finite:
        return {"finite": False}
    change = dihedral_angles(deformed, tris, edges) - dihedral_angles(rest, tris, edges)
    conf = conformal_distortion(rest, deformed, tris)
    return {"finite": True, "dihedral_rms_deg": float(np.sqrt((change ** 2).mean())),
            "dihedral_p99_deg": float(np.percentile(np.abs(change), 99)),
            "conformal_rms": float(np.sqrt((conf ** 2).mean())),
            "max_move": float(np.linalg.norm(deformed - rest, axis=1).max() / diag)}
