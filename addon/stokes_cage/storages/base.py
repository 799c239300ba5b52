"""What every storage is: the ``Storage`` class a storage subclasses (it registers itself by its tag), and
what storages share: the hidden helper object a binding may keep beside the mesh, and face terms (a
binding's property, Green coordinates': the cage's triangles on a hidden mesh, each with its rest edge
data, read back as the core's FaceTerms)."""
import re
from typing import NamedTuple

import bpy
import numpy as np

from .. import attributes, core
from ..names import FACE_REST, FACE_SCALE, REST

# tag -> the storage's one instance, filled as each subclass is defined (storages/__init__.py imports them).
REGISTRY = {}


class Written(NamedTuple):
    """What a storage's write leaves for the modifier: its tree, the tree's inputs it sets (by name) and the
    binding's metadata beyond the common keys."""
    tree: object
    inputs: dict = {}
    meta: dict = {}


class Storage:
    """One way a binding's weights live in the .blend. A subclass sets the class attributes and implements
    ``write``, ``dense_weights`` and ``describe``; the rest have defaults. The binding's metadata
    (``obj["stokes_cage"]``, a dict) carries its tag as ``storage``, its namespace as ``prefix``, its cage's
    vertex count as ``cage_vertices`` and, where it has them, its face terms' triangle count as
    ``cage_triangles``."""

    tag = ""               # stored as the metadata's "storage"; also the Bind operator's Storage identifier
    label = description = ""   # the Bind operator's Storage menu entry
    order = 0              # its place in that menu
    default = False        # the menu's default
    fallback = False       # what a bind result no chosen storage holds is written with
    options = ()           # the Bind operator's properties that apply to it (drawn under the menu)
    kinds = ()             # what follows the namespace in the names of the mesh attributes it writes
    per_vertex_default = False   # what a bind the chosen storage does not accept uses instead
    per_cage = False       # one bind per cage for every object (a field), not one per object
    object_types = ("MESH",)   # what it binds

    def accepts(self, method: dict, outside: str) -> bool:
        """Whether it can hold a bind with this method (its row of core.METHODS) and outside rule (the
        Bind operator's), decided before binding; the bind then uses the fallback."""
        return True

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.tag:
            REGISTRY[cls.tag] = cls()

    def form(self, method: dict) -> str:
        """The core's ``form`` to bind ``method`` (its row of core.METHODS) with for this storage."""
        return "dense"

    def holds(self, result) -> bool:
        """Whether it can store this bind result (the core's Binding)."""
        return True

    def write(self, obj, cage, result, cage_local, prefix: str, options: dict) -> Written:
        """Writes ``result`` (bound in obj's local space against ``cage_local``) on obj's mesh under
        ``prefix`` and on any helper object it makes; returns what the modifier needs."""
        raise NotImplementedError

    def dense_weights(self, obj, meta) -> np.ndarray:
        """The stored vertex weights as a dense (N, C) float64 matrix, as the deformer applies them."""
        raise NotImplementedError

    def face_terms(self, obj, meta):
        """The core's FaceTerms of a binding with face terms (else None)."""
        return None

    def rest(self, obj, meta) -> np.ndarray:
        """Every vertex's rest term Σ w c (+ Σ ψ n with face terms), (N, 3) float64."""
        mesh = obj.data
        return attributes.read_vector(mesh, meta["prefix"] + REST)

    def influence(self, obj, meta, vertices) -> np.ndarray:
        """The sum of the stored weights of these cage vertices at every mesh vertex, (N,)."""
        return self.dense_weights(obj, meta)[:, list(vertices)].sum(1)

    def describe(self, meta) -> str:
        """Where the weights live, for the panel's box: "grid 64 (9,037 nodes)"."""
        raise NotImplementedError

    def problem(self, obj, meta):
        """What changed since the bind that this storage cannot follow (a rebind is needed), or None: a
        per-vertex storage needs the vertex count it was bound with and its helper object."""
        if "nodes_object" in meta and helper(meta) is None:
            return f"the binding's hidden object '{meta.get('nodes_object')}' was deleted: rebind"
        if obj.type != "MESH" or len(obj.data.vertices) != meta.get("mesh_vertices"):
            return f"the mesh has {len(obj.data.vertices)} vertices, it had {meta.get('mesh_vertices')} at bind: rebind"
        return None

    def remove(self, obj, meta) -> None:
        """Removes what the binding stored beyond its modifier and metadata: its mesh attributes (its
        namespace) and its helper object."""
        if obj.type == "MESH":
            attributes.remove_matching(obj.data, re.escape(meta["prefix"]) + attribute_kinds())
        remove_helper(meta)

    def sequence_problem(self, meta):
        """Why Fit Cage to Sequence cannot use this binding (it solves a linear system in the cage), or None."""
        if has_face_terms(meta):
            return ("is bound with Green coordinates, whose face terms are not linear in the cage: rebind with "
                    "Projected Harmonic (the default) to fit a sequence")
        return None


def attribute_kinds() -> str:
    """A regular expression of what follows a namespace in the name of any storage's mesh attribute (a
    kind ending in "_" is numbered: "w_<l>")."""
    kinds = sorted({k for s in REGISTRY.values() for k in s.kinds})
    return "(" + "|".join(re.escape(k) + (r"\d+" if k.endswith("_") else "") for k in kinds) + ")"


def has_face_terms(meta) -> bool:
    """Whether the binding carries face terms (Green coordinates'): a property of the binding, whichever
    storage holds it."""
    return "cage_triangles" in meta


def method_uses_grid(meta) -> bool:
    """Whether the binding's method solves on a grid (so its resolution means something)."""
    return any(m["name"].upper() == meta.get("method") and m["grid"] for m in core.METHODS)


def helper_object(obj, name, points, triangles=None):
    """A hidden object in the mesh's collections (so appending the mesh brings it along) holding ``points``
    (and the ``triangles`` over them), never drawn: a binding's data only."""
    data = bpy.data.meshes.new(name)
    if triangles is None:
        data.vertices.add(len(points))
        data.vertices.foreach_set("co", np.ascontiguousarray(points, dtype=np.float32).ravel())
    else:
        data.from_pydata([tuple(p) for p in points], [], [tuple(t) for t in triangles])
    return hidden_object(obj, name, data)


def hidden_object(beside, name, data):
    """A new object of ``data`` in ``beside``'s collections, hidden, unselectable and not rendered."""
    holder = bpy.data.objects.new(name, data)
    for collection in beside.users_collection:
        collection.objects.link(holder)
    holder.hide_viewport = holder.hide_render = holder.hide_select = True
    return holder


def helper(meta):
    """The binding's hidden helper object (named by its metadata's "nodes_object"), or None."""
    name = meta.get("nodes_object")
    return None if name is None else bpy.data.objects.get(name)


def helper_mesh(meta):
    """The helper object's mesh; ValueError if the object is gone."""
    holder = helper(meta)
    if holder is None:
        raise ValueError(f"the binding's hidden object '{meta.get('nodes_object')}' is missing: rebind")
    return holder.data


def remove_helper(meta) -> None:
    """The binding's hidden object and its mesh go with the binding."""
    remove_object(helper(meta))


def remove_object(holder) -> None:
    """A hidden object (None: nothing) and its mesh where nothing else uses it."""
    if holder is not None:
        data = holder.data
        bpy.data.objects.remove(holder)
        if data is not None and data.users == 0:
            bpy.data.meshes.remove(data)


def write_face_rest(faces_mesh, rest_cage, triangles) -> None:
    """Each rest triangle's (|u|², |v|², u·v) and 1 / (sqrt(8) area), for its stretch in the tree."""
    a, b, c = (rest_cage[triangles[:, k]] for k in range(3))
    u, v = b - a, c - a
    area = 0.5 * np.linalg.norm(np.cross(u, v), axis=1)
    scale = np.where(area > 0, 1.0 / (np.sqrt(8.0) * np.maximum(area, 1e-300)), 0.0)
    attributes.write_vector(faces_mesh, FACE_REST, np.stack([(u * u).sum(1), (v * v).sum(1), (u * v).sum(1)], 1), "FACE")
    faces_mesh.attributes.new(FACE_SCALE, "FLOAT", "FACE").data.foreach_set(
        "value", np.ascontiguousarray(scale, dtype=np.float32))


def face_terms(psi, faces_mesh, meta):
    """The core's FaceTerms: the face coordinates ``psi`` (N, T), the cage's triangles as the bind oriented
    them (the faces of the hidden mesh, in order) and the rest cage."""
    corners = np.empty(3 * len(faces_mesh.polygons), dtype=np.int32)
    faces_mesh.polygons.foreach_get("vertices", corners)   # every face a triangle
    rest = np.array(list(meta["rest_cage"]), dtype=np.float64).reshape(-1, 3)
    return core.FaceTerms(psi, corners.reshape(-1, 3).astype(np.uint32), rest)
