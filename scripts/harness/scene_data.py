"""Meshes into and out of a Blender scene as NumPy arrays; shared by the scripts and the Blender tests."""
import numpy as np

from harness.blender import bpy


def mesh_object(name, verts, faces):
    """A new mesh object linked to the scene, from vertices (N, 3) and faces (index lists)."""
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(v) for v in verts], [], [tuple(f) for f in faces])
    me.update()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def select_for_bind(mesh, cage):
    """Selects the mesh and the cage, the cage active: what the bind operator binds."""
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    cage.select_set(True)
    bpy.context.view_layer.objects.active = cage


def set_positions(ob, co):
    """Writes the vertex positions (N, 3) of the object's own mesh."""
    ob.data.vertices.foreach_set("co", np.ascontiguousarray(co, dtype=np.float32).ravel())
    ob.data.update()


def evaluated_positions(ob):
    """The object's evaluated vertex positions (its local space, modifiers and shape keys applied)."""
    dg = bpy.context.evaluated_depsgraph_get()
    dg.update()
    me = ob.evaluated_get(dg).data
    out = np.empty(len(me.vertices) * 3, dtype=np.float32)
    me.attributes["position"].data.foreach_get("vector", out)
    return out.reshape(-1, 3).astype(np.float64)


def bind_mesh_deform(ob, cage, precision: int) -> float:
    """A new Mesh Deform modifier "md" on ``ob`` (visible) driven by ``cage`` at ``precision``, bound; the
    seconds its bind took (the operator and the evaluation that binds)."""
    import time
    md = ob.modifiers.new("md", "MESH_DEFORM")
    md.object, md.precision = cage, precision
    bpy.context.view_layer.objects.active = ob
    t = time.perf_counter()
    with bpy.context.temp_override(object=ob, active_object=ob):
        bpy.ops.object.meshdeform_bind(modifier=md.name)
    bpy.context.view_layer.update()
    return time.perf_counter() - t
