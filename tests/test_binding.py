"""The Binding as Python holds it: one native type for every form (dense, grid, Green, Green through the
grid), its arrays the same objects on every read, a binding stored with np.savez of ``to_arrays()`` and
made again by ``Binding.from_arrays`` (and pickled) deforms exactly as the original, and the skinning and
sequence fits take it as they take its weights."""
import pickle

import numpy as np
import pytest

import stokes_cage as sc
from standin import squashed_sphere_in_cage

FORMS = [dict(), dict(form="grid"), dict(method="green"), dict(method="green", form="grid"), dict(method="mvc"),
         dict(method="stokes", boundary="free", form="grid")]


def _setup():
    return squashed_sphere_in_cage(10, 14)


@pytest.mark.parametrize("kw", FORMS, ids=lambda kw: "-".join(kw.values()) or "default")
def test_a_stored_binding_deforms_as_the_original(kw, tmp_path):
    cv, cf, mv = _setup()
    b = sc.bind(cv, cf, mv, resolution=20, **kw)
    assert isinstance(b, sc.Binding) and (b.grid is None) == (kw.get("form") != "grid")
    assert (b.faces is None) == (kw.get("method") != "green")
    rng = np.random.default_rng(1)
    poses = cv[None] + 0.1 * rng.standard_normal((3, *cv.shape))
    np.savez(tmp_path / "b.npz", **b.to_arrays())
    stored = sc.Binding.from_arrays(np.load(tmp_path / "b.npz"))
    pickled = pickle.loads(pickle.dumps(b))
    for other in (stored, pickled):
        assert other.report == b.report and np.array_equal(other.outside, b.outside) and repr(other) == repr(b)
        np.testing.assert_array_equal(other.deform(poses[0]), b.deform(poses[0]))
        np.testing.assert_array_equal(other.deform(poses, rest_points=mv, rest_cage=cv),
                                      b.deform(poses, rest_points=mv, rest_cage=cv))
        np.testing.assert_array_equal(other.weights, b.weights)
    np.testing.assert_array_equal(sc.deform(b, poses[1]), b.deform(poses[1]))
    np.testing.assert_array_equal(b.deform(cv, rest_points=mv, rest_cage=cv), mv)   # the offset form: rest exact


@pytest.mark.parametrize("kw", FORMS[:4], ids=lambda kw: "-".join(kw.values()) or "default")
def test_deform_through_a_binding_is_its_weights_and_face_terms(kw):
    cv, cf, mv = _setup()
    b = sc.bind(cv, cf, mv, resolution=20, **kw)
    pose = cv * [1.1, 0.9, 1.2] + 0.02
    assert b.grid is None or not b.has_dense_weights
    f = b.faces
    if b.grid is not None and f is not None:   # reading the face terms is cheap; their weights come on demand
        assert not b.has_dense_weights
    direct = b.weights @ pose + (0 if f is None else f.weights @ f.vectors(pose))
    np.testing.assert_allclose(b.deform(pose), direct, atol=1e-12)
    assert b.has_dense_weights
    assert b.weights is b.weights and b.report is b.report and b.outside is b.outside


def test_the_grid_and_face_terms_hand_out_their_own_arrays_and_build_from_python():
    cv, cf, mv = _setup()
    b = sc.bind(cv, cf, mv, resolution=20, method="green", form="grid")
    g, f = b.grid, b.faces
    assert g.corners is g.corners and g.corners.dtype == np.uint32 and g.corners.shape == (len(mv), 8)
    again = sc.GridWeights(g.corners.astype(np.int32), g.coefficients.tolist(),
                           g.node_weights, g.node_positions, node_face_weights=g.node_face_weights)
    assert again.node_weights is g.node_weights                       # C-contiguous float64: kept, not copied
    np.testing.assert_array_equal(again.dense(), g.dense())
    np.testing.assert_array_equal(again.dense(g.node_face_weights), f.weights)
    terms = sc.FaceTerms(f.weights, f.triangles, f.rest_cage)
    manual = sc.Binding(weights=b.weights, faces=terms, outside=b.outside)
    np.testing.assert_allclose(manual.deform(cv * 1.1), b.deform(cv * 1.1), atol=1e-12)
    np.testing.assert_allclose(g.gather(np.stack([g.node_positions] * 2)), np.stack([g.dense(g.node_positions)] * 2))
    with pytest.raises(sc.StokesCageError, match="node_positions must have shape"):
        sc.GridWeights(g.corners, g.coefficients, g.node_weights, g.node_positions[:-1])
    with pytest.raises(sc.StokesCageError, match="needs its weights"):
        sc.Binding()


def test_deform_of_a_binding_refuses_what_it_always_refused():
    cv, cf, mv = _setup()
    for kw in FORMS[:4]:
        b = sc.bind(cv, cf, mv, resolution=20, **kw)
        with pytest.raises(sc.StokesCageError, match="both rest_points and rest_cage"):
            sc.deform(b, cv, rest_points=mv)
        with pytest.raises(sc.StokesCageError, match="cage_positions must have shape"):
            sc.deform(b, cv[:, :2])
        with pytest.raises(sc.StokesCageError, match="cage_positions must have shape"):
            sc.deform(b, cv[:-1])


def test_the_fits_take_the_binding():
    cv, cf, mv = _setup()
    rng = np.random.default_rng(2)
    poses = cv[None] + 0.05 * rng.standard_normal((4, *cv.shape))
    b = sc.bind(cv, cf, mv, resolution=20)
    a, w = sc.fit_skinning(b, poses, cv), sc.fit_skinning(b.weights, poses, cv)
    assert all(np.array_equal(x, y) for x, y in zip(a[:2], w[:2]))
    g = sc.bind(cv, cf, mv, method="green")
    targets = g.deform(poses, rest_points=mv, rest_cage=cv) - mv
    a, w = sc.fit_skinning(g, poses, cv), sc.fit_skinning(g.weights, poses, cv, targets=targets)
    assert np.array_equal(a[0], w[0]) and np.allclose(a[1], w[1], atol=1e-9)
    frames = sc.deform(b, poses)
    fit = sc.fit_cage_sequence(b, frames, rest_cage=cv, cage_faces=cf)
    np.testing.assert_allclose(sc.rebuild_frames(b, fit[0], fit[1]), frames, atol=1e-9)


@pytest.mark.parametrize("kw", [dict(method="green"), dict(method="green", form="grid")], ids=["dense", "grid"])
def test_face_terms_pickle_on_their_own(kw):
    cv, cf, mv = _setup()
    faces = sc.bind(cv, cf, mv, resolution=20, **kw).faces
    again = pickle.loads(pickle.dumps(faces))
    assert isinstance(again, sc.FaceTerms)
    for name in ("weights", "triangles", "rest_cage"):
        assert np.array_equal(getattr(again, name), getattr(faces, name)), name
    pose = cv * [1.0, 1.2, 0.9]
    assert np.array_equal(again.vectors(pose), faces.vectors(pose))
