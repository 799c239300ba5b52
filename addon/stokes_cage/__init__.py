"""Stokes Cage: bind meshes to a control cage with Stokes coordinates and deform them live.

Registration only; see operators.py (bind, unbind, bake), rig.py (the armature bake), capture_ops.py
(generate a cage, fit a captured sequence, edit it), influence.py and influence_ops.py (show a cage vertex's
influence), nodes.py (the Geometry Nodes deformer), storage.py and ui.py.
"""
import bpy

from . import capture_ops, influence, influence_ops, operators, ui

CLASSES = operators.classes + capture_ops.classes + influence_ops.classes + ui.classes


@bpy.app.handlers.persistent
def _forget_displays(*_):
    influence.clear_all()


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.app.handlers.load_pre.append(_forget_displays)
    bpy.types.WindowManager.stokes_cage_progress = bpy.props.FloatProperty(default=0.0, min=0.0, max=1.0)
    bpy.types.VIEW3D_MT_object.append(ui.menu)


def unregister():
    bpy.types.VIEW3D_MT_object.remove(ui.menu)
    del bpy.types.WindowManager.stokes_cage_progress
    if _forget_displays in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_forget_displays)
    influence.clear_all()
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
