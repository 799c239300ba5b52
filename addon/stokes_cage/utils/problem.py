"""Which cage elements an error names, as selection masks: the fields a StokesCageError carries (``edge``,
``face``, ``vertices``: the hole's boundary loop) become vertex, edge and face selections for Edit Mode."""
import numpy as np


def selection(error, vertex_count: int, edges: np.ndarray, face_vertices: list):
    """(select_vertex (V,), select_edge (E,), select_face (F,)) bool masks for what ``error`` names on a cage
    with ``edges`` (E, 2) and faces ``face_vertices`` (lists of indices), or None if it names no edge or face
    of this cage."""
    edge, face = getattr(error, "edge", None), getattr(error, "face", None)
    n_e, n_f = len(edges), len(face_vertices)
    sel_v, sel_e, sel_f = np.zeros(vertex_count, bool), np.zeros(n_e, bool), np.zeros(n_f, bool)
    if edge is not None:
        a, b = int(edge[0]), int(edge[1])
        if max(a, b) >= vertex_count:
            return None
        sel_v[[a, b]] = True
        if getattr(error, "kind", "") == "open_edge":  # the whole boundary loop of the hole
            loop = [int(i) for i in getattr(error, "vertices", ()) if int(i) < vertex_count]
            sel_v[loop] = True
        if n_e:
            edges = np.asarray(edges).reshape(-1, 2)
            sel_e[sel_v[edges[:, 0]] & sel_v[edges[:, 1]]] = True
        return sel_v, sel_e, sel_f
    if face is not None:
        if int(face) >= n_f:
            return None
        sel_f[int(face)] = True
        sel_v[list(face_vertices[int(face)])] = True
        return sel_v, sel_e, sel_f
    return None
