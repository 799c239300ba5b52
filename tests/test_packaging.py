"""The extension zip installs on every Linux Blender runs on: its bundled wheel is built for glibc 2.17
(manylinux2014), auditwheel finds nothing in it beyond that policy, and the manifest lists the wheel and
the platforms it covers."""
import importlib.util
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from build_extension import choose, glibc, platforms
from harness.paths import ROOT


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    if importlib.util.find_spec("bpy") is None:
        pytest.skip("bpy is not installed: Blender's extension CLI builds the zip (bash scripts/test.sh installs it)")
    # Into a temporary folder: dist/ holds the zip the user built with the README's command.
    out = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, str(ROOT / "scripts" / "build_extension.py"), "--blender-python", sys.executable,
                    "--out", str(out)], check=True, capture_output=True)
    zip_path = out / "stokes_cage-0.1.0.zip"
    assert zip_path.exists()
    return zip_path, tmp_path_factory.mktemp("unpacked")


def test_the_bundled_wheel_is_manylinux2014(package):
    path, out = package
    with zipfile.ZipFile(path) as z:
        manifest = tomllib.loads(z.read("blender_manifest.toml").decode())
        wheels = [n for n in z.namelist() if n.endswith(".whl")]
        assert len(wheels) == 1, wheels
        (out / "w").mkdir()
        z.extract(wheels[0], out / "w")
    name = Path(wheels[0]).name
    assert re.search(r"-cp311-abi3-manylinux2014_x86_64(\.manylinux_2_17_x86_64)?\.whl$", name), name
    assert glibc(name) == (2, 17) and glibc(name) <= (2, 28)         # RHEL/Rocky 8 ship glibc 2.28
    assert manifest["platforms"] == ["linux-x64"] and manifest["wheels"] == [f"./wheels/{name}"]
    # auditwheel reads the symbols the library needs: nothing beyond the manylinux2014 policy.
    shown = subprocess.run([sys.executable, "-m", "auditwheel", "show", str(out / "w" / wheels[0])],
                           capture_output=True, text=True)
    if shown.returncode != 0 and "No module named auditwheel" in shown.stderr:
        pytest.fail("auditwheel is missing: bash scripts/setup.sh installs it into .venv")
    text = " ".join(shown.stdout.split())
    assert 'is consistent with the following platform tag: "manylinux_2_17_x86_64"' in text, shown.stdout
    needed = set(re.findall(r"GLIBC_(\d+)\.(\d+)", shown.stdout))
    assert needed and max((int(a), int(b)) for a, b in needed) <= (2, 17)


def test_platform_tags_map_to_blender_platforms():
    assert platforms("stokes_cage-0.1.0-cp311-abi3-manylinux2014_x86_64.manylinux_2_17_x86_64.whl") == ["linux-x64"]
    assert platforms("stokes_cage-0.1.0-cp311-abi3-manylinux_2_28_aarch64.whl") == ["linux-arm64"]
    assert platforms("stokes_cage-0.1.0-cp311-abi3-win_amd64.whl") == ["windows-x64"]
    assert platforms("stokes_cage-0.1.0-cp311-abi3-macosx_10_12_x86_64.macosx_11_0_arm64.macosx_10_12_universal2.whl") == \
        ["macos-arm64", "macos-x64"]
    # Two Linux builds of one platform: the one for the older glibc goes in.
    old, new = "s-0.1-cp311-abi3-manylinux2014_x86_64.whl", "s-0.1-cp311-abi3-manylinux_2_34_x86_64.whl"
    assert choose([new, old, "s-0.1-cp311-abi3-win_amd64.whl"]) == [old, "s-0.1-cp311-abi3-win_amd64.whl"]
