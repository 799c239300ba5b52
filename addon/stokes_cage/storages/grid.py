"""Grid storage: each vertex's grid cell on the mesh, its 8 nodes ``P g_<k>`` and trilinear coefficients
``P s_<k>`` (namespace ``P``); the nodes on a hidden object, one point each, holding their weights packed
three cage vertices to a vector (``.sc_x_<m>``, unprefixed: the object is this binding's own) and their
rest term ``.sc_rest`` = Σ_l u_l c_l. Nodes objects from before the packing hold ``.sc_w_<l>`` and still
read and evaluate. nodes/grid.py's deformer.

With face terms (Green coordinates: their closed form at the nodes) the hidden object is the mesh of the
cage's triangles (``names.green_faces_name``), whose points are the cage's own followed by the nodes, with
each node's face coordinates ``.sc_y_<m>`` too and a rest term Σ φ c + Σ ψ n (zero on the cage's points),
and each triangle's rest edge data; the cells' node indices count from past the cage's points."""
import numpy as np

from .. import attributes, core
from ..names import (GREEN_FACE_LANES, GRID_COEFF, GRID_INDEX, GRID_LANES, NAMESPACE, REST, WEIGHT,
                     green_faces_name, grid_nodes_name)
from ..nodes import faces as faces_tree, grid as grid_tree
from .base import Storage, Written, face_terms, has_face_terms, helper_mesh, helper_object, write_face_rest


class Grid(Storage):
    tag, label = "GRID", "Grid"
    description = ("Weights at the grid nodes the mesh's cells use, 8 per vertex interpolated (exact, far smaller "
                   "and faster on dense meshes; Green coordinates: their closed form at the nodes, within about "
                   "2e-3 of the mesh's size of it at resolution 48; mean value coordinates: dense)")
    order, per_vertex_default = 1, True
    kinds = (GRID_INDEX, GRID_COEFF)

    def form(self, method):
        return "grid" if method["grid"] or method["face_terms"] else "dense"

    def holds(self, result):
        return result.grid is not None

    def write(self, obj, cage, result, cage_local, prefix, options):
        grid, faces = result.grid, result.faces
        c = len(cage_local)
        if faces is None:
            first, triangles = 0, None
            holder = helper_object(obj, grid_nodes_name(obj.name, cage.name), grid.node_positions)
            helper_input = grid_tree.NODES_HELPER[0]
        else:   # the nodes are loose points after the cage's own
            first, triangles = c, np.asarray(faces.triangles, dtype=np.int64)
            holder = helper_object(obj, green_faces_name(obj.name, cage.name),
                                   np.vstack([cage_local, grid.node_positions]), triangles)
            helper_input = faces_tree.FACES_HELPER[0]
        attributes.write_cells(obj.data, grid.corners.astype(np.int64) + first, grid.coefficients, prefix)

        def padded(rows):
            return np.vstack([np.zeros((first, rows.shape[1])), rows]) if first else rows
        attributes.write_lanes(holder.data, padded(grid.node_weights), NAMESPACE + GRID_LANES)
        rest = grid.node_weights @ cage_local
        meta = dict(nodes_object=holder.name, grid_nodes=int(len(grid.node_weights)))
        if faces is not None:
            attributes.write_lanes(holder.data, padded(grid.node_face_weights), NAMESPACE + GREEN_FACE_LANES)
            rest = rest + grid.node_face_weights @ faces.vectors(cage_local)
            meta["cage_triangles"] = len(triangles)
        attributes.write_vector(holder.data, NAMESPACE + REST, padded(rest))
        if faces is not None:
            write_face_rest(holder.data, cage_local, triangles)
        tree = grid_tree.ensure_tree(c, None if faces is None else len(triangles))
        return Written(tree, {helper_input: holder}, meta)

    def grid(self, mesh, meta):
        """The core's GridWeights (each vertex's 8 nodes and coefficients, the nodes' weights, positions and,
        with face terms, face coordinates) and the nodes' rest terms (M, 3); ValueError if the hidden
        object is gone."""
        nodes_mesh = helper_mesh(meta)
        c = int(meta["cage_vertices"])
        first = c if has_face_terms(meta) else 0
        corners, coefficients = attributes.read_cells(mesh, meta["prefix"])
        positions = np.empty(len(nodes_mesh.vertices) * 3, dtype=np.float32)
        nodes_mesh.vertices.foreach_get("co", positions)

        def lanes(count, name):
            return attributes.read_lanes(nodes_mesh, count, NAMESPACE + name, NAMESPACE + WEIGHT)[first:].astype(np.float64)
        extra = {}
        if has_face_terms(meta):
            extra["node_face_weights"] = lanes(len(nodes_mesh.polygons), GREEN_FACE_LANES)
        grid = core.GridWeights(corners - first, coefficients, lanes(c, GRID_LANES),
                                positions.reshape(-1, 3)[first:].astype(np.float64), **extra)
        return grid, attributes.read_vector(nodes_mesh, NAMESPACE + REST)[first:]

    def dense_weights(self, obj, meta):
        return self.grid(obj.data, meta)[0].dense()   # each row interpolated from its cell's nodes

    def face_terms(self, obj, meta):
        if not has_face_terms(meta):
            return None
        grid = self.grid(obj.data, meta)[0]
        return face_terms(grid.dense(grid.node_face_weights), helper_mesh(meta), meta)

    def rest(self, obj, meta):
        grid, node_rest = self.grid(obj.data, meta)
        return grid.gather(node_rest)   # interpolated as the weights are

    def influence(self, obj, meta, vertices):
        grid, _ = self.grid(obj.data, meta)   # the chosen columns summed at the nodes, then interpolated
        return grid.dense(grid.node_weights[:, list(vertices)].sum(1, keepdims=True))[:, 0]

    def describe(self, meta):
        return f"grid {meta.get('resolution')} ({int(meta['grid_nodes']):,} nodes)"
