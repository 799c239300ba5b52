"""Small helpers shared by the Blender tests; the scene I/O is the scripts' own (scripts/harness/scene_data.py)."""
import bpy
import numpy as np

from harness.render import picture
from harness.scene_data import evaluated_positions, mesh_object, select_for_bind, set_positions as set_cage

__all__ = ["picture", "blob_scene", "box_cage", "clean_scene", "draw_panel", "evaluated_positions", "key_cage_poses", "mesh_object",
           "procedural_poses", "reopened_and_appended", "select_for_bind", "set_cage", "undo_context", "bind_recording",
           "assert_reopens_and_appends_as_here", "key_cage_scale", "assert_bake_plays_back_live", "mesh_record",
           "assert_unbinds_to", "assert_follows_every_pose"]


def clean_scene():
    """A clean scene without touching preferences (factory settings would disable the extension)."""
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.armatures, bpy.data.node_groups, bpy.data.actions,
                 bpy.data.shape_keys):
        for item in list(coll):
            try:
                coll.remove(item)
            except (AttributeError, RuntimeError):
                pass
    bpy.context.scene.frame_set(1)


def undo_context():
    """Undo needs a window in the context; headless Blender has one window manager window."""
    return bpy.context.temp_override(window=bpy.context.window_manager.windows[0])


def draw_panel(obj) -> list:
    """Runs the sidebar panel's draw code for obj with a stand-in layout (headless Blender has no UI to draw
    into) and returns what it drew: label texts and operator ids."""
    from bl_ext.user_default.stokes_cage import ui

    class Layout:
        def __init__(self):
            self.calls = []

        def __getattr__(self, name):
            def record(*args, **kwargs):
                self.calls.append((name, args, kwargs))
                return self
            return record

    class Context:
        def __init__(self, obj):
            self.active_object, self.window_manager = obj, bpy.context.window_manager

    helpers = {k: v for k, v in vars(ui.VIEW3D_PT_stokes_cage).items() if isinstance(v, staticmethod)}
    panel = type("Panel", (), {"layout": Layout(), **helpers})()
    ui.VIEW3D_PT_stokes_cage.draw(panel, Context(obj))
    return [c[2].get("text") or (c[1][0] if c[1] else None) for c in panel.layout.calls]


def key_cage_poses(cage, poses, start=1):
    """Each pose (in the cage's data space) as a shape key shown on its own frame."""
    from bl_ext.user_default.stokes_cage import shapekeys
    shapekeys.write_frame_keys(cage, "Pose", np.asarray(poses), start)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = start, start + len(poses) - 1


def blob_scene():
    """No shared data needed: a squashed UV sphere with an object transform in a box cage of its own,
    keyed through rest, a bend, a squash and a twist of the cage (frames 1 to 4). Returns (mesh, cage)."""
    clean_scene()
    bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12, radius=1.0)
    mesh = bpy.context.active_object
    mesh.name = "Blob"
    co = np.array([v.co for v in mesh.data.vertices]) * [1.0, 0.7, 1.3]
    mesh.data.vertices.foreach_set("co", co.astype(np.float32).ravel())
    mesh.location, mesh.rotation_euler, mesh.scale = (1.0, -2.0, 0.5), (0.3, 0.0, 0.6), (2.0, 2.0, 2.0)
    g = np.linspace(-1.0, 1.0, 3)
    cv = np.array([(x, y, z) for z in g for y in g for x in g]) * [1.3, 1.0, 1.6]
    cv = cv[np.abs(cv).max(1) > 0]  # the 26 surface nodes of a 3x3x3 lattice, faces below
    bpy.context.view_layer.update()  # the mesh's matrix_world, which the cage copies
    cage = box_cage(cv, mesh)
    key_cage_poses(cage, procedural_poses(cv))
    bpy.context.view_layer.update()
    return mesh, cage


def box_cage(cv, mesh, name="Box"):
    """The 3x3x3 lattice's surface (cv: its 26 nodes, scaled per axis) as 24 outward quads, with the
    mesh's object transform, so its data is in the mesh's local space."""
    scale = np.abs(cv).max(0)
    idx = {tuple(np.round(p / scale).astype(int)): i for i, p in enumerate(cv)}
    faces = []
    for axis in range(3):
        for side in (-1, 1):
            u, v = [a for a in range(3) if a != axis]
            for a in (-1, 0):
                for b in (-1, 0):
                    quad = []
                    for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = [0, 0, 0]
                        p[axis], p[u], p[v] = side, a + du, b + dv
                        quad.append(idx[tuple(p)])
                    n = np.cross(cv[quad[1]] - cv[quad[0]], cv[quad[2]] - cv[quad[0]])
                    faces.append(quad if n[axis] * side > 0 else quad[::-1])
    cage = mesh_object(name, cv, faces)
    cage.matrix_world = mesh.matrix_world.copy()
    return cage


def procedural_poses(cv):
    """Rest, then a bend, a squash and a twist of the cage (mesh-local coordinates)."""
    z = cv[:, 2] / np.abs(cv[:, 2]).max()
    bend = cv + np.outer(0.4 * z ** 2, [1.0, 0.0, 0.0])
    squash = cv * [1.2, 1.2, 0.75]
    a = 0.6 * z
    twist = np.column_stack([cv[:, 0] * np.cos(a) - cv[:, 1] * np.sin(a), cv[:, 0] * np.sin(a) + cv[:, 1] * np.cos(a), cv[:, 2]])
    return [cv, bend, squash, twist]


def reopened_and_appended(path, name: str, helper_prefix: str, tmp_path) -> dict:
    """In a fresh Blender without the add-on: the evaluated positions of object ``name`` in the .blend at
    ``path`` as reopened, and appended alone into an empty file (which must bring an object whose name
    starts with ``helper_prefix`` along): {"reopened": (N, 3), "appended": (N, 3)}."""
    import os
    import subprocess
    import sys
    import textwrap
    out = tmp_path / "positions.npz"
    script = textwrap.dedent(f"""
        import bpy, numpy as np, addon_utils
        def positions(ob):
            me = ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
            a = np.empty(len(me.vertices) * 3, dtype=np.float32)
            me.attributes["position"].data.foreach_get("vector", a)
            return a.reshape(-1, 3)
        bpy.ops.wm.open_mainfile(filepath={str(path)!r})
        assert not any(m.__name__.endswith("stokes_cage") for m in addon_utils.modules() if addon_utils.check(m.__name__)[1])
        reopened = positions(bpy.data.objects[{name!r}])
        bpy.ops.wm.read_homefile(use_empty=True)
        with bpy.data.libraries.load({str(path)!r}, link=False) as (src, dst):
            dst.objects = [{name!r}]
        bpy.context.scene.collection.objects.link(dst.objects[0])
        assert any(o.name.startswith({helper_prefix!r}) for o in bpy.data.objects)
        np.savez({str(out)!r}, reopened=reopened, appended=positions(dst.objects[0]))
    """)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "fresh_user"))
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-3000:]
    return dict(np.load(out))


def assert_reopens_and_appends_as_here(mesh, helper_prefix: str, tmp_path) -> None:
    """The file saved now, reopened without the add-on and appended alone into an empty one
    (reopened_and_appended, bringing its helper object, named from ``helper_prefix``, along): ``mesh``
    evaluates there to the bit as it does here."""
    here = evaluated_positions(mesh)
    path = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    got = reopened_and_appended(path, mesh.name, helper_prefix, tmp_path)
    np.testing.assert_array_equal(got["reopened"], here)
    np.testing.assert_array_equal(got["appended"], here)


def assert_follows_every_pose(mesh, cage, reference, rest_points, rest_cage, folder, what: str) -> list:
    """The mesh in place with the cage at rest, then on each of ``folder``'s cage_deformed_*.obj poses set
    on the cage where the core deforms it (sc.deform of the Binding ``reference`` from ``rest_points`` and
    ``rest_cage``), to 1e-5 of its diagonal (float32 in Blender's sums). Returns [(pose file, pose, expected)]
    for checks of the caller's own; ``what`` names the deformer in a failure."""
    import stokes_cage as sc
    diag = np.linalg.norm(rest_points.max(0) - rest_points.min(0))
    assert np.abs(evaluated_positions(mesh) - rest_points).max() < 1e-5 * diag, f"{what}: not in place at rest"
    out = []
    for p in sorted(folder.glob("cage_deformed_*.obj")):
        pose = sc.load_obj(p)[0]
        set_cage(cage, pose)
        expected = sc.deform(reference, pose, rest_points=rest_points, rest_cage=rest_cage)
        err = np.abs(evaluated_positions(mesh) - expected).max() / diag
        assert err < 1e-5, f"{p.name}: {what} off the core's by {err:.2e} of the diagonal"
        out.append((p, pose, expected))
    assert out, f"no cage_deformed_*.obj in {folder}"
    return out


def key_cage_scale(cage, keys: dict) -> None:
    """The cage's object scale keyed: {frame: (x, y, z)}."""
    for frame, scale in keys.items():
        cage.scale = scale
        cage.keyframe_insert("scale", frame=frame)


def assert_bake_plays_back_live(mesh, frame_start: int, frame_end: int) -> list:
    """The mesh's live positions on each frame (the cage's animation must move it), then a shape-key bake of
    those frames, whose playback must be them within 1e-6 of the mesh's diagonal; returns the live ones."""
    scene = bpy.context.scene
    live = []
    for f in range(frame_start, frame_end + 1):
        scene.frame_set(f)
        live.append(evaluated_positions(mesh))
    assert np.abs(live[-1] - live[0]).max() > 1.0, "the cage's animation hardly moves the mesh"
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_bake(frame_start=frame_start, frame_end=frame_end,
                                           target="SHAPE_KEYS") == {"FINISHED"}
    co = np.empty(len(mesh.data.vertices) * 3, dtype=np.float32)
    mesh.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    diag = np.linalg.norm(co.max(0) - co.min(0))
    for f in range(frame_start, frame_end + 1):
        scene.frame_set(f)
        err = np.abs(evaluated_positions(mesh) - live[f - frame_start]).max() / diag
        assert err < 1e-6, f"frame {f}: baked playback off the live result by {err:.2e}"
    return live


def mesh_record(mesh) -> tuple:
    """What an unbind must restore: the mesh's vertex bytes, its attribute names, the objects in the file."""
    co = np.empty(len(mesh.data.vertices) * 3, dtype=np.float32)
    mesh.data.vertices.foreach_get("co", co)
    return co.tobytes(), sorted(a.name for a in mesh.data.attributes), set(bpy.data.objects.keys())


def assert_unbinds_to(mesh, before) -> None:
    """Unbind on ``mesh`` alone leaves it as ``before`` (mesh_record) and without a modifier."""
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"}
    assert mesh_record(mesh) == before
    assert not mesh.modifiers


def bind_recording(armadillo, **bind_options):
    """Binds the armadillo fixture's mesh to its cage with these Bind options, after recording what an
    unbind must restore (mesh_record): (mesh, cage, mesh vertices, cage vertices, cage faces, that record)."""
    mesh, cage, mv, cv, cf = armadillo
    before = mesh_record(mesh)
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(**bind_options) == {"FINISHED"}
    return mesh, cage, mv, cv, cf, before
