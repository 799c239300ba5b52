"""fit_skinning: exact where it can be (against a brute force over supports), better than truncating the
dense weights, within the engine budget on the armadillo's shipped poses, and clear about bad input."""
import itertools

import numpy as np
import pytest

import stokes_cage as sc


def objective(s, t, target):
    """Σ_f |Σ_j s_j t_fj − target_f|² for one vertex: s (B,), t (F, B, 3), target (F, 3)."""
    return float((np.einsum("j,fjd->fd", s, t) - target).ravel() @ (np.einsum("j,fjd->fd", s, t) - target).ravel())


def brute_force(t, target, k):
    """The best weights over every support of at most k bones: on each, the equality-constrained least
    squares min |A s − b|², 1ᵀs = 1 by its KKT system, kept when non-negative."""
    f, b, _ = t.shape
    a = t.transpose(0, 2, 1).reshape(3 * f, b)
    best, arg = np.inf, None
    for m in range(1, k + 1):
        for support in itertools.combinations(range(b), m):
            sub = a[:, support]
            kkt = np.block([[2 * sub.T @ sub, np.ones((m, 1))], [np.ones((1, m)), np.zeros((1, 1))]])
            rhs = np.concatenate([2 * sub.T @ target.ravel(), [1.0]])
            sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:m]
            if np.all(sol >= -1e-12):
                s = np.zeros(b)
                s[list(support)] = sol
                v = objective(s, t, target)
                if v < best:
                    best, arg = v, s
    return best, arg


def random_case(seed, n=40, c=6, frames=3, negative=True):
    rng = np.random.default_rng(seed)
    rest = rng.standard_normal((c, 3))
    poses = rest[None] + 0.3 * rng.standard_normal((frames, c, 3))
    w = rng.dirichlet(np.ones(c) * 0.7, size=n)
    if negative:
        w = w * 1.3 - 0.3 / c   # some weights negative, as Stokes weights are; rows still sum to 1
    return w, poses, rest


def test_unlimited_fit_is_the_exact_optimum():
    for seed in range(5):
        w, poses, rest = random_case(seed)
        idx, s, rep = sc.fit_skinning(w, poses, rest, max_influences=6, regularization=1e-12)
        t = poses - rest[None]
        for i in range(0, len(w), 7):
            target = np.einsum("j,fjd->fd", w[i], t)
            dense = np.zeros(6)
            np.add.at(dense, idx[i], s[i])
            best, _ = brute_force(t, target, 6)
            assert objective(dense, t, target) <= best + 1e-9 * (1 + best)


def test_limited_fit_beats_truncation_and_is_near_the_best_support():
    worse = 0
    for seed in range(5):
        w, poses, rest = random_case(seed)
        # The data term alone (a negligible pull), so the objective below is the one the fit minimises.
        idx, s, rep = sc.fit_skinning(w, poses, rest, max_influences=2, regularization=1e-12)
        assert idx.shape == s.shape == (40, 2) and idx.dtype == np.int32
        assert np.all(s >= 0) and np.allclose(s.sum(1), 1.0, atol=1e-12) and np.all(s[:, 0] >= s[:, 1])
        t = poses - rest[None]
        for i in range(len(w)):
            target = np.einsum("j,fjd->fd", w[i], t)
            ours = np.zeros(6)
            np.add.at(ours, idx[i], s[i])
            top = np.argsort(-w[i])[:2]
            cut = np.zeros(6)
            cut[top] = np.clip(w[i][top], 0, None) / np.clip(w[i][top], 0, None).sum()
            best, _ = brute_force(t, target, 2)
            assert objective(ours, t, target) <= objective(cut, t, target) + 1e-12
            # Backward elimination is greedy: allowed to miss the best pair, but rarely and not by much.
            assert objective(ours, t, target) <= 4 * best + 1e-12
            worse += objective(ours, t, target) > best * (1 + 1e-6) + 1e-12
    assert worse <= 0.25 * 5 * 40, f"{worse} of 200 vertices missed the best support"


def test_skin_and_report_agree_with_a_direct_computation():
    w, poses, rest = random_case(3, n=25)
    points = w @ rest
    idx, s, rep = sc.fit_skinning(w, poses, rest, max_influences=3, rest_points=points)
    frames = sc.skin(points, idx, s, poses, rest)
    manual = points[None] + np.stack([np.einsum("nk,nkd->nd", s, (p - rest)[idx]) for p in poses])
    np.testing.assert_allclose(frames, manual, atol=1e-12)
    live = sc.deform(w, poses, rest_points=points, rest_cage=rest)
    err = np.linalg.norm(frames - live, axis=2) / np.linalg.norm(points.max(0) - points.min(0))
    np.testing.assert_allclose(rep["rms"], np.sqrt((err ** 2).mean(1)), rtol=1e-9)
    np.testing.assert_allclose(rep["max"], err.max(1), rtol=1e-9)
    assert rep["frames"] == 3 and rep["vertices"] == 25 and rep["bones"] == 6 and rep["max_influences"] == 3


def test_static_bone_takes_what_a_mask_leaves_at_rest():
    w, poses, rest = random_case(4, n=30, negative=False)   # non-negative: reproducible exactly
    gain = np.linspace(0.0, 1.0, 30)
    idx, s, rep = sc.fit_skinning(w * gain[:, None], poses, rest, max_influences=7, static_bone=True,
                                  regularization=1e-9, rest_points=w @ rest)
    assert idx.max() == 6 and rep["bones"] == 7
    assert idx[0, 0] == 6 and s[0, 0] == pytest.approx(1.0)          # gain 0: on the static bone alone
    target = sc.deform(w, poses, rest_points=w @ rest, rest_cage=rest) - (w @ rest)[None]
    frames = sc.skin(w @ rest, idx, s, poses, rest) - (w @ rest)[None]
    np.testing.assert_allclose(frames, target * gain[None, :, None], atol=1e-6)


def test_bad_input_names_the_problem():
    w, poses, rest = random_case(0)
    with pytest.raises(sc.StokesCageError, match=r"cage_frames must have shape \(F, 6, 3\)"):
        sc.fit_skinning(w, poses[:, :5], rest)
    with pytest.raises(sc.StokesCageError, match="rest_cage has 5 vertices"):
        sc.fit_skinning(w, poses, rest[:5])
    with pytest.raises(sc.StokesCageError, match="max_influences must be at least 1"):
        sc.fit_skinning(w, poses, rest, max_influences=0)
    with pytest.raises(sc.StokesCageError, match="regularization"):
        sc.fit_skinning(w, poses, rest, regularization=0.0)
    bad = poses.copy()
    bad[1, 2, 0] = np.nan
    with pytest.raises(sc.StokesCageError, match="NaN"):
        sc.fit_skinning(w, bad, rest)


def test_progress_can_cancel():
    w, poses, rest = random_case(1, n=5000)
    with pytest.raises(sc.Cancelled):
        sc.fit_skinning(w, poses, rest, progress=lambda f: False)


@pytest.fixture(scope="module")
def armadillo(shipped):
    cv, cf = sc.load_obj(shipped / "armadillo" / "cage.obj")
    mv, _ = sc.load_obj(shipped / "armadillo" / "mesh.obj")
    poses = np.array([sc.load_obj(p)[0] for p in sorted((shipped / "armadillo").glob("cage_deformed_*.obj"))])
    # The references were measured on Stokes weights (with the projected harmonic default: RMS 3.7e-3 at k=4).
    return cv, mv, poses, sc.bind(cv, cf, mv, method="stokes", resolution=64).weights


@pytest.mark.parametrize("k, rms_ref, max_ref", [(4, 3.3e-3, 3.5e-2), (8, 1.5e-3, 9.6e-3)])
def test_armadillo_poses_fit_within_the_reference(armadillo, k, rms_ref, max_ref):
    """The 10 shipped poses; the references are plain NNLS with translation-only bones (the issue's)."""
    cv, mv, poses, w = armadillo
    idx, s, rep = sc.fit_skinning(w, poses, cv, max_influences=k, rest_points=mv)
    print(f"k={k}: RMS {rep['rms_all']:.2e} max {rep['max_all']:.2e} in {rep['seconds']:.2f} s")
    assert rep["rms_all"] <= rms_ref and rep["max_all"] <= max_ref
    assert np.all(s >= 0) and np.allclose(s.sum(1), 1.0, atol=1e-12) and idx.shape == (len(mv), k)
    # Better than cutting the dense weights to their k largest, the naive export, by a wide margin.
    top = np.argsort(-w, axis=1)[:, :k]
    cut = np.take_along_axis(w, top, 1)
    cut /= cut.sum(1, keepdims=True)
    live = sc.deform(w, poses, rest_points=mv, rest_cage=cv)
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    trunc = np.linalg.norm(sc.skin(mv, top, cut, poses, cv) - live, axis=2) / diag
    assert rep["rms_all"] < 0.6 * np.sqrt((trunc ** 2).mean())


def kabsch(src, dst):
    """The least-squares rotation and translation taking src (n, 3) to dst, independently (NumPy's SVD)."""
    cs, cd = src.mean(0), dst.mean(0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return r, cd - r @ cs


def test_a_bone_budget_finds_rigid_pieces_exactly():
    """Three blocks of points, each moved rigidly in every frame (rotations up to 0.9 rad): three rigid bones
    reproduce them to round-off, with one weight per vertex, and the bones' motions are the blocks'."""
    rng = np.random.default_rng(7)
    blocks = [rng.normal(size=(60, 3)) * 0.3 + c for c in ([-3, 0, 0], [0, 2, 0], [3, 0, 1])]
    rest = np.concatenate(blocks)
    frames = []
    truth = []
    for f in range(5):
        moved, motions = [], []
        for b, pts in enumerate(blocks):
            a = 0.9 * np.sin(f + b)
            axis = np.array([np.cos(b), np.sin(b), 0.5]) / np.linalg.norm([np.cos(b), np.sin(b), 0.5])
            k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            r = np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k
            t = np.array([0.2 * f, -0.1 * b * f, 0.05 * f * f])
            moved.append(pts @ r.T + t)
            motions.append((r, t))
        frames.append(np.concatenate(moved))
        truth.append(motions)
    frames = np.array(frames)
    # The "cage" is the points themselves with identity weights, so the deformer's targets are the frames.
    w = np.eye(len(rest))
    fit = sc.fit_skinning(w, frames, rest, max_influences=2, max_bones=3, rest_points=rest)
    idx, s, rep = fit
    assert rep["bones"] == 3 and fit.transforms.shape == (5, 3, 4, 3) and fit.heads.shape == (3, 3)
    assert rep["max_all"] < 1e-9, rep["max_all"]
    assert np.allclose(sc.skin_bones(rest, idx, s, fit.transforms), frames, atol=1e-9)
    for f in range(5):
        for b, pts in enumerate(blocks):
            j = idx[b * 60, 0]
            assert np.all(idx[b * 60:(b + 1) * 60, 0] == j) and np.allclose(s[b * 60:(b + 1) * 60, 0], 1.0)
            r, t = kabsch(pts, frames[f, b * 60:(b + 1) * 60])
            np.testing.assert_allclose(fit.transforms[f, j, :3], r, atol=1e-9)
            np.testing.assert_allclose(fit.transforms[f, j, 3], t, atol=1e-9)
    assert np.allclose(sorted(map(tuple, np.round(fit.heads, 9))), sorted(tuple(np.round(p.mean(0), 9)) for p in blocks))


def test_a_bone_budget_fits_what_it_reports():
    """On a random deformer: at most B bones and k non-negative weights summing to 1 per vertex, every bone
    transform a rotation, the report's errors those of the skinned points against p + W (c' - c), and more
    bones fit better."""
    w, poses, rest = random_case(5, n=300, c=12, frames=4, negative=False)
    points = w @ rest + 0.01
    targets = sc.deform(w, poses, rest_points=points, rest_cage=rest)
    diag = np.linalg.norm(points.max(0) - points.min(0))
    rms = []
    for b in (3, 6):
        fit = sc.fit_skinning(w, poses, rest, max_influences=3, max_bones=b, rest_points=points, static_bone=True)
        idx, s, rep = fit
        assert rep["bones"] == b and idx.max() < b and np.all(s >= 0) and np.allclose(s.sum(1), 1.0, atol=1e-12)
        r = fit.transforms[:, :, :3]
        assert np.allclose(np.einsum("fbij,fbik->fbjk", r, r), np.eye(3), atol=1e-9)
        assert np.allclose(np.linalg.det(r), 1.0, atol=1e-9)
        assert np.allclose(fit.transforms[:, b - 1, :3], np.eye(3)) and np.allclose(fit.transforms[:, b - 1, 3], 0)
        err = np.linalg.norm(sc.skin_bones(points, idx, s, fit.transforms) - targets, axis=2) / diag
        assert abs(np.sqrt((err ** 2).mean()) - rep["rms_all"]) < 1e-12 and abs(err.max() - rep["max_all"]) < 1e-12
        rms.append(rep["rms_all"])
    assert rms[1] < rms[0]


def test_a_bone_budget_is_checked_and_cancellable():
    w, poses, rest = random_case(2, n=2000, c=8, frames=3, negative=False)
    with pytest.raises(sc.StokesCageError, match="max_bones"):
        sc.fit_skinning(w, poses, rest, max_bones=0)
    with pytest.raises(sc.StokesCageError, match="max_bones 5000"):
        sc.fit_skinning(w, poses, rest, max_bones=5000)
    with pytest.raises(sc.Cancelled):
        sc.fit_skinning(w, poses, rest, max_bones=6, progress=lambda f: False)


@pytest.mark.parametrize("bones, rms_max, max_max", [(32, 2.7e-3, 1.7e-2), (110, 1.85e-3, 1.05e-2)])
def test_armadillo_rig_within_a_bone_budget(shipped, bones, rms_max, max_max):
    """The issue's targets: the default bind at 64, rest and the 10 shipped poses, 4 influences, a root
    bone (as the bake makes): with 32 bones what 110 translation bones reach on Stokes weights, with 110
    half of the translation rig's figures on the default weights."""
    cv, cf = sc.load_obj(shipped / "armadillo" / "cage.obj")
    mv, _ = sc.load_obj(shipped / "armadillo" / "mesh.obj")
    poses = np.array([sc.load_obj(p)[0] for p in sorted((shipped / "armadillo").glob("cage_deformed_*.obj"))])
    frames = np.concatenate([cv[None], poses])
    w = sc.bind(cv, cf, mv).weights
    fit = sc.fit_skinning(w, frames, cv, max_influences=4, max_bones=bones, rest_points=mv, static_bone=True)
    rep = fit.report
    print(f"{bones} bones: RMS {rep['rms_all']:.2e} max {rep['max_all']:.2e} in {rep['seconds']:.1f} s")
    assert rep["bones"] == bones and rep["rms_all"] <= rms_max and rep["max_all"] <= max_max
