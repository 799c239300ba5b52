"""The release's zips (scripts/release.sh writes them into $STOKES_DIST, dist/): one for all five platforms
and one per platform, each accepted by Blender's own extension CLI, each carrying exactly the wheels its
manifest names, byte for byte the ones built."""
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from build_extension import find_cli, platforms

ROOT = Path(__file__).resolve().parents[2]
DIST = Path(os.environ.get("STOKES_DIST", ROOT / "dist"))
WHEELS = Path(os.environ.get("STOKES_PLATFORM_WHEELS", ROOT / "target" / "platform-wheels"))
ALL = ["linux-x64", "macos-arm64", "macos-x64", "windows-arm64", "windows-x64"]


def zips() -> dict:
    """Blender platform (or "all") -> the zip for it."""
    found = {}
    for z in sorted(DIST.glob("stokes_cage-*.zip")):
        suffix = z.stem.rsplit("-", 1)[-1]
        found[suffix.replace("_", "-") if suffix.replace("_", "-") in ALL else "all"] = z
    return found


def manifest(z: Path) -> dict:
    """The manifest as Blender reads it: a split zip's own platforms and wheels are in [build.generated],
    which Blender's CLI writes and which stands over the top-level lists."""
    with zipfile.ZipFile(z) as f:
        m = tomllib.loads(f.read("blender_manifest.toml").decode())
    return m | m.get("build", {}).get("generated", {})


def test_one_zip_for_all_platforms_and_one_for_each():
    assert sorted(zips()) == sorted(ALL + ["all"]), sorted(p.name for p in DIST.glob("*.zip"))


@pytest.mark.parametrize("which", ALL + ["all"])
def test_each_zip_carries_exactly_its_platforms_wheels(which):
    z = zips()[which]
    m = manifest(z)
    want = ALL if which == "all" else [which]
    assert sorted(m["platforms"]) == want
    with zipfile.ZipFile(z) as f:
        inside = {Path(n).name: f.read(n) for n in f.namelist() if n.endswith(".whl")}
    assert sorted(f"./wheels/{n}" for n in inside) == sorted(m["wheels"])
    assert sorted(p for n in inside for p in platforms(n)) == want
    for name, data in inside.items():
        assert data == (WHEELS / name).read_bytes(), f"{name} in {z.name} is not the wheel that was built"


@pytest.mark.parametrize("which", ALL + ["all"])
def test_blenders_cli_accepts_each_zip(which):
    cli = find_cli(sys.executable)
    run = subprocess.run([sys.executable, cli, "validate", str(zips()[which])], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
