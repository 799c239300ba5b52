"""Performance capture in the scene: the generated cage as an object, the fitted animation as plain data,
and the cage-motion edits.

The fitted animation: the cage gets one shape key per frame ("Fit <frame>"), the captured mesh one per
frame with the detail the cage cannot carry ("Capture <frame>", the residual R_f, positioned so that the
live deformer's offset form gives W C_f + R_f exactly). Edits are a Geometry Nodes modifier on the cage
("Stokes Cage Edit", every input keyframable) or, for smoothing, a rewrite of the cage keys. The operators
are operators/capture.py."""
import bpy
import numpy as np

from . import core, names, nodes, shapekeys, storage

SOURCE_MODIFIERS = {"MESH_CACHE", "MESH_SEQUENCE_CACHE"}


def add_generated_cage(context, obj, vertices, faces):
    """A wireframe cage object for obj from Generate Cage's output, in obj's collections and transform,
    selected with obj and active (ready for Bind)."""
    me = bpy.data.meshes.new(f"{obj.name} Cage")
    me.from_pydata([tuple(x) for x in vertices], [], [tuple(int(i) for i in t) for t in faces])
    me.update()
    cage = bpy.data.objects.new(f"{obj.name} Cage", me)
    for coll in obj.users_collection:
        coll.objects.link(cage)
    cage.matrix_world = obj.matrix_world
    cage.display_type = "WIRE"
    cage.hide_render = True
    for o in context.selected_objects:
        o.select_set(False)
    obj.select_set(True)
    cage.select_set(True)
    context.view_layer.objects.active = cage
    return cage


def write_fit(context, obj, cage, cage_to_mesh, cages, residuals, rest_term, start: int, report: dict) -> list:
    """Writes a sequence fit: cage keys (back in the cage's own space), the mean pose, mesh keys with the
    residual detail, the capture metadata; switches off the modifiers that played the capture. Returns the
    names of the modifiers switched off."""
    inv = np.linalg.inv(cage_to_mesh)
    local = cages @ inv[:3, :3].T + inv[:3, 3]
    shapekeys.write_frame_keys(cage, names.CAGE_KEYS, local, start)
    set_mean_pose(cage, local.mean(axis=0))
    # The mesh: the deformer adds W C'_f - rest term to the shape-keyed positions, so key f holds
    # R_f + rest term and the unedited cage gives back the captured frame.
    shapekeys.write_frame_keys(obj, names.MESH_KEYS, residuals + rest_term[None], start)
    disabled = []
    for m in obj.modifiers:
        if m.type in SOURCE_MODIFIERS and (m.show_viewport or m.show_render):
            m.show_viewport = m.show_render = False
            disabled.append(m.name)
    meta = storage.metadata(obj)
    mod = obj.modifiers.get(meta.get("modifier", ""))
    if mod is not None:
        mod.show_viewport = mod.show_render = True
    obj[names.CAPTURE_META] = {"frame_start": start, "frames": len(cages), "cage": cage.name,
                               "rms_max": max(report["rms"]), "max_max": max(report["max"]),
                               "reduction": report["reduction"], "disabled_modifiers": disabled}
    cage[names.CAPTURE_META] = {"frame_start": start, "frames": len(cages), "mesh": obj.name}
    context.scene.frame_start, context.scene.frame_end = start, start + len(cages) - 1
    return disabled


def set_mean_pose(cage, mean) -> None:
    """The average fitted pose (cage space), which Exaggerate scales the motion about."""
    attr = cage.data.attributes.get(names.MEAN_ATTRIBUTE) or cage.data.attributes.new(
        names.MEAN_ATTRIBUTE, "FLOAT_VECTOR", "POINT")
    attr.data.foreach_set("vector", np.asarray(mean, dtype=np.float32).ravel())


def ensure_edit_modifier(cage):
    tree = nodes.ensure_edit_tree()
    mod = cage.modifiers.get(names.EDIT_MODIFIER)
    if mod is None:
        mod = cage.modifiers.new(names.EDIT_MODIFIER, "NODES")
        mod.node_group = tree
        co = np.empty(len(cage.data.vertices) * 3)
        cage.data.vertices.foreach_get("co", co)
        mod[nodes.input_identifier(tree, "Pivot")] = tuple(co.reshape(-1, 3).mean(0))
    return mod, tree


def bound_meshes(cage) -> list:
    return [o for o in bpy.data.objects if storage.metadata(o, cage.name) is not None]


def _volume_now(context, obj) -> float:
    ev = obj.evaluated_get(context.evaluated_depsgraph_get()).data
    co = np.empty(len(ev.vertices) * 3, dtype=np.float32)
    ev.vertices.foreach_get("co", co)
    return float(core.mesh_volume(co.reshape(-1, 3).astype(np.float64), [list(p.vertices) for p in ev.polygons]))


def volume_change(context, cage, mod) -> str:
    """Volume of each bound mesh at the current frame with the edit against without it (closed meshes)."""
    parts = []
    for obj in bound_meshes(cage):
        v1 = _volume_now(context, obj)
        mod.show_viewport = False
        v0 = _volume_now(context, obj)
        mod.show_viewport = True
        if abs(v0) > 0:
            parts.append(f"{obj.name} volume {100 * (v1 / v0 - 1):+.2f}%")
    return "; ".join(parts)
