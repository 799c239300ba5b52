"""Small helpers shared by the Blender tests."""
import bpy
import numpy as np


def mesh_object(name, verts, faces):
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(v) for v in verts], [], [tuple(f) for f in faces])
    me.update()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def evaluated_positions(ob):
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    me = ob.evaluated_get(dg).data
    out = np.empty(len(me.vertices) * 3, dtype=np.float32)
    me.attributes["position"].data.foreach_get("vector", out)
    return out.reshape(-1, 3).astype(np.float64)


def set_cage(cage, co):
    cage.data.vertices.foreach_set("co", np.ascontiguousarray(co, dtype=np.float32).ravel())
    cage.data.update()


def select_for_bind(mesh, cage):
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    cage.select_set(True)
    bpy.context.view_layer.objects.active = cage


def clean_scene():
    """A clean scene without touching preferences (factory settings would disable the extension)."""
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.node_groups, bpy.data.actions, bpy.data.shape_keys):
        for item in list(coll):
            try:
                coll.remove(item)
            except (AttributeError, RuntimeError):
                pass
    bpy.context.scene.frame_set(1)
