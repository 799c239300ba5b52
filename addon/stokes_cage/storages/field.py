"""Field storage: the cage's deformation field, one per cage for every object bound to it.

The bind solves the cage's grid (in the cage's own space) and keeps the node rows U of every cell the bound
objects' points touch, dilated by a cell all round (utils/field.py), on one hidden helper mesh per cage
(``names.field_name``): its vertices are the field's box of grid nodes, its edges the field's nodes
holding U packed three cage vertices to a vector (``.sc_x_<m>``) and the rest term U c (names.py has the
layout). The helper's transform maps box coordinates onto the grid (the cage's transform at bind, then
the box's corner and the cell size), so the trees work in cell units. With Green coordinates the edges
also hold the face weights ψ / h (``.sc_y_<m>``, in cells) and the rest term adds Σ ψ n; the cage's
triangles then sit on a second hidden mesh (``names.field_faces_name``), named by the helper modifier's
Faces input.

The helper's own modifier computes D = U (c' − c) once per evaluation; each bound object's modifier looks
its points up in it as they arrive (nodes/field.py). Nothing is stored per point: an edited mesh, a
modifier before the deformer, Curves and point clouds all follow wherever their points stay inside the
field's cells. Binding another object to the cage extends the field (solving again only when some of its
cells are missing) and keeps the one helper.
"""
import bpy
import numpy as np
from mathutils import Matrix

from .. import attributes, core, scene_io
from ..names import (FIELD_COVERED, FIELD_DEFORMER_NAME, FIELD_META, FIELD_MODIFIER, FIELD_TABLE, FORMAT,
                     GREEN_FACE_LANES, GRID_LANES, META, NAMESPACE, REST, field_faces_name, field_name)
from ..nodes import faces as faces_tree
from ..nodes import field as field_tree, input_identifier, inputs
from ..utils import field as fieldmath
from .base import (REGISTRY, Storage, Written, face_terms, helper_object, hidden_object, remove_object,
                   write_face_rest)

# The options a field is solved with: binding with other values re-solves it for every object it serves.
SOLVE_OPTIONS = ("method", "resolution", "boundary", "tolerance")
# The field's metadata key naming its triangles mesh (Green coordinates' face terms).
FIELD_FACES_KEY = "faces"


class Field(Storage):
    tag, label = "FIELD", "Field"
    description = ("The cage's deformation field: weights at the grid nodes around every object bound to the "
                   "cage, shared by all of them and looked up at each point as it arrives, so editing the mesh "
                   "or adding modifiers before the deformer needs no rebind; binds curves and point clouds "
                   "too, and Grease Pencil (Blender 4.3 and later). Nothing per vertex (exact; Green "
                   "coordinates: their closed form at the nodes; mean value coordinates, and the Fixed and "
                   "Refuse outside rules, use Grid)")
    order, default = -1, True
    per_cage = True
    # Grease Pencil takes Geometry Nodes from 4.3 (4.2's experimental GREASEPENCIL objects have no frames).
    object_types = ("MESH", "CURVES", "POINTCLOUD") + (("GREASEPENCIL",) if bpy.app.version >= (4, 3, 0) else ())

    def form(self, method):
        return "grid"

    def accepts(self, method, outside):
        return bool(method["grid"] or method["face_terms"]) and outside == "DEFORM"

    def holds(self, result):
        return result.grid is not None

    def problem(self, obj, meta):
        holder = helper_of(meta)
        if holder is None:
            return f"the cage's field '{meta.get('field')}' was deleted: rebind"
        if FIELD_FACES_KEY in holder[FIELD_META] and faces_of(holder) is None:
            return f"the field's triangles '{holder[FIELD_META][FIELD_FACES_KEY]}' were deleted: rebind"
        return scene_io.unbindable(obj)   # a Grease Pencil layer given a transform since

    def remove(self, obj, meta):
        holder = helper_of(meta)
        # remove_binding deleted obj's metadata first: obj is no longer among the users.
        if holder is not None and not meta.get("keep_field") and not users(holder):
            remove_object(faces_of(holder))
            remove_object(holder)
        update_layered(obj)

    def dense_weights(self, obj, meta):
        rows, t, _ = lookup(obj, meta)
        return fieldmath.interpolate(rows, t, read_rows(helper_of(meta)))

    def face_terms(self, obj, meta, found=None):
        """``found``: obj's points' lookup (rows, coefficients), where the caller has it already."""
        holder = helper_of(meta)
        if holder is None or faces_of(holder) is None:
            return None
        rows, t = found or lookup(obj, meta)[:2]
        psi = fieldmath.interpolate(rows, t, read_face_rows(holder)) * cell_scale(obj, holder)
        return face_terms(psi, faces_of(holder).data, dict(rest_cage=rest_cage_in(obj, holder).ravel()))

    def rest(self, obj, meta):
        holder = helper_of(meta)
        cage = rest_cage_in(obj, holder)
        rows, t, _ = lookup(obj, meta)   # once, for the vertex and the face terms
        rest = fieldmath.interpolate(rows, t, read_rows(holder)) @ cage
        terms = self.face_terms(obj, meta, (rows, t))
        return rest if terms is None else rest + terms.weights @ terms.vectors(cage)

    def influence(self, obj, meta, vertices):
        rows, t, _ = lookup(obj, meta)   # the chosen columns summed at the nodes, then interpolated
        return fieldmath.interpolate(rows, t, read_rows(helper_of(meta))[:, list(vertices)].sum(1, keepdims=True))[:, 0]

    def describe(self, meta):
        holder = helper_of(meta)
        return "field (missing)" if holder is None else "field " + summary(holder)


def helper_of(meta):
    """The field's helper object named by a binding's metadata, or None."""
    return bpy.data.objects.get(meta.get("field", ""))


def users(holder) -> list:
    """The objects bound to this field."""
    return [o for o in bpy.data.objects if field_keys(o, holder)]


def field_keys(obj, holder) -> list:
    """The keys of obj's bindings to this field: a binding's metadata (storage.py's, under a key starting
    with META) names it."""
    return [k for k, v in obj.items()
            if k.startswith(META) and k != FIELD_META and hasattr(v, "get") and v.get("field") == holder.name]


def summary(holder) -> str:
    """The field for the panel: "64 (31,461 nodes, 2 object(s))"."""
    f = holder[FIELD_META]
    return f"{f['resolution']} ({int(f['nodes']):,} nodes, {len(users(holder))} object(s))"


def field_of(cage):
    """The cage's field helper, or None."""
    holder = bpy.data.objects.get(field_name(cage.name))
    return holder if holder is not None and FIELD_META in holder and holder[FIELD_META].get("cage") == cage.name else None


def layout_of(holder) -> fieldmath.Layout:
    mesh, meta = holder.data, holder[FIELD_META]
    table = np.empty(len(mesh.vertices), dtype=np.int32)
    mesh.attributes[FIELD_TABLE].data.foreach_get("value", table)
    covered = np.zeros(len(mesh.vertices), dtype=bool)
    mesh.attributes[FIELD_COVERED].data.foreach_get("value", covered)
    return fieldmath.Layout(meta["lo"], meta["dims"], table, covered)


def read_rows(holder) -> np.ndarray:
    """U (M, C) float64 at the field's nodes."""
    c = int(holder[FIELD_META]["cage_vertices"])
    return attributes.read_lanes(holder.data, c, NAMESPACE + GRID_LANES, domain="EDGE").astype(np.float64)


def read_face_rows(holder) -> np.ndarray:
    """Green coordinates' face weights ψ (M, T) float64 at the field's nodes, in cells (ψ / h)."""
    t = int(holder[FIELD_META]["cage_triangles"])
    return attributes.read_lanes(holder.data, t, NAMESPACE + GREEN_FACE_LANES, domain="EDGE").astype(np.float64)


def faces_of(holder):
    """The hidden mesh of the cage's triangles a field with face terms (Green coordinates) reads (its
    modifier's Faces input, whatever the object is called now), or None."""
    mod = holder.modifiers.get(FIELD_MODIFIER)
    if FIELD_FACES_KEY not in holder[FIELD_META] or mod is None or mod.node_group is None:
        return None
    name = faces_tree.FACES_HELPER[0]
    return mod[input_identifier(mod.node_group, name)] if name in inputs(mod.node_group) else None


def cell_scale(obj, holder) -> float:
    """A length of one in the helper's space (a cell), in obj's: face weights scale with it. Exact where the
    object's transform relative to the cage is a similarity; Green coordinates' normals have no exact
    counterpart under a non-uniform scale."""
    m = scene_io.cage_to_mesh_matrix(obj, holder)[:3, :3]
    return float(np.cbrt(np.linalg.det(m)))   # negative for a mirror: the triangles' normals flip with it


def lookup(obj, meta):
    """Each of obj's points' 8 field rows, coefficients and whether its cell is covered."""
    holder = helper_of(meta)
    if holder is None:
        raise ValueError(f"the cage's field '{meta.get('field')}' is missing: rebind")
    layout = layout_of(holder)
    return layout.lookup(scene_io.object_points(obj, holder) + layout.lo)   # box coordinates, as the tree


def uncovered(obj, meta) -> int:
    """How many of obj's points lie outside the field's cells (they stay where they are)."""
    return int((~lookup(obj, meta)[2]).sum())


_UNCOVERED = {}


def uncovered_cached(obj, meta) -> int:
    """``uncovered`` for the panel, which draws on every redraw: kept while the point count, the field and
    the object's transform stay as they were (a sculpt that keeps the count is seen at the next bind)."""
    holder = helper_of(meta)
    key = (scene_io.point_count(obj), holder.name, int(holder[FIELD_META]["nodes"]),
           tuple(tuple(r) for r in obj.matrix_world), tuple(tuple(r) for r in holder.matrix_world))
    if _UNCOVERED.get(obj.name, (None,))[0] != key:
        _UNCOVERED[obj.name] = (key, uncovered(obj, meta))
    return _UNCOVERED[obj.name][1]


def rest_cage_in(obj, holder) -> np.ndarray:
    """The field's rest cage in obj's local space, as the objects and the cage stand now."""
    f = holder[FIELD_META]
    local = np.array(list(f["rest_cage"]), dtype=np.float64).reshape(-1, 3)   # the cage's space
    box = fieldmath.to_grid(local, f) - np.asarray(f["lo"])   # the helper's
    return scene_io.moved(box, holder, obj)


class FieldJob:
    """One cage's field for the objects being bound to it: inputs read on the main thread (every point
    in the cage's space, the field's own objects' too), the solve in the worker (skipped when the field
    already covers them with the same options), then the helper and the objects' modifiers written."""

    def __init__(self, context, cage, objects, kwargs, options):
        self.cage, self.objects, self.obj = cage, list(objects), objects[0]
        self.bind_options = options   # what the objects' metadata records
        self.options = {k: options[k] for k in SOLVE_OPTIONS}
        self.kwargs = dict(kwargs, form="grid", outside="deform")
        self.cage_rest, self.faces = scene_io.evaluated_cage_local(context, cage, cage)
        self.frame = core.grid_frame(self.cage_rest, self.kwargs["resolution"])
        holder = field_of(cage)
        others = [o for o in (users(holder) if holder is not None else []) if o not in self.objects]
        self.others = others
        points = [scene_io.object_points(o, cage) for o in self.objects + others]
        self.cells = fieldmath.cells_of(fieldmath.to_grid(np.vstack(points), self.frame))
        self.reuse, self.result, self.seconds, self.warnings = False, None, 0.0, []
        if holder is not None and self._same_field(holder):
            have = layout_of(holder).covered_cells()
            merged = fieldmath.unique_cells(np.vstack([have, self.cells]))
            self.reuse = len(merged) == len(have)
            self.cells = merged

    @classmethod
    def again(cls, context, cage, objects):
        """A job solving the cage's field again with its own options, for these objects and its own."""
        f = field_of(cage)[FIELD_META]
        options = {k: f[k] for k in SOLVE_OPTIONS}
        kwargs = dict(method=f["method"].lower(), resolution=f["resolution"], boundary=f["boundary"].lower(),
                      tol=f["tolerance"])
        return cls(context, cage, objects, kwargs, dict(options, storage=Field.tag, outside="DEFORM"))

    def _same_field(self, holder) -> bool:
        f = holder[FIELD_META]
        rest = np.array(list(f["rest_cage"])).reshape(-1, 3)
        return (all(f.get(k) == v for k, v in self.options.items()) and rest.shape == self.cage_rest.shape
                and (FIELD_FACES_KEY not in f or faces_of(holder) is not None)   # a rebind brings them back
                and np.allclose(rest, self.cage_rest, rtol=0, atol=1e-9 * self.frame["h"]))

    @property
    def done(self) -> bool:
        return self.reuse or self.result is not None

    def compute(self, progress=None):
        if self.reuse:
            return
        centers = fieldmath.centers(self.cells, self.frame)
        self.result = core.bind(self.cage_rest, self.faces, centers, progress=progress, **self.kwargs)
        self.seconds = self.result.report["seconds"]
        # The bound points are the cells' centres: the core's notes about points outside the cage are about
        # them, not the objects' (whose weights extend outside the cage as the Deform rule says).
        self.warnings = [w for w in self.result.report["warnings"] if "outside" not in w]

    def apply(self, options=None):
        from .. import binding
        options = self.bind_options if options is None else options
        holder = field_of(self.cage) if self.reuse else write_field(self.cage, self.result, self.frame,
                                                                    self.cage_rest, self.options)
        kind = REGISTRY[Field.tag]
        meta = dict(field=holder.name)
        if "cage_triangles" in holder[FIELD_META]:
            meta["cage_triangles"] = int(holder[FIELD_META]["cage_triangles"])   # has_face_terms
        for obj in self.objects:
            written = Written(field_tree.ensure_deformer(), {field_tree.FIELD_HELPER[0]: holder},
                              dict(meta, mesh_vertices=scene_io.point_count(obj)))
            binding.apply_binding(obj, self.cage, None, rest_cage_in(obj, holder), options, kind=kind,
                                  written=written, keep_field=True)
            update_layered(obj)
        if not self.reuse:   # solved anew (other options, a new rest): the field's other objects say so too
            record(holder, self.others)


def record(holder, objects) -> None:
    """The bindings of these objects to the field say what it now holds: its solve options, its rest cage
    (in each one's space) and size, and its face terms' triangle count (Green coordinates) or none."""
    f = holder[FIELD_META]
    for obj in objects:
        for key in field_keys(obj, holder):
            stored = obj[key]
            stored.update({k: f[k] for k in SOLVE_OPTIONS})
            stored["rest_cage"] = rest_cage_in(obj, holder).ravel().tolist()
            stored["cage_vertices"] = int(f["cage_vertices"])
            if "cage_triangles" in f:
                stored["cage_triangles"] = int(f["cage_triangles"])
            elif "cage_triangles" in stored:
                del stored["cage_triangles"]


def write_field(cage, result, frame, cage_rest, options):
    """The cage's helper (made, or its mesh replaced) holding this bind's field; its modifier set up."""
    grid = result.grid
    nodes = fieldmath.node_coords(grid.node_positions, frame)
    layout = fieldmath.Layout.of_nodes(nodes)
    rest_box = fieldmath.to_grid(cage_rest, frame) - layout.lo
    u = np.asarray(grid.node_weights, dtype=np.float64)
    mesh = bpy.data.meshes.new(field_name(cage.name))
    boxed = layout.box_positions()
    mesh.vertices.add(len(boxed))
    mesh.vertices.foreach_set("co", boxed.astype(np.float32).ravel())
    first = fieldmath.flat(nodes - layout.lo, layout.dims)
    mesh.edges.add(len(nodes))
    mesh.edges.foreach_set("vertices", np.stack([first, (first + 1) % len(boxed)], 1).astype(np.int32).ravel())
    mesh.attributes.new(FIELD_TABLE, "INT", "POINT").data.foreach_set("value", layout.table)
    mesh.attributes.new(FIELD_COVERED, "BOOLEAN", "POINT").data.foreach_set("value", layout.covered)
    attributes.write_lanes(mesh, u, NAMESPACE + GRID_LANES, "EDGE")
    rest = u @ rest_box
    triangles = None
    if result.faces is not None:   # Green coordinates: ψ in cells, the rest term's Σ ψ n in cells too
        psi = np.asarray(grid.node_face_weights, dtype=np.float64) / frame["h"]
        triangles = np.asarray(result.faces.triangles, dtype=np.int64)
        attributes.write_lanes(mesh, psi, NAMESPACE + GREEN_FACE_LANES, "EDGE")
        rest = rest + psi @ result.faces.vectors(cage_rest)   # unit normals: the stretch against its own rest
    attributes.write_vector(mesh, NAMESPACE + REST, rest, "EDGE")

    holder = field_of(cage)
    if holder is None:
        holder = hidden_object(cage, field_name(cage.name), mesh)
    else:
        old, holder.data = holder.data, mesh
        if old.users == 0:
            bpy.data.meshes.remove(old)
    corner = np.asarray(frame["origin"]) + frame["h"] * layout.lo
    holder.matrix_world = cage.matrix_world @ Matrix.Translation(corner.tolist()) @ Matrix.Scale(frame["h"], 4)
    old_faces = faces_of(holder) if FIELD_META in holder else None
    mod = holder.modifiers.get(FIELD_MODIFIER) or holder.modifiers.new(FIELD_MODIFIER, "NODES")
    mod.node_group = field_tree.ensure_field_tree(len(cage_rest), None if triangles is None else len(triangles))
    mod[input_identifier(mod.node_group, "Cage")] = cage
    meta = dict(format=FORMAT, cage=cage.name, cage_vertices=len(cage_rest), nodes=len(nodes),
                rest_cage=np.asarray(cage_rest).ravel().tolist(), origin=list(frame["origin"]), h=frame["h"],
                lo=layout.lo.tolist(), dims=layout.dims.tolist(), **options)
    remove_object(old_faces)
    if triangles is not None:
        faces = helper_object(cage, field_faces_name(cage.name), rest_box, triangles)
        write_face_rest(faces.data, rest_box, triangles)
        mod[input_identifier(mod.node_group, faces_tree.FACES_HELPER[0])] = faces
        meta.update({FIELD_FACES_KEY: faces.name, "cage_triangles": len(triangles)})
    holder[FIELD_META] = meta
    return holder


def update_layered(obj) -> None:
    """Every field deformer on obj hands its lookup position on when there are two or more (layered
    cages add their offsets)."""
    mods = [m for m in obj.modifiers if m.type == "NODES" and m.node_group is not None
            and m.node_group.name.startswith(FIELD_DEFORMER_NAME)]
    for m in mods:
        m[input_identifier(m.node_group, field_tree.LAYERED[0])] = len(mods) > 1
