"""The grid deformers: p' = p + Σ_k s_k D(g_k), with D_j = Σ_l u_l(j) c'_l − Σ_l u_l(j) c_l per grid node.

The node pass builds D as one field over the M nodes, three cage vertices per multiply-add (the node
weights are packed that way, ``x_<m>``), and stores it on the nodes; the vertex pass gathers each vertex's
8 nodes. With face terms (Green coordinates) D also takes Σ_j ψ_j(node) s_j n'_j, and the nodes are loose
points of the hidden triangles mesh after the cage's own (faces.py)."""
from . import faces, forwarding, interface, object_geometry, offset_by, tree
from .lanes import CAGE_LANES, cage_lanes, gather, node_pass
from ..names import GREEN_FACE_LANES, GREEN_TREE_NAME, GRID_LANES, GRID_TREE_NAME, NAMESPACE, REST

GRID_TREE_VERSION = 3
# The hidden vertices-only object of the grid nodes: the modifier input's name and description.
NODES_HELPER = ("Nodes", "The hidden object holding this binding's grid nodes (set by Bind)")


def ensure_tree(cage_vertices: int, triangles=None):
    """The grid deformer for this cage size (with ``triangles``: with that many face terms). The nodes'
    attribute names are fixed (the hidden object is this binding's own), so one tree serves every binding
    of the size."""
    if triangles is None:
        name, version, helper = f"{GRID_TREE_NAME} {cage_vertices}", GRID_TREE_VERSION, NODES_HELPER
        core = f"{GRID_TREE_NAME} Core {cage_vertices}"
    else:
        name, version, helper = (f"{GREEN_TREE_NAME} Grid {cage_vertices}x{triangles}", faces.GREEN_TREE_VERSION,
                                 faces.FACES_HELPER)
        core = f"{GREEN_TREE_NAME} Grid Core {cage_vertices}x{triangles}"
    made, current = tree(name, version)
    if current:
        return made
    return forwarding(made, _core(core, version, helper, cage_vertices, triangles), helper)


def _core(name, version, helper, cage_vertices, triangles):
    made, current = tree(name, version)
    if current:
        return made
    interface(made, helper)
    gi, go = made.nodes.new("NodeGroupInput"), made.nodes.new("NodeGroupOutput")
    if triangles is None:
        cage = object_geometry(made, gi.outputs["Cage"], "RELATIVE")
        # Only the nodes' attributes are read, never their positions: the nodes object's transform is moot.
        nodes = object_geometry(made, gi.outputs[helper[0]], "ORIGINAL")
        terms = [(cage_lanes(made, cage), cage_vertices, NAMESPACE + GRID_LANES, CAGE_LANES, "POINT")]
    else:
        vertex_lanes, face_lanes, nodes = faces.stretched_normals(made, gi)
        terms = [(vertex_lanes, cage_vertices, NAMESPACE + GRID_LANES, CAGE_LANES, "POINT"),
                 (face_lanes, triangles, NAMESPACE + GREEN_FACE_LANES, faces.FACE_LANES, "FACE")]
    offset_by(made, gi, go, gather(made, gi, node_pass(made, nodes, terms, NAMESPACE + REST)))
    return made
