"""The grid form through Python (bind(..., form="grid")): its interpolation is the dense weights, deform
takes the Binding (one pose, a stack, the offset form) and moves points as W C' does, and the form never
builds the (N, C) matrix unless asked for ``weights``."""
import numpy as np
import pytest

import stokes_cage as sc
from standin import squashed_sphere_in_cage


def _setup():
    return squashed_sphere_in_cage(14, 20)


@pytest.mark.parametrize("method,boundary", [("projected_harmonic", "mvc"), ("harmonic", "mvc"), ("stokes", "mvc"),
                                             ("stokes", "clamped"), ("stokes", "free")])
def test_the_grid_form_interpolates_to_the_dense_weights(method, boundary):
    cv, cf, mv = _setup()
    dense = sc.bind(cv, cf, mv, method=method, boundary=boundary, resolution=20)
    grid = sc.bind(cv, cf, mv, method=method, boundary=boundary, resolution=20, form="grid")
    g = grid.grid
    assert grid.report["form"] == "grid" and grid.report["grid_nodes"] == len(g.node_weights) > 0
    assert g.corners.shape == (len(mv), 8) and g.coefficients.shape == (len(mv), 8)
    assert g.node_weights.shape[1] == len(cv) and g.node_positions.shape == (len(g.node_weights), 3)
    np.testing.assert_allclose(g.coefficients.sum(axis=1), 1.0, atol=1e-12)
    # The weights on first use, the interpolation (an einsum here, independent of the core's own sum).
    np.testing.assert_allclose(grid.weights, dense.weights, rtol=0, atol=1e-13)
    if dense.report["polished"]:   # exact methods: node rows exact at their nodes
        np.testing.assert_allclose(g.node_weights @ cv, g.node_positions, atol=1e-12)
        np.testing.assert_allclose(g.node_weights.sum(axis=1), 1.0, atol=1e-12)


def test_deform_takes_a_grid_binding_as_it_takes_the_weights():
    cv, cf, mv = _setup()
    b = sc.bind(cv, cf, mv, resolution=20, form="grid")
    rng = np.random.default_rng(3)
    poses = cv[None] + 0.1 * rng.standard_normal((3, *cv.shape))
    w = b.grid.dense()
    np.testing.assert_allclose(sc.deform(b, poses[0]), w @ poses[0], atol=1e-12)
    np.testing.assert_allclose(sc.deform(b, poses), np.einsum("nc,fcd->fnd", w, poses), atol=1e-12)
    offset = sc.deform(b, poses[1], rest_points=mv, rest_cage=cv)
    np.testing.assert_allclose(offset, mv + w @ (poses[1] - cv), atol=1e-12)
    np.testing.assert_array_equal(sc.deform(b, cv, rest_points=mv, rest_cage=cv), mv)   # rest: exact
    assert not b.has_dense_weights, "deforming through the grid formed the dense matrix"
    with pytest.raises(sc.StokesCageError, match="both rest_points and rest_cage"):
        sc.deform(b, cv, rest_points=mv)


def test_the_grid_form_needs_a_grid_method():
    cv, cf, mv = _setup()
    with pytest.raises(sc.StokesCageError, match='form="dense"'):
        sc.bind(cv, cf, mv, method="mvc", form="grid")
    with pytest.raises(sc.StokesCageError, match="unknown form"):
        sc.bind(cv, cf, mv, form="sparse")
