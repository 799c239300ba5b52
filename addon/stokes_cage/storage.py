"""A mesh's bindings: their metadata, whether each still fits, and what each stores, read through the
storage registry (storages/), which knows where each storage keeps its weights.

A mesh may be bound to several cages (layered: a body cage and a small face cage); binding k in slot k owns
a namespace ``P`` = ``.sc_`` for slot 0 (the names of a single binding, as ever) and ``.sc<k>_`` after it,
which prefixes every attribute it writes on the mesh. ``obj["stokes_cage"]`` (slot 0) or
``obj["stokes_cage.<k>"]`` holds its metadata: what was bound to what, with which options, the storage's
tag (``storage``), the rest cage, the counts to detect a needed rebind, its hidden helper object
(``nodes_object``) if it has one, its face terms' triangle count (``cage_triangles``, Green coordinates')
if it has them; ``format`` versions it (1: Green coordinates were the storage "GREEN"; still read).

Everything is plain Blender data, so the file evaluates and renders without the add-on.
"""
import re

import numpy as np

from . import attributes, storages
from .names import FORMAT, META, NAMESPACE

_META_KEY = re.compile(rf"^{re.escape(META)}(\.(\d+))?$")
# What follows a binding's namespace in the names of the attributes any storage writes.
_KIND = storages.attribute_kinds()
_OURS = r"\.sc\d*_" + _KIND   # any binding's namespace, then a kind


def namespace(slot: int) -> str:
    return NAMESPACE if slot == 0 else f".sc{slot}_"


def meta_key(slot: int) -> str:
    return META if slot == 0 else f"{META}.{slot}"


def _owner(obj_or_mesh, meta):
    """The bound object: given, or found by its mesh (scripts written for per-vertex storages pass the
    mesh; a field binding needs the object's transform)."""
    if hasattr(obj_or_mesh, "matrix_world"):
        return obj_or_mesh
    import bpy
    for o in bpy.data.objects:
        if o.data == obj_or_mesh and o.get(meta.get("key", META)) is not None:
            return o
    raise ValueError("no object uses this mesh with this binding: pass the object")


def read_dense_weights(obj, meta: dict) -> np.ndarray:
    """The stored weights as a dense (N, C) float64 matrix, whichever storage the bind used (grid storage:
    each vertex's row interpolated from its cell's nodes, as the deformer does; with face terms, the vertex
    coordinates)."""
    return storages.of(meta).dense_weights(_owner(obj, meta), meta)


def read_face_terms(obj, meta: dict):
    """The core's FaceTerms of a binding with face terms (Green coordinates'), else None."""
    return storages.of(meta).face_terms(_owner(obj, meta), meta)


def read_rest(obj, meta: dict) -> np.ndarray:
    """Every vertex's rest term Σ_l w_l c_l (+ Σ ψ n with face terms), (N, 3) float64, whichever storage."""
    return storages.of(meta).rest(_owner(obj, meta), meta)


def read_influence(obj, meta: dict, vertices) -> np.ndarray:
    """The sum of the stored weights of these cage vertices at every mesh vertex, (N,)."""
    obj = _owner(obj, meta)
    if not len(vertices):
        return np.zeros(len(obj.data.vertices))
    return storages.of(meta).influence(obj, meta, vertices)


def describe(meta: dict) -> str:
    """Where a binding's weights live, for its box in the panel: "grid 64 (9,037 nodes)"; a storage this
    add-on does not know (a newer one's) is named, not raised: the panel draws on every redraw."""
    try:
        return storages.of(meta).describe(meta)
    except ValueError:
        return f"storage '{meta.get('storage')}' of a newer Stokes Cage"


def sequence_problem(meta: dict):
    """Why Fit Cage to Sequence cannot use this binding, or None."""
    try:
        return storages.of(meta).sequence_problem(meta)
    except ValueError as e:
        return str(e)


def read_weights(mesh, cage_vertices: int, prefix: str = NAMESPACE) -> np.ndarray:
    """Dense storage's weights "<prefix>w_<l>", (N, C) float32."""
    return attributes.read_weights(mesh, cage_vertices, prefix)


def remove_weights(mesh, prefix=None) -> int:
    """Removes one binding's attributes (its namespace), or every binding's with prefix None."""
    return attributes.remove_matching(mesh, _OURS if prefix is None else re.escape(prefix) + _KIND)


def bindings(obj) -> list:
    """Every binding's metadata on obj, by slot, each with its "slot", "prefix" and metadata "key"."""
    out = []
    for key in obj.keys():
        match = _META_KEY.match(key)
        if match is None:
            continue
        slot = int(match.group(2) or 0)
        m = dict(obj[key])
        m.setdefault("prefix", namespace(slot))
        m.update(slot=slot, key=key)
        out.append(m)
    return sorted(out, key=lambda m: m["slot"])


def is_bound(obj) -> bool:
    return any(_META_KEY.match(k) for k in obj.keys())


def metadata(obj, cage=None):
    """The binding to the cage named ``cage``, or the first binding; None if there is none."""
    for m in bindings(obj):
        if cage is None or m.get("cage") == cage:
            return m
    return None


def free_slot(obj, cage_name: str) -> int:
    """The slot a bind to this cage writes: its existing binding's (a rebind), else the lowest free one."""
    taken = {m["slot"]: m.get("cage") for m in bindings(obj)}
    for slot, name in taken.items():
        if name == cage_name:
            return slot
    return next(k for k in range(len(taken) + 1) if k not in taken)


def binding_problem(obj, meta=None):
    """None if the binding (``meta``, default the first) still fits, else a sentence saying what changed
    (a rebind is needed)."""
    m = metadata(obj) if meta is None else meta
    if m is None:
        return None
    if m.get("format", 0) > FORMAT:
        return (f"bound by a newer Stokes Cage (format {m.get('format')}); it still evaluates, but update the "
                "add-on to rebind or bake")
    try:
        kind = storages.of(m)
    except ValueError as e:
        return str(e)
    problem = kind.problem(obj, m)
    if problem:
        return problem
    import bpy
    cage = bpy.data.objects.get(m.get("cage", ""))
    if cage is None:
        return f"the cage '{m.get('cage')}' no longer exists: pick a cage and rebind"
    if cage.type != "MESH" or len(cage.data.vertices) != m.get("cage_vertices"):
        return f"the cage has {len(cage.data.vertices)} vertices, it had {m.get('cage_vertices')} at bind: rebind"
    # The deformer samples the *evaluated* cage by vertex index: a modifier that adds or removes
    # vertices (Subdivision, Wireframe, Remesh, ...) scrambles it.
    ev = cage.evaluated_get(bpy.context.evaluated_depsgraph_get())
    n = len(ev.data.vertices) if ev.type == "MESH" else -1
    if n != len(cage.data.vertices):
        changers = [md.name for md in cage.modifiers if md.show_viewport and md.type not in DEFORM_ONLY]
        return (f"a modifier on the cage ({', '.join(changers) or 'one of them'}) changes its vertex count "
                f"({len(cage.data.vertices)} -> {n}); the deformer needs the cage's own vertices: switch it off "
                "or move it to a copy of the cage")
    return None


# Cage modifiers that move vertices without changing their number (safe under the deformer).
DEFORM_ONLY = {"ARMATURE", "CAST", "CURVE", "DISPLACE", "HOOK", "LAPLACIANDEFORM", "LATTICE", "MESH_DEFORM",
               "SHRINKWRAP", "SIMPLE_DEFORM", "SMOOTH", "CORRECTIVE_SMOOTH", "LAPLACIANSMOOTH", "SURFACE_DEFORM",
               "WARP", "WAVE", "MESH_CACHE", "MESH_SEQUENCE_CACHE", "NODES"}
