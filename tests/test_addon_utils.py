"""The add-on's bpy-free helpers (addon/stokes_cage/utils), tested without Blender: loaded straight from
their folder, which proves they import nothing from bpy or the add-on's bpy modules."""
import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

UTILS = Path(__file__).resolve().parents[1] / "addon" / "stokes_cage" / "utils"


def _load(name):
    package = "stokes_cage_addon_utils"
    if package not in sys.modules:
        spec = importlib.util.spec_from_file_location(package, UTILS / "__init__.py",
                                                      submodule_search_locations=[str(UTILS)])
        sys.modules[package] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules[package])
    return importlib.import_module(f"{package}.{name}")


topk, pc2, frames, problem = (_load(n) for n in ("topk", "pc2", "frames", "problem"))


def test_utils_never_import_bpy():
    import ast
    for p in UTILS.glob("*.py"):
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                assert all(a.name.split(".")[0] in {"numpy", "struct"} for a in node.names), p.name
            elif isinstance(node, ast.ImportFrom):
                assert node.level == 0 and node.module.split(".")[0] in {"numpy", "struct"}, p.name


def test_top_k_keeps_the_largest_weights_renormalised():
    rng = np.random.default_rng(1)
    w = rng.random((50, 12))
    w /= w.sum(1, keepdims=True)
    idx, t = topk.top_k(w, 4)
    assert idx.dtype == np.int32 and idx.shape == (50, 4) and t.shape == (50, 4)
    np.testing.assert_allclose(t.sum(1), 1.0, atol=1e-12)
    # An independent selection: the 4 largest by a full sort.
    ref = np.sort(np.argsort(-w, axis=1)[:, :4], axis=1)
    assert (np.sort(idx, axis=1) == ref).all()
    np.testing.assert_allclose(t, np.take_along_axis(w, idx, 1) / np.take_along_axis(w, idx, 1).sum(1, keepdims=True))
    # k beyond the columns keeps every weight, unchanged.
    idx, t = topk.top_k(w, 40)
    np.testing.assert_allclose(topk.densify(idx, t, 12), w, atol=1e-12)


def test_pc2_round_trip_and_header(tmp_path):
    f = np.random.default_rng(2).normal(size=(5, 7, 3)).astype(np.float32)
    path = tmp_path / "x.pc2"
    pc2.write_pc2(path, f, 3)
    data = path.read_bytes()
    assert data[:12] == b"POINTCACHE2\0" and len(data) == 32 + f.size * 4
    back, start = pc2.read_pc2(path)
    assert start == 3.0 and (back == f).all()
    path.write_bytes(data[:40])
    with pytest.raises(ValueError, match="header promises 5 x 7 x 3"):
        pc2.read_pc2(path)


def test_frame_range_and_vertex_count_checks():
    assert list(frames.frame_range(3, 5)) == [3, 4, 5] and list(frames.frame_range(4, 4)) == [4]
    with pytest.raises(ValueError, match="End frame 2 is before start frame 5"):
        frames.frame_range(5, 2)
    frames.check_vertex_count("frame 1", 10, 10)
    with pytest.raises(ValueError, match="f_003.obj has 9 vertices, the template 10"):
        frames.check_vertex_count("f_003.obj", 9, 10)
    assert frames.diagonal(np.array([[0, 0, 0], [3, 4, 12.0]])) == 13.0 and frames.diagonal(np.zeros((0, 3))) == 0.0


def test_problem_selection_reads_the_error_fields():
    # A cube's edges and faces; an open edge (1, 3) whose hole runs through 1, 3, 7, 5.
    edges = np.array([[0, 1], [1, 3], [3, 2], [2, 0], [4, 5], [5, 7], [7, 6], [6, 4], [0, 4], [1, 5], [3, 7], [2, 6]])
    faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2]]
    hole = SimpleNamespace(kind="open_edge", edge=(1, 3), face=0, vertices=(1, 3, 7, 5))
    v, e, f = problem.selection(hole, 8, edges, faces)
    assert set(np.flatnonzero(v)) == {1, 3, 5, 7} and not f.any()
    assert {tuple(x) for x in edges[e]} == {(1, 3), (5, 7), (1, 5), (3, 7)}
    # A non-manifold edge selects just that edge, even with vertices listed.
    v, e, _ = problem.selection(SimpleNamespace(kind="non_manifold_edge", edge=(0, 1), face=None, vertices=()), 8, edges, faces)
    assert set(np.flatnonzero(v)) == {0, 1} and {tuple(x) for x in edges[e]} == {(0, 1)}
    v, e, f = problem.selection(SimpleNamespace(kind="degenerate_face", edge=None, face=3, vertices=()), 8, edges, faces)
    assert list(np.flatnonzero(f)) == [3] and set(np.flatnonzero(v)) == {2, 3, 6, 7} and not e.any()
    # Nothing to select: no location, or indices beyond this cage (it changed since the error).
    assert problem.selection(SimpleNamespace(kind="too_big", edge=None, face=None), 8, edges, faces) is None
    assert problem.selection(SimpleNamespace(kind="open_edge", edge=(1, 30), face=0, vertices=()), 8, edges, faces) is None
    assert problem.selection(SimpleNamespace(kind="degenerate_face", edge=None, face=9), 8, edges, faces) is None


def test_field_lookup_interpolates_the_node_rows_and_knows_its_cells():
    """utils/field.py against an independent computation: the field of a few cells, with an affine
    function stored at its nodes, returns that function at any point of a covered cell (trilinear
    interpolation reproduces affine functions), and no rows for points in cells it lacks."""
    field = _load("field")
    frame = dict(origin=[0.5, -1.0, 2.0], h=0.25)
    rng = np.random.default_rng(7)
    inside = frame["origin"] + frame["h"] * rng.uniform([2, 3, 1], [4.99, 5.99, 3.99], (200, 3))
    cells = field.cells_of(field.to_grid(inside, frame), dilation=0)
    assert len(cells) == 3 * 3 * 3 and field.cells_of(field.to_grid(inside, frame)).shape[0] == 5 * 5 * 5
    corners = np.unique((cells[:, None, :] + field.CORNERS[None]).reshape(-1, 3), axis=0)
    rows = np.column_stack([corners @ [1.0, -2.0, 0.5] + 3.0, corners[:, 0] * 0 + 1.0])   # affine in the node
    layout = field.Layout.of_nodes(corners)
    assert layout.covered.sum() == len(cells)
    got_rows, t, ok = layout.lookup(field.to_grid(inside, frame))
    assert ok.all()
    np.testing.assert_allclose(t.sum(1), 1.0, atol=1e-12)
    g = field.to_grid(inside, frame)
    np.testing.assert_allclose(field.interpolate(got_rows, t, rows)[:, 0], g @ [1.0, -2.0, 0.5] + 3.0, atol=1e-9)
    outside = frame["origin"] + frame["h"] * np.array([[0.5, 0.5, 0.5], [5.5, 3.5, 2.5], [2.5, 3.5, 9.5]])
    assert not layout.lookup(field.to_grid(outside, frame))[2].any()
    np.testing.assert_allclose(field.centers(cells, frame), frame["origin"] + frame["h"] * (cells + 0.5))


def test_unique_cells_is_numpy_unique_of_the_rows():
    """The field's row de-duplication (one int64 key per row) against numpy's own, negative cells too."""
    field = _load("field")
    rng = np.random.default_rng(7)
    cells = rng.integers(-6, 9, size=(5000, 3)) * np.array([1, 3, 1])
    np.testing.assert_array_equal(field.unique_cells(cells), np.unique(cells, axis=0))
    assert field.unique_cells(np.zeros((0, 3), np.int64)).shape == (0, 3)
