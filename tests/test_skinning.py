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
