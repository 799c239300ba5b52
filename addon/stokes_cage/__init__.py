"""Stokes Cage: bind meshes to a control cage with Stokes coordinates and deform them live.

Registration only; see operators.py, capture_ops.py (generate a cage, fit a captured sequence, edit it), nodes.py (the Geometry Nodes deformer), storage.py and ui.py.
"""
import bpy

from . import capture_ops, operators, ui


def register():
    for cls in operators.classes + capture_ops.classes + ui.classes:
        bpy.utils.register_class(cls)
    bpy.types.WindowManager.stokes_cage_progress = bpy.props.FloatProperty(default=0.0, min=0.0, max=1.0)
    bpy.types.VIEW3D_MT_object.append(ui.menu)


def unregister():
    bpy.types.VIEW3D_MT_object.remove(ui.menu)
    del bpy.types.WindowManager.stokes_cage_progress
    for cls in reversed(operators.classes + capture_ops.classes + ui.classes):
        bpy.utils.unregister_class(cls)
