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
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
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
        assert name in STUB.read_text(encoding="utf-8") and hasattr(sc._native, name)


def test_the_stub_literals_are_what_the_core_accepts():
    _, tree = _stub_functions()
    # Both ways: a name the core's parser accepts that the stub lacks fails, and so does the reverse.
    for literal, option in (("Method", "method"), ("Boundary", "boundary"), ("Solver", "solver"), ("Outside", "outside"),
                            ("Form", "form")):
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


def _typed_dict_keys(tree, name):
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == name)
    return {s.target.id for s in cls.body if isinstance(s, ast.AnnAssign)}


def test_the_stub_reports_are_the_dicts_the_core_returns():
    """Every report crosses as a dict; its TypedDict in the stub names exactly its keys, both ways."""
    _, tree = _stub_functions()
    v, f = cube()
    b = sc.bind(v, f, [[0.5, 0.5, 0.5], [0.2, 0.3, 0.4]], resolution=16)
    assert isinstance(b.report, dict) and set(b.report) == _typed_dict_keys(tree, "BindReport")
    assert set(b.report["grid"]) == _typed_dict_keys(tree, "Grid")
    assert set(b.report["stages"][0]) == _typed_dict_keys(tree, "StageInfo")
    assert set(b.report["blocks"][0]) == _typed_dict_keys(tree, "BlockInfo")
    assert b.report["method"] == "projected_harmonic" and b.report["points"] == 2
    assert sc.bind(v, f, [[0.5, 0.5, 0.5]], method="mvc").report["grid"] is None   # no grid: None, as the stub says
    sphere_v = np.array(v, float) * 2 - 0.5
    _, _, rep = sc.generate_cage(sphere_v, f, target_vertices=12, report=True)
    assert set(rep) == _typed_dict_keys(tree, "CageReport") and isinstance(rep["grid"], list)
    w = sc.bind(v, f, sphere_v * 0.2 + 0.4).weights
    poses = np.stack([np.array(v, float) * s for s in (1.0, 1.1)])
    fit = sc.fit_cage_sequence(w, np.einsum("nc,fcd->fnd", w, poses), rest_cage=np.array(v, float), cage_faces=f)
    assert set(fit.report) == _typed_dict_keys(tree, "FitReport")
    skin = sc.fit_skinning(w, poses, np.array(v, float), max_influences=2)
    assert set(skin.report) == _typed_dict_keys(tree, "SkinningReport")


def test_the_method_and_option_tables_describe_what_bind_accepts():
    _, tree = _stub_functions()
    assert [m["name"] for m in sc.METHODS][0] == "projected_harmonic"      # the default first
    names = [m["name"] for m in sc.METHODS] + [a for m in sc.METHODS for a in m["aliases"]]
    assert sorted(names) == sorted(sc._native.OPTION_NAMES["method"])
    options = {o["name"]: o for o in sc.OPTIONS}
    for m in sc.METHODS:
        assert set(m) == _typed_dict_keys(tree, "MethodInfo")
        assert set(m["options"]) <= set(options), m["name"]
        # The grid methods, and Green coordinates (their grid form), take a resolution; the others not.
        assert (m["grid"] or m["face_terms"]) == ("resolution" in m["options"]), m["name"]
        if m["grid"]:   # a grid method either fixes its boundary data or takes the option
            assert (m["boundary"] is None) == ("boundary" in m["options"]), m["name"]
    assert options["resolution"]["default"] == 64 and options["resolution"]["min"] == sc.MIN_RESOLUTION
    assert options["resolution"]["max"] == sc.MAX_RESOLUTION and options["tol"]["default"] == sc.DEFAULT_TOL
    for o in sc.OPTIONS:
        assert set(o) <= _typed_dict_keys(tree, "OptionInfo"), o["name"]
        if o["type"] == "choice":   # every choice shown is a name the core accepts
            assert {c["name"] for c in o["choices"]} <= set(sc._native.OPTION_NAMES[o["name"]]), o["name"]
    # What the table says a method ignores, it ignores: Stokes is the only one whose weights the boundary moves.
    pts = [[0.5, 0.5, 0.5], [0.2, 0.3, 0.7]]
    for m in sc.METHODS:
        ws = [sc.bind(v, f, pts, method=m["name"], boundary=bd, resolution=16).weights for bd in ("mvc", "clamped")
              for v, f in [cube()]]
        assert np.array_equal(ws[0], ws[1]) == ("boundary" not in m["options"]), m["name"]
