"""A binding's life in the scene: computing the binds of several meshes (all or nothing), writing one
(weights, the deformer modifier, metadata) beside the mesh's other bindings, and removing one with what an
armature bake added. Where each piece is stored is storage.py's; the deformer tree is nodes.py's."""
import bpy
import numpy as np

from . import core, names, nodes, rig, scene_io, storage
from .utils.topk import top_k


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
        if j.result.faces is not None:   # Green coordinates: their own storage, through the grid or not
            green = j.result.grid is None
            apply_binding(j.obj, j.cage, j.result.weights if green else None, j.cage_local,
                          dict(options, storage="GREEN"), grid=j.result.grid, faces=j.result.faces)
        elif j.result.grid is not None:
            apply_binding(j.obj, j.cage, None, j.cage_local, options, grid=j.result.grid)
        else:
            apply_binding(j.obj, j.cage, j.result.weights, j.cage_local, dict(options, storage=_dense(options)))


def _dense(options: dict) -> str:
    """The storage a dense result is written with: Grid storage of a method without a grid (mean value
    coordinates) falls back to Dense."""
    return "DENSE" if options.get("storage", "DENSE") == "GRID" else options.get("storage", "DENSE")


def apply_binding(obj, cage, weights, cage_local, options: dict, grid=None, faces=None) -> None:
    """Writes a binding to this cage: in place of an earlier binding to the same cage, else beside the
    mesh's other bindings (their offsets add), in the lowest free slot. ``grid`` (the core's GridWeights)
    writes grid storage instead of ``weights``; ``faces`` (the core's FaceTerms) Green storage beside them."""
    slot = storage.free_slot(obj, cage.name)
    old = storage.metadata(obj, cage.name)
    if old is not None:
        remove_binding(obj, old)
    prefix = storage.namespace(slot)
    if faces is not None:
        _apply_green(obj, cage, weights, faces, cage_local, options, slot, prefix, grid)
        return
    if grid is not None:
        _apply_grid(obj, cage, grid, cage_local, options, slot, prefix)
        return
    topk = options.get("storage") == "TOPK"
    if topk:
        idx, w = top_k(weights, options.get("top_k", 16))
        rest = np.einsum("nk,nkd->nd", w, cage_local[idx])
        storage.write_topk(obj.data, idx, w, rest, prefix)
    else:
        storage.write_weights(obj.data, weights, weights @ cage_local, prefix)
    tree = nodes.ensure_tree(topk)
    mod, position = _add_modifier(obj, cage, tree, prefix)
    if topk:
        mod[nodes.input_identifier(tree, "K")] = int(min(options.get("top_k", 16), weights.shape[1]))
    scene_io.move_modifier(obj, mod, position)
    _write_meta(obj, slot, cage, mod, prefix, int(weights.shape[1]), cage_local, options)


def _write_meta(obj, slot, cage, mod, prefix, cage_vertices, cage_local, options, **extra) -> None:
    obj[storage.meta_key(slot)] = dict(format=storage.FORMAT, cage=cage.name, modifier=mod.name, prefix=prefix,
                                       mesh_vertices=len(obj.data.vertices), cage_vertices=cage_vertices,
                                       rest_cage=np.ascontiguousarray(cage_local, dtype=np.float64).ravel().tolist(),
                                       **options, **extra)


def _add_modifier(obj, cage, tree, prefix):
    """The deformer modifier of this binding, after the mesh's other cage deformers and before anything
    else: it deforms the original vertices the weights were computed for (the others only add offsets)."""
    position = max((list(obj.modifiers).index(m) + 1 for m in scene_io.our_modifiers(obj)), default=0)
    mod = obj.modifiers.new(names.modifier_name(cage.name), "NODES")
    mod.node_group = tree
    mod[nodes.input_identifier(tree, "Cage")] = cage
    mod[nodes.input_identifier(tree, "Namespace")] = prefix
    return mod, position


def _apply_grid(obj, cage, grid, cage_local, options, slot, prefix) -> None:
    """Grid storage: each vertex's 8 nodes and coefficients on the mesh, the nodes' weights and rest term
    on a hidden vertices-only object in the mesh's collections, which the modifier names."""
    node_rest = grid.node_weights @ cage_local
    name = names.grid_nodes_name(obj.name, cage.name)
    data = bpy.data.meshes.new(name)
    data.vertices.add(len(grid.node_weights))
    data.vertices.foreach_set("co", np.ascontiguousarray(grid.node_positions, dtype=np.float32).ravel())
    holder = _hidden_mesh_object(obj, name, data)
    storage.write_grid(obj.data, data, grid.corners, grid.coefficients, grid.node_weights, node_rest, prefix)
    tree = nodes.ensure_grid_tree(int(grid.node_weights.shape[1]))
    mod, position = _add_modifier(obj, cage, tree, prefix)
    mod[nodes.input_identifier(tree, "Nodes")] = holder
    scene_io.move_modifier(obj, mod, position)
    _write_meta(obj, slot, cage, mod, prefix, int(grid.node_weights.shape[1]), cage_local, options,
                nodes_object=holder.name, grid_nodes=int(len(grid.node_weights)))


def _hidden_mesh_object(obj, name, data):
    """A hidden object for ``data`` in the mesh's collections (so appending the mesh brings it along)."""
    holder = bpy.data.objects.new(name, data)
    for collection in obj.users_collection:
        collection.objects.link(holder)
    holder.hide_viewport = holder.hide_render = holder.hide_select = True   # data only, never drawn
    return holder


def _apply_green(obj, cage, phi, faces, cage_local, options, slot, prefix, grid=None) -> None:
    """Green storage: the vertex and face coordinates on the mesh, the cage's triangles (as the bind
    oriented them) on a hidden mesh the modifier names, whose points the tree moves with the cage. Through
    the grid (``grid``: the core's GridWeights with the nodes' face coordinates), the nodes are loose
    points of that mesh after the cage's, holding the coordinates, and the mesh only its cells."""
    triangles = np.asarray(faces.triangles, dtype=np.int64)
    cage_local = np.asarray(cage_local, dtype=np.float64)
    name = names.green_faces_name(obj.name, cage.name)
    data = bpy.data.meshes.new(name)
    points = cage_local if grid is None else np.vstack([cage_local, grid.node_positions])   # nodes: loose points
    data.from_pydata([tuple(p) for p in points], [], [tuple(t) for t in triangles])
    holder = _hidden_mesh_object(obj, name, data)
    c, extra = len(cage_local), dict(cage_triangles=len(triangles))
    if grid is None:
        rest = phi @ cage_local + faces.weights @ faces.vectors(cage_local)
        storage.write_green(obj.data, data, phi, faces.weights, rest, cage_local, triangles, prefix)
        tree = nodes.ensure_green_tree(c, len(triangles), prefix)
    else:
        storage.write_green_grid(obj.data, data, grid, cage_local, triangles, faces.vectors(cage_local), prefix)
        tree = nodes.ensure_green_grid_tree(c, len(triangles))
        extra["grid_nodes"] = int(len(grid.node_weights))
    mod, position = _add_modifier(obj, cage, tree, prefix)
    mod[nodes.input_identifier(tree, "Faces")] = holder
    scene_io.move_modifier(obj, mod, position)
    _write_meta(obj, slot, cage, mod, prefix, c, cage_local, options, nodes_object=holder.name, **extra)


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
        _remove_nodes_object(m)
    if meta is None:
        for mod in scene_io.our_modifiers(obj):
            obj.modifiers.remove(mod)
            found = True
        if obj.type == "MESH" and storage.remove_weights(obj.data):
            found = True
    return found


def _remove_nodes_object(meta) -> None:
    """A grid or Green binding's hidden object and its mesh go with the binding."""
    holder = bpy.data.objects.get(meta.get("nodes_object", "")) if meta.get("storage") in storage.HELPED else None
    if holder is not None:
        data = holder.data
        bpy.data.objects.remove(holder)
        if data is not None and data.users == 0:
            bpy.data.meshes.remove(data)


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
