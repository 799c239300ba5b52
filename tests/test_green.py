"""Green coordinates (method="green"): against a NumPy transcription of the paper's Algorithm 1 (Lipman,
Levin and Cohen-Or 2008, GCTriInt with its trigonometry as printed, vectorised over points), inside a
cube and a non-convex cage; the rest reproduction identity; invariance under a similarity of the cage;
the face terms under a cage shear (not affine: by design); and points outside the cage."""
import numpy as np
import pytest

import stokes_cage as sc


def gc_tri_int(p, v1, v2, eta):
    """GCTriInt(p, v1, v2, eta) as the paper prints it; p, v1, v2, eta (K, 3) -> (K,)."""
    def unit_cos(a, b):
        return np.clip(np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)), -1, 1)
    with np.errstate(all="ignore"):
        alpha = np.arccos(unit_cos(v2 - v1, p - v1))
        beta = np.arccos(unit_cos(v1 - p, v2 - p))
        lam = np.einsum("ij,ij->i", p - v1, p - v1) * np.sin(alpha) ** 2
        c = np.einsum("ij,ij->i", p - eta, p - eta)
        terms = []
        for theta in (np.pi - alpha, np.pi - alpha - beta):
            s, co = np.sin(theta), np.cos(theta)
            terms.append(-np.sign(s) / 2 * (
                2 * np.sqrt(c) * np.arctan(np.sqrt(c) * co / np.sqrt(lam + s ** 2 * c))
                + np.sqrt(lam) * np.log(2 * np.sqrt(lam) * s ** 2 / (1 - co) ** 2
                                        * (1 - 2 * c * co / (c * (1 + co) + lam + np.sqrt(lam ** 2 + lam * c * s ** 2))))))
        out = -1 / (4 * np.pi) * np.abs(terms[0] - terms[1] - np.sqrt(c) * beta)
    return np.nan_to_num(out)   # a degenerate sub-triangle (p on an edge's line) contributes nothing


def green_reference(cv, tris, pts):
    """Algorithm 1: phi (N, C), psi (N, T) for points inside a closed, outward-oriented triangle cage."""
    n_pts = len(pts)
    phi, psi = np.zeros((n_pts, len(cv))), np.zeros((n_pts, len(tris)))
    zero = np.zeros((n_pts, 3))
    for j, t in enumerate(tris):
        a, b, c = cv[t]
        n = np.cross(b - a, c - a)
        n /= np.linalg.norm(n)
        v = [cv[t[k]][None, :] - pts for k in range(3)]
        p = (v[0] @ n)[:, None] * n[None, :]
        total, w, normals = np.zeros(n_pts), np.zeros((n_pts, 3)), []
        for k in range(3):
            a_, b_ = v[k], v[(k + 1) % 3]
            s = np.sign(np.cross(a_ - p, b_ - p) @ n)
            total += s * gc_tri_int(p, a_, b_, zero)
            q = np.cross(b_, a_)
            normals.append(q / np.linalg.norm(q, axis=1, keepdims=True))
            w += normals[k] * gc_tri_int(zero, b_, a_, zero)[:, None]
        big_i = -np.abs(total)
        psi[:, j] = -big_i
        w += big_i[:, None] * n[None, :]
        ok = np.linalg.norm(w, axis=1) > 1e-12
        for k in range(3):
            nn = normals[(k + 1) % 3]
            phi[ok, t[k]] += np.einsum("ij,ij->i", nn, w)[ok] / np.einsum("ij,ij->i", nn, v[k])[ok]
    return phi, psi


def cube_cage():
    v = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)
    f = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    return v, f


def l_cage():
    """A non-convex L-shaped prism (its notch is a reflex edge), as triangles."""
    outline = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)
    v = np.vstack([np.c_[outline, np.zeros(6)], np.c_[outline, np.ones(6)]])
    bottom = [[0, 5, 4], [0, 4, 3], [0, 3, 1], [1, 3, 2]]          # seen from below: outward
    top = [[6 + a, 6 + c, 6 + b] for a, b, c in bottom]
    sides = []
    for k in range(6):
        a, b = k, (k + 1) % 6
        sides += [[a, b, 6 + b], [a, 6 + b, 6 + a]]
    return v, bottom + top + sides


def inside_points(cv, cf, count, rng):
    lo, hi = cv.min(0), cv.max(0)
    pts = rng.uniform(lo + 0.02, hi - 0.02, size=(4 * count, 3))
    b = sc.bind(cv, cf, pts, method="mvc", outside="deform")
    return pts[~b.outside][:count]


@pytest.mark.parametrize("cage", [cube_cage, l_cage], ids=["cube", "non-convex L"])
def test_green_coordinates_match_the_papers_algorithm(cage):
    cv, cf = cage()
    pts = inside_points(cv, cf, 60, np.random.default_rng(3))
    b = sc.bind(cv, cf, pts, method="green")
    assert b.faces is not None and b.weights.shape == (len(pts), len(cv))
    tris = b.faces.triangles.astype(int)
    assert b.faces.weights.shape == (len(pts), len(tris))
    phi, psi = green_reference(cv, tris, pts)
    # The closed forms agree to round-off (the reference evaluates the printed trigonometry; ours the
    # same integrals without it): 1e-10 leaves four orders over the differences measured (~1e-14).
    assert np.abs(b.weights - phi).max() < 1e-10
    assert np.abs(b.faces.weights - psi).max() < 1e-10


@pytest.mark.parametrize("cage", [cube_cage, l_cage], ids=["cube", "non-convex L"])
def test_rest_reproduction_and_partition_of_unity(cage):
    cv, cf = cage()
    pts = inside_points(cv, cf, 200, np.random.default_rng(5))
    b = sc.bind(cv, cf, pts, method="green")
    diag = np.linalg.norm(cv.max(0) - cv.min(0))
    assert np.abs(sc.deform(b, cv) - pts).max() < 1e-8 * diag          # p = sum phi c + sum psi n
    assert np.abs(b.weights.sum(1) - 1).max() < 1e-10
    # The offset form moves nothing at rest, and the absolute form agrees with it in any pose.
    pose = cv + np.random.default_rng(6).normal(scale=0.05, size=cv.shape)
    assert np.abs(sc.deform(b, cv, rest_points=pts, rest_cage=cv) - pts).max() < 1e-14 * diag
    assert np.abs(sc.deform(b, pose, rest_points=pts, rest_cage=cv) - sc.deform(b, pose)).max() < 1e-8 * diag


def test_invariant_under_a_similarity_of_the_cage_but_not_affine():
    cv, cf = l_cage()
    pts = inside_points(cv, cf, 150, np.random.default_rng(7))
    b = sc.bind(cv, cf, pts, method="green")
    angle, axis = 0.9, np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    def similar(x):
        return 1.7 * x @ rot.T + np.array([0.3, -4.0, 2.0])
    # Exact to round-off: the vertex terms carry the rotation and translation, the face terms' stretch the
    # uniform scale and their normals the rotation.
    assert np.abs(sc.deform(b, similar(cv)) - similar(pts)).max() < 1e-9
    # A shear is not reproduced: Green coordinates are conformal in spirit, not affine (by design).
    shear = np.array([[1.0, 0.6, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    err = np.abs(sc.deform(b, cv @ shear.T) - pts @ shear.T).max()
    assert err > 1e-3, err


def test_points_outside_are_fixed_or_refused():
    cv, cf = cube_cage()
    pts = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [0.2, 0.3, 0.9]])
    with pytest.raises(sc.StokesCageError) as e:
        sc.bind(cv, cf, pts, method="green")                   # outside="deform": no extension here
    assert e.value.kind == "no_extension" and (e.value.count, e.value.point) == (1, 1)
    assert "outside=\"fixed\"" in str(e.value)
    with pytest.raises(sc.StokesCageError) as e:
        sc.bind(cv, cf, pts, method="green", outside="refuse")
    assert e.value.kind == "points_outside"
    b = sc.bind(cv, cf, pts, method="green", outside="fixed")
    assert b.outside.tolist() == [False, True, False]
    assert not b.weights[1].any() and not b.faces.weights[1].any()
    pose = cv * 1.3
    moved = sc.deform(b, pose, rest_points=pts, rest_cage=cv)
    assert np.array_equal(moved[1], pts[1])                     # fixed: it stays where it is
    assert np.abs(moved[[0, 2]] - 1.3 * pts[[0, 2]]).max() < 1e-9
    assert b.report["points_fixed"] == 1
    # Through the grid the same, also for a point far outside the grid itself.
    far = np.vstack([pts, [[40.0, -3.0, 9.0]]])
    g = sc.bind(cv, cf, far, method="green", outside="fixed", form="grid", resolution=16)
    assert g.outside.tolist() == [False, True, False, True] and not g.grid.coefficients[[1, 3]].any()
    moved = sc.deform(g, pose, rest_points=far, rest_cage=cv)
    assert np.array_equal(moved[[1, 3]], far[[1, 3]]) and np.abs(moved[[0, 2]] - 1.3 * far[[0, 2]]).max() < 1e-9


def test_the_grid_form_deforms_points_outside_by_the_nodes_extension():
    """form="grid" with outside="deform" (what a cage's field binds: the cell centres of its dilated cells,
    some outside the cage): a point outside the cage within the grid takes its cell's interpolated node
    coordinates (the nodes outside carry the extension across the nearest face), so sum(phi) = 1 and the
    rest reproduction hold there as inside, and a point inside gets exactly its rows under outside="fixed".
    A point past the grid's box has no cell: still refused, by name."""
    cv, cf = cube_cage()
    pts = np.array([[0.5, 0.5, 0.5], [1.05, 0.5, 0.4], [0.2, -0.04, 1.03]])   # the last two just outside
    g = sc.bind(cv, cf, pts, method="green", outside="deform", form="grid", resolution=16)
    fixed = sc.bind(cv, cf, pts, method="green", outside="fixed", form="grid", resolution=16)
    assert g.outside.tolist() == [False, True, True] and g.grid.coefficients[[1, 2]].sum(1) == pytest.approx(1.0)
    assert np.abs(g.weights.sum(1) - 1).max() < 1e-10
    assert np.abs(sc.deform(g, cv) - pts).max() < 1e-9
    np.testing.assert_allclose(g.weights[0], fixed.weights[0], atol=1e-12)
    moved = sc.deform(g, cv * 1.3, rest_points=pts, rest_cage=cv)
    assert np.abs(moved - 1.3 * pts).max() < 1e-9                # a similarity: Green reproduces it, outside too
    with pytest.raises(sc.StokesCageError) as e:
        sc.bind(cv, cf, np.vstack([pts, [[40.0, -3.0, 9.0]]]), method="green", outside="deform", form="grid",
                resolution=16)
    assert e.value.kind == "no_extension" and (e.value.count, e.value.point) == (1, 3)


def test_a_quad_cage_binds_through_its_triangles_and_rejects_a_wrong_pose():
    cv, cf = cube_cage()
    pts = np.array([[0.5, 0.5, 0.5], [0.1, 0.8, 0.3]])
    b = sc.bind(cv, cf, pts, method="green")
    assert len(b.faces.triangles) == 12                       # each quad fanned into two triangles
    with pytest.raises(sc.StokesCageError, match="shape"):
        sc.deform(b, cv[:7])
    stack = np.stack([cv, cv * 2.0])
    out = sc.deform(b, stack)
    assert out.shape == (2, 2, 3) and np.abs(out[1] - 2.0 * pts).max() < 1e-9


def test_a_rig_fits_green_coordinates_own_frames():
    """fit_skinning(targets=...): the offsets a deformer that is not linear in the cage makes. Given W (c' - c)
    as targets it is the default fit exactly; given Green's offsets it fits them better than the default,
    which only sees the vertex terms."""
    cv, cf = l_cage()
    pts = inside_points(cv, cf, 120, np.random.default_rng(11))
    b = sc.bind(cv, cf, pts, method="green")
    rng = np.random.default_rng(12)
    frames = np.stack([cv + rng.normal(scale=0.08, size=cv.shape) for _ in range(4)])
    linear = np.einsum("nc,fcd->fnd", b.weights, frames - cv[None])
    plain = sc.fit_skinning(b.weights, frames, cv, rest_points=pts)
    same = sc.fit_skinning(b.weights, frames, cv, rest_points=pts, targets=linear)
    assert np.array_equal(plain[0], same[0]) and np.allclose(plain[1], same[1])
    green = sc.deform(b, frames, rest_points=pts, rest_cage=cv) - pts[None]
    fit = sc.fit_skinning(b.weights, frames, cv, rest_points=pts, targets=green)
    def error(f):
        return np.linalg.norm(sc.skin(pts, f[0], f[1], frames, cv) - (pts[None] + green), axis=2).max()
    assert error(fit) < error(plain)
    assert abs(fit.report["max_all"] * np.linalg.norm(pts.max(0) - pts.min(0)) - error(fit)) < 1e-9
    with pytest.raises(sc.StokesCageError, match="targets must have shape"):
        sc.fit_skinning(b.weights, frames, cv, targets=green[:2])


def test_a_point_on_the_cage_gets_the_limit_from_inside():
    """On a face the integrals give half the point (the jump across the surface); the kernel completes it
    with the face's own coordinates, which is the limit from inside: no error, and continuous."""
    cv, cf = cube_cage()
    # On the x = 1, z = 1 and y = 1 faces (the ones the inside test counts in: on the surface it may go
    # either way, and points it counts out are fixed or refused as any outside point).
    on = np.array([[1.0, 0.4, 0.35], [0.3, 0.6, 1.0], [0.3, 1.0, 0.6]])
    inward = on - 1e-7 * np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    b, near = sc.bind(cv, cf, on, method="green"), sc.bind(cv, cf, inward, method="green")
    assert np.abs(b.weights.sum(1) - 1).max() < 1e-10
    assert np.abs(sc.deform(b, cv) - on).max() < 1e-10
    # 1e-7 inward moves every coordinate by at most a few 1e-7 (their gradients are O(1) on a unit cube).
    assert np.abs(b.weights - near.weights).max() < 1e-5
    assert np.abs(b.faces.weights - near.faces.weights).max() < 1e-5


def test_the_grid_form_interpolates_the_coordinates_at_the_nodes():
    """form="grid": per point its cell's 8 nodes; the nodes' phi and psi are the closed form's (the
    reference's, at nodes inside), the points' the trilinear interpolation, and the grid deformation equals
    the interpolated coordinates' own. Rest reproduction and sum(phi) = 1 hold exactly everywhere, also in
    cells that straddle the cage (their outside nodes carry the extension across the nearest face)."""
    cv, cf = l_cage()
    pts = inside_points(cv, cf, 300, np.random.default_rng(13))
    b = sc.bind(cv, cf, pts, method="green", form="grid", resolution=16)
    g = b.grid
    assert g.node_face_weights.shape == (len(g.node_weights), len(b.faces.triangles)) and repr(b).endswith("green, grid)")
    tris = b.faces.triangles.astype(int)
    phi, psi = green_reference(cv, tris, g.node_positions)
    inside = np.abs(phi.sum(1) - 1) < 1e-9                        # the raw integrals give 0 outside
    assert 0 < inside.sum() < len(inside)
    assert np.abs(g.node_weights[inside] - phi[inside]).max() < 1e-10
    assert np.abs(g.node_face_weights[inside] - psi[inside]).max() < 1e-10
    deep = inside[g.corners].all(1)                               # points whose whole cell is inside
    interp_phi = np.einsum("nk,nkc->nc", g.coefficients[deep], phi[g.corners[deep]])
    assert deep.sum() > 50 and np.abs(b.weights[deep] - interp_phi).max() < 1e-10
    diag = np.linalg.norm(cv.max(0) - cv.min(0))
    assert np.abs(b.weights.sum(1) - 1).max() < 1e-10
    assert np.abs(sc.deform(b, cv) - pts).max() < 1e-9 * diag
    pose = cv + np.random.default_rng(14).normal(scale=0.05, size=cv.shape)
    direct = b.weights @ pose + b.faces.weights @ b.faces.vectors(pose)
    assert np.abs(sc.deform(b, pose) - direct).max() < 1e-12 * diag
    offset = sc.deform(b, pose, rest_points=pts, rest_cage=cv)
    assert np.abs(offset - direct).max() < 1e-9 * diag
    # Not the closed form itself (Green coordinates are not trilinear), but near it on a fine grid.
    exact = sc.bind(cv, cf, pts, method="green")
    err = np.abs(sc.deform(exact, pose) - sc.deform(b, pose)).max() / diag
    assert 1e-6 < err < 2e-2, err


def test_the_grid_form_refuses_what_it_cannot_hold():
    cv, cf = cube_cage()
    pts = np.array([[0.5, 0.5, 0.5]])
    with pytest.raises(sc.StokesCageError, match="resolution 4 is out of range"):
        sc.bind(cv, cf, pts, method="green", form="grid", resolution=4)
    with pytest.raises(sc.StokesCageError, match="memory budget"):
        sc.bind(cv, cf, pts, method="green", form="grid", memory_budget=1000)
    with pytest.raises(sc.StokesCageError, match="grid form"):
        sc.bind(cv, cf, pts, method="mvc", form="grid")
