"""Files saved by the last release still evaluate, read and unbind: tests/fixtures/legacy holds small scenes
bound by the add-on of an earlier commit with every storage (dense, grid, top K, Green dense and through
the grid, two cages layered on one mesh), written by scripts/make_legacy_fixtures.py (which commit: its
README and legacy.json), each with its cage left in a pose and a record of what it must evaluate to.

(a) Without the add-on, in a fresh Blender: each file's mesh at the saved pose is where the writing
Blender evaluated it, and where the release's own stokes_cage.bind and deform put it (recorded when the
file was written); with its cages moved back to rest, the mesh is at rest.
(b) With this checkout's add-on: the panel shows what the release's did, the modifier still deforms,
Show Influence shows the stored weights of a cage vertex, and Unbind leaves the mesh as it was before the
bind (its vertices to the bit, its attributes, no modifier, metadata or helper object left)."""
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from helpers import draw_panel, evaluated_positions  # noqa: E402

LEGACY = Path(__file__).resolve().parents[1] / "fixtures" / "legacy"


def _version(text: str) -> tuple:
    return tuple(int(x) for x in re.findall(r"\d+", text)[:3])


# One set per Blender that wrote them (blender50: 5.0.1, blender42: 4.2 LTS), each with its legacy.json.
SETS = {d.name: json.loads((d / "legacy.json").read_text()) for d in sorted(LEGACY.iterdir()) if (d / "legacy.json").exists()}
FILES = {f"{s}/{f['file']}": dict(f, set=s, blender=r["written_by"]["blender"]) for s, r in SETS.items() for f in r["files"]}
# The weights, the rest terms and every position are float32 in the file: each term of the deformer's sums
# (26 cage vertices, and 48 triangles for Green coordinates) rounds at 6e-8 of its size, so a hundred such
# roundings, 1e-5 of the diagonal, bound the distance to the float64 reference (the writer measured 1.2e-7
# at most). The same Blender evaluating the same saved data must give the same bits.
TOLERANCE = 1e-5


def readable(name) -> bool:
    return _version(bpy.app.version_string)[:2] >= _version(FILES[name]["blender"])[:2]


def cases(names):
    """The files as parameters; those of a later Blender than this one skip with the reason."""
    return [pytest.param(n, marks=pytest.mark.skipif(
        not readable(n), reason=f"written by Blender {FILES[n]['blender']}, whose files Blender "
                                f"{bpy.app.version_string} cannot open ('not a blend file')")) for n in names]


def positions(record, key) -> np.ndarray:
    return np.array(record[key], dtype=np.float32 if key in ("rest", "evaluated") else np.float64)


def assert_at(got, record, what):
    """got (N, 3) is the recorded evaluation: to the bit in the writing Blender, and within TOLERANCE of the
    diagonal of the reference in any."""
    off = np.abs(got - positions(record, "expected")).max() / record["diagonal"]
    assert off < TOLERANCE, f"{record['file']} {what}: {off:.2e} of the diagonal off the release's deform"
    if record["blender"] == bpy.app.version_string:
        np.testing.assert_array_equal(got.astype(np.float32), positions(record, "evaluated"), err_msg=what)


@pytest.fixture(scope="module")
def without_add_on(tmp_path_factory):
    """Every fixture this Blender can read, opened in a fresh Blender whose user folder has no add-on:
    {name: {"posed": (N, 3), "rest": (N, 3) with the cages at rest}}."""
    tmp = tmp_path_factory.mktemp("legacy")
    names = [n for n in FILES if readable(n)]
    records = [(n, str(LEGACY / n), FILES[n]) for n in names]
    (tmp / "records.json").write_text(json.dumps(records))
    script = textwrap.dedent(f"""
        import json, sys
        sys.path.insert(0, {str(Path(__file__).resolve().parents[2] / "scripts")!r})
        from harness.scene_data import bpy, evaluated_positions as positions
        import addon_utils, numpy as np
        out = {{}}
        for name, path, rec in json.loads(open({str(tmp / "records.json")!r}).read()):
            bpy.ops.wm.open_mainfile(filepath=path)
            assert not any(m.__name__.endswith("stokes_cage") for m in addon_utils.modules()
                           if addon_utils.check(m.__name__)[1]), "the add-on is enabled"
            mesh = bpy.data.objects[rec["mesh"]]
            out[name + ":posed"] = positions(mesh)
            for b in rec["bindings"]:
                co = np.array(b["cage_rest"], dtype=np.float32).ravel()
                bpy.data.objects[b["cage"]].data.vertices.foreach_set("co", co)
                bpy.data.objects[b["cage"]].data.update()
            out[name + ":rest"] = positions(mesh)
        np.savez({str(tmp / "positions.npz")!r}, **out)
    """)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp / "fresh_user"))
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-3000:]
    got = np.load(tmp / "positions.npz")
    return {name: {"posed": got[name + ":posed"], "rest": got[name + ":rest"]} for name in names}


@pytest.mark.parametrize("name", cases(sorted(FILES)))
def test_a_saved_file_evaluates_without_the_add_on(without_add_on, name):
    record = FILES[name]
    assert_at(without_add_on[name]["posed"].astype(np.float64), record, "at the saved pose")
    rest = positions(record, "rest")
    # The pose moves the mesh (so the weights are what is being checked), and the rest cage undoes it.
    assert np.abs(positions(record, "expected") - rest).max() > 1e-2 * record["diagonal"]
    off = np.abs(without_add_on[name]["rest"] - rest).max() / record["diagonal"]
    assert off < TOLERANCE, f"{name}: {off:.2e} of the diagonal off the rest mesh with the cages at rest"


@pytest.fixture()
def opened(extension, request):
    record = FILES[request.param]
    bpy.ops.wm.open_mainfile(filepath=str(LEGACY / request.param))
    mesh = bpy.data.objects[record["mesh"]]
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    yield record, mesh
    bpy.ops.wm.read_homefile(use_empty=True)


@pytest.mark.parametrize("opened", cases(sorted(FILES)), indirect=True)
def test_a_saved_file_reads_shows_influence_and_unbinds_with_the_add_on(opened):
    record, mesh = opened
    assert_at(evaluated_positions(mesh), record, "with the add-on")
    shown = [t for t in draw_panel(mesh) if isinstance(t, str)]
    missing = [label for label in record["panel"] if label not in shown]
    assert not missing, f"the panel no longer shows {missing} (it shows {shown})"
    for b in record["bindings"]:
        assert mesh.modifiers.get(b["modifier"]) is not None
        if b["helper"]:
            assert b["helper"] in bpy.data.objects
        # Show Influence reads the stored weights (the vertex terms for Green coordinates): the release's
        # weights of that cage vertex, through float32 (1e-5 of the largest weight: a hundred roundings).
        assert bpy.ops.object.stokes_cage_show_influence(cage_vertex=b["influence_vertex"], cage=b["cage"]) == {"FINISHED"}
        got = np.empty(len(mesh.data.vertices), dtype=np.float32)
        mesh.data.attributes["Stokes Influence"].data.foreach_get("value", got)
        want = np.array(b["influence"])
        off = np.abs(got - want).max() / np.abs(want).max()
        assert off < 1e-5, f"{record['file']}, cage {b['cage']}: influence {off:.1e} off the stored weights"
        assert bpy.ops.object.stokes_cage_hide_influence() == {"FINISHED"}
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"}
    assert not [m.name for m in mesh.modifiers], "a modifier is left"
    assert not [k for k in mesh.keys() if k.startswith("stokes_cage")], "binding metadata is left"
    assert sorted(a.name for a in mesh.data.attributes) == record["attributes_before"]
    assert sorted(bpy.data.objects.keys()) == record["objects_before"], "a helper object is left"
    co = np.empty(len(mesh.data.vertices) * 3, dtype=np.float32)
    mesh.data.vertices.foreach_get("co", co)
    np.testing.assert_array_equal(co.reshape(-1, 3), positions(record, "rest"))
    np.testing.assert_array_equal(evaluated_positions(mesh).astype(np.float32), positions(record, "rest"))


@pytest.mark.parametrize("opened", cases([n for n in sorted(FILES) if n.endswith("/green_dense.blend")]), indirect=True)
def test_a_saved_green_tree_is_kept_as_saved_and_a_new_bind_uses_todays(opened):
    """The release built a Green dense tree per namespace (its prefix in the tree's name and attribute
    names); today's one tree reads the Namespace input. The saved binding keeps its saved tree and still
    evaluates as recorded while a new Green binding beside it (slot 1) gets today's tree."""
    record, mesh = opened
    (b,) = record["bindings"]
    old = mesh.modifiers[b["modifier"]].node_group
    old_name = old.name
    assert old_name.endswith(" " + b["prefix"]), old_name   # the release's per-namespace tree
    box = bpy.data.objects[b["cage"]]
    second = box.copy()
    second.data = box.data.copy()
    second.name = "Second"
    mesh.users_collection[0].objects.link(second)
    if second.data.shape_keys is not None:
        second.shape_key_clear()
    co = np.array(b["cage_rest"], dtype=np.float32).ravel()
    second.data.vertices.foreach_set("co", co)   # at rest: its binding adds no offset
    second.data.update()
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    second.select_set(True)
    bpy.context.view_layer.objects.active = second
    assert bpy.ops.object.stokes_cage_bind(method="GREEN", outside="FIXED", storage="DENSE") == {"FINISHED"}
    new = mesh.modifiers["StokesCage Second"].node_group
    assert mesh.modifiers[b["modifier"]].node_group == old and old.name == old_name
    assert new != old and not new.name.endswith(b["prefix"]), new.name
    # Within float32 of the recorded evaluation (the new binding's offset at rest is zero up to rounding).
    off = np.abs(evaluated_positions(mesh) - positions(record, "expected")).max() / record["diagonal"]
    assert off < TOLERANCE, f"{record['file']}: {off:.2e} of the diagonal off beside a new Green binding"
