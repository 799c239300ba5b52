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

    def __init__(self, obj, cage, points, cage_local, faces, kwargs, storage=None):
        self.obj, self.cage, self.points, self.cage_local, self.faces = obj, cage, points, cage_local, faces
        self.kwargs, self.result, self.storage = kwargs, None, storage   # storage: the tag prepare chose

    @property
    def objects(self) -> list:
        return [self.obj]

    @property
    def done(self) -> bool:
        return self.result is not None

    @property
    def seconds(self) -> float:
        return self.result.report["seconds"]

    @property
    def warnings(self) -> list:
        return self.result.report["warnings"]

    def compute(self, progress=None):
        self.result = core.bind(self.cage_local, self.faces, self.points, progress=progress, **self.kwargs)

    def apply(self, options):
        apply_binding(self.obj, self.cage, self.result, self.cage_local,
                      options if self.storage is None else dict(options, storage=self.storage))


def compute(jobs, progress=None):
    """Runs every job's bind in the calling thread, the progress spread over the jobs. Raises the first
    error; writes nothing. A job is a mesh's bind (BindJob) or a cage's field for its objects
    (storages/field.py's FieldJob)."""
    for k, j in enumerate(jobs):
        part = None if progress is None else (lambda f, k=k: progress((k + f) / len(jobs)))
        j.compute(part)


def apply_all(jobs, options: dict) -> None:
    """Writes the bindings, only once every job has a result: a cancelled or failed bind changes nothing."""
    if not all(j.done for j in jobs):
        raise RuntimeError("not every mesh has bound; nothing was written")
    for j in jobs:
        j.apply(options)


def apply_binding(obj, cage, result, cage_local, options: dict, kind=None, written=None, keep_field=False) -> None:
    """Writes a bind result (the core's Binding) to this cage: in place of an earlier binding to the same
    cage, else beside the mesh's other bindings (their offsets add), in the lowest free slot, with the
    storage ``options["storage"]`` names where it can hold the result (storages.for_result). A per-cage
    storage passes its ``kind`` and what it ``written`` instead (its field was written for all its objects;
    ``keep_field``: an earlier binding to it keeps it)."""
    kind = kind or storages.for_result(options.get("storage"), result)
    slot = storage.free_slot(obj, cage.name)
    old = storage.metadata(obj, cage.name)
    if old is not None:
        remove_binding(obj, dict(old, keep_field=keep_field))
    prefix = storage.namespace(slot)
    cage_local = np.asarray(cage_local, dtype=np.float64)
    if written is None:
        written = kind.write(obj, cage, result, cage_local, prefix, options)
    mod, position = _add_modifier(obj, cage, written.tree, prefix, kind.per_cage)
    inputs = dict(written.inputs)
    if nodes.VERTICES in nodes.inputs(written.tree) and obj.type == "MESH":
        inputs.setdefault(nodes.VERTICES, len(obj.data.vertices))
    for name, value in inputs.items():
        mod[nodes.input_identifier(written.tree, name)] = value
    scene_io.move_modifier(obj, mod, position)
    meta = dict(format=FORMAT, cage=cage.name, modifier=mod.name, prefix=prefix, cage_vertices=len(cage_local),
                rest_cage=cage_local.ravel().tolist(), **dict(options, storage=kind.tag), **written.meta)
    meta.setdefault("mesh_vertices", len(obj.data.vertices) if obj.type == "MESH" else 0)
    obj[storage.meta_key(slot)] = meta


def _add_modifier(obj, cage, tree, prefix, field: bool):
    """The deformer modifier of this binding, after the mesh's other cage deformers and before anything
    else: it deforms the original vertices the weights were computed for (the others only add offsets).
    A field deformer goes before the per-vertex ones (which add offsets whatever the positions) and after
    the other field deformers (each hands the next its lookup position)."""
    ours = scene_io.our_modifiers(obj)
    at = {m.name: list(obj.modifiers).index(m) for m in ours}
    fields = [at[m.name] for m in ours if m.node_group.name.startswith(names.FIELD_DEFORMER_NAME)]
    if field:
        position = max(fields) + 1 if fields else min(at.values(), default=0)
    else:
        position = max(at.values(), default=-1) + 1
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
        storages.remove(obj, m)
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
