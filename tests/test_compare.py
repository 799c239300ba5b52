"""The comparison script (scripts/compare.py) in a reduced run: one small model, a coarse grid, Mesh Deform
at precision 3, small pictures. Checks that every measure is there and means what it says."""
import importlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from harness.paths import SCRIPTS


@pytest.fixture(scope="module")
def reduced(data, tmp_path_factory):
    try:
        importlib.import_module("bpy")
        importlib.import_module("matplotlib")
    except ImportError as e:
        if os.environ.get("STOKES_REQUIRE_BPY") == "1":
            pytest.fail(f"the comparison needs bpy and matplotlib: {e}")
        pytest.skip(f"the comparison needs bpy and matplotlib: {e}")
    out = tmp_path_factory.mktemp("compare")
    cmd = [sys.executable, str(SCRIPTS / "compare.py"), "--data", str(data), "--models", "sphere",
           "--resolutions", "16", "--md-precisions", "3", "--md7", "--live-resolution", "16",
           "--picture-size", "64", "--picture-models", "sphere", "--no-libigl", "--out", str(out), "--docs", str(out / "docs")]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    return out, json.loads((out / "compare.json").read_text())


def rows(result, deformer):
    return [r for r in result["models"]["sphere"]["rows"] if r["deformer"] == deformer]


def test_every_bind_ran_and_was_measured(reduced):
    _, result = reduced
    for r in result["models"]["sphere"]["rows"]:
        assert "error" not in r, r
        assert r["bind_s"] > 0 and r["peak_rss_mb"] >= 0
        assert all(p["finite"] for p in r["poses"]) and len(r["poses"]) == 1
        assert 0.0 < r["locality_mean"] <= r["locality_max"] <= 1.0
    assert {r["deformer"] for r in result["models"]["sphere"]["rows"]} == {
        "Projected Harmonic", "Stokes", "Harmonic", "Mean Value", "Green", "Mesh Deform"}
    assert {r["boundary"] for r in rows(result, "Stokes")} == {"mvc", "clamped", "free"}
    # Green coordinates reproduce the rest pose and a similarity (the affine test's rotation and uniform
    # scale) from their vertex and face terms, in closed form, without being affine.
    green = rows(result, "Green")[0]
    assert green["table1"]["max"] < 1e-8 and green["affine"]["max"] < 1e-8
    for r in result["models"]["sphere"]["rows"]:
        assert all(p["conformal_rms"] >= 0 for p in r["poses"])


def test_reproduction_measures_separate_the_boundary_data(reduced):
    _, result = reduced
    stokes = {r["boundary"]: r for r in rows(result, "Stokes")}
    # Mean value data reproduces the identity and affine maps to round-off (the polish projection) ...
    assert stokes["mvc"]["table1"]["max"] < 1e-12 and stokes["mvc"]["affine"]["max"] < 1e-12
    # ... clamped data cannot (the paper's Table 1 error), and Mesh Deform's offset form is between.
    assert stokes["clamped"]["table1"]["rms"] > 1e-3
    md = rows(result, "Mesh Deform")[0]
    assert md["rest_max"] < 1e-6                  # it stores an offset: the rest pose is exact
    assert 1e-6 < md["affine"]["max"] < 1e-1
    assert md["affine"]["rms"] <= md["affine"]["max"]


def test_smoothness_is_zero_for_no_motion_and_positive_for_a_pose(reduced, data):
    import numpy as np
    from bench import mesh_measures as m
    import stokes_cage as sc
    _, result = reduced
    v, f = sc.load_obj(data / "sphere" / "mesh.obj")
    tris = m.triangles(f)
    edges = m.interior_edges(tris)
    assert len(edges) == 3 * len(tris) // 2       # a closed triangle mesh: every edge has two triangles
    diag = m.diagonal(v)
    R = m.R_AFFINE
    still = m.pose_metrics(v, v @ R.T, tris, edges, diag)   # rotation and uniform scale: no bending
    assert still["dihedral_rms_deg"] < 1e-6
    squashed = m.pose_metrics(v, v * np.array([1.0, 1.0, 0.3]), tris, edges, diag)
    assert squashed["dihedral_rms_deg"] > 1.0
    assert all(r["poses"][0]["dihedral_rms_deg"] > 0 for r in result["models"]["sphere"]["rows"])


def test_live_timings_tables_and_pictures_are_written(reduced):
    out, result = reduced
    live = result["models"]["sphere"]["live"]
    assert live["ours_grid_ms"] > 0 and live["ours_dense_ms"] > 0 and live["ours_top16_ms"] > 0 and live["mesh_deform_p3_ms"] > 0
    md = (out / "compare.md").read_text()
    for heading in ("### Bind and reproduction", "### Poses", "### Live evaluation", "### Targets"):
        assert heading in md
    assert "| sphere | Mesh Deform | hat (offset) | p3 (10) |" in md
    assert [t["met"] for t in result["targets"] if "affine" in t["target"]] == [True]
    for name in ("compare_poses", "compare_error", "compare_weight", "compare_bind"):
        png = out / "docs" / f"{name}.png"
        assert png.stat().st_size > 5000, png


def test_conformal_distortion_is_zero_for_similarities_and_the_stretch_for_a_stretch():
    from bench.mesh_measures import conformal_distortion
    rng = np.random.default_rng(1)
    rest = rng.normal(size=(30, 3))
    tris = np.array([(i, i + 1, i + 2) for i in range(0, 27, 3)])
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    similar = 2.5 * rest @ q.T + [1.0, -2.0, 0.5]
    assert np.abs(conformal_distortion(rest, similar, tris)).max() < 1e-9
    # Flat triangles in the z = 0 plane stretched by 1.5 along x: sigma1 / sigma2 - 1 = 0.5 exactly.
    flat = rest.copy()
    flat[:, 2] = 0.0
    stretched = flat * [1.5, 1.0, 1.0]
    assert np.allclose(conformal_distortion(flat, stretched, tris), 0.5)
