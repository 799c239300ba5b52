"""The live deformer as plain Geometry Nodes data (no add-on needed to evaluate or render it).

One fixed tree serves every cage size: a Repeat Zone runs once per cage point, reads the weight
attribute ``.sc_w_<i>`` of that cage vertex (name built at run time), samples the evaluated cage position
i (Object Info in relative space: shape keys, armatures, hooks, transforms and live Edit Mode all count)
and accumulates Σ w_i c'_i as a field. The offset form p' = p + (Σ w c' − Σ w c_rest) keeps the rest pose
exact; Strength and a Mask field (a vertex group, chosen in the modifier) scale the offset.

Built so that it evaluates identically in Blender 4.2 LTS and 5.x: the index is an INT repeat item and the
name comes from Value to String + Join Strings (4.2 has no Format String node and no Iteration output).
"""
import bpy

from .names import (EDIT_TREE_NAME, FACE_REST, FACE_SCALE, GREEN_FACE_LANES, GREEN_TREE_NAME, GRID_COEFF, GRID_CORNERS,
                    GRID_INDEX, GRID_LANES, GRID_TREE_NAME, LANES_TREE_NAME, MEAN_ATTRIBUTE, NAMESPACE, REST, TOPK_INDEX,
                    TOPK_TREE_NAME, TOPK_WEIGHT, TREE_NAME, WEIGHT)

TREE_VERSION = 2
# A binding's attributes are "<namespace>w_<i>", "<namespace>rest" (and "<namespace>i_<j>", "t_<j>" for
# top-k); the modifier's Namespace input names them, so several bindings on one mesh never collide.


def _socket(tree, name, in_out, socket_type, default=None, min_value=None, max_value=None):
    s = tree.interface.new_socket(name, in_out=in_out, socket_type=socket_type)
    if default is not None:
        s.default_value = default
    if min_value is not None:
        s.min_value = min_value
    if max_value is not None:
        s.max_value = max_value
    return s


def _tree(name: str, version: int):
    """(tree, True) if this .blend already has the tree at this version; else (a new tree, False) to build
    into. A tree of an older version is renamed, not rebuilt: the modifiers that use it keep their inputs
    (rebuilding the interface would drop them) and keep evaluating as they did."""
    tree = bpy.data.node_groups.get(name)
    if tree is not None and tree.get("stokes_cage_tree_version") == version:
        return tree, True
    if tree is not None:
        tree.name = f"{name} v{tree.get('stokes_cage_tree_version', 0)}"
    tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
    tree["stokes_cage_tree_version"] = version
    return tree, False


def ensure_tree(topk: bool = False) -> bpy.types.NodeTree:
    """The shared deformer tree, built once per .blend. Dense: the zone runs over the cage points and
    reads weight ``.sc_w_<i>``. Top-k: it runs K times (modifier input) and reads per-point index
    ``.sc_i_<j>`` and weight ``.sc_t_<j>``, sampling the cage at a per-point index."""
    tree, current = _tree(TOPK_TREE_NAME if topk else TREE_NAME, TREE_VERSION)
    if current:
        return tree
    _socket(tree, "Geometry", "INPUT", "NodeSocketGeometry")
    _socket(tree, "Cage", "INPUT", "NodeSocketObject")
    _socket(tree, "Strength", "INPUT", "NodeSocketFloat", 1.0, 0.0, 1.0)
    mask = _socket(tree, "Mask", "INPUT", "NodeSocketFloat", 1.0, 0.0, 1.0)
    mask.description = "Pick a vertex group here (the arrow next to the value) to limit the deformation"
    if topk:
        _socket(tree, "K", "INPUT", "NodeSocketInt", 16, 1, 64)
    ns = _socket(tree, "Namespace", "INPUT", "NodeSocketString", NAMESPACE)
    ns.description = "Prefix of this binding's attributes (set by Bind; several cages on one mesh differ here)"
    _socket(tree, "Geometry", "OUTPUT", "NodeSocketGeometry")

    n, link = tree.nodes, tree.links.new
    gi = n.new("NodeGroupInput")
    go = n.new("NodeGroupOutput")
    info = n.new("GeometryNodeObjectInfo")
    info.transform_space = "RELATIVE"
    link(gi.outputs["Cage"], info.inputs["Object"])
    size = n.new("GeometryNodeAttributeDomainSize")
    size.component = "MESH"
    link(info.outputs["Geometry"], size.inputs["Geometry"])

    rin = n.new("GeometryNodeRepeatInput")
    rout = n.new("GeometryNodeRepeatOutput")
    rin.pair_with_output(rout)
    rout.repeat_items.clear()
    rout.repeat_items.new("VECTOR", "Sum")
    rout.repeat_items.new("INT", "Index")
    if topk:
        link(gi.outputs["K"], rin.inputs["Iterations"])
    else:
        link(size.outputs["Point Count"], rin.inputs["Iterations"])

    def attribute_name(kind, numbered=True):
        """Namespace + kind (+ the repeat index): Join Strings joins in reverse link order, so the
        number is linked first, then the kind, then the namespace."""
        join = n.new("GeometryNodeStringJoin")
        if numbered:
            to_str = n.new("FunctionNodeValueToString")
            link(rin.outputs["Index"], to_str.inputs["Value"])
            link(to_str.outputs["String"], join.inputs["Strings"])
        pre = n.new("FunctionNodeInputString")
        pre.string = kind
        link(pre.outputs["String"], join.inputs["Strings"])
        link(gi.outputs["Namespace"], join.inputs["Strings"])
        return join.outputs["String"]

    weight = n.new("GeometryNodeInputNamedAttribute")
    weight.data_type = "FLOAT"
    link(attribute_name(TOPK_WEIGHT if topk else WEIGHT), weight.inputs["Name"])

    position = n.new("GeometryNodeInputPosition")
    sample = n.new("GeometryNodeSampleIndex")
    sample.data_type = "FLOAT_VECTOR"
    sample.domain = "POINT"
    link(info.outputs["Geometry"], sample.inputs["Geometry"])
    link(position.outputs["Position"], sample.inputs["Value"])
    if topk:
        index = n.new("GeometryNodeInputNamedAttribute")
        index.data_type = "INT"
        link(attribute_name(TOPK_INDEX), index.inputs["Name"])
        link(index.outputs["Attribute"], sample.inputs["Index"])
    else:
        link(rin.outputs["Index"], sample.inputs["Index"])

    scaled = n.new("ShaderNodeVectorMath")
    scaled.operation = "SCALE"
    link(sample.outputs["Value"], scaled.inputs[0])
    link(weight.outputs["Attribute"], scaled.inputs["Scale"])
    acc = n.new("ShaderNodeVectorMath")
    acc.operation = "ADD"
    link(rin.outputs["Sum"], acc.inputs[0])
    link(scaled.outputs["Vector"], acc.inputs[1])
    link(acc.outputs["Vector"], rout.inputs["Sum"])
    inc = n.new("ShaderNodeMath")
    inc.operation = "ADD"
    inc.inputs[1].default_value = 1.0
    link(rin.outputs["Index"], inc.inputs[0])
    link(inc.outputs["Value"], rout.inputs["Index"])

    rest = n.new("GeometryNodeInputNamedAttribute")
    rest.data_type = "FLOAT_VECTOR"
    link(attribute_name(REST, numbered=False), rest.inputs["Name"])
    delta = n.new("ShaderNodeVectorMath")
    delta.operation = "SUBTRACT"
    link(rout.outputs["Sum"], delta.inputs[0])
    link(rest.outputs["Attribute"], delta.inputs[1])
    gain = n.new("ShaderNodeMath")
    gain.operation = "MULTIPLY"
    link(gi.outputs["Strength"], gain.inputs[0])
    link(gi.outputs["Mask"], gain.inputs[1])
    offset = n.new("ShaderNodeVectorMath")
    offset.operation = "SCALE"
    link(delta.outputs["Vector"], offset.inputs[0])
    link(gain.outputs["Value"], offset.inputs["Scale"])
    setpos = n.new("GeometryNodeSetPosition")
    link(gi.outputs["Geometry"], setpos.inputs["Geometry"])
    link(offset.outputs["Vector"], setpos.inputs["Offset"])
    link(setpos.outputs["Geometry"], go.inputs["Geometry"])
    for i, node in enumerate(tree.nodes):
        node.location = (220 * (i % 10), -260 * (i // 10))
    return tree


GRID_TREE_VERSION = 2
# The node pass's running sum, an attribute of the nodes geometry inside the tree (never saved), and the
# evaluated cage's coordinates packed three points to a vector (attributes of the cage inside the tree).
_DISPLACEMENT = ".sc_d"
_CAGE_LANES = (".sc_lx", ".sc_ly", ".sc_lz")


def ensure_grid_tree(cage_vertices: int) -> bpy.types.NodeTree:
    """The grid deformer: p' = p + Σ_k s_k D(g_k), with D_j = Σ_l u_l(j) c'_l − Σ_l u_l(j) c_l per grid node.

    The modifier's own tree only forwards its inputs to a group (GRID_TREE_NAME + " Core") that does the
    work: Blender logs the socket values of a modifier's root tree for the editor whenever the depsgraph
    is active, and of a nested group only while an editor shows it. In the group, the node pass builds D
    as one field over the M nodes, three cage vertices per multiply-add (the node weights are packed that
    way, ``x_<m>``), and stores it on the nodes; the vertex pass gathers each vertex's 8 nodes with Sample
    Index and sums them in a balanced tree."""
    tree, current = _tree(f"{GRID_TREE_NAME} {cage_vertices}", GRID_TREE_VERSION)
    if current:
        return tree
    return _forwarding(tree, _grid_core(cage_vertices), GRID_HELPER)


# The hidden object each helped deformer reads: its input's name and description.
GRID_HELPER = ("Nodes", "The hidden object holding this binding's grid nodes (set by Bind)")
GREEN_HELPER = ("Faces", "The hidden mesh of the cage's triangles of this binding (set by Bind)")


def _helped_interface(tree, helper) -> None:
    """The interface of the grid and Green deformers: the dense one's, plus the hidden helper object."""
    _socket(tree, "Geometry", "INPUT", "NodeSocketGeometry")
    _socket(tree, "Cage", "INPUT", "NodeSocketObject")
    _socket(tree, helper[0], "INPUT", "NodeSocketObject").description = helper[1]
    _socket(tree, "Strength", "INPUT", "NodeSocketFloat", 1.0, 0.0, 1.0)
    mask = _socket(tree, "Mask", "INPUT", "NodeSocketFloat", 1.0, 0.0, 1.0)
    mask.description = "Pick a vertex group here (the arrow next to the value) to limit the deformation"
    ns = _socket(tree, "Namespace", "INPUT", "NodeSocketString", NAMESPACE)
    ns.description = "Prefix of this binding's attributes (set by Bind; several cages on one mesh differ here)"
    _socket(tree, "Geometry", "OUTPUT", "NodeSocketGeometry")


def _forwarding(tree, core, helper):
    """The modifier's own tree: every input forwarded to ``core``, a nested group, where Blender does not
    log socket values unless an editor shows it."""
    _helped_interface(tree, helper)
    n, link = tree.nodes, tree.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    group = n.new("GeometryNodeGroup")
    group.node_tree = core
    for name in ("Geometry", "Cage", helper[0], "Strength", "Mask", "Namespace"):
        link(gi.outputs[name], group.inputs[name])
    link(group.outputs["Geometry"], go.inputs["Geometry"])
    for i, node in enumerate(tree.nodes):
        node.location = (260 * i, 0)
    return tree


def _named(tree, data_type, name=None, name_socket=None):
    """A Named Attribute node of ``tree`` (a fixed name, or one from a socket), its Attribute output."""
    node = tree.nodes.new("GeometryNodeInputNamedAttribute")
    node.data_type = data_type
    if name_socket is not None:
        tree.links.new(name_socket, node.inputs["Name"])
    else:
        node.inputs["Name"].default_value = name
    return node.outputs["Attribute"]


def _grid_core(cage_vertices: int) -> bpy.types.NodeTree:
    tree, current = _tree(f"{GRID_TREE_NAME} Core {cage_vertices}", GRID_TREE_VERSION)
    if current:
        return tree
    _helped_interface(tree, GRID_HELPER)
    n, link = tree.nodes, tree.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")

    cage = n.new("GeometryNodeObjectInfo")
    cage.transform_space = "RELATIVE"
    link(gi.outputs["Cage"], cage.inputs["Object"])
    # Only the nodes' attributes are read, never their positions: the nodes object's transform is moot.
    grid = n.new("GeometryNodeObjectInfo")
    grid.transform_space = "ORIGINAL"
    link(gi.outputs["Nodes"], grid.inputs["Object"])

    # Node pass: D = Σ_l u_l c'_l − rest as one field, three cage vertices per multiply-add, evaluated once
    # over the M nodes and stored there.
    lanes = _packed(tree, cage.outputs["Geometry"], "POINT", n.new("GeometryNodeInputPosition").outputs["Position"],
                    _CAGE_LANES)
    displaced = _node_pass(tree, grid.outputs["Geometry"],
                           [(lanes, cage_vertices, NAMESPACE + GRID_LANES, _CAGE_LANES, "POINT")], NAMESPACE + REST)
    # Vertex pass: Σ_k s_k D(g_k).
    _offset_by(tree, gi, go, _gathered(tree, gi, displaced))
    return tree


def _packed(tree, geometry, domain: str, value, names) -> "bpy.types.NodeSocket":
    """``geometry`` with ``value`` (a vector field on ``domain``) packed three elements to a vector per axis:
    attribute names[a] at element m is (value_3m, value_3m+1, value_3m+2)[a] (past the last element: 0),
    so one multiply-add takes three handles."""
    n, link = tree.nodes, tree.links.new
    index = n.new("GeometryNodeInputIndex")
    parts = []
    for k in range(3):
        at = n.new("ShaderNodeMath")
        at.operation = "MULTIPLY_ADD"
        link(index.outputs["Index"], at.inputs[0])
        at.inputs[1].default_value, at.inputs[2].default_value = 3.0, float(k)
        sample = n.new("GeometryNodeSampleIndex")
        sample.data_type, sample.domain = "FLOAT_VECTOR", domain
        link(geometry, sample.inputs["Geometry"])
        link(value, sample.inputs["Value"])
        link(at.outputs["Value"], sample.inputs["Index"])
        split = n.new("ShaderNodeSeparateXYZ")
        link(sample.outputs["Value"], split.inputs[0])
        parts.append(split)
    for axis, name in enumerate(names):
        packed = n.new("ShaderNodeCombineXYZ")
        for k in range(3):
            link(parts[k].outputs[axis], packed.inputs[k])
        node = n.new("GeometryNodeStoreNamedAttribute")
        node.data_type, node.domain = "FLOAT_VECTOR", domain
        link(geometry, node.inputs["Geometry"])
        node.inputs["Name"].default_value = name
        link(packed.outputs["Vector"], node.inputs["Value"])
        geometry = node.outputs["Geometry"]
    return geometry


def _lane_sum(tree, lanes, handles: int, weights: str, lane_names, domain: str, groups=None) -> "bpy.types.NodeSocket":
    """Σ_h w_h x_h as a field: the packed weights "<weights><m>" (fields of the geometry evaluating it) times
    the packed handle values ``lane_names`` of ``lanes`` (on ``domain``), in blocks of _LANE_BLOCK groups (one
    small group each: Blender builds a large node tree slowly), the blocks summed as a balanced tree. With
    ``groups`` (a range of m), only those groups of three handles."""
    groups = range((handles + 2) // 3) if groups is None else groups
    sums = []
    for first in range(groups.start, groups.stop, _LANE_BLOCK):
        node = tree.nodes.new("GeometryNodeGroup")
        node.node_tree = _lane_block(first, min(_LANE_BLOCK, groups.stop - first), weights, lane_names, domain)
        tree.links.new(lanes, node.inputs["Lanes"])
        sums.append(node.outputs["Sum"])
    return _balanced_sum(sums, _vector_math(tree))


# The node pass runs as independent parts of about this many groups of three handles each, every part a
# Store of its partial sum: Blender evaluates independent nodes in parallel, but one field over fewer than
# ~10k elements on one core. On the armadillo's Green grid (9k nodes; 37 vertex and 72 face groups) one
# part took 6.6 ms, three (37 | 32 | 40) 4.1 to 4.4, two balanced ones mixing both terms 5.2, one part per
# block of 16 4.3 to 5.7; the default's grid (37 groups) stays one part: split in three it took 2.7
# against 1.9 ms.
_PART_GROUPS = 36


def _node_pass(tree, nodes_geometry, terms, rest: str):
    """``nodes_geometry`` with D = Σ over ``terms`` of their lane sums − the nodes' ``rest`` attribute
    stored as _DISPLACEMENT: each term's (lanes, handles, weights, lane names, domain) groups split into
    parts of about _PART_GROUPS (on _LANE_BLOCK boundaries), each part a Store of its partial sum on its
    own copy of the nodes, then added up on the first by index."""
    vmath = _vector_math(tree)
    parts = []
    for lanes, handles, weights, lane_names, domain in terms:
        groups = (handles + 2) // 3
        pieces = max(1, round(groups / _PART_GROUPS))
        bounds = [round(groups * k / pieces / _LANE_BLOCK) * _LANE_BLOCK for k in range(pieces)] + [groups]
        for lo, hi in zip(bounds, bounds[1:]):
            if hi > lo:
                parts.append(_lane_sum(tree, lanes, handles, weights, lane_names, domain, range(lo, hi)))
    first = _store_point_vector(tree, nodes_geometry, _DISPLACEMENT,
                                vmath("SUBTRACT", parts[0], _named(tree, "FLOAT_VECTOR", rest)))
    if len(parts) == 1:
        return first
    index = tree.nodes.new("GeometryNodeInputIndex").outputs["Index"]
    total = _named(tree, "FLOAT_VECTOR", _DISPLACEMENT)
    for k, part in enumerate(parts[1:], 1):
        name = f"{_DISPLACEMENT}{k}"
        stored = _store_point_vector(tree, nodes_geometry, name, part)
        at = tree.nodes.new("GeometryNodeSampleIndex")
        at.data_type, at.domain = "FLOAT_VECTOR", "POINT"
        tree.links.new(stored, at.inputs["Geometry"])
        tree.links.new(_named(tree, "FLOAT_VECTOR", name), at.inputs["Value"])
        tree.links.new(index, at.inputs["Index"])
        total = vmath("ADD", total, at.outputs["Value"])
    return _store_point_vector(tree, first, _DISPLACEMENT, total)


_LANE_BLOCK = 16


def _lane_block(first: int, count: int, weights: str, lane_names, domain: str) -> bpy.types.NodeTree:
    """Σ_{m = first}^{first + count - 1} of the packed weights "<weights><m>" (a field) times the handles'
    packed values at element m of Lanes (single values): a chain of multiply-adds per axis (in a nested
    group a chain costs the field evaluator no more than a balanced tree), each axis's three lanes summed
    at the end. Built once per file for each (first, count, weights, lanes)."""
    tree, current = _tree(f"{LANES_TREE_NAME} {first}+{count} {weights} {domain.lower()}", GRID_TREE_VERSION)
    if current:
        return tree
    _socket(tree, "Lanes", "INPUT", "NodeSocketGeometry")
    _socket(tree, "Sum", "OUTPUT", "NodeSocketVector")
    n, link = tree.nodes, tree.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    lane_fields = [_named(tree, "FLOAT_VECTOR", name) for name in lane_names]
    packed = [_named(tree, "FLOAT_VECTOR", f"{weights}{m}") for m in range(first, first + count)]
    total = n.new("ShaderNodeCombineXYZ")
    for axis in range(3):
        acc = None
        for i, m in enumerate(range(first, first + count)):
            coordinate = n.new("GeometryNodeSampleIndex")
            coordinate.data_type, coordinate.domain = "FLOAT_VECTOR", domain
            link(gi.outputs["Lanes"], coordinate.inputs["Geometry"])
            link(lane_fields[axis], coordinate.inputs["Value"])
            coordinate.inputs["Index"].default_value = m
            step = n.new("ShaderNodeVectorMath")
            step.operation = "MULTIPLY_ADD"
            link(packed[i], step.inputs[0])
            link(coordinate.outputs["Value"], step.inputs[1])
            if acc is None:
                step.inputs[2].default_value = (0.0, 0.0, 0.0)
            else:
                link(acc, step.inputs[2])
            acc = step.outputs["Vector"]
        lanes_sum = n.new("ShaderNodeVectorMath")
        lanes_sum.operation = "DOT_PRODUCT"
        link(acc, lanes_sum.inputs[0])
        lanes_sum.inputs[1].default_value = (1.0, 1.0, 1.0)
        link(lanes_sum.outputs["Value"], total.inputs[axis])
    link(total.outputs["Vector"], go.inputs["Sum"])
    for i, node in enumerate(tree.nodes):
        node.location = (200 * (i % 14), -220 * (i // 14))
    return tree


GREEN_TREE_VERSION = 1
_FACE_LANES = (".sc_fx", ".sc_fy", ".sc_fz")
_FACE_VECTOR = ".sc_fv"


def ensure_green_tree(cage_vertices: int, triangles: int, prefix: str) -> bpy.types.NodeTree:
    """Green coordinates' deformer: p' = p + Σ_i φ_i c'_i + Σ_j ψ_j s_j n'_j − (Σ φ c + Σ ψ n), evaluated
    on the mesh. The cage triangles' stretched normals s_j n'_j are computed in the tree from the evaluated
    cage (its points moved onto the hidden triangles mesh the modifier names, whose faces hold each rest
    triangle's edge data), then both sums take three handles per multiply-add, as the grid deformer's node
    pass does. The modifier's own tree forwards to a nested group (socket logging: see ensure_grid_tree);
    the attribute names are the binding's (``prefix``), so the group is built per namespace."""
    tree, current = _tree(f"{GREEN_TREE_NAME} {cage_vertices}x{triangles} {prefix}", GREEN_TREE_VERSION)
    if current:
        return tree
    return _forwarding(tree, _green_core(cage_vertices, triangles, prefix), GREEN_HELPER)


def _green_core(cage_vertices: int, triangles: int, prefix: str) -> bpy.types.NodeTree:
    tree, current = _tree(f"{GREEN_TREE_NAME} Core {cage_vertices}x{triangles} {prefix}", GREEN_TREE_VERSION)
    if current:
        return tree
    _helped_interface(tree, GREEN_HELPER)
    gi, go = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    vmath = _vector_math(tree)
    vertex_lanes, face_lanes, _ = _green_lanes(tree, gi)
    total = vmath("ADD", _lane_sum(tree, vertex_lanes, cage_vertices, prefix + GRID_LANES, _CAGE_LANES, "POINT"),
                  _lane_sum(tree, face_lanes, triangles, prefix + GREEN_FACE_LANES, _FACE_LANES, "FACE"))
    offset = vmath("SUBTRACT", total, _named(tree, "FLOAT_VECTOR", prefix + REST))
    _offset_by(tree, gi, go, offset)
    return tree


def ensure_green_grid_tree(cage_vertices: int, triangles: int) -> bpy.types.NodeTree:
    """Green coordinates through the grid: the node pass of ensure_green_tree's sums over the grid nodes
    (loose points of the hidden triangles mesh, after the cage's own points), D = Σ φ c' + Σ ψ s n' − rest
    stored on them, then the grid deformer's 8-node gather per vertex. The nodes' attribute names are
    fixed (the hidden mesh is this binding's own), so one tree serves every binding of this size."""
    tree, current = _tree(f"{GREEN_TREE_NAME} Grid {cage_vertices}x{triangles}", GREEN_TREE_VERSION)
    if current:
        return tree
    return _forwarding(tree, _green_grid_core(cage_vertices, triangles), GREEN_HELPER)


def _green_grid_core(cage_vertices: int, triangles: int) -> bpy.types.NodeTree:
    tree, current = _tree(f"{GREEN_TREE_NAME} Grid Core {cage_vertices}x{triangles}", GREEN_TREE_VERSION)
    if current:
        return tree
    _helped_interface(tree, GREEN_HELPER)
    gi, go = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    vertex_lanes, face_lanes, helper = _green_lanes(tree, gi)
    displaced = _node_pass(tree, helper, [
        (vertex_lanes, cage_vertices, NAMESPACE + GRID_LANES, _CAGE_LANES, "POINT"),
        (face_lanes, triangles, NAMESPACE + GREEN_FACE_LANES, _FACE_LANES, "FACE")], NAMESPACE + REST)
    _offset_by(tree, gi, go, _gathered(tree, gi, displaced))
    return tree




def _green_lanes(tree, gi):
    """The evaluated cage's points packed per axis (_CAGE_LANES), and the hidden triangles mesh with its
    points moved onto them (it starts with the cage's vertices, in order), each triangle's stretched normal
    s_j n'_j packed on its faces (_FACE_LANES): (cage lanes, face lanes, the triangles mesh as given)."""
    n, link = tree.nodes, tree.links.new
    vmath = _vector_math(tree)
    position = n.new("GeometryNodeInputPosition").outputs["Position"]
    index = n.new("GeometryNodeInputIndex").outputs["Index"]
    cage = n.new("GeometryNodeObjectInfo")
    cage.transform_space = "RELATIVE"
    link(gi.outputs["Cage"], cage.inputs["Object"])
    faces = n.new("GeometryNodeObjectInfo")
    faces.transform_space = "ORIGINAL"
    link(gi.outputs["Faces"], faces.inputs["Object"])

    at_cage = n.new("GeometryNodeSampleIndex")
    at_cage.data_type, at_cage.domain = "FLOAT_VECTOR", "POINT"
    link(cage.outputs["Geometry"], at_cage.inputs["Geometry"])
    link(position, at_cage.inputs["Value"])
    link(index, at_cage.inputs["Index"])
    moved = n.new("GeometryNodeSetPosition")
    link(faces.outputs["Geometry"], moved.inputs["Geometry"])
    link(at_cage.outputs["Value"], moved.inputs["Position"])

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
    link(_named(tree, "FLOAT_VECTOR", FACE_REST), rest.inputs[0])

    def fmath(op, a, b=None):
        node = n.new("ShaderNodeMath")
        node.operation = op
        link(a, node.inputs[0])
        if b is not None:
            link(b, node.inputs[1])
        return node.outputs["Value"]
    s2 = fmath("ADD", fmath("MULTIPLY", vmath("DOT_PRODUCT", u2, u2), rest.outputs["Y"]),
               fmath("MULTIPLY", vmath("DOT_PRODUCT", v2, v2), rest.outputs["X"]))
    s2 = fmath("SUBTRACT", s2, fmath("MULTIPLY", fmath("MULTIPLY", vmath("DOT_PRODUCT", u2, v2), rest.outputs["Z"]),
                                     _constant(tree, 2.0)))
    stretch = fmath("MULTIPLY", fmath("SQRT", fmath("MAXIMUM", s2, _constant(tree, 0.0))),
                    _named(tree, "FLOAT", FACE_SCALE))
    vector = vmath("SCALE", vmath("NORMALIZE", vmath("CROSS_PRODUCT", u2, v2)), scale=stretch)
    store = n.new("GeometryNodeStoreNamedAttribute")
    store.data_type, store.domain = "FLOAT_VECTOR", "FACE"
    link(moved.outputs["Geometry"], store.inputs["Geometry"])
    store.inputs["Name"].default_value = _FACE_VECTOR
    link(vector, store.inputs["Value"])

    vertex_lanes = _packed(tree, cage.outputs["Geometry"], "POINT", position, _CAGE_LANES)
    face_lanes = _packed(tree, store.outputs["Geometry"], "FACE", _named(tree, "FLOAT_VECTOR", _FACE_VECTOR), _FACE_LANES)
    return vertex_lanes, face_lanes, faces.outputs["Geometry"]


def _offset_by(tree, gi, go, offset) -> None:
    """The mesh moved by ``offset`` times Strength and Mask: the deformers' last step."""
    n, link = tree.nodes, tree.links.new
    gain = n.new("ShaderNodeMath")
    gain.operation = "MULTIPLY"
    link(gi.outputs["Strength"], gain.inputs[0])
    link(gi.outputs["Mask"], gain.inputs[1])
    setpos = n.new("GeometryNodeSetPosition")
    link(gi.outputs["Geometry"], setpos.inputs["Geometry"])
    link(_vector_math(tree)("SCALE", offset, scale=gain.outputs["Value"]), setpos.inputs["Offset"])
    link(setpos.outputs["Geometry"], go.inputs["Geometry"])
    for i, node in enumerate(tree.nodes):
        node.location = (220 * (i % 12), -240 * (i // 12))


def _store_point_vector(tree, geometry, name, value):
    node = tree.nodes.new("GeometryNodeStoreNamedAttribute")
    node.data_type = "FLOAT_VECTOR"
    node.domain = "POINT"
    tree.links.new(geometry, node.inputs["Geometry"])
    node.inputs["Name"].default_value = name
    tree.links.new(value, node.inputs["Value"])
    return node.outputs["Geometry"]


def _gathered(tree, gi, displaced):
    """Σ_k s_k D(g_k) per vertex: its 8 grid nodes ``P g_<k>`` (P the Namespace input) of the nodes
    geometry ``displaced`` (which holds D as _DISPLACEMENT) with coefficients ``P s_<k>``, the eight terms
    summed as a balanced tree."""
    n, link = tree.nodes, tree.links.new
    vmath = _vector_math(tree)

    def per_vertex(kind_name, k):
        join = n.new("GeometryNodeStringJoin")
        number = n.new("FunctionNodeInputString")
        number.string = f"{kind_name}{k}"
        link(number.outputs["String"], join.inputs["Strings"])
        link(gi.outputs["Namespace"], join.inputs["Strings"])
        return join.outputs["String"]

    terms = []
    displacement = _named(tree, "FLOAT_VECTOR", _DISPLACEMENT)   # one field, read by all eight gathers
    for k in range(GRID_CORNERS):
        gather = n.new("GeometryNodeSampleIndex")
        gather.data_type = "FLOAT_VECTOR"
        gather.domain = "POINT"
        link(displaced, gather.inputs["Geometry"])
        link(displacement, gather.inputs["Value"])
        link(_named(tree, "INT", name_socket=per_vertex(GRID_INDEX, k)), gather.inputs["Index"])
        coefficient = _named(tree, "FLOAT", name_socket=per_vertex(GRID_COEFF, k))
        terms.append(vmath("SCALE", gather.outputs["Value"], scale=coefficient))
    return _balanced_sum(terms, vmath)


def _constant(tree, value: float):
    node = tree.nodes.new("ShaderNodeValue")
    node.outputs[0].default_value = value
    return node.outputs[0]


def _vector_math(tree):
    """vmath(op, a, b=None, scale=None): a Vector Math node of ``tree`` on these sockets, its output."""
    def vmath(op, a, b=None, scale=None):
        node = tree.nodes.new("ShaderNodeVectorMath")
        node.operation = op
        tree.links.new(a, node.inputs[0])
        if b is not None:
            tree.links.new(b, node.inputs[1])
        if scale is not None:
            tree.links.new(scale, node.inputs["Scale"])
        return node.outputs["Value" if op == "DOT_PRODUCT" else "Vector"]
    return vmath


def _balanced_sum(terms, vmath):
    """Σ terms as a tree of pairwise additions (depth log2 of the count)."""
    while len(terms) > 1:
        terms = [vmath("ADD", terms[i], terms[i + 1]) if i + 1 < len(terms) else terms[i] for i in range(0, len(terms), 2)]
    return terms[0]


def input_identifier(tree, name: str) -> str:
    for item in tree.interface.items_tree:
        if getattr(item, "in_out", None) == "INPUT" and item.name == name:
            return item.identifier
    raise KeyError(name)


EDIT_TREE_VERSION = 1


def ensure_edit_tree() -> bpy.types.NodeTree:
    """The cage-motion edit, applied to the (fitted, animated) cage by a modifier, so every input can be
    keyframed and the mesh follows live:

        e  = m + Exaggerate (c - m)              m: the temporal mean pose, attribute ``.sc_mean``
        c' = q + s a(a·(e - q)) + (e - q - a(a·(e - q))) / sqrt(s)

    with q the Pivot, a the unit Axis and s the Stretch: a volume-preserving squash and stretch (det 1).
    Without ``.sc_mean`` (a cage that was never fitted) exaggeration does nothing."""
    tree, current = _tree(EDIT_TREE_NAME, EDIT_TREE_VERSION)
    if current:
        return tree
    _socket(tree, "Geometry", "INPUT", "NodeSocketGeometry")
    _socket(tree, "Exaggerate", "INPUT", "NodeSocketFloat", 1.0, 0.0, 10.0)
    _socket(tree, "Stretch", "INPUT", "NodeSocketFloat", 1.0, 0.05, 20.0)
    _socket(tree, "Axis", "INPUT", "NodeSocketVector", (0.0, 0.0, 1.0))
    _socket(tree, "Pivot", "INPUT", "NodeSocketVector", (0.0, 0.0, 0.0))
    _socket(tree, "Geometry", "OUTPUT", "NodeSocketGeometry")
    n, link = tree.nodes, tree.links.new
    gi = n.new("NodeGroupInput")
    go = n.new("NodeGroupOutput")
    pos = n.new("GeometryNodeInputPosition")
    mean = n.new("GeometryNodeInputNamedAttribute")
    mean.data_type = "FLOAT_VECTOR"
    mean.inputs["Name"].default_value = MEAN_ATTRIBUTE
    switch = n.new("GeometryNodeSwitch")
    switch.input_type = "VECTOR"
    link(mean.outputs["Exists"], switch.inputs["Switch"])
    link(pos.outputs["Position"], switch.inputs["False"])
    link(mean.outputs["Attribute"], switch.inputs["True"])

    vmath = _vector_math(tree)

    m = switch.outputs["Output"]
    e = vmath("ADD", m, vmath("SCALE", vmath("SUBTRACT", pos.outputs["Position"], m), scale=gi.outputs["Exaggerate"]))
    d = vmath("SUBTRACT", e, gi.outputs["Pivot"])
    a = vmath("NORMALIZE", gi.outputs["Axis"])
    along = vmath("SCALE", a, scale=vmath("DOT_PRODUCT", d, a))
    across = vmath("SUBTRACT", d, along)
    inv = n.new("ShaderNodeMath")
    inv.operation = "POWER"
    link(gi.outputs["Stretch"], inv.inputs[0])
    inv.inputs[1].default_value = -0.5
    moved = vmath("ADD", vmath("SCALE", along, scale=gi.outputs["Stretch"]), vmath("SCALE", across, scale=inv.outputs["Value"]))
    final = vmath("ADD", moved, gi.outputs["Pivot"])
    setpos = n.new("GeometryNodeSetPosition")
    link(gi.outputs["Geometry"], setpos.inputs["Geometry"])
    link(final, setpos.inputs["Position"])
    link(setpos.outputs["Geometry"], go.inputs["Geometry"])
    for i, node in enumerate(tree.nodes):
        node.location = (200 * (i % 8), -220 * (i // 8))
    return tree
