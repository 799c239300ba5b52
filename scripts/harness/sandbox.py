"""A throwaway Blender user folder for a script that runs bpy, and the extension built and installed there.

    from harness.blender import bpy      # bpy, with this module imported first
    from harness import sandbox
    sandbox.install_extension()

(A script that imports bpy itself must import this module before it: Blender reads the folder as it starts.)

The folder (BLENDER_USER_RESOURCES, so the user's own Blender settings and extensions are never touched) and
the extension zip built for it are removed when the process exits; dist/ is left alone. A folder the caller
set in BLENDER_USER_RESOURCES is the caller's: used as it is and kept. STOKES_EXTENSION_ZIP names a zip to
install instead of building one (scripts/test_windows.sh: the release's windows-x64 zip, in Blender for
Windows under Wine).
"""
import atexit
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from harness.paths import SCRIPTS

_made = []


def _folder() -> Path:
    if os.environ.get("BLENDER_USER_RESOURCES"):
        return Path(os.environ["BLENDER_USER_RESOURCES"])
    made = tempfile.mkdtemp(prefix="stokes_cage_user_")
    os.environ["BLENDER_USER_RESOURCES"] = made
    _made.append(made)
    # Registered before bpy is imported, so it runs after bpy's own exit handler (atexit runs last-in first).
    atexit.register(cleanup)
    return Path(made)


def cleanup() -> None:
    """Removes the folder if this module made it (at exit by itself; call it before an os._exit)."""
    while _made:
        shutil.rmtree(_made.pop(), ignore_errors=True)


FOLDER = _folder()


def build_extension(out: Path) -> Path:
    """Builds the extension zip into `out` with this interpreter's bpy (scripts/build_extension.py)."""
    run = subprocess.run([sys.executable, str(SCRIPTS / "build_extension.py"), "--blender-python",
                          sys.executable, "--out", str(out)], capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(f"building the extension failed:\n{run.stdout}{run.stderr}")
    return sorted(Path(out).glob("stokes_cage-*.zip"))[-1]


def install_extension() -> str:
    """Builds the extension into the sandbox, installs and enables it; returns its module name."""
    import addon_utils
    import bpy
    given = os.environ.get("STOKES_EXTENSION_ZIP")
    zip_path = Path(given) if given else build_extension(Path(tempfile.mkdtemp(prefix="build_", dir=FOLDER)))
    bpy.ops.extensions.package_install_files(filepath=str(zip_path), repo="user_default", enable_on_install=True)
    name = "bl_ext.user_default.stokes_cage"
    if addon_utils.check(name) != (True, True):
        raise SystemExit("the Stokes Cage extension did not enable")
    return name


def scene_with_extension():
    """How every demo starts: the extension installed and enabled (install_extension), then an empty scene,
    which it returns."""
    import bpy
    install_extension()
    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene
