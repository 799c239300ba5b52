"""Performance capture in the scene: the generated cage as an object, the fitted animation as plain data,
and the cage-motion edits.

The fitted animation: the cage gets one shape key per frame ("Fit <frame>"), the captured mesh one per
frame with the detail the cage cannot carry ("Capture <frame>", the residual R_f, positioned so that the
live deformer's offset form gives W C_f + R_f exactly). Edits are a Geometry Nodes modifier on the cage
("Stokes Cage Edit", every input keyframable; its tree is built here from nodes/' blocks) or, for
smoothing, a rewrite of the cage keys. The operators are operators/capture.py."""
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
    tree = ensure_edit_tree()
    mod = cage.modifiers.get(names.EDIT_MODIFIER)
    if mod is None:
        mod = cage.modifiers.new(names.EDIT_MODIFIER, "NODES")
        mod.node_group = tree
        co = np.empty(len(cage.data.vertices) * 3)
        cage.data.vertices.foreach_get("co", co)
        mod[nodes.input_identifier(tree, "Pivot")] = tuple(co.reshape(-1, 3).mean(0))
    return mod, tree


EDIT_TREE_VERSION = 1


def ensure_edit_tree():
    """The cage-motion edit, applied to the (fitted, animated) cage by a modifier, so every input can be
    keyframed and the mesh follows live:

        e  = m + Exaggerate (c - m)              m: the temporal mean pose, attribute ``.sc_mean``
        c' = q + s a(a·(e - q)) + (e - q - a(a·(e - q))) / sqrt(s)

    with q the Pivot, a the unit Axis and s the Stretch: a volume-preserving squash and stretch (det 1).
    Without ``.sc_mean`` (a cage that was never fitted) exaggeration does nothing."""
    tree, current = nodes.tree(names.EDIT_TREE_NAME, EDIT_TREE_VERSION)
    if current:
        return tree
    nodes.socket(tree, "Geometry", "INPUT", "NodeSocketGeometry")
    nodes.socket(tree, "Exaggerate", "INPUT", "NodeSocketFloat", 1.0, 0.0, 10.0)
    nodes.socket(tree, "Stretch", "INPUT", "NodeSocketFloat", 1.0, 0.05, 20.0)
    nodes.socket(tree, "Axis", "INPUT", "NodeSocketVector", (0.0, 0.0, 1.0))
    nodes.socket(tree, "Pivot", "INPUT", "NodeSocketVector", (0.0, 0.0, 0.0))
    nodes.socket(tree, "Geometry", "OUTPUT", "NodeSocketGeometry")
    n, link = tree.nodes, tree.links.new
    gi = n.new("NodeGroupInput")
    go = n.new("NodeGroupOutput")
    pos = n.new("GeometryNodeInputPosition")
    mean = n.new("GeometryNodeInputNamedAttribute")
    mean.data_type = "FLOAT_VECTOR"
    mean.inputs["Name"].default_value = names.MEAN_ATTRIBUTE
    switch = n.new("GeometryNodeSwitch")
    switch.input_type = "VECTOR"
    link(mean.outputs["Exists"], switch.inputs["Switch"])
    link(pos.outputs["Position"], switch.inputs["False"])
    link(mean.outputs["Attribute"], switch.inputs["True"])

    vmath = nodes.vector_math(tree)

    m = switch.outputs["Output"]
    e = vmath("ADD", m, vmath("SCALE", vmath("SUBTRACT", pos.outputs["Position"], m), scale=gi.outputs["Exaggerate"]))
    d = vmath("SUBTRACT", e, gi.outputs["Pivot"])
    a = vmath("NORMALIZE", gi.outputs["Axis"])
    along = vmath("SCALE", a, scale=vmath("DOT_PRODUCT", d, a))
    across = vmath("SUBTRACT", d, along)
    inv = n.new("ShaderNodeMath")
    inv.operation = "POWER"
    link(gi.outputs["Stretch"], inv.inputs[0])
    inv.inputs[1].default_value = -0.5
    moved = vmath("ADD", vmath("SCALE", along, scale=gi.outputs["Stretch"]), vmath("SCALE", across, scale=inv.outputs["Value"]))
    final = vmath("ADD", moved, gi.outputs["Pivot"])
    setpos = n.new("GeometryNodeSetPosition")
    link(gi.outputs["Geometry"], setpos.inputs["Geometry"])
    link(final, setpos.inputs["Position"])
    link(setpos.outputs["Geometry"], go.inputs["Geometry"])
    nodes.arrange(tree, 8, 200, 220)
    return tree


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
