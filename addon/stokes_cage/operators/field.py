"""A cage's field: Edit Rest Cage (a toggle on the cage) and Extend Field (cover an object's points that
left the field's cells)."""
import bpy

from .. import core, rest_edit, scene_io, storage
from ..storages import field as field_storage


class OBJECT_OT_stokes_cage_edit_rest(bpy.types.Operator):
    """Toggle Edit Rest Cage: while on, editing the cage's mesh changes its rest shape (the bound objects stay at rest and the field re-solves after each edit); off, moving the cage deforms them again"""

    bl_idname = "object.stokes_cage_edit_rest"
    bl_label = "Edit Rest Cage"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        o = context.active_object
        return o is not None and field_storage.field_of(o) is not None

    def execute(self, context):
        cage = context.active_object
        try:
            if rest_edit.is_editing(cage):
                rest_edit.stop(context, cage)
                self.report({"INFO"}, f"{cage.name}: rest cage set; moving it deforms the bound objects again")
            else:
                rest_edit.start(cage)
                self.report({"INFO"}, f"{cage.name}: edit its mesh to change the rest cage (the objects stay at rest)")
        except (core.StokesCageError, ValueError) as e:
            self.report({"ERROR"}, f"{cage.name}: {e}")
            return {"CANCELLED"}
        return {"FINISHED"}


class OBJECT_OT_stokes_cage_extend_field(bpy.types.Operator):
    """Extend the cage's field over the points of the selected objects that lie outside it (solving again with the field's own options)"""

    bl_idname = "object.stokes_cage_extend_field"
    bl_label = "Extend Field"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return any(_field_binding(o) for o in context.selected_objects)

    def execute(self, context):
        by_cage = {}   # one solve per cage for all its selected objects
        for obj in context.selected_objects:
            meta = _field_binding(obj)
            if meta is None:
                continue
            cage = bpy.data.objects.get(meta.get("cage", ""))
            if field_storage.helper_of(meta) is None or cage is None:
                self.report({"ERROR"}, f"{obj.name}: {storage.binding_problem(obj, meta)}")
                return {"CANCELLED"}
            by_cage.setdefault(cage.name, (cage, []))[1].append(obj)
        with scene_io.object_mode(context):
            for cage, objects in by_cage.values():
                job = field_storage.FieldJob.again(context, cage, objects)
                try:
                    job.compute()
                except (core.StokesCageError, core.Cancelled) as e:
                    self.report({"ERROR"}, f"{cage.name}: {e}")
                    return {"CANCELLED"}
                job.apply()
        done = sum(len(objects) for _, objects in by_cage.values())
        self.report({"INFO"}, f"Extended the field over {done} object(s)")
        return {"FINISHED"}


def _field_binding(obj):
    return next((m for m in storage.bindings(obj) if "field" in m), None)


classes = (OBJECT_OT_stokes_cage_edit_rest, OBJECT_OT_stokes_cage_extend_field)
