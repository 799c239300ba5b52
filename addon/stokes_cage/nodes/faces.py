"""Face terms (Green coordinates' Σ_j ψ_j s_j n'_j): the cage triangles' stretched normals computed in the
tree from the evaluated cage, and the deformer of a binding that keeps its vertex and face coordinates on
the mesh. The grid deformer (grid.py) takes the same face term at its nodes.

The triangles are a hidden mesh the modifier names (its Faces input), whose points start with the cage's
own, in order; each face holds its rest triangle's edge data, FACE_REST = (|u|², |v|², u·v) and
FACE_SCALE = 1 / (sqrt(8) area)."""
from . import (attribute_name, constant, forwarding, interface, math, named, object_geometry, offset_by,
               sample_index, store_vector, tree, vector_math)
from .lanes import CAGE_LANES, cage_lanes, lane_sum, packed
from ..names import FACE_REST, FACE_SCALE, GREEN_FACE_LANES, GREEN_TREE_NAME, GRID_LANES, REST

GREEN_TREE_VERSION = 2
# The hidden triangles mesh: the modifier input's name and description.
FACES_HELPER = ("Faces", "The hidden mesh of the cage's triangles of this binding (set by Bind)")
# Inside the tree (never saved): each triangle's stretched normal, and the same packed three to a vector.
FACE_LANES = (".sc_fx", ".sc_fy", ".sc_fz")
_FACE_VECTOR = ".sc_fv"


def stretched_normals(made, gi):
    """The evaluated cage's points packed per axis (CAGE_LANES), and the hidden triangles mesh with its
    points moved onto them, each triangle's stretched normal s_j n'_j packed on its faces (FACE_LANES):
    (cage lanes, face lanes, the triangles mesh as given)."""
    n, link = made.nodes, made.links.new
    vmath, fmath = vector_math(made), math(made)
    position = n.new("GeometryNodeInputPosition").outputs["Position"]
    index = n.new("GeometryNodeInputIndex").outputs["Index"]
    cage = object_geometry(made, gi.outputs["Cage"], "RELATIVE")
    faces = object_geometry(made, gi.outputs["Faces"], "ORIGINAL")
    moved = n.new("GeometryNodeSetPosition")
    link(faces, moved.inputs["Geometry"])
    link(sample_index(made, cage, position, index), moved.inputs["Position"])

    # Per triangle (its corners are 3j, 3j + 1, 3j + 2): u' and v', its stretch s against the rest triangle,
    # s = sqrt(|u'|² |v|² − 2 (u'·v')(u·v) + |v'|² |u|²) / (sqrt(8) area), and s n'.
    corners = []
    for k in range(3):
        corner = n.new("ShaderNodeMath")
        corner.operation = "MULTIPLY_ADD"
        link(index, corner.inputs[0])
        corner.inputs[1].default_value, corner.inputs[2].default_value = 3.0, float(k)
        vertex = n.new("GeometryNodeVertexOfCorner")
        link(corner.outputs["Value"], vertex.inputs["Corner Index"])
        at = n.new("GeometryNodeFieldAtIndex")
        at.data_type, at.domain = "FLOAT_VECTOR", "POINT"
        link(vertex.outputs["Vertex Index"], at.inputs["Index"])
        link(position, at.inputs["Value"])
        corners.append(at.outputs["Value"])
    u2, v2 = vmath("SUBTRACT", corners[1], corners[0]), vmath("SUBTRACT", corners[2], corners[0])
    rest = n.new("ShaderNodeSeparateXYZ")      # (|u|², |v|², u·v)
    link(named(made, "FLOAT_VECTOR", FACE_REST), rest.inputs[0])
    s2 = fmath("ADD", fmath("MULTIPLY", vmath("DOT_PRODUCT", u2, u2), rest.outputs["Y"]),
               fmath("MULTIPLY", vmath("DOT_PRODUCT", v2, v2), rest.outputs["X"]))
    s2 = fmath("SUBTRACT", s2, fmath("MULTIPLY", fmath("MULTIPLY", vmath("DOT_PRODUCT", u2, v2), rest.outputs["Z"]),
                                     constant(made, 2.0)))
    stretch = fmath("MULTIPLY", fmath("SQRT", fmath("MAXIMUM", s2, constant(made, 0.0))),
                    named(made, "FLOAT", FACE_SCALE))
    vector = vmath("SCALE", vmath("NORMALIZE", vmath("CROSS_PRODUCT", u2, v2)), scale=stretch)
    normals = store_vector(made, moved.outputs["Geometry"], _FACE_VECTOR, vector, "FACE")

    vertex_lanes = cage_lanes(made, cage, position)
    face_lanes = packed(made, normals, "FACE", named(made, "FLOAT_VECTOR", _FACE_VECTOR), FACE_LANES)
    return vertex_lanes, face_lanes, faces


def ensure_tree(cage_vertices: int, triangles: int):
    """Face terms kept on the mesh: p' = p + Σ_i φ_i c'_i + Σ_j ψ_j s_j n'_j − (Σ φ c + Σ ψ n), both sums
    three handles per multiply-add. The attributes are read in the binding's namespace (the Namespace
    input), so one tree serves every binding of the size. Files of the release before this one hold a
    tree per namespace, its prefix in its name and in its attribute names (``ensure_tree`` of then): they
    keep it and evaluate as saved; a new bind uses this one."""
    made, current = tree(f"{GREEN_TREE_NAME} {cage_vertices}x{triangles}", GREEN_TREE_VERSION)
    if current:
        return made
    return forwarding(made, _core(cage_vertices, triangles), FACES_HELPER)


def _core(cage_vertices: int, triangles: int):
    made, current = tree(f"{GREEN_TREE_NAME} Core {cage_vertices}x{triangles}", GREEN_TREE_VERSION)
    if current:
        return made
    interface(made, FACES_HELPER)
    gi, go = made.nodes.new("NodeGroupInput"), made.nodes.new("NodeGroupOutput")
    vmath, namespace = vector_math(made), gi.outputs["Namespace"]
    vertex_lanes, face_lanes, _ = stretched_normals(made, gi)
    total = vmath("ADD",
                  lane_sum(made, vertex_lanes, cage_vertices, GRID_LANES, CAGE_LANES, "POINT", namespace=namespace),
                  lane_sum(made, face_lanes, triangles, GREEN_FACE_LANES, FACE_LANES, "FACE", namespace=namespace))
    rest = named(made, "FLOAT_VECTOR", name_socket=attribute_name(made, namespace, REST))
    offset_by(made, gi, go, vmath("SUBTRACT", total, rest))
    return made
