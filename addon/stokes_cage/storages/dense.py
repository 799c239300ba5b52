"""Dense storage: every weight of every vertex on the mesh, in the binding's namespace ``P``:
- ``P w_<l>``, a FLOAT per cage vertex l, and ``P rest`` = Σ_l w_l c_l at bind time (the offset form's rest
  term); the repeat-zone deformer (nodes/zone.py);
- with face terms (Green coordinates): the vertex coordinates packed three to a vector, ``P x_<m>``, the
  face coordinates ``P y_<m>`` and ``P rest`` = Σ φ c + Σ ψ n; the cage's triangles on a hidden mesh
  (``names.green_faces_name``) with each triangle's rest edge data; nodes/faces.py's deformer."""
import numpy as np

from .. import attributes
from ..names import GREEN_FACE_LANES, GRID_LANES, REST, WEIGHT, green_faces_name
from ..nodes import faces as faces_tree, zone
from .base import (Storage, Written, face_terms, has_face_terms, helper_mesh, helper_object, method_uses_grid,
                   write_face_rest)


class Dense(Storage):
    tag, label, description = "DENSE", "Dense", "Every weight of every vertex (exact)"
    order, fallback = 0, True
    kinds = (WEIGHT, GRID_LANES, GREEN_FACE_LANES, REST)

    def write(self, obj, cage, result, cage_local, prefix, options):
        mesh, phi, faces = obj.data, result.weights, result.faces
        if faces is None:
            attributes.write_columns(mesh, phi, prefix + WEIGHT)
            attributes.write_vector(mesh, prefix + REST, phi @ cage_local)
            return Written(zone.ensure_tree())
        triangles = np.asarray(faces.triangles, dtype=np.int64)
        holder = helper_object(obj, green_faces_name(obj.name, cage.name), cage_local, triangles)
        attributes.write_lanes(mesh, phi, prefix + GRID_LANES)
        attributes.write_lanes(mesh, faces.weights, prefix + GREEN_FACE_LANES)
        attributes.write_vector(mesh, prefix + REST, phi @ cage_local + faces.weights @ faces.vectors(cage_local))
        write_face_rest(holder.data, cage_local, triangles)
        return Written(faces_tree.ensure_tree(len(cage_local), len(triangles)),
                       {faces_tree.FACES_HELPER[0]: holder},
                       dict(nodes_object=holder.name, cage_triangles=len(triangles)))

    def dense_weights(self, obj, meta):
        mesh = obj.data
        c, prefix = int(meta["cage_vertices"]), meta["prefix"]
        if has_face_terms(meta):   # the vertex coordinates φ (the face terms are not weights)
            return attributes.read_lanes(mesh, c, prefix + GRID_LANES, prefix + WEIGHT).astype(np.float64)
        return attributes.read_weights(mesh, c, prefix).astype(np.float64)

    def face_terms(self, obj, meta):
        mesh = obj.data
        if not has_face_terms(meta):
            return None
        faces_mesh = helper_mesh(meta)
        psi = attributes.read_lanes(mesh, len(faces_mesh.polygons), meta["prefix"] + GREEN_FACE_LANES,
                                    meta["prefix"] + WEIGHT)
        return face_terms(psi.astype(np.float64), faces_mesh, meta)

    def influence(self, obj, meta, vertices):
        mesh = obj.data
        if has_face_terms(meta):
            return super().influence(obj, meta, vertices)
        out, buf = np.zeros(len(mesh.vertices)), np.empty(len(mesh.vertices), dtype=np.float32)
        for v in vertices:   # only the attributes of the chosen cage vertices
            mesh.attributes[f"{meta['prefix']}{WEIGHT}{v}"].data.foreach_get("value", buf)
            out += buf
        return out

    def describe(self, meta):
        # Methods without a grid (Green coordinates' closed form, mean value coordinates) have no resolution.
        return f"dense, resolution {meta.get('resolution')}" if method_uses_grid(meta) else "dense"
