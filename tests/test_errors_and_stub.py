"""Errors carry what they point at as fields (kind, edge, face, vertices, point, count), and the typed stub
of the native module (_native.pyi) describes the module as it is."""
import ast
import inspect
from pathlib import Path

import numpy as np
import pytest

import stokes_cage as sc
from test_native_bind import cube

STUB = Path(sc.__file__).with_name("_native.pyi")


def _raised(fn, *args, **kwargs):
    with pytest.raises(sc.StokesCageError) as info:
        fn(*args, **kwargs)
    return info.value


def test_an_open_cage_names_its_edge_face_and_hole():
    v, f = cube()
    e = _raised(sc.bind, v, f[1:], [[0.5, 0.5, 0.5]])
    assert e.kind == "open_edge" and e.count == 4
    # The hole is where face 0 was: its edge, and its four corners as the loop (independently: face 0).
    assert set(e.edge) <= set(f[0]) and sorted(e.vertices) == sorted(f[0])
    assert e.face is not None and f"edge ({e.edge[0]}, {e.edge[1]})" in str(e)


def test_fields_of_other_errors():
    v, f = cube()
    e = _raised(sc.bind, v, [[0, 2, 3, 9]] + f[1:], [[0.5, 0.5, 0.5]])
    assert (e.kind, e.face, e.edge) == ("index_out_of_range", 0, None)
    e = _raised(sc.bind, v, f, [[0.5, 0.5, 0.5], [np.nan, 0, 0]])
    assert (e.kind, e.point, e.vertices) == ("non_finite", 1, ())
    e = _raised(sc.bind, v, f, [[0.5, 0.5, 0.5], [0.5, 0.5, 1.4], [2, 2, 2]], resolution=16, outside="refuse")
    assert (e.kind, e.count, e.point) == ("points_outside", 2, 1)
    e = _raised(sc.bind, v, f + [f[0]], [[0.5, 0.5, 0.5]])
    assert e.kind == "non_manifold_edge" and e.count == 3 and set(e.edge) <= set(f[0])
    e = _raised(sc.bind, v, f, [[0.5, 0.5, 0.5]], method="bbw")
    assert e.kind == "bad_option" and e.edge is None and e.face is None
    # Raised by the Python layer's own checks: the same fields, at their defaults.
    e = _raised(sc.bind, v, f, [[0.5, 0.5]])
    assert (e.kind, e.edge, e.face, e.vertices, e.count) == ("bad_input", None, None, (), None)


def _stub_functions():
    tree = ast.parse(STUB.read_text())
    return {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}, tree


def _literal(tree, name):
    for n in tree.body:
        if isinstance(n, ast.Assign) and n.targets[0].id == name:
            return [e.value for e in n.value.slice.elts]
    raise KeyError(name)


def test_the_stub_lists_every_function_with_its_parameters():
    funcs, _ = _stub_functions()
    native = {n for n, o in vars(sc._native).items() if callable(o) and not isinstance(o, type)}
    assert set(funcs) == native
    for name, node in funcs.items():
        params = [a.arg for a in node.args.args]
        assert params == list(inspect.signature(getattr(sc._native, name)).parameters), name
    for name in ("StokesCageError", "Cancelled", "MIN_RESOLUTION", "MAX_RESOLUTION", "OPTION_NAMES"):
        assert name in STUB.read_text() and hasattr(sc._native, name)


def test_the_stub_literals_are_what_the_core_accepts():
    _, tree = _stub_functions()
    # Both ways: a name the core's parser accepts that the stub lacks fails, and so does the reverse.
    for literal, option in (("Method", "method"), ("Boundary", "boundary"), ("Solver", "solver"), ("Outside", "outside")):
        assert sorted(_literal(tree, literal)) == sorted(sc._native.OPTION_NAMES[option]), literal
    v, f = cube()
    for method in _literal(tree, "Method"):
        assert sc.bind(v, f, [[0.5, 0.5, 0.5]], method=method, resolution=16).weights.shape == (1, 8)
    for boundary in _literal(tree, "Boundary"):
        sc.bind(v, f, [[0.5, 0.5, 0.5]], boundary=boundary, resolution=16)
    for solver in _literal(tree, "Solver"):
        # Jacobi capped at a few sweeps: only that the name is accepted matters here.
        sc.bind(v, f, [[0.5, 0.5, 0.5]], solver=solver, resolution=16, **({"max_iterations": 3} if solver == "jacobi" else {}))
    for outside in _literal(tree, "Outside"):
        sc.bind(v, f, [[0.5, 0.5, 0.5]], outside=outside, resolution=16)
    kinds = _literal(tree, "ErrorKind")
    assert len(kinds) == len(set(kinds)) and {"open_edge", "too_big", "bad_input"} <= set(kinds)
    # The error fields the stub declares are the ones a raised error has.
    e = _raised(sc.bind, v, f[1:], [[0.5, 0.5, 0.5]])
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "StokesCageError")
    for field in (s.target.id for s in cls.body if isinstance(s, ast.AnnAssign)):
        assert hasattr(e, field), field
