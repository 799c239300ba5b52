"""Edit Rest Cage: while it is on for a cage with a field, editing the cage's own mesh changes the rest
cage. The field's modifier holds (D = 0: every bound object stays at its rest shape), and each edit
re-solves the field from the cage as it now is, debounced (``DEBOUNCE_S`` after the last change), through
``update``, the one function the interactive path (a depsgraph handler and a timer) and scripts call.
Points whose cell centre now lies outside the cage are painted in ``OUTSIDE_ATTRIBUTE`` (a color attribute
the viewport shows in Attribute color mode) and counted for the panel. Off again, the cage deforms the
objects from its new rest shape.
"""
import time

import bpy
import numpy as np

from . import core, scene_io
from .names import FIELD_META, FIELD_MODIFIER, OUTSIDE_ATTRIBUTE
from .nodes import field as field_tree, input_identifier
from .storages import field as field_storage
from .utils import field as fieldmath

DEBOUNCE_S = 0.3
_last_change = {}   # cage name -> time of its last edit not yet solved
OUTSIDE_COLOR, INSIDE_COLOR = (1.0, 0.05, 0.02, 1.0), (0.8, 0.8, 0.8, 1.0)


def is_editing(cage) -> bool:
    holder = field_storage.field_of(cage)
    return holder is not None and bool(holder[FIELD_META].get("editing_rest"))


def _hold(holder, on: bool) -> None:
    mod = holder.modifiers[FIELD_MODIFIER]
    mod[input_identifier(mod.node_group, field_tree.HOLD)] = on
    meta = holder[FIELD_META]
    meta["editing_rest"] = on
    holder.update_tag()


def start(cage) -> None:
    """Edit Rest Cage on: the field holds, and edits of the cage's mesh re-solve it."""
    holder = field_storage.field_of(cage)
    if holder is None:
        raise ValueError(f"'{cage.name}' has no field: bind objects to it with Field storage first")
    _hold(holder, True)
    _install()


def stop(context, cage) -> None:
    """Edit Rest Cage off: a last re-solve if an edit is pending, the hold released, the marks removed."""
    holder = field_storage.field_of(cage)
    if holder is None:
        return
    if cage.name in _last_change:
        update(context, cage)
    _hold(holder, False)
    for obj in field_storage.users(holder):
        scene_io.remove_point_attribute(obj, OUTSIDE_ATTRIBUTE)
    if not any(is_editing(o) for o in bpy.data.objects if o.type == "MESH"):
        _uninstall()


def update(context, cage) -> dict:
    """Re-solves the cage's field with the cage as it is now as its rest (same options, the same objects'
    cells), marks and counts the points whose cell centre lies outside the cage; returns
    {"seconds", "outside": {object name: count}}."""
    _last_change.pop(cage.name, None)
    holder = field_storage.field_of(cage)
    objects = field_storage.users(holder)
    job = field_storage.FieldJob.again(context, cage, objects)
    t = time.perf_counter()
    job.compute()
    counts = {}
    if job.result is not None:
        holder = field_storage.write_field(cage, job.result, job.frame, job.cage_rest, job.options)
        _hold(holder, True)
        outside_cells = job.cells[np.asarray(job.result.outside)]
        field_storage.record(holder, objects)
        for obj in objects:
            counts[obj.name] = _mark(obj, cage, job.frame, outside_cells)
    holder[FIELD_META]["outside"] = counts
    return dict(seconds=time.perf_counter() - t, outside=counts)


def _mark(obj, cage, frame, outside_cells) -> int:
    """Paints obj's points whose cell centre is outside the cage (``outside_cells``, (K, 3)); their count."""
    cells = np.floor(fieldmath.to_grid(scene_io.object_points(obj, cage), frame)).astype(np.int64)
    out = fieldmath.among(cells, outside_cells)
    scene_io.write_point_colors(obj, OUTSIDE_ATTRIBUTE, np.where(out[:, None], OUTSIDE_COLOR, INSIDE_COLOR))
    return int(out.sum())


def outside_count(cage):
    """The panel's count: points outside the cage at the last re-solve, or None."""
    holder = field_storage.field_of(cage)
    counts = None if holder is None else holder[FIELD_META].get("outside")
    return None if counts is None else sum(int(v) for v in dict(counts).values())


@bpy.app.handlers.persistent
def _changed(scene, depsgraph):
    for u in depsgraph.updates:
        target = u.id.original if hasattr(u.id, "original") else u.id
        if isinstance(target, bpy.types.Object) and u.is_updated_geometry and is_editing(target):
            if target.name not in _last_change:
                bpy.app.timers.register(lambda name=target.name: _settle(name), first_interval=DEBOUNCE_S)
            _last_change[target.name] = time.monotonic()


def _settle(name):
    """Timer: re-solves once the cage has been still for DEBOUNCE_S; else waits again."""
    when = _last_change.get(name)
    if when is None:
        return None
    wait = DEBOUNCE_S - (time.monotonic() - when)
    if wait > 0:
        return wait
    cage = bpy.data.objects.get(name)
    if cage is not None and is_editing(cage):
        try:
            update(bpy.context, cage)
        except (core.StokesCageError, ValueError) as e:   # a half-edited cage (open, flat): wait for more edits
            print(f"Stokes Cage: Edit Rest Cage: {e}")
    return None


def _install():
    if _changed not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(_changed)


def _uninstall():
    if _changed in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_changed)
    _last_change.clear()
