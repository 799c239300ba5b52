"""Sidebar panel (View3D > Sidebar > Stokes Cage) and Object menu entries."""
import bpy

from . import influence, names, rest_edit, storage
from .storages import field as field_storage
from .operators.bake import OBJECT_OT_stokes_cage_bake
from .operators.bind import OBJECT_OT_stokes_cage_bind, OBJECT_OT_stokes_cage_unbind


class VIEW3D_PT_stokes_cage(bpy.types.Panel):
    bl_label = "Stokes Cage"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Stokes Cage"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        progress = context.window_manager.stokes_cage_progress
        if progress > 0.0:
            row = layout.row()
            row.label(text=f"Working... {100 * progress:.0f}%", icon="TIME")
            row.operator("object.stokes_cage_cancel", text="", icon="CANCEL")
        layout.operator(OBJECT_OT_stokes_cage_bind.bl_idname, icon="MOD_MESHDEFORM")
        if obj is None:
            return
        self.draw_capture(layout, obj)
        metas = storage.bindings(obj)
        if field_storage.field_of(obj) is not None:
            self.draw_field(layout, obj)
        if not metas:
            if any(storage.metadata(o, obj.name) is not None for o in bpy.data.objects):
                self.draw_influence(layout, obj)   # a cage: show what its selected vertices move
            else:
                layout.label(text="Select meshes, then the cage (active)")
            return
        for meta in metas:  # one box per cage the mesh is bound to; their offsets add
            self.draw_binding(layout, obj, meta)
        if obj.type == "MESH":   # bakes write mesh data (shape keys, vertex groups)
            layout.operator(OBJECT_OT_stokes_cage_bake.bl_idname, icon="REC")
        layout.operator(OBJECT_OT_stokes_cage_unbind.bl_idname, icon="X",
                        **({"text": "Unbind All"} if len(metas) > 1 else {}))
        self.draw_influence(layout, obj)

    @staticmethod
    def draw_binding(layout, obj, meta):
        box = layout.box()
        row = box.row()
        row.label(text=f"Bound to {meta.get('cage')}", icon="LINKED")
        op = row.operator(OBJECT_OT_stokes_cage_unbind.bl_idname, text="", icon="X")
        op.cage = meta.get("cage", "")
        box.label(text=f"{meta.get('method', '').replace('_', ' ').title()}, {storage.describe(meta)}, outside "
                       f"{meta.get('outside', 'DEFORM').lower()}")
        baked = meta.get("rig")
        if baked is not None:
            bones = f" of {baked['bones']}" if "bones" in baked else ""   # rigs baked before budgets lack it
            box.label(text=f"Rig {baked['rig']}: {baked['influences']} bones per vertex{bones}, error max "
                           f"{baked['max']:.1e} of the size", icon="ARMATURE_DATA")
        if obj.type == "MESH":
            op = box.operator(OBJECT_OT_stokes_cage_bake.bl_idname, text="Bake to Armature", icon="ARMATURE_DATA")
            op.target, op.cage = "ARMATURE", meta.get("cage", "")
        if "field" in meta and field_storage.helper_of(meta) is not None:
            missing = field_storage.uncovered_cached(obj, meta)
            if missing:
                box.label(text=f"{missing:,} points outside the field stay put", icon="ERROR")
                box.operator("object.stokes_cage_extend_field", icon="ADD")
        problem = storage.binding_problem(obj, meta)
        if problem:
            box.label(text=problem, icon="ERROR")
            box.operator(OBJECT_OT_stokes_cage_bind.bl_idname, text="Rebind", icon="FILE_REFRESH")

    @staticmethod
    def draw_field(layout, cage):
        box = layout.box()
        box.label(text="Field " + field_storage.summary(field_storage.field_of(cage)), icon="MOD_LATTICE")
        editing = rest_edit.is_editing(cage)
        box.operator("object.stokes_cage_edit_rest", icon="EDITMODE_HLT", depress=editing)
        if editing:
            count = rest_edit.outside_count(cage)
            if count:
                box.label(text=f"{count:,} points outside the cage (shown in '{names.OUTSIDE_ATTRIBUTE}')", icon="ERROR")

    @staticmethod
    def draw_influence(layout, obj):
        box = layout.box()
        box.label(text="Influence", icon="MOD_VERTEX_WEIGHT")
        if influence.is_shown(obj) or any(influence.is_shown(o) for o in bpy.data.objects if o.type == "MESH"):
            box.operator("object.stokes_cage_hide_influence", icon="HIDE_ON")
        else:
            box.operator("object.stokes_cage_show_influence", icon="HIDE_OFF")


    @staticmethod
    def draw_capture(layout, obj):
        box = layout.box()
        box.label(text="Performance Capture", icon="ARMATURE_DATA")
        box.operator("object.stokes_cage_generate", icon="MESH_ICOSPHERE")
        if storage.is_bound(obj):
            box.operator("object.stokes_cage_fit_sequence", icon="ANIM")
        if obj.get(names.CAPTURE_META) is not None and "mesh" in obj[names.CAPTURE_META]:
            box.operator("object.stokes_cage_squash_stretch", icon="FULLSCREEN_ENTER")
            box.operator("object.stokes_cage_exaggerate", icon="FORCE_HARMONIC")
            box.operator("object.stokes_cage_smooth_motion", icon="SMOOTHCURVE")


def menu(self, context):
    self.layout.separator()
    self.layout.operator(OBJECT_OT_stokes_cage_bind.bl_idname)
    self.layout.operator(OBJECT_OT_stokes_cage_unbind.bl_idname)
    self.layout.operator(OBJECT_OT_stokes_cage_bake.bl_idname)
    self.layout.operator("object.stokes_cage_generate")
    self.layout.operator("object.stokes_cage_fit_sequence")
    self.layout.operator("object.stokes_cage_show_influence")
    self.layout.operator("object.stokes_cage_hide_influence")


classes = (VIEW3D_PT_stokes_cage,)

