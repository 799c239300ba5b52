"""The main job (scripts/render_demo.py, what scripts/demo.sh runs) end to end at a small size: it binds
with the add-on's defaults, keeps every pose in frame, writes what the README says, leaves no sandbox
behind, and refuses a method the bind operator does not offer with a sentence. On 5.0 and 4.2 LTS alike (the
run's Blender is this test's)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.paths import SCRIPTS

bpy = pytest.importorskip("bpy")


def run_demo(*args, temp=None):
    """The main job in a process of its own; with ``temp``, that is its temporary folder (TMPDIR)."""
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    if temp is not None:
        env["TMPDIR"] = str(temp)
    return subprocess.run([sys.executable, str(SCRIPTS / "render_demo.py"), *args], capture_output=True,
                          text=True, env=env)


def sandboxes(folder):
    return set(Path(folder).glob("stokes_cage_user_*"))


def test_the_main_job_renders_every_pose_in_frame_with_the_default_method(tmp_path):
    # A temporary folder of the run's own: another Blender job on the machine (a second test run, a render)
    # may make and remove sandboxes in the shared one meanwhile.
    temp = tmp_path / "temp"
    temp.mkdir()
    run = run_demo("--size", "64", "48", "--out", str(tmp_path), temp=temp)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    report = json.loads((tmp_path / "render_report.json").read_text())
    assert report["binding"]["method"] == "PROJECTED_HARMONIC" and report["binding"]["resolution"] == 64
    names = [f["pose"] for f in report["frames"]]
    assert names == ["rest", "squash", "stretch", "bend", "bend_back", "twist", "twist_back"]
    for f in report["frames"]:
        im = bpy.data.images.load(str(tmp_path / f["file"]))
        w, h = im.size
        px = np.array(im.pixels[:], dtype=np.float32).reshape(h, w, 4)[:, :, :3]
        bpy.data.images.remove(im)
        # Rows run bottom-up; the top row is the world's colour alone when the model is in frame.
        background = px[-1, 0]
        assert np.abs(px[-1] - background).max() < 0.02, f"{f['pose']}: the model reaches the top edge"
    assert (tmp_path / "contact_sheet.png").stat().st_size > 0 and (tmp_path / "demo.blend").stat().st_size > 0
    assert not sandboxes(temp), "the run left its Blender user folder behind"


def test_the_main_job_refuses_a_method_the_operator_does_not_offer(tmp_path):
    run = run_demo("--method", "bbw", "--out", str(tmp_path))
    assert run.returncode != 0
    assert "--method BBW is not one the bind operator offers: use one of PROJECTED_HARMONIC, STOKES" in run.stderr
