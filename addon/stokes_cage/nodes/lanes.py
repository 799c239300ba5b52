"""The sums behind the grid and face-term deformers: values packed three handles to a vector, so one
multiply-add takes three; the node pass (D = Σ_h w_h x'_h − rest over the grid nodes, stored on them) and
the gather (each vertex's Σ_k s_k D(g_k) over its cell's 8 nodes)."""
from . import (balanced_sum, attribute_name, named, sample_index, socket, store_vector, tree, vector_math)
from ..names import GRID_COEFF, GRID_CORNERS, GRID_INDEX, LANES_TREE_NAME, NAMESPACE

LANES_VERSION = 2
# The node pass's running sum, an attribute of the nodes geometry inside the tree (never saved), and the
# evaluated cage's coordinates packed three points to a vector (attributes of the cage inside the tree).
DISPLACEMENT = ".sc_d"
CAGE_LANES = (".sc_lx", ".sc_ly", ".sc_lz")
# Handles' groups of three summed by one lane block (one small nested group each: Blender builds a large
# node tree slowly).
LANE_BLOCK = 16
# The node pass runs as independent parts of about this many groups of three handles each, every part a
# Store of its partial sum: Blender evaluates independent nodes in parallel, but one field over fewer than
# ~10k elements on one core. On the armadillo's Green grid (9k nodes; 37 vertex and 72 face groups) one
# part took 6.6 ms, three (37 | 32 | 40) 4.1 to 4.4, two balanced ones mixing both terms 5.2, one part per
# block of 16 4.3 to 5.7; the default's grid (37 groups) stays one part: split in three it took 2.7
# against 1.9 ms.
PART_GROUPS = 36
# A namespaced lane block's input (the deformer's own Namespace, forwarded), and its size: its names are
# joined at run time, one Join Strings node per weight (each node some µs per update: on the armadillo's
# Green dense tree, 37 vertex and 72 face groups, blocks of 16 cost 0.2 to 0.3 ms more than the per-prefix
# tree's fixed names), and each nested group costs too, so fewer, larger blocks win that back (blocks of
# 24: +0.13 ms, 40: -0.05 to +0.12 ms, within this machine's noise, 80: +0.8 ms; medians of 30 to 40
# rounds, one process). Larger blocks build more slowly (Blender's node API grows with the tree): the
# whole Green tree of that cage took 1.0 s at 16, 1.35 s at 24, 2.4 s at 40 (the per-prefix one 0.8 s),
# once per file and cage size, at its first bind.
NAMESPACE_INPUT = "Namespace"
NAMESPACED_LANE_BLOCK = 40


def packed(made, geometry, domain: str, value, names):
    """``geometry`` with ``value`` (a vector field on ``domain``) packed three elements to a vector per axis:
    attribute names[a] at element m is (value_3m, value_3m+1, value_3m+2)[a] (past the last element: 0),
    so one multiply-add takes three handles."""
    n, link = made.nodes, made.links.new
    index = n.new("GeometryNodeInputIndex")
    parts = []
    for k in range(3):
        at = n.new("ShaderNodeMath")
        at.operation = "MULTIPLY_ADD"
        link(index.outputs["Index"], at.inputs[0])
        at.inputs[1].default_value, at.inputs[2].default_value = 3.0, float(k)
        split = n.new("ShaderNodeSeparateXYZ")
        link(sample_index(made, geometry, value, at.outputs["Value"], domain), split.inputs[0])
        parts.append(split)
    for axis, name in enumerate(names):
        combined = n.new("ShaderNodeCombineXYZ")
        for k in range(3):
            link(parts[k].outputs[axis], combined.inputs[k])
        geometry = store_vector(made, geometry, name, combined.outputs["Vector"], domain)
    return geometry


def cage_lanes(made, cage, position=None):
    """The evaluated cage ``cage`` with its points' positions (``position``: a Position node's output, or a
    new one) packed per axis as CAGE_LANES."""
    position = position or made.nodes.new("GeometryNodeInputPosition").outputs["Position"]
    return packed(made, cage, "POINT", position, CAGE_LANES)


def lane_sum(made, lanes, handles: int, weights: str, lane_names, domain: str, groups=None, namespace=None):
    """Σ_h w_h x_h as a field: the packed weights "<weights><m>" (fields of the geometry evaluating it) times
    the packed handle values ``lane_names`` of ``lanes`` (on ``domain``), in blocks of LANE_BLOCK groups,
    the blocks summed as a balanced tree. With ``groups`` (a range of m), only those groups of three. With
    ``namespace`` (a string socket of ``made``) the weights are "<namespace><weights><m>", their names joined
    in the blocks at run time, so the blocks serve every namespace."""
    groups = range((handles + 2) // 3) if groups is None else groups
    sums = []
    block = LANE_BLOCK if namespace is None else NAMESPACED_LANE_BLOCK
    for first in range(groups.start, groups.stop, block):
        node = made.nodes.new("GeometryNodeGroup")
        node.node_tree = _lane_block(first, min(block, groups.stop - first), weights, lane_names, domain,
                                     namespace is not None)
        made.links.new(lanes, node.inputs["Lanes"])
        if namespace is not None:
            made.links.new(namespace, node.inputs[NAMESPACE_INPUT])
        sums.append(node.outputs["Sum"])
    return balanced_sum(sums, vector_math(made))


def node_pass(made, nodes_geometry, terms, rest: str, on: str = "POINT"):
    """``nodes_geometry`` with D = Σ over ``terms`` of their lane sums − the nodes' ``rest`` attribute
    stored as DISPLACEMENT: each term's (lanes, handles, weights, lane names, domain) groups split into
    parts of about PART_GROUPS (on LANE_BLOCK boundaries), each part a Store of its partial sum on its own
    copy of the nodes, then added up on the first by index. The nodes are the elements of domain ``on`` (a
    field's nodes are its helper's edges)."""
    vmath = vector_math(made)
    parts = []
    for lanes, handles, weights, lane_names, domain in terms:
        groups = (handles + 2) // 3
        pieces = max(1, round(groups / PART_GROUPS))
        bounds = [round(groups * k / pieces / LANE_BLOCK) * LANE_BLOCK for k in range(pieces)] + [groups]
        for lo, hi in zip(bounds, bounds[1:]):
            if hi > lo:
                parts.append(lane_sum(made, lanes, handles, weights, lane_names, domain, range(lo, hi)))
    first = store_vector(made, nodes_geometry, DISPLACEMENT, vmath("SUBTRACT", parts[0], named(made, "FLOAT_VECTOR", rest)),
                         on)
    if len(parts) == 1:
        return first
    index = made.nodes.new("GeometryNodeInputIndex").outputs["Index"]
    total = named(made, "FLOAT_VECTOR", DISPLACEMENT)
    for k, part in enumerate(parts[1:], 1):
        name = f"{DISPLACEMENT}{k}"
        stored = store_vector(made, nodes_geometry, name, part, on)
        total = vmath("ADD", total, sample_index(made, stored, named(made, "FLOAT_VECTOR", name), index, on))
    return store_vector(made, first, DISPLACEMENT, total, on)


def _lane_block(first: int, count: int, weights: str, lane_names, domain: str, namespaced: bool = False):
    """Σ_{m = first}^{first + count - 1} of the packed weights "<weights><m>" (a field; ``namespaced``:
    "<Namespace><weights><m>", the block's Namespace input joined to each name) times the handles' packed
    values at element m of Lanes (single values): a chain of multiply-adds per axis (in a nested group a
    chain costs the field evaluator no more than a balanced tree), each axis's three lanes summed at the
    end. Built once per file for each (first, count, weights, lanes, namespaced)."""
    prefix = f"<{NAMESPACE_INPUT}>" if namespaced else ""
    made, current = tree(f"{LANES_TREE_NAME} {first}+{count} {prefix}{weights} {domain.lower()}", LANES_VERSION)
    if current:
        return made
    socket(made, "Lanes", "INPUT", "NodeSocketGeometry")
    if namespaced:
        socket(made, NAMESPACE_INPUT, "INPUT", "NodeSocketString", NAMESPACE)
    socket(made, "Sum", "OUTPUT", "NodeSocketVector")
    n, link = made.nodes, made.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    lane_fields = [named(made, "FLOAT_VECTOR", name) for name in lane_names]
    if namespaced:
        own = [f"{weights}{m}" for m in range(first, first + count)]
        names = _namespaced(made, gi.outputs[NAMESPACE_INPUT], own)
        weight_fields = [named(made, "FLOAT_VECTOR", name_socket=name) for name in names]
    else:
        weight_fields = [named(made, "FLOAT_VECTOR", f"{weights}{m}") for m in range(first, first + count)]
    total = n.new("ShaderNodeCombineXYZ")
    for axis in range(3):
        acc = None
        for i, m in enumerate(range(first, first + count)):
            step = n.new("ShaderNodeVectorMath")
            step.operation = "MULTIPLY_ADD"
            link(weight_fields[i], step.inputs[0])
            link(sample_index(made, gi.outputs["Lanes"], lane_fields[axis], m, domain), step.inputs[1])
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
    for i, node in enumerate(made.nodes):
        node.location = (200 * (i % 14), -220 * (i // 14))
    return made


def _namespaced(made, namespace, names) -> list:
    """"<namespace><name>" for each of ``names``, one Join Strings node each: the namespace and one shared
    empty string joined with the name as the delimiter (every node of a tree costs the evaluator some µs
    per update: with a String node per name as well, as ``attribute_name`` makes, the armadillo's Green
    dense tree took 0.5 ms more than with fixed names, with this 0.2 to 0.3 ms). Join Strings joins in the
    reverse of link order: the empty string is linked first."""
    empty = made.nodes.new("FunctionNodeInputString").outputs["String"]
    out = []
    for name in names:
        join = made.nodes.new("GeometryNodeStringJoin")
        join.inputs["Delimiter"].default_value = name
        made.links.new(empty, join.inputs["Strings"])
        made.links.new(namespace, join.inputs["Strings"])
        out.append(join.outputs["String"])
    return out


def gather(made, gi, displaced):
    """Σ_k s_k D(g_k) per vertex: its 8 grid nodes ``P g_<k>`` (P the Namespace input) of the nodes
    geometry ``displaced`` (which holds D as DISPLACEMENT) with coefficients ``P s_<k>``, the eight terms
    summed as a balanced tree."""
    vmath = vector_math(made)
    namespace = gi.outputs["Namespace"]
    displacement = named(made, "FLOAT_VECTOR", DISPLACEMENT)   # one field, read by all eight gathers
    terms = []
    for k in range(GRID_CORNERS):
        corner = named(made, "INT", name_socket=attribute_name(made, namespace, f"{GRID_INDEX}{k}"))
        coefficient = named(made, "FLOAT", name_socket=attribute_name(made, namespace, f"{GRID_COEFF}{k}"))
        terms.append(vmath("SCALE", sample_index(made, displaced, displacement, corner), scale=coefficient))
    return balanced_sum(terms, vmath)
