"""A binding's life in the scene: computing the binds of several meshes (all or nothing), writing one
(its storage's data, the deformer modifier, metadata) beside the mesh's other bindings, and removing one
with what an armature bake added. What each storage writes and which tree evaluates it are the storage's
(storages/); the metadata is storage.py's."""
import bpy
import numpy as np

from . import core, names, nodes, rig, scene_io, storage, storages
from .names import FORMAT


class BindJob:
    """One mesh's bind: inputs read on the main thread, the result computed in the worker thread."""

    def __init__(self, obj, cage, points, cage_local, faces, kwargs):
        self.obj, self.cage, self.points, self.cage_local, self.faces = obj, cage, points, cage_local, faces
        self.kwargs, self.result = kwargs, None


def compute(jobs, progress=None):
    """Runs every job's bind in the calling thread, the progress spread over the jobs. Raises the first
    error; writes nothing."""
    for k, j in enumerate(jobs):
        part = None if progress is None else (lambda f, k=k: progress((k + f) / len(jobs)))
        j.result = core.bind(j.cage_local, j.faces, j.points, progress=part, **j.kwargs)


def apply_all(jobs, options: dict) -> None:
    """Writes the bindings, only once every job has a result: a cancelled or failed bind changes nothing."""
    if any(j.result is None for j in jobs):
        raise RuntimeError("not every mesh has bound; nothing was written")
    for j in jobs:
        apply_binding(j.obj, j.cage, j.result, j.cage_local, options)


def apply_binding(obj, cage, result, cage_local, options: dict) -> None:
    """Writes a bind result (the core's Binding) to this cage: in place of an earlier binding to the same
    cage, else beside the mesh's other bindings (their offsets add), in the lowest free slot, with the
    storage ``options["storage"]`` names where it can hold the result (storages.for_result)."""
    kind = storages.for_result(options.get("storage"), result)
    slot = storage.free_slot(obj, cage.name)
    old = storage.metadata(obj, cage.name)
    if old is not None:
        remove_binding(obj, old)
    prefix = storage.namespace(slot)
    cage_local = np.asarray(cage_local, dtype=np.float64)
    written = kind.write(obj, cage, result, cage_local, prefix, options)
    mod, position = _add_modifier(obj, cage, written.tree, prefix)
    for name, value in written.inputs.items():
        mod[nodes.input_identifier(written.tree, name)] = value
    scene_io.move_modifier(obj, mod, position)
    obj[storage.meta_key(slot)] = dict(format=FORMAT, cage=cage.name, modifier=mod.name, prefix=prefix,
                                       mesh_vertices=len(obj.data.vertices), cage_vertices=len(cage_local),
                                       rest_cage=cage_local.ravel().tolist(),
                                       **dict(options, storage=kind.tag), **written.meta)


def _add_modifier(obj, cage, tree, prefix):
    """The deformer modifier of this binding, after the mesh's other cage deformers and before anything
    else: it deforms the original vertices the weights were computed for (the others only add offsets)."""
    position = max((list(obj.modifiers).index(m) + 1 for m in scene_io.our_modifiers(obj)), default=0)
    mod = obj.modifiers.new(names.modifier_name(cage.name), "NODES")
    mod.node_group = tree
    mod[nodes.input_identifier(tree, "Cage")] = cage
    mod[nodes.input_identifier(tree, "Namespace")] = prefix
    return mod, position


def remove_binding(obj, meta=None) -> bool:
    """Removes one binding (``meta``: its modifier, attributes, metadata and what an armature bake added),
    or with None every binding and any stray modifier or attribute of ours. True if anything was there."""
    found = False
    for m in storage.bindings(obj) if meta is None else [meta]:
        if m.get("rig") is not None:
            remove_rig(obj, m)
        mod = obj.modifiers.get(m.get("modifier", ""))
        if mod is not None and mod in scene_io.our_modifiers(obj):
            obj.modifiers.remove(mod)
        if m["key"] in obj:
            del obj[m["key"]]
        found = True
        if meta is not None and obj.type == "MESH":
            storage.remove_weights(obj.data, m["prefix"])
        storages.remove_helper(m)
    if meta is None:
        for mod in scene_io.our_modifiers(obj):
            obj.modifiers.remove(mod)
            found = True
        if obj.type == "MESH" and storage.remove_weights(obj.data):
            found = True
    return found


def remove_rig(obj, meta) -> None:
    """Removes the rig an armature bake made for this binding, handing its place in the parent chain on."""
    _hand_over_rig(obj, meta)
    rig.remove_rig(obj, dict(meta["rig"]))


def _hand_over_rig(obj, meta) -> None:
    """Before a binding's rig goes: a later binding's rig that hangs under it (each rig bake makes the mesh
    its child, so two rigs chain) takes over its parent, and with it what the mesh had before either."""
    going = dict(meta["rig"])
    for other in storage.bindings(obj):
        baked = other.get("rig")
        if other["key"] == meta["key"] or baked is None or baked.get("parent") != going["rig"]:
            continue
        child = bpy.data.objects.get(baked["rig"])
        if child is not None:
            world = child.matrix_world.copy()
            child.parent = bpy.data.objects.get(going["parent"]) if going["parent"] else None
            child.matrix_world = world
        stored = obj[other["key"]]["rig"]
        for key in ("parent", "parent_type", "parent_bone", "parent_inverse"):
            stored[key] = going[key]
