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

from .names import (EDIT_TREE_NAME, GRID_COEFF, GRID_CORNERS, GRID_INDEX, GRID_TREE_NAME, MEAN_ATTRIBUTE, NAMESPACE, REST,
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


GRID_TREE_VERSION = 1
# The node pass's running sum, an attribute of the nodes geometry inside the tree (never saved).
_DISPLACEMENT = ".sc_d"


def ensure_grid_tree(cage_vertices: int) -> bpy.types.NodeTree:
    """The grid deformer: p' = p + Σ_k s_k D(g_k), with D_j = Σ_l u_l(j) c'_l − Σ_l u_l(j) c_l per grid node.

    The modifier's own tree only forwards its inputs to a group (GRID_TREE_NAME + " Core") that does the
    work: Blender logs the socket values of a modifier's root tree for the editor whenever the depsgraph
    is active, and of a nested group only while an editor shows it. In the group, the node pass
    is the dense tree's Repeat Zone over the cage points, building Σ_l w_l c'_l as a field, evaluated once
    over the M nodes and stored as an attribute there; the vertex pass gathers each vertex's 8 nodes with
    Sample Index and sums them in a balanced tree."""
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


def _grid_core(cage_vertices: int) -> bpy.types.NodeTree:
    tree, current = _tree(f"{GRID_TREE_NAME} Core {cage_vertices}", GRID_TREE_VERSION)
    if current:
        return tree
    _grid_interface(tree)
    n, link = tree.nodes, tree.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")

    vmath = _vector_math(tree)

    def named(data_type, name=None, name_socket=None):
        node = n.new("GeometryNodeInputNamedAttribute")
        node.data_type = data_type
        if name_socket is not None:
            link(name_socket, node.inputs["Name"])
        else:
            node.inputs["Name"].default_value = name
        return node.outputs["Attribute"]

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

    # Node pass: D = Σ_l w_l c'_l − rest as one field, its C terms written out (in blocks of
    # _BLOCK, a group built once per file) and summed as a balanced tree (a chain of C additions costs
    # the field evaluator far more), evaluated once over the M nodes and stored as an attribute there.
    block = _grid_block()
    sums = []
    for first in range(0, cage_vertices, _BLOCK):
        node = n.new("GeometryNodeGroup")
        node.node_tree = block
        link(cage.outputs["Geometry"], node.inputs["Cage"])
        node.inputs["First"].default_value = first
        sums.append(node.outputs["Sum"])
    displaced = store(grid.outputs["Geometry"], _DISPLACEMENT,
                      vmath("SUBTRACT", _balanced_sum(sums, vmath), named("FLOAT_VECTOR", NAMESPACE + REST)))

    # Vertex pass: Σ_k s_k D(g_k), the eight terms summed as a balanced tree.
    def per_vertex(kind_name, k):
        join = n.new("GeometryNodeStringJoin")
        number = n.new("FunctionNodeInputString")
        number.string = f"{kind_name}{k}"
        link(number.outputs["String"], join.inputs["Strings"])
        link(gi.outputs["Namespace"], join.inputs["Strings"])
        return join.outputs["String"]

    terms = []
    displacement = named("FLOAT_VECTOR", _DISPLACEMENT)   # one field, read by all eight gathers
    for k in range(GRID_CORNERS):
        gather = n.new("GeometryNodeSampleIndex")
        gather.data_type = "FLOAT_VECTOR"
        gather.domain = "POINT"
        link(displaced, gather.inputs["Geometry"])
        link(displacement, gather.inputs["Value"])
        link(named("INT", name_socket=per_vertex(GRID_INDEX, k)), gather.inputs["Index"])
        terms.append(vmath("SCALE", gather.outputs["Value"], scale=named("FLOAT", name_socket=per_vertex(GRID_COEFF, k))))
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


_BLOCK = 16


def _grid_block() -> bpy.types.NodeTree:
    """Σ_{l = First}^{First + 15} w_l c'_l as a field: the weight attribute ".sc_w_<l>" times cage point l
    (Sample Index), summed as a balanced tree. Past the cage's last point both read 0."""
    tree, current = _tree(f"{GRID_TREE_NAME} Block", GRID_TREE_VERSION)
    if current:
        return tree
    _socket(tree, "Cage", "INPUT", "NodeSocketGeometry")
    _socket(tree, "First", "INPUT", "NodeSocketInt", 0, 0)
    _socket(tree, "Sum", "OUTPUT", "NodeSocketVector")
    n, link = tree.nodes, tree.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")

    vmath = _vector_math(tree)

    position = n.new("GeometryNodeInputPosition")
    terms = []
    for i in range(_BLOCK):
        index = n.new("ShaderNodeMath")
        index.operation = "ADD"
        link(gi.outputs["First"], index.inputs[0])
        index.inputs[1].default_value = float(i)
        corner = n.new("GeometryNodeSampleIndex")
        corner.data_type = "FLOAT_VECTOR"
        corner.domain = "POINT"
        link(gi.outputs["Cage"], corner.inputs["Geometry"])
        link(position.outputs["Position"], corner.inputs["Value"])
        link(index.outputs["Value"], corner.inputs["Index"])
        join = n.new("GeometryNodeStringJoin")   # joins in reverse link order: the number first
        to_str = n.new("FunctionNodeValueToString")
        link(index.outputs["Value"], to_str.inputs["Value"])
        link(to_str.outputs["String"], join.inputs["Strings"])
        kind = n.new("FunctionNodeInputString")
        kind.string = NAMESPACE + WEIGHT
        link(kind.outputs["String"], join.inputs["Strings"])
        weight = n.new("GeometryNodeInputNamedAttribute")
        weight.data_type = "FLOAT"
        link(join.outputs["String"], weight.inputs["Name"])
        terms.append(vmath("SCALE", corner.outputs["Value"], scale=weight.outputs["Attribute"]))
    link(_balanced_sum(terms, vmath), go.inputs["Sum"])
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
