"""Headless Blender (the bpy module) in a sandboxed user folder, with the built extension installed."""
import os
import sys

import pytest

from harness import sandbox  # the sandboxed user folder, removed at exit: before the first bpy import

try:
    import bpy
except ImportError:
    bpy = None
HAVE_BPY = bpy is not None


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
    """Builds the extension zip with Blender's CLI into the sandbox (dist/ is the user's), installs and enables
    it; returns the module name."""
    name = sandbox.install_extension()
    assert hasattr(bpy.types, "OBJECT_OT_stokes_cage_bind")
    return name


@pytest.fixture()
def armadillo(extension, data):
    """A clean scene with the armadillo and its cage, both under the same object transform (so a bind must
    work in the mesh's local space): (mesh, cage, mesh vertices, cage vertices, cage faces)."""
    import stokes_cage as sc
    from helpers import clean_scene, mesh_object
    clean_scene()
    mv, mf = sc.load_obj(data / "armadillo" / "mesh.obj")
    cv, cf = sc.load_obj(data / "armadillo" / "cage.obj")
    mesh = mesh_object("Armadillo", mv, mf)
    cage = mesh_object("Cage", cv, cf)
    for ob in (mesh, cage):
        ob.location = (3.0, -1.0, 0.5)
        ob.rotation_euler = (0.2, 0.0, 0.4)
        ob.scale = (0.01, 0.01, 0.01)
    bpy.context.view_layer.update()
    return mesh, cage, mv, cv, cf


_exit_status = {}


def pytest_sessionfinish(session, exitstatus):
    _exit_status["status"] = int(exitstatus)


def pytest_unconfigure(config):
    """bpy 4.2 crashes at process exit once its glTF exporter has run: a static SpaceType destructor frees a
    Python class after the interpreter is gone (PyGILState_Ensure on a null interpreter; 5.0 is fine). The
    results are all reported by now, so leave without the C++ static destructors, keeping pytest's status."""
    if HAVE_BPY and "status" in _exit_status:
        if bpy.app.version < (4, 3, 0):
            sandbox.cleanup()  # os._exit skips the exit handler that would remove it
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(_exit_status["status"])
