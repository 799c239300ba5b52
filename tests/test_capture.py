"""Performance-capture reuse in Python: generate_cage, fit_cage_sequence on a synthetic capture with a known
answer, and the edits (squash and stretch, exaggeration, smoothing)."""
import numpy as np
import pytest

import stokes_cage as sc


def synthetic_capture(cv, poses, weights, frames=60, noise=0.0, seed=0):
    """Cage poses interpolated between the shipped poses (rest -> 01 -> 02 -> ...) over `frames` frames,
    the mesh deformed by them, plus Gaussian noise (std `noise` per coordinate)."""
    keys = np.array([cv] + list(poses))
    t = np.linspace(0, len(keys) - 1, frames)
    i = np.minimum(t.astype(int), len(keys) - 2)
    a = (t - i)[:, None, None]
    truth = (1 - a) * keys[i] + a * keys[i + 1]
    clean = np.einsum("nc,fcd->fnd", weights, truth)
    rng = np.random.default_rng(seed)
    return truth, clean + noise * rng.standard_normal(clean.shape)


@pytest.fixture(scope="module")
def armadillo(data):
    cv, cf = sc.load_obj(data / "armadillo" / "cage.obj")
    mv, mf = sc.load_obj(data / "armadillo" / "mesh.obj")
    poses = [sc.load_obj(p)[0] for p in sorted((data / "armadillo").glob("cage_deformed_*.obj"))[:4]]
    # Stokes weights, as the fit's bound below was worked out for (with the projected harmonic default the fit
    # still meets its Gauss-Markov bound, but that bound is 0.68 of the per-vertex noise, not below 0.5).
    b = sc.bind(cv, cf, mv, method="stokes", resolution=32)
    return cv, cf, mv, mf, poses, b.weights


def test_fit_recovers_cage_poses_from_a_noisy_capture(armadillo):
    cv, cf, mv, mf, poses, w = armadillo
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    noise = 1e-3 * diag
    truth, frames = synthetic_capture(cv, poses, w, 60, noise)
    fit = sc.fit_cage_sequence(w, frames, rest_cage=cv, cage_faces=cf, regularization=1e-6)
    cages, residuals = fit
    assert cages.shape == (60, len(cv), 3) and residuals.shape == (60, len(mv), 3)
    err = np.linalg.norm(cages - truth, axis=2)
    # Each cage vertex is a least-squares estimate from many mesh vertices. Gauss-Markov: its error has
    # covariance sigma^2 (W^T W)^-1 per axis, so the RMS error is sigma sqrt(3 tr((W^T W)^-1) / C). The fit
    # must reach that bound (within sampling error) and it is well below the per-vertex noise.
    predicted = noise * np.sqrt(3 * np.trace(np.linalg.inv(w.T @ w)) / w.shape[1])
    rms_err = np.sqrt((err ** 2).mean())
    assert abs(rms_err / predicted - 1) < 0.1, (rms_err, predicted)
    assert rms_err < 0.5 * noise * np.sqrt(3) and np.median(err) < 0.3 * noise * np.sqrt(3)
    # The residual is the noise the cage cannot carry: its RMS per frame is close to the noise's.
    rms = np.array(fit.report["rms"]) * diag
    assert np.all(rms < 1.05 * noise * np.sqrt(3)) and np.all(rms > 0.9 * noise * np.sqrt(3))
    assert fit.report["frames"] == 60 and abs(fit.report["reduction"] - len(cv) / len(mv)) < 1e-12
    # Unedited, the sequence comes back exactly.
    np.testing.assert_allclose(sc.rebuild_frames(w, cages, residuals), frames, atol=1e-9 * diag)


def test_fit_without_noise_is_exact_and_regularization_matters_only_where_unconstrained(armadillo):
    cv, cf, mv, mf, poses, w = armadillo
    truth, frames = synthetic_capture(cv, poses, w, 8, 0.0)
    cages, residuals = sc.fit_cage_sequence(w, frames, rest_cage=cv, cage_faces=cf, regularization=1e-10)
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    assert np.abs(cages - truth).max() < 1e-4 * diag
    assert np.abs(residuals).max() < 1e-6 * diag


def test_fit_refuses_frames_of_another_mesh(armadillo):
    cv, cf, mv, mf, poses, w = armadillo
    with pytest.raises(sc.StokesCageError, match="frames must have shape"):
        sc.fit_cage_sequence(w, np.zeros((3, 100, 3)), rest_cage=cv)


def test_squash_and_stretch_preserves_volume_and_reproduces_the_affine_map(armadillo):
    cv, cf, mv, mf, poses, w = armadillo
    truth, frames = synthetic_capture(cv, poses, w, 10, 0.0)
    cages, residuals = sc.fit_cage_sequence(w, frames, rest_cage=cv, cage_faces=cf)
    pivot = cv.mean(0)
    s = np.linspace(1.0, 1.6, 10)
    edited = sc.squash_stretch(cages, s, axis=2, pivot=pivot)
    assert np.allclose(edited[0], cages[0])
    # The cage map is exactly x -> q + S (x - q) with det S = 1.
    S = np.diag([1 / np.sqrt(1.6), 1 / np.sqrt(1.6), 1.6])
    np.testing.assert_allclose(edited[-1], pivot + (cages[-1] - pivot) @ S.T, atol=1e-9)
    assert np.isclose(np.linalg.det(S), 1.0)
    # Stokes weights reproduce affine maps, so the mesh is stretched the same way (the residual detail
    # rides along unscaled) and keeps its volume to within the detail's share.
    out = sc.rebuild_frames(w, edited, residuals)
    v0 = sc.mesh_volume(frames, mf)
    v1 = sc.mesh_volume(out, mf)
    assert np.all(np.abs(v1 / v0 - 1) < 1e-3), v1 / v0 - 1
    # Exactly: P' = W S C + R = S (W C + R) - S R + R, the residual detail unscaled.
    np.testing.assert_allclose(out[-1] - (pivot + (frames[-1] - pivot) @ S.T), residuals[-1] @ (np.eye(3) - S).T,
                               atol=1e-9 * np.linalg.norm(np.ptp(mv, 0)))


def test_exaggerate_and_smooth():
    rng = np.random.default_rng(1)
    base = rng.normal(size=(20, 3))
    t = np.arange(30, dtype=float)[:, None, None]
    motion = base[None] + 0.1 * t * np.array([1.0, 0.0, 0.0])   # linear in time
    np.testing.assert_allclose(sc.exaggerate(motion, 1.0), motion)
    mean = motion.mean(0)
    np.testing.assert_allclose(sc.exaggerate(motion, 2.0) - mean, 2 * (motion - mean))
    # Smoothing keeps a linear motion (mirrored ends) and removes jitter.
    np.testing.assert_allclose(sc.smooth_trajectory(motion, 2.0), motion, atol=1e-12)
    jitter = motion + 0.05 * rng.normal(size=motion.shape)
    assert np.abs(sc.smooth_trajectory(jitter, 2.0) - motion).std() < 0.5 * np.abs(jitter - motion).std()


def test_generate_cage_encloses_the_mesh_and_binds(data):
    mv, mf = sc.load_obj(data / "cactus" / "mesh.obj")
    cv, cf, rep = sc.generate_cage(mv, mf, target_vertices=80, report=True)
    assert cv.shape == (rep["vertices"], 3) and cf.shape == (rep["faces"], 3)
    assert rep["vertices"] <= 80 and rep["genus"] == 0 and rep["components"] == 1
    assert 2 * rep["vertices"] - 4 == rep["faces"]   # closed genus-0 triangle mesh: F = 2V - 4
    assert rep["clearance_over_diagonal"] > 0.01     # half the default 3% offset, at least
    b = sc.bind(cv, cf, mv, resolution=32, outside="refuse")
    assert b.report["points_outside_cage"] == 0
    with pytest.raises(sc.StokesCageError, match="8 to 1,000"):
        sc.generate_cage(mv, mf, target_vertices=2)


def test_fit_refuses_a_green_binding_rather_than_fit_its_vertex_terms_alone():
    from standin import squashed_sphere_in_cage
    cv, cf, mv = squashed_sphere_in_cage(6, 8)
    green = sc.bind(cv, cf, mv, method="green")
    frames = np.stack([mv, mv * 1.1])
    with pytest.raises(sc.StokesCageError, match="Green coordinates binding cannot fit cage poses"):
        sc.fit_cage_sequence(green, frames, rest_cage=cv, cage_faces=cf)
    with pytest.raises(sc.StokesCageError, match="Green coordinates binding cannot fit cage poses"):
        sc.rebuild_frames(green, np.stack([cv, cv]), np.zeros((2, len(mv), 3)))
    exact = sc.bind(cv, cf, mv, resolution=16)   # the same call with an exact binding fits
    cages, residuals = sc.fit_cage_sequence(exact, frames, rest_cage=cv, cage_faces=cf)
    assert cages.shape == (2, len(cv), 3) and residuals.shape == (2, len(mv), 3)
