"""The main job (scripts/render_demo.py, what scripts/demo.sh runs) end to end at a small size: it binds
with the add-on's defaults, frames every pose of Suzanne, the shipped armadillo (its stand-in on a clone)
and an elongated Z-up capsule from a three-quarter view of its broad side, filling half to nine tenths of
the frame (measured from the saved .blend's camera with bpy_extras, not from the job's own figures), draws
the posed cage unless told not to, labels the contact sheet and titles it (where Blender can draw text into
an image: 5.0, not 4.2), leaves no sandbox behind, and names and checks the methods the bind operator
offers. On 5.0 and 4.2 LTS alike (the run's Blender is this test's)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.paths import SCRIPTS

bpy = pytest.importorskip("bpy")
from helpers import picture  # noqa: E402

# In a fresh process without the add-on (factory preferences): for every frame, the box of the evaluated
# mesh's vertices in the camera's frame (0..1 from the bottom-left; z is the depth), and the wire's and the
# cage's world boxes when the wire is there.
MEASURE = """
import json, sys
import bpy
from bpy_extras.object_utils import world_to_camera_view
blend, mesh_name, cage_name = sys.argv[-3:]
bpy.ops.wm.open_mainfile(filepath=blend)
scene = bpy.context.scene
mesh, cage = bpy.data.objects[mesh_name], bpy.data.objects[cage_name]
wire = bpy.data.objects.get("Cage (wire)")
def world(ob):
    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    return [ev.matrix_world @ v.co for v in ev.data.vertices]
out = {"frames": [], "wire": wire is not None, "deformer_objects": sorted(
    v.name for m in mesh.modifiers if m.type == "NODES" for v in m.values() if isinstance(v, bpy.types.Object))}
for f in range(scene.frame_start, scene.frame_end + 1):
    scene.frame_set(f)
    p = [world_to_camera_view(scene, scene.camera, co) for co in world(mesh)]
    row = {"box": [min(q.x for q in p), max(q.x for q in p), min(q.y for q in p), max(q.y for q in p)],
           "depth": min(q.z for q in p)}
    if wire is not None:
        row["wire"] = [list(map(min, zip(*world(wire)))), list(map(max, zip(*world(wire))))]
        row["cage"] = [list(map(min, zip(*world(cage)))), list(map(max, zip(*world(cage))))]
    out["frames"].append(row)
cam = scene.camera.matrix_world
out["view"] = list(cam.to_3x3() @ __import__("mathutils").Vector((0, 0, -1)))
print("MEASURED " + json.dumps(out))
"""


def run_demo(*args, temp=None):
    """The main job in a process of its own; with ``temp``, that is its temporary folder (TMPDIR)."""
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    if temp is not None:
        env["TMPDIR"] = str(temp)
    return subprocess.run([sys.executable, str(SCRIPTS / "render_demo.py"), *args], capture_output=True,
                          text=True, env=env)


def measured(out: Path) -> dict:
    """What MEASURE finds in the job's saved demo.blend."""
    report = json.loads((out / "render_report.json").read_text())
    run = subprocess.run([sys.executable, "-c", MEASURE, str(out / "demo.blend"), report["mesh_object"],
                          report["cage_object"]], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    line = next(x for x in run.stdout.splitlines() if x.startswith("MEASURED "))
    return json.loads(line[len("MEASURED "):])


def assert_framed(out: Path, names) -> dict:
    """Every frame's projected mesh box inside the frame and at least half of it in its larger direction;
    the box over all frames at most nine tenths. Returns the measurement."""
    m = measured(out)
    assert len(m["frames"]) == len(names)
    union = np.array([[f["box"][0], f["box"][1], f["box"][2], f["box"][3]] for f in m["frames"]])
    for name, f in zip(names, m["frames"]):
        x0, x1, y0, y1 = f["box"]
        assert f["depth"] > 0, f"{name}: part of the model is behind the camera"
        assert 0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1, f"{name}: the model crosses the frame's edge: {f['box']}"
        assert max(x1 - x0, y1 - y0) >= 0.5, f"{name}: the model fills only {max(x1 - x0, y1 - y0):.2f} of the frame"
    fill = max(union[:, 1].max() - union[:, 0].min(), union[:, 3].max() - union[:, 2].min())
    assert fill <= 0.9, f"every pose together fills {fill:.2f} of the frame: the camera is too close"
    return m


def pixels(path: Path) -> np.ndarray:
    return picture(path)[:, :, :3]


def sandboxes(folder):
    return set(Path(folder).glob("stokes_cage_user_*"))


def test_the_main_job_frames_labels_and_draws_the_cage_with_the_default_method(tmp_path):
    # A temporary folder of the run's own: another Blender job on the machine (a second test run, a render)
    # may make and remove sandboxes in the shared one meanwhile.
    temp = tmp_path / "temp"
    temp.mkdir()
    run = run_demo("--size", "64", "48", "--samples", "2", "--out", str(tmp_path), temp=temp)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    report = json.loads((tmp_path / "render_report.json").read_text())
    assert report["binding"]["method"] == "PROJECTED_HARMONIC" and report["binding"]["resolution"] == 64
    names = [f["pose"] for f in report["frames"]]
    assert names == ["rest", "squash", "stretch", "bend", "bend_back", "twist", "twist_back"]
    m = assert_framed(tmp_path, names)
    # Suzanne is wider than deep: the camera faces her front (-y), turned less than halfway to a side.
    view = np.array(m["view"])
    assert view[1] > abs(view[0]) and view[2] < -0.2, f"the camera looks along {view}"
    # The wire follows the posed cage (its box, widened by the tube's radius), and the deformer reads the
    # cage, not the wire.
    # (It also reads the hidden object of its grid nodes' weights.)
    assert m["wire"], "the cage is not drawn"
    assert "Cage" in m["deformer_objects"] and "Cage (wire)" not in m["deformer_objects"], m["deformer_objects"]
    for name, f in zip(names, m["frames"]):
        cage, wire = np.array(f["cage"]), np.array(f["wire"])
        assert np.abs(wire - cage).max() < 0.03 * np.linalg.norm(cage[1] - cage[0]), f"{name}: the wire is not the posed cage"
    # The sheet: 4 tiles a row under a title band, each frame as rendered with its label strip under it; the
    # empty eighth cell is the backdrop. The layout the job reports must add up to the sheet's size.
    sheet, first = pixels(tmp_path / "contact_sheet.png"), pixels(tmp_path / "frame_001.png")
    h, w = first.shape[:2]
    layout = report["contact_sheet"]
    lab, head = layout["label"], layout["title"]
    assert layout["tile"] == [w, h] and (layout["cols"], layout["rows"]) == (4, 2)
    assert sheet.shape[:2] == (2 * (h + lab) + head, 4 * w)
    empty = sheet[:h + lab, 3 * w:]                  # rows run bottom-up: the bottom row's last cell
    assert np.abs(empty - first[-1, 0]).max() < 2 / 255, "the empty cell is not the backdrop"
    top = sheet.shape[0] - head                      # the first cell's top row, under the title band
    assert np.abs(sheet[top - h:top, :w] - first).max() < 2 / 255, "the first tile is not the first frame as rendered"
    import blf
    if hasattr(blf, "bind_imbuf"):                   # 5.0 draws text into an image (the job's Blender); 4.2 cannot
        strip = sheet[top - h - lab:top - h, :w]
        assert lab >= 8 and strip.max() - strip.min() > 0.5, "the first tile has no label"
        band = sheet[-head:]
        assert head >= 14 and band.max() - band.min() > 0.5, "the title line is empty"
    else:
        assert lab == head == 0, "a sheet without text has no room left for it"
    assert (tmp_path / "demo.blend").stat().st_size > 0
    assert not sandboxes(temp), "the run left its Blender user folder behind"


def test_an_elongated_z_up_model_is_seen_from_its_flank_every_pose_in_frame(tmp_path):
    from standin import write_elongated
    model = write_elongated(tmp_path / "capsule")
    out = tmp_path / "out"
    run = run_demo("--data", str(model), "--up-axis", "Z", "--no-cage", "--size", "64", "48", "--samples", "1",
                   "--out", str(out))
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    report = json.loads((out / "render_report.json").read_text())
    names = [f["pose"] for f in report["frames"]]
    assert names == ["rest"] + [f"cage_deformed_{k:02d}" for k in range(1, 5)]
    m = assert_framed(out, names)
    # Long along y, so the camera looks across y (at its flank), and its length runs across the frame.
    view = np.array(m["view"])
    assert abs(view[0]) > abs(view[1]), f"the camera looks along the model's length: {view}"
    # In pixels of the 64 x 48 frame: from the flank, three-quarter and above, about 1.8 times as wide as
    # high; looked at along its length it would be about half as wide as high.
    x0, x1, y0, y1 = m["frames"][0]["box"]
    wide = (x1 - x0) * 64 / ((y1 - y0) * 48)
    assert wide > 1.4, f"the rest pose is not seen lengthwise across the frame: {wide:.2f} times as wide as high"
    assert not m["wire"] and not report["cage_shown"], "--no-cage still drew the cage"


def test_the_armadillo_every_pose_in_frame(tmp_path, data):
    run = run_demo("--data", str(data / "armadillo"), "--size", "64", "48", "--samples", "1",
                   "--out", str(tmp_path))
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    report = json.loads((tmp_path / "render_report.json").read_text())
    assert len(report["frames"]) == 11
    assert_framed(tmp_path, [f["pose"] for f in report["frames"]])


def test_the_help_names_every_method_the_bind_operator_offers(extension):
    methods = bpy.ops.object.stokes_cage_bind.get_rna_type().properties["method"].enum_items.keys()
    assert "GREEN" in methods
    run = subprocess.run([sys.executable, str(SCRIPTS / "render_demo.py"), "--help"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    text = " ".join(run.stdout.split())
    missing = [m for m in methods if m not in text]
    assert not missing, f"--help leaves out {missing}"


def test_the_main_job_refuses_a_method_the_operator_does_not_offer(tmp_path):
    run = run_demo("--method", "bbw", "--out", str(tmp_path))
    assert run.returncode != 0
    assert "--method BBW is not one the bind operator offers: use one of PROJECTED_HARMONIC, STOKES" in run.stderr
