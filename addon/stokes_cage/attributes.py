"""Point attributes in and out as NumPy arrays: the few shapes every storage writes (one float per column,
columns packed three to a vector, a vector per point, a vertex's grid cell). No storage knows another's
layout; they all write through these. No bpy here (a mesh's own methods only)."""
import numpy as np

from .names import GRID_COEFF, GRID_CORNERS, GRID_INDEX, WEIGHT


def write_columns(mesh, values: np.ndarray, name: str, kind: str = "FLOAT") -> None:
    """One point attribute "<name><l>" per column l of ``values`` (N, K): FLOAT, or INT with kind="INT"."""
    dtype = np.int32 if kind == "INT" else np.float32
    for l in range(values.shape[1]):
        mesh.attributes.new(f"{name}{l}", kind, "POINT").data.foreach_set(
            "value", np.ascontiguousarray(values[:, l], dtype=dtype))


def read_columns(mesh, count: int, name: str, kind: str = "FLOAT") -> np.ndarray:
    """The columns write_columns wrote, (N, count) float32 (int32 with kind="INT")."""
    dtype = np.int32 if kind == "INT" else np.float32
    n = len(mesh.vertices)
    out, buf = np.empty((n, count), dtype=dtype), np.empty(n, dtype=dtype)
    for l in range(count):
        mesh.attributes[f"{name}{l}"].data.foreach_get("value", buf)
        out[:, l] = buf
    return out


def read_weights(mesh, cage_vertices: int, prefix: str) -> np.ndarray:
    """Dense weights "<prefix>w_<l>", (N, C) float32."""
    return read_columns(mesh, cage_vertices, prefix + WEIGHT)


def write_vector(mesh, name: str, values: np.ndarray, domain: str = "POINT") -> None:
    """A FLOAT_VECTOR attribute (one row of ``values`` per element of ``domain``)."""
    mesh.attributes.new(name, "FLOAT_VECTOR", domain).data.foreach_set(
        "vector", np.ascontiguousarray(values, dtype=np.float32).ravel())


def read_vector(mesh, name: str) -> np.ndarray:
    """A FLOAT_VECTOR attribute, (N, 3) float64."""
    out = np.empty(len(mesh.attributes[name].data) * 3, dtype=np.float32)
    mesh.attributes[name].data.foreach_get("vector", out)
    return out.reshape(-1, 3).astype(np.float64)


def write_lanes(mesh, weights: np.ndarray, name: str, domain: str = "POINT") -> None:
    """Weights (M, H) as ceil(H / 3) vector attributes "<name><m>" = columns 3m, 3m + 1, 3m + 2 (zero past H)
    on ``domain``: the tree multiplies three handles at a time."""
    m, c = weights.shape
    for g in range((c + 2) // 3):
        lanes = np.zeros((m, 3), dtype=np.float32)
        block = weights[:, 3 * g:3 * g + 3]
        lanes[:, :block.shape[1]] = block
        mesh.attributes.new(f"{name}{g}", "FLOAT_VECTOR", domain).data.foreach_set("vector", lanes.ravel())


def read_lanes(mesh, handles: int, name: str, unpacked: str = "", domain: str = "POINT") -> np.ndarray:
    """The weights write_lanes wrote, (M, H) float32; data from before the packing holds one float per
    handle, "<unpacked><l>", and reads as well."""
    if f"{name}0" not in mesh.attributes:
        return read_columns(mesh, handles, unpacked)
    m = len(mesh.edges if domain == "EDGE" else mesh.vertices)
    w = np.empty((m, 3 * ((handles + 2) // 3)), dtype=np.float32)
    buf = np.empty(3 * m, dtype=np.float32)
    for g in range(w.shape[1] // 3):
        mesh.attributes[f"{name}{g}"].data.foreach_get("vector", buf)
        w[:, 3 * g:3 * g + 3] = buf.reshape(m, 3)
    return w[:, :handles]


def write_cells(mesh, corners: np.ndarray, coefficients: np.ndarray, prefix: str) -> None:
    """Each vertex's 8 grid nodes "<prefix>g_<k>" and trilinear coefficients "<prefix>s_<k>"."""
    write_columns(mesh, corners, prefix + GRID_INDEX, "INT")
    write_columns(mesh, coefficients, prefix + GRID_COEFF)


def read_cells(mesh, prefix: str):
    """What write_cells wrote: (corners (N, 8) int32, coefficients (N, 8) float64)."""
    return (read_columns(mesh, GRID_CORNERS, prefix + GRID_INDEX, "INT"),
            read_columns(mesh, GRID_CORNERS, prefix + GRID_COEFF).astype(np.float64))


def remove_matching(mesh, pattern: str) -> int:
    """Removes every attribute whose whole name matches the regular expression ``pattern``; their count."""
    import re
    names = [a.name for a in mesh.attributes if re.fullmatch(pattern, a.name)]
    for name in names:
        mesh.attributes.remove(mesh.attributes[name])
    return len(names)
