"""Headless Blender (the bpy module) in a sandboxed user folder, with the built extension installed."""
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SANDBOX = tempfile.mkdtemp(prefix="stokes_cage_bpy_")
os.environ["BLENDER_USER_RESOURCES"] = SANDBOX  # must precede the first import of bpy

try:
    import bpy  # noqa: F401
    HAVE_BPY = True
except ImportError:
    HAVE_BPY = False


def pytest_collection_modifyitems(config, items):
    if HAVE_BPY:
        return
    if os.environ.get("STOKES_REQUIRE_BPY") == "1":
        raise pytest.UsageError("bpy is required (STOKES_REQUIRE_BPY=1) but cannot be imported")
    skip = pytest.mark.skip(reason="bpy (pip install bpy==5.0.1) is not installed: Blender tests skipped")
    for item in items:
        if "blender" in str(item.fspath):
            item.add_marker(skip)


@pytest.fixture(scope="session")
def extension():
    """Builds dist/stokes_cage-*.zip with Blender's CLI, installs and enables it; returns the module name."""
    import addon_utils
    import bpy
    subprocess.run([sys.executable, str(ROOT / "scripts" / "build_extension.py"), "--blender-python", sys.executable],
                   check=True, capture_output=True)
    zips = sorted((ROOT / "dist").glob("stokes_cage-*.zip"))
    result = bpy.ops.extensions.package_install_files(filepath=str(zips[-1]), repo="user_default",
                                                      enable_on_install=True)
    assert result == {"FINISHED"}
    name = "bl_ext.user_default.stokes_cage"
    assert addon_utils.check(name) == (True, True), "the extension is installed but not enabled"
    assert hasattr(bpy.types, "OBJECT_OT_stokes_cage_bind")
    return name


_exit_status = {}


def pytest_sessionfinish(session, exitstatus):
    _exit_status["status"] = int(exitstatus)


def pytest_unconfigure(config):
    """bpy 4.2 crashes at process exit once its glTF exporter has run: a static SpaceType destructor frees a
    Python class after the interpreter is gone (PyGILState_Ensure on a null interpreter; 5.0 is fine). The
    results are all reported by now, so leave without the C++ static destructors, keeping pytest's status."""
    if HAVE_BPY and "status" in _exit_status:
        import bpy
        if bpy.app.version < (4, 3, 0):
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(_exit_status["status"])
