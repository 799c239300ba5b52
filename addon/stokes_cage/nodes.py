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

from .names import (EDIT_TREE_NAME, GRID_COEFF, GRID_CORNERS, GRID_INDEX, GRID_LANES, GRID_TREE_NAME, MEAN_ATTRIBUTE, NAMESPACE, REST,
                    TOPK_INDEX, TOPK_TREE_NAME, TOPK_WEIGHT, TREE_NAME, WEIGHT)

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
    core = _grid_core(cage_vertices)
    _grid_interface(tree)
    n, link = tree.nodes, tree.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    group = n.new("GeometryNodeGroup")
    group.node_tree = core
    for name in ("Geometry", "Cage", "Nodes", "Strength", "Mask", "Namespace"):
        link(gi.outputs[name], group.inputs[name])
    link(group.outputs["Geometry"], go.inputs["Geometry"])
    for i, node in enumerate(tree.nodes):
        node.location = (260 * i, 0)
    return tree


def _grid_interface(tree) -> None:
    _socket(tree, "Geometry", "INPUT", "NodeSocketGeometry")
    _socket(tree, "Cage", "INPUT", "NodeSocketObject")
    nodes = _socket(tree, "Nodes", "INPUT", "NodeSocketObject")
    nodes.description = "The hidden object holding this binding's grid nodes (set by Bind)"
    _socket(tree, "Strength", "INPUT", "NodeSocketFloat", 1.0, 0.0, 1.0)
    mask = _socket(tree, "Mask", "INPUT", "NodeSocketFloat", 1.0, 0.0, 1.0)
    mask.description = "Pick a vertex group here (the arrow next to the value) to limit the deformation"
    ns = _socket(tree, "Namespace", "INPUT", "NodeSocketString", NAMESPACE)
    ns.description = "Prefix of this binding's attributes (set by Bind; several cages on one mesh differ here)"
    _socket(tree, "Geometry", "OUTPUT", "NodeSocketGeometry")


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
    _grid_interface(tree)
    n, link = tree.nodes, tree.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")

    vmath = _vector_math(tree)

    def store(geometry, name, value):
        node = n.new("GeometryNodeStoreNamedAttribute")
        node.data_type = "FLOAT_VECTOR"
        node.domain = "POINT"
        link(geometry, node.inputs["Geometry"])
        node.inputs["Name"].default_value = name
        link(value, node.inputs["Value"])
        return node.outputs["Geometry"]

    cage = n.new("GeometryNodeObjectInfo")
    cage.transform_space = "RELATIVE"
    link(gi.outputs["Cage"], cage.inputs["Object"])
    # Only the nodes' attributes are read, never their positions: the nodes object's transform is moot.
    grid = n.new("GeometryNodeObjectInfo")
    grid.transform_space = "ORIGINAL"
    link(gi.outputs["Nodes"], grid.inputs["Object"])

    # The cage's coordinates three points to a vector: at cage point m, (x_3m, x_3m+1, x_3m+2) and the same
    # for y and z, so one multiply-add per node takes three cage vertices (past the last point: 0).
    index, position = n.new("GeometryNodeInputIndex"), n.new("GeometryNodeInputPosition")
    points = []
    for k in range(3):
        at = n.new("ShaderNodeMath")
        at.operation = "MULTIPLY_ADD"
        link(index.outputs["Index"], at.inputs[0])
        at.inputs[1].default_value, at.inputs[2].default_value = 3.0, float(k)
        sample = n.new("GeometryNodeSampleIndex")
        sample.data_type, sample.domain = "FLOAT_VECTOR", "POINT"
        link(cage.outputs["Geometry"], sample.inputs["Geometry"])
        link(position.outputs["Position"], sample.inputs["Value"])
        link(at.outputs["Value"], sample.inputs["Index"])
        split = n.new("ShaderNodeSeparateXYZ")
        link(sample.outputs["Value"], split.inputs[0])
        points.append(split)
    lanes = cage.outputs["Geometry"]
    for axis, name in enumerate(_CAGE_LANES):
        packed = n.new("ShaderNodeCombineXYZ")
        for k in range(3):
            link(points[k].outputs[axis], packed.inputs[k])
        lanes = store(lanes, name, packed.outputs["Vector"])

    # Node pass: D = Σ_l u_l c'_l − rest as one field, in blocks of _LANE_BLOCK packed groups (one small
    # group each: Blender builds a large tree slowly), evaluated once over the M nodes and stored there.
    groups = (cage_vertices + 2) // 3
    sums = []
    for first in range(0, groups, _LANE_BLOCK):
        node = n.new("GeometryNodeGroup")
        node.node_tree = _lane_block(first, min(_LANE_BLOCK, groups - first))
        link(lanes, node.inputs["Lanes"])
        sums.append(node.outputs["Sum"])
    displaced = store(grid.outputs["Geometry"], _DISPLACEMENT,
                      vmath("SUBTRACT", _balanced_sum(sums, vmath), _named(tree, "FLOAT_VECTOR", NAMESPACE + REST)))

    # Vertex pass: Σ_k s_k D(g_k), the eight terms summed as a balanced tree.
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
    total = _balanced_sum(terms, vmath)
    gain = n.new("ShaderNodeMath")
    gain.operation = "MULTIPLY"
    link(gi.outputs["Strength"], gain.inputs[0])
    link(gi.outputs["Mask"], gain.inputs[1])
    setpos = n.new("GeometryNodeSetPosition")
    link(gi.outputs["Geometry"], setpos.inputs["Geometry"])
    link(vmath("SCALE", total, scale=gain.outputs["Value"]), setpos.inputs["Offset"])
    link(setpos.outputs["Geometry"], go.inputs["Geometry"])
    for i, node in enumerate(tree.nodes):
        node.location = (220 * (i % 12), -240 * (i // 12))
    return tree


_LANE_BLOCK = 16


def _lane_block(first: int, count: int) -> bpy.types.NodeTree:
    """Σ_{m = first}^{first + count - 1} of the packed weights "x_<m>" (a field of the nodes) times the
    cage's packed coordinates at point m (single values from Lanes): a chain of multiply-adds per axis (in
    a nested group a chain costs the field evaluator no more than a balanced tree), each axis's three
    lanes summed at the end. Built once per file for each (first, count)."""
    tree, current = _tree(f"{GRID_TREE_NAME} Lanes {first}+{count}", GRID_TREE_VERSION)
    if current:
        return tree
    _socket(tree, "Lanes", "INPUT", "NodeSocketGeometry")
    _socket(tree, "Sum", "OUTPUT", "NodeSocketVector")
    n, link = tree.nodes, tree.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    lane_fields = [_named(tree, "FLOAT_VECTOR", name) for name in _CAGE_LANES]
    weights = [_named(tree, "FLOAT_VECTOR", f"{NAMESPACE}{GRID_LANES}{m}") for m in range(first, first + count)]
    total = n.new("ShaderNodeCombineXYZ")
    for axis in range(3):
        acc = None
        for i, m in enumerate(range(first, first + count)):
            coordinate = n.new("GeometryNodeSampleIndex")
            coordinate.data_type, coordinate.domain = "FLOAT_VECTOR", "POINT"
            link(gi.outputs["Lanes"], coordinate.inputs["Geometry"])
            link(lane_fields[axis], coordinate.inputs["Value"])
            coordinate.inputs["Index"].default_value = m
            step = n.new("ShaderNodeVectorMath")
            step.operation = "MULTIPLY_ADD"
            link(weights[i], step.inputs[0])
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
