"""Where a binding lives in the .blend: weight attributes on the mesh, the rest term, metadata on the object.

Everything is plain Blender data, so the file evaluates and renders without the add-on. A mesh may be
bound to several cages (layered: a body cage and a small face cage); binding k in slot k owns a namespace
``P`` = ``.sc_`` for slot 0 (the names of a single binding, as ever) and ``.sc<k>_`` after it:
- ``P w_<l>``: FLOAT point attribute per cage vertex l (hidden from the attribute list by the dot)
- ``P rest``: FLOAT_VECTOR point attribute, Σ_l w_l c_l at bind time (the offset form's rest term)
- ``P i_<j>``, ``P t_<j>``: with top-k storage, the j-th index and weight instead of ``P w_<l>``
- ``P g_<k>``, ``P s_<k>``: with grid storage, the k-th node of the vertex's grid cell and its trilinear
  coefficient, instead of ``P w_<l>`` and ``P rest``; the nodes' weights ``w_<l>`` and rest term ``rest``
  are point attributes of a hidden vertices-only object (``names.grid_nodes_name``), one vertex per node
- Green coordinates: ``P x_<m>`` and ``P y_<m>``, the vertex and face coordinates packed three to a vector,
  and ``P rest``; the cage's triangles on a hidden mesh (``names.green_faces_name``) with each triangle's
  rest edge data. Through the grid (metadata ``grid_nodes``), the mesh holds only ``P g_<k>`` and ``P s_<k>``
  and the nodes are loose points of that hidden mesh after the cage's own, with ``x_``, ``y_`` and ``rest``
- ``obj["stokes_cage"]`` (slot 0) or ``obj["stokes_cage.<k>"]``: what was bound to what, with which
  options, the rest cage, and the counts to detect a needed rebind; ``FORMAT`` versions it.
"""
import re

import numpy as np

from . import core

from .names import (FACE_REST, FACE_SCALE, FORMAT, GREEN_FACE_LANES, GRID_COEFF, GRID_CORNERS, GRID_INDEX,
                    GRID_LANES, META, NAMESPACE, REST, TOPK_INDEX, TOPK_WEIGHT, WEIGHT)

_META_KEY = re.compile(rf"^{re.escape(META)}(\.(\d+))?$")
# What follows a binding's namespace in its attribute names.
_KIND = rf"({WEIGHT}\d+|{TOPK_INDEX}\d+|{TOPK_WEIGHT}\d+|{GRID_INDEX}\d+|{GRID_COEFF}\d+|{GRID_LANES}\d+|{GREEN_FACE_LANES}\d+|{REST})"
_OURS = re.compile(r"^\.sc\d*_" + _KIND + "$")


def namespace(slot: int) -> str:
    return NAMESPACE if slot == 0 else f".sc{slot}_"


def meta_key(slot: int) -> str:
    return META if slot == 0 else f"{META}.{slot}"


def write_weights(mesh, weights: np.ndarray, rest_term: np.ndarray, prefix: str = NAMESPACE) -> None:
    attrs = mesh.attributes
    for l in range(weights.shape[1]):
        a = attrs.new(f"{prefix}{WEIGHT}{l}", "FLOAT", "POINT")
        a.data.foreach_set("value", np.ascontiguousarray(weights[:, l], dtype=np.float32))
    r = attrs.new(f"{prefix}{REST}", "FLOAT_VECTOR", "POINT")
    r.data.foreach_set("vector", np.ascontiguousarray(rest_term, dtype=np.float32).ravel())


def write_topk(mesh, idx: np.ndarray, w: np.ndarray, rest_term: np.ndarray, prefix: str = NAMESPACE) -> None:
    attrs = mesh.attributes
    for j in range(idx.shape[1]):
        attrs.new(f"{prefix}{TOPK_INDEX}{j}", "INT", "POINT").data.foreach_set("value", np.ascontiguousarray(idx[:, j]))
        attrs.new(f"{prefix}{TOPK_WEIGHT}{j}", "FLOAT", "POINT").data.foreach_set(
            "value", np.ascontiguousarray(w[:, j], dtype=np.float32))
    attrs.new(f"{prefix}{REST}", "FLOAT_VECTOR", "POINT").data.foreach_set(
        "vector", np.ascontiguousarray(rest_term, dtype=np.float32).ravel())


def write_grid(mesh, nodes_mesh, corners: np.ndarray, coefficients: np.ndarray, node_weights: np.ndarray,
               node_rest: np.ndarray, prefix: str = NAMESPACE) -> None:
    """Grid storage: each vertex's 8 nodes and coefficients on the mesh; on ``nodes_mesh`` (one vertex per
    node, already sized) every node's weights and rest term Σ_l u_l c_l."""
    _write_cells(mesh, corners, coefficients, prefix)
    write_lanes(nodes_mesh, node_weights)
    r = nodes_mesh.attributes.new(NAMESPACE + REST, "FLOAT_VECTOR", "POINT")
    r.data.foreach_set("vector", np.ascontiguousarray(node_rest, dtype=np.float32).ravel())


def _write_cells(mesh, corners: np.ndarray, coefficients: np.ndarray, prefix: str) -> None:
    """Each vertex's 8 grid nodes ``P g_<k>`` and trilinear coefficients ``P s_<k>`` (what
    _corners_and_coefficients reads back)."""
    attrs = mesh.attributes
    for k in range(GRID_CORNERS):
        attrs.new(f"{prefix}{GRID_INDEX}{k}", "INT", "POINT").data.foreach_set(
            "value", np.ascontiguousarray(corners[:, k], dtype=np.int32))
        attrs.new(f"{prefix}{GRID_COEFF}{k}", "FLOAT", "POINT").data.foreach_set(
            "value", np.ascontiguousarray(coefficients[:, k], dtype=np.float32))


def write_lanes(mesh, weights: np.ndarray, name: str = NAMESPACE + GRID_LANES) -> None:
    """Weights (M, H) as ceil(H / 3) vector attributes "<name><m>" = columns 3m, 3m + 1, 3m + 2 (zero past H)."""
    m, c = weights.shape
    for g in range((c + 2) // 3):
        lanes = np.zeros((m, 3), dtype=np.float32)
        block = weights[:, 3 * g:3 * g + 3]
        lanes[:, :block.shape[1]] = block
        mesh.attributes.new(f"{name}{g}", "FLOAT_VECTOR", "POINT").data.foreach_set("vector", lanes.ravel())


def read_lanes(mesh, handles: int, name: str = NAMESPACE + GRID_LANES) -> np.ndarray:
    """The weights write_lanes wrote, (M, H) float32; a nodes object from before the packing holds "w_<l>"."""
    if f"{name}0" not in mesh.attributes:
        return read_weights(mesh, handles)
    m = len(mesh.vertices)
    w = np.empty((m, 3 * ((handles + 2) // 3)), dtype=np.float32)
    buf = np.empty(3 * m, dtype=np.float32)
    for g in range(w.shape[1] // 3):
        mesh.attributes[f"{name}{g}"].data.foreach_get("vector", buf)
        w[:, 3 * g:3 * g + 3] = buf.reshape(m, 3)
    return w[:, :handles]


def write_green(mesh, faces_mesh, phi: np.ndarray, psi: np.ndarray, rest_term: np.ndarray, rest_cage: np.ndarray,
                triangles: np.ndarray, prefix: str = NAMESPACE) -> None:
    """Green storage: the vertex and face coordinates packed on the mesh with the rest term Σ φ c + Σ ψ n;
    on ``faces_mesh`` (the cage's triangles, already built) each triangle's rest edge data for its stretch."""
    write_lanes(mesh, phi, prefix + GRID_LANES)
    write_lanes(mesh, psi, prefix + GREEN_FACE_LANES)
    mesh.attributes.new(prefix + REST, "FLOAT_VECTOR", "POINT").data.foreach_set(
        "vector", np.ascontiguousarray(rest_term, dtype=np.float32).ravel())
    _write_face_rest(faces_mesh, rest_cage, triangles)


def write_green_grid(mesh, faces_mesh, grid, rest_cage: np.ndarray, triangles: np.ndarray, rest_faces: np.ndarray,
                     prefix: str = NAMESPACE) -> None:
    """Green coordinates through the grid: each vertex's 8 nodes and coefficients on the mesh (its corners
    offset by the cage's C points, which come first on ``faces_mesh``); on ``faces_mesh``, whose loose
    points after those are the nodes, every node's φ and ψ packed and its rest term Σ φ c + Σ ψ n (zero on
    the cage's own points), and each triangle's rest edge data."""
    c = len(rest_cage)
    _write_cells(mesh, grid.corners.astype(np.int64) + c, grid.coefficients, prefix)

    def padded(rows):
        return np.vstack([np.zeros((c, rows.shape[1])), rows])
    write_lanes(faces_mesh, padded(grid.node_weights))
    write_lanes(faces_mesh, padded(grid.node_face_weights), NAMESPACE + GREEN_FACE_LANES)
    rest = padded(grid.node_weights @ rest_cage + grid.node_face_weights @ rest_faces)
    faces_mesh.attributes.new(NAMESPACE + REST, "FLOAT_VECTOR", "POINT").data.foreach_set(
        "vector", np.ascontiguousarray(rest, dtype=np.float32).ravel())
    _write_face_rest(faces_mesh, rest_cage, triangles)


def _write_face_rest(faces_mesh, rest_cage, triangles) -> None:
    """Each rest triangle's (|u|², |v|², u·v) and 1 / (sqrt(8) area), for its stretch in the tree."""
    a, b, c = (rest_cage[triangles[:, k]] for k in range(3))
    u, v = b - a, c - a
    rest = np.stack([(u * u).sum(1), (v * v).sum(1), (u * v).sum(1)], axis=1)
    area = 0.5 * np.linalg.norm(np.cross(u, v), axis=1)
    scale = np.where(area > 0, 1.0 / (np.sqrt(8.0) * np.maximum(area, 1e-300)), 0.0)
    faces_mesh.attributes.new(FACE_REST, "FLOAT_VECTOR", "FACE").data.foreach_set(
        "vector", np.ascontiguousarray(rest, dtype=np.float32).ravel())
    faces_mesh.attributes.new(FACE_SCALE, "FLOAT", "FACE").data.foreach_set(
        "value", np.ascontiguousarray(scale, dtype=np.float32))


def read_grid(mesh, meta: dict):
    """Grid storage back: the core's ``GridWeights`` (each vertex's 8 nodes and coefficients, the nodes'
    weights and positions) and the nodes' rest terms (M, 3); ValueError if the nodes object is gone."""
    nodes_mesh = _nodes_or_raise(meta)
    corners, coefficients = _corners_and_coefficients(mesh, meta.get("prefix", NAMESPACE))
    positions = np.empty(len(nodes_mesh.vertices) * 3, dtype=np.float32)
    nodes_mesh.vertices.foreach_get("co", positions)
    grid = core.GridWeights(corners, coefficients,
                            read_lanes(nodes_mesh, int(meta["cage_vertices"])).astype(np.float64),
                            positions.reshape(-1, 3).astype(np.float64))
    return grid, read_rest_term(nodes_mesh)


def read_green(mesh, meta: dict):
    """A Green binding back: its vertex coordinates (N, C) float64 and the core's ``FaceTerms`` (the face
    coordinates, the cage's triangles as the bind oriented them, the rest cage); through the grid, each
    vertex's coordinates interpolated from its cell's nodes, as the deformer does. ValueError if its
    triangles mesh is gone."""
    faces_mesh = _nodes_or_raise(meta)
    prefix = meta.get("prefix", NAMESPACE)
    c, t = int(meta["cage_vertices"]), len(faces_mesh.polygons)
    corners = np.empty(3 * t, dtype=np.int32)
    faces_mesh.polygons.foreach_get("vertices", corners)   # every face a triangle, in the bind's order
    rest = np.array(list(meta["rest_cage"]), dtype=np.float64).reshape(-1, 3)
    if meta.get("grid_nodes"):
        grid = _green_grid(mesh, faces_mesh, meta)
        phi, psi = grid.dense(), grid.dense(grid.node_face_weights)
    else:
        phi = read_lanes(mesh, c, prefix + GRID_LANES).astype(np.float64)
        psi = read_lanes(mesh, t, prefix + GREEN_FACE_LANES).astype(np.float64)
    return phi, core.FaceTerms(psi, corners.reshape(-1, 3).astype(np.uint32), rest)


def _corners_and_coefficients(mesh, prefix):
    n = len(mesh.vertices)
    corners, coefficients = np.empty((n, GRID_CORNERS), dtype=np.int32), np.empty((n, GRID_CORNERS), dtype=np.float32)
    ibuf, fbuf = np.empty(n, dtype=np.int32), np.empty(n, dtype=np.float32)
    for k in range(GRID_CORNERS):
        mesh.attributes[f"{prefix}{GRID_INDEX}{k}"].data.foreach_get("value", ibuf)
        mesh.attributes[f"{prefix}{GRID_COEFF}{k}"].data.foreach_get("value", fbuf)
        corners[:, k], coefficients[:, k] = ibuf, fbuf
    return corners, coefficients.astype(np.float64)


def _green_grid(mesh, faces_mesh, meta):
    """Green storage through the grid back as the core's GridWeights (with its face coordinates), the
    nodes renumbered past the cage's points they follow on the triangles mesh."""
    c, t = int(meta["cage_vertices"]), len(faces_mesh.polygons)
    corners, coefficients = _corners_and_coefficients(mesh, meta.get("prefix", NAMESPACE))
    positions = np.empty(len(faces_mesh.vertices) * 3, dtype=np.float32)
    faces_mesh.vertices.foreach_get("co", positions)
    phi = read_lanes(faces_mesh, c).astype(np.float64)[c:]
    psi = read_lanes(faces_mesh, t, NAMESPACE + GREEN_FACE_LANES).astype(np.float64)[c:]
    return core.GridWeights(corners - c, coefficients, phi, positions.reshape(-1, 3)[c:].astype(np.float64),
                            node_face_weights=psi)


def grid_nodes(meta):
    """The mesh of a grid binding's nodes object, or None (not grid storage, or the object is gone)."""
    import bpy
    ob = bpy.data.objects.get(meta.get("nodes_object", "")) if meta.get("storage") in HELPED else None
    return None if ob is None else ob.data


# Storages whose binding keeps a hidden helper object (named by the metadata's "nodes_object"): the grid
# nodes, or Green coordinates' cage triangles.
HELPED = ("GRID", "GREEN")


def remove_weights(mesh, prefix=None) -> int:
    """Removes one binding's attributes (its namespace), or every binding's with prefix None."""
    if prefix is None:
        names = [a.name for a in mesh.attributes if _OURS.match(a.name)]
    else:
        names = [a.name for a in mesh.attributes
                 if a.name.startswith(prefix) and re.fullmatch(_KIND, a.name[len(prefix):])]
    for name in names:
        mesh.attributes.remove(mesh.attributes[name])
    return len(names)


def read_weights(mesh, cage_vertices: int, prefix: str = NAMESPACE) -> np.ndarray:
    w = np.empty((len(mesh.vertices), cage_vertices), dtype=np.float32)
    buf = np.empty(len(mesh.vertices), dtype=np.float32)
    for l in range(cage_vertices):
        mesh.attributes[f"{prefix}{WEIGHT}{l}"].data.foreach_get("value", buf)
        w[:, l] = buf
    return w


def read_rest_term(mesh, prefix: str = NAMESPACE) -> np.ndarray:
    """The rest term Σ_l w_l c_l stored at bind time, (N, 3) float64 (of the grid nodes with grid storage:
    use ``read_rest``)."""
    rest = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.attributes[prefix + REST].data.foreach_get("vector", rest)
    return rest.reshape(-1, 3).astype(np.float64)


def read_rest(mesh, meta: dict) -> np.ndarray:
    """Every vertex's rest term Σ_l w_l c_l, (N, 3) float64, whichever storage the bind used."""
    prefix = meta.get("prefix", NAMESPACE)
    if meta.get("storage") == "GREEN" and meta.get("grid_nodes"):   # Σ φ c + Σ ψ n, interpolated
        faces_mesh = _nodes_or_raise(meta)
        node_rest = read_rest_term(faces_mesh)[int(meta["cage_vertices"]):]
        return _green_grid(mesh, faces_mesh, meta).gather(node_rest)
    if meta.get("storage") != "GRID":
        return read_rest_term(mesh, prefix)   # Green: Σ φ c + Σ ψ n, the rest of its offset form
    grid, node_rest = read_grid(mesh, meta)
    return grid.dense(node_rest)   # interpolated as the weights are


def _nodes_or_raise(meta):
    nodes_mesh = grid_nodes(meta)
    if nodes_mesh is None:
        raise ValueError(f"the grid binding's nodes object '{meta.get('nodes_object')}' is missing: rebind")
    return nodes_mesh


def read_dense_weights(mesh, meta: dict) -> np.ndarray:
    """The stored weights as a dense (N, C) float64 matrix, whichever storage the bind used (grid storage:
    each vertex's row interpolated from its cell's nodes, as the deformer does)."""
    c = int(meta["cage_vertices"])
    prefix = meta.get("prefix", NAMESPACE)
    if meta.get("storage") == "GRID":
        return read_grid(mesh, meta)[0].dense()
    if meta.get("storage") == "GREEN" and meta.get("grid_nodes"):   # φ interpolated (ψ is not needed)
        return _green_grid(mesh, _nodes_or_raise(meta), meta).dense()
    if meta.get("storage") == "GREEN":   # the vertex coordinates φ (the face terms are not weights)
        return read_lanes(mesh, c, prefix + GRID_LANES).astype(np.float64)
    if meta.get("storage") != "TOPK":
        return read_weights(mesh, c, prefix).astype(np.float64)
    n = len(mesh.vertices)
    w = np.zeros((n, c))
    idx, val = np.empty(n, dtype=np.int32), np.empty(n, dtype=np.float32)
    rows = np.arange(n)
    j = 0
    while f"{prefix}{TOPK_INDEX}{j}" in mesh.attributes:
        mesh.attributes[f"{prefix}{TOPK_INDEX}{j}"].data.foreach_get("value", idx)
        mesh.attributes[f"{prefix}{TOPK_WEIGHT}{j}"].data.foreach_get("value", val)
        np.add.at(w, (rows, idx), val)
        j += 1
    return w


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
    if m.get("storage") in HELPED and grid_nodes(m) is None:
        return f"the binding's hidden object '{m.get('nodes_object')}' was deleted: rebind"
    if obj.type != "MESH" or len(obj.data.vertices) != m.get("mesh_vertices"):
        return f"the mesh has {len(obj.data.vertices)} vertices, it had {m.get('mesh_vertices')} at bind: rebind"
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
