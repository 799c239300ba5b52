"""Show Influence (a cage vertex's weight, or the cage selection's, on the bound mesh) and
Hide Influence. The display itself is influence.py."""
import bpy
from bpy.props import IntProperty, StringProperty

from .. import influence, names, storage


class OBJECT_OT_stokes_cage_show_influence(bpy.types.Operator):
    """Colour the bound mesh by the weight of a cage vertex (or of the cage's selection, followed live in
    Edit Mode): red where it pulls, blue where it pushes the other way"""

    bl_idname = "object.stokes_cage_show_influence"
    bl_label = "Show Influence"
    bl_options = {"REGISTER", "UNDO"}

    cage_vertex: IntProperty(name="Cage Vertex", default=influence.SELECTION, min=-1,
                             description="Which cage vertex; -1: the vertices selected on the cage in Edit Mode")
    cage: StringProperty(name="Cage", description="Which binding (its cage's name); empty: the first")

    @classmethod
    def poll(cls, context):
        return any(storage.is_bound(o) for o in _targets(context))

    def execute(self, context):
        shown = 0
        for obj in _targets(context):
            meta = storage.metadata(obj, self.cage or None)
            if meta is None:
                continue
            try:
                values = influence.show(context, obj, meta, self.cage_vertex)
            except ValueError as e:
                self.report({"ERROR"}, f"{obj.name}: {e}")
                return {"CANCELLED"}
            shown += 1
            what = "the cage's selection" if self.cage_vertex == influence.SELECTION else f"cage vertex {self.cage_vertex}"
            self.report({"INFO"}, f"{obj.name}: influence of {what} from {values.min():.3f} to {values.max():.3f}")
        if not shown:
            self.report({"ERROR"}, f"No selected mesh is bound to '{self.cage}'")
            return {"CANCELLED"}
        return {"FINISHED"}


class OBJECT_OT_stokes_cage_hide_influence(bpy.types.Operator):
    """Stop showing the influence: removes its attributes and preview material, restores the shading"""

    bl_idname = "object.stokes_cage_hide_influence"
    bl_label = "Hide Influence"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        n = sum(influence.hide(o) for o in list(bpy.data.objects) if o.type == "MESH" and
                (influence.is_shown(o) or names.INFLUENCE_ATTRIBUTE in o.data.attributes))
        self.report({"INFO"}, f"Influence hidden on {n} mesh(es)")
        return {"FINISHED"}


def _targets(context):
    """The selected bound meshes; with the cage active in Edit Mode, the meshes bound to it (the display is
    a mesh color attribute and material: curves, point clouds and Grease Pencil bound to a field are left)."""
    active = context.active_object
    if active is not None and active.mode == "EDIT":
        return [o for o in bpy.data.objects if o.type == "MESH" and storage.metadata(o, active.name) is not None]
    return [o for o in context.selected_objects if o.type == "MESH" and storage.is_bound(o)]


classes = (OBJECT_OT_stokes_cage_show_influence, OBJECT_OT_stokes_cage_hide_influence)
