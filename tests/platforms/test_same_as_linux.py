"""The Windows module (under Wine, scripts/test_windows.sh) against the Linux module's answers on the same
inputs (scripts/platforms/reference.py wrote them to $STOKES_LINUX_REFERENCE): every method and form of
the armadillo, the same errors with the same messages.

What must hold (the guarantee): the closed forms (mvc, green) and the direct solver are the same arithmetic
on both platforms, so 1e-12. The iterative solves stop at a relative residual of tol (1e-8), where every
weight is within 7e-8 of a converged solve (options.rs, DEFAULT_TOL, measured at 64 and 128): two such
solves that round differently may differ by twice that, so 2e-7. The grid's cells and coefficients depend
on no solve: 1e-12.

What holds today, and is checked apart: the same bits. The transcendentals are the libm crate's on every
platform (native/src/kernels/math.rs) and nothing else asks the OS for arithmetic, so a difference within
the tolerance still means something platform-dependent crept in (a C library call, say)."""
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

import stokes_cage as sc

EXACT = 1e-12
ITERATIVE = 2e-7


@pytest.fixture(scope="module")
def reference():
    path = os.environ.get("STOKES_LINUX_REFERENCE")
    if not path:
        pytest.fail("STOKES_LINUX_REFERENCE names the Linux module's answers: scripts/test_windows.sh writes them")
    z = np.load(path)
    faces = json.loads(str(z["faces"]))
    return z, z["cage"], faces, z["points"]


def tolerance(opts: dict) -> float:
    closed = opts["method"] in ("mvc", "green") and opts.get("form", "dense") == "dense"
    return EXACT if closed or opts.get("solver") == "direct" else ITERATIVE


def _cases():
    path = os.environ.get("STOKES_LINUX_REFERENCE")
    return json.loads(str(np.load(path)["cases"])) if path else []


@pytest.mark.parametrize("name,opts", _cases(), ids=[c[0] for c in _cases()])
def test_the_same_weights_as_linux(reference, name, opts):
    z, cage, faces, pts = reference
    b = sc.bind(cage, faces, pts, **opts)
    tol = tolerance(opts)
    assert np.array_equal(b.outside, z[f"{name}/outside"])
    got = {"weights": b.weights}
    if b.grid is not None:
        assert np.array_equal(b.grid.corners, z[f"{name}/corners"]), "the grid's cells differ"
        np.testing.assert_allclose(b.grid.coefficients, z[f"{name}/coefficients"], rtol=0, atol=EXACT)
        got["node_weights"] = b.grid.node_weights
    if b.faces is not None:
        got["face_weights"] = b.faces.weights
    assert set(k for k in z.files if k.startswith(name + "/")) >= {f"{name}/{k}" for k in got}
    for k, v in got.items():
        ref = z[f"{name}/{k}"]
        assert v.shape == ref.shape, k
        err = float(np.abs(v - ref).max())
        assert err <= tol, f"{name} {k}: max difference {err:.2e} from the Linux module's (tolerance {tol:.0e})"
        assert np.array_equal(v, ref), f"{name} {k}: within tolerance ({err:.1e}) but not the same bits as Linux"


def test_the_same_errors_as_linux(reference):
    z, cage, faces, pts = reference
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts" / "platforms"))
    from reference import bad_inputs
    expected = {e["name"]: e for e in json.loads(str(z["errors"]))}
    calls = dict(bad_inputs(cage, faces, pts))
    assert set(calls) == set(expected)
    for name, call in calls.items():
        with pytest.raises(sc.StokesCageError) as info:
            call()
        want = expected[name]
        assert info.value.kind == want["kind"], name
        if want["kind"] == "io":
            # The OS words its own reason, and writes the path its own way: the start says the same.
            path = str(Path("no such folder") / "cage.obj")
            assert str(info.value).startswith(f"cannot read {path}: "), str(info.value)
        else:
            assert str(info.value) == want["message"], name
