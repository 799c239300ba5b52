"""Stokes Cage: bind meshes to a control cage with Stokes coordinates and deform them live.

Registration only. The layout (docs/development.md has the whole map):
- ``operators/``: the operators, by job (bind, bake, capture, influence), operators only;
- ``worker.py``: the one way long work runs (thread, progress, Esc and Cancel, all-or-nothing apply);
- ``scene_io.py``: reading scene data (positions, frames, sequences) and small writes (modifier order,
  the selection of a problem); ``names.py``: every name written into a .blend;
- ``binding.py`` (write and remove a binding), ``storage.py`` (a mesh's bindings and their metadata),
  ``storages/`` (the storage registry: one class per way the weights live in the .blend), ``attributes.py``
  (point attributes as arrays), ``nodes/`` (the Geometry Nodes deformers, from shared blocks), ``bake.py``
  and ``rig.py`` (bakes), ``capture.py`` (performance capture and its edit tree), ``influence.py`` (the
  influence display), ``shapekeys.py``, ``ui.py`` (panel and menu);
- ``utils/``: helpers without bpy, tested without Blender.
"""
import bpy

from . import influence, operators, ui

CLASSES = operators.classes + ui.classes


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
