"""Small helpers shared by the Blender tests; the scene I/O is the scripts' own (scripts/scene_data.py)."""
import sys
from pathlib import Path

import bpy

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
from scene_data import evaluated_positions, mesh_object, set_positions as set_cage  # noqa: E402,F401


def select_for_bind(mesh, cage):
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    cage.select_set(True)
    bpy.context.view_layer.objects.active = cage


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

    panel = type("Panel", (), {"layout": Layout(), "draw_capture": staticmethod(ui.VIEW3D_PT_stokes_cage.draw_capture)})()
    ui.VIEW3D_PT_stokes_cage.draw(panel, Context(obj))
    return [c[2].get("text") or (c[1][0] if c[1] else None) for c in panel.layout.calls]
