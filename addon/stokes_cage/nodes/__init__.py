"""The live deformers as plain Geometry Nodes data (no add-on needed to evaluate or render them), built
from a few shared blocks, each written once here or in ``lanes.py``:

- ``interface``: a deformer's inputs (Geometry, Cage, the hidden helper object if any, Strength, Mask,
  its own extras such as Top K's K, Namespace) and its Geometry output;
- ``offset_by``: the mesh moved by an offset field times Strength and Mask (every deformer's last step);
- ``forwarding``: the modifier's own tree, which only forwards its inputs to a nested group that does the
  work (Blender logs the socket values of a modifier's root tree whenever the depsgraph is active, and of
  a nested group only while an editor shows it);
- ``lanes.node_pass`` and ``lanes.gather``: the grid deformers' pass over the grid nodes (sums that take
  three handles per multiply-add) and each vertex's gather of its cell's 8 nodes.

A tree family per file: ``zone.py`` (weights per vertex read in a Repeat Zone: dense and Top K),
``grid.py`` (through the grid nodes), ``field.py`` (a cage's deformation field, looked up at any
geometry's points), ``faces.py`` (the cage triangles' stretched normals, for a binding
with face terms: Green coordinates). Each storage (storages/) asks its family for its tree.

Built so that a tree evaluates identically in Blender 4.2 LTS and 5.x: a counter is an INT repeat item and
names come from Value to String + Join Strings (4.2 has no Format String node and no Iteration output).
"""
import bpy

from ..names import NAMESPACE


def socket(tree, name, in_out, socket_type, default=None, min_value=None, max_value=None):
    s = tree.interface.new_socket(name, in_out=in_out, socket_type=socket_type)
    if default is not None:
        s.default_value = default
    if min_value is not None:
        s.min_value = min_value
    if max_value is not None:
        s.max_value = max_value
    return s


def tree(name: str, version: int):
    """(tree, True) if this .blend already has the tree at this version; else (a new tree, False) to build
    into. A tree of an older version is renamed, not rebuilt: the modifiers that use it keep their inputs
    (rebuilding the interface would drop them) and keep evaluating as they did."""
    found = bpy.data.node_groups.get(name)
    if found is not None and found.get("stokes_cage_tree_version") == version:
        return found, True
    if found is not None:
        found.name = f"{name} v{found.get('stokes_cage_tree_version', 0)}"
    made = bpy.data.node_groups.new(name, "GeometryNodeTree")
    made["stokes_cage_tree_version"] = version
    return made, False


# A per-vertex deformer's guard: the vertex count it was bound with (0: none). A mesh whose count changed
# (Subdivide, a loop cut, a remesh) reads interpolated attributes that mean nothing; it is left as it is.
VERTICES = "Vertices"


def interface(tree, helper=None, extra=(), guard=True) -> None:
    """A deformer's interface: Geometry, Cage, ``helper`` ((name, description) of the hidden object it
    reads, or None), Strength, Mask, the ``extra`` sockets ((name, type, default, min, max) each), Namespace,
    with ``guard`` Vertices; Geometry out."""
    socket(tree, "Geometry", "INPUT", "NodeSocketGeometry")
    socket(tree, "Cage", "INPUT", "NodeSocketObject")
    if helper is not None:
        socket(tree, helper[0], "INPUT", "NodeSocketObject").description = helper[1]
    socket(tree, "Strength", "INPUT", "NodeSocketFloat", 1.0, 0.0, 1.0)
    mask = socket(tree, "Mask", "INPUT", "NodeSocketFloat", 1.0, 0.0, 1.0)
    mask.description = "Pick a vertex group here (the arrow next to the value) to limit the deformation"
    for name, socket_type, default, low, high in extra:
        socket(tree, name, "INPUT", socket_type, default, low, high)
    ns = socket(tree, "Namespace", "INPUT", "NodeSocketString", NAMESPACE)
    ns.description = "Prefix of this binding's attributes (set by Bind; several cages on one mesh differ here)"
    if guard:
        socket(tree, VERTICES, "INPUT", "NodeSocketInt", 0, 0).description = (
            "The mesh's vertex count at bind (set by Bind): with another count it is left undeformed (rebind)")
    socket(tree, "Geometry", "OUTPUT", "NodeSocketGeometry")


def inputs(tree) -> list:
    return [item.name for item in tree.interface.items_tree if getattr(item, "in_out", None) == "INPUT"]


def input_identifier(tree, name: str) -> str:
    for item in tree.interface.items_tree:
        if getattr(item, "in_out", None) == "INPUT" and item.name == name:
            return item.identifier
    raise KeyError(name)


def forwarding(tree, core, helper, extra=(), guard=True):
    """The modifier's own tree: ``interface`` with ``helper`` and ``extra``, every input forwarded to
    ``core`` (a nested group with the same inputs), where Blender does not log socket values unless an
    editor shows it."""
    interface(tree, helper, extra, guard)
    return forward(tree, core)


def forward(tree, core):
    """``tree`` (its interface made) as a root that passes every input to the nested group ``core`` and
    returns its Geometry."""
    n, link = tree.nodes, tree.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    group = n.new("GeometryNodeGroup")
    group.node_tree = core
    for name in inputs(tree):
        link(gi.outputs[name], group.inputs[name])
    link(group.outputs["Geometry"], go.inputs["Geometry"])
    arrange(tree, 3, 260, 0)
    return tree


def offset_by(tree, gi, go, offset) -> None:
    """The mesh moved by ``offset`` times Strength and Mask (and, with a Vertices input, only while the
    mesh has that many vertices): every deformer's last step."""
    gain = tree.nodes.new("ShaderNodeMath")
    gain.operation = "MULTIPLY"
    tree.links.new(gi.outputs["Strength"], gain.inputs[0])
    tree.links.new(gi.outputs["Mask"], gain.inputs[1])
    if VERTICES in gi.outputs:
        gain = _guarded(tree, gi, gain)
    setpos = tree.nodes.new("GeometryNodeSetPosition")
    tree.links.new(gi.outputs["Geometry"], setpos.inputs["Geometry"])
    tree.links.new(vector_math(tree)("SCALE", offset, scale=gain.outputs["Value"]), setpos.inputs["Offset"])
    tree.links.new(setpos.outputs["Geometry"], go.inputs["Geometry"])
    arrange(tree, 12, 220, 240)


def _guarded(tree, gi, gain):
    """``gain`` times (the mesh has Vertices points, or Vertices is 0); in Blender 4.3+ a mismatch also shows
    a warning on the modifier."""
    n, link = tree.nodes, tree.links.new
    size = n.new("GeometryNodeAttributeDomainSize")
    size.component = "MESH"
    link(gi.outputs["Geometry"], size.inputs["Geometry"])
    differs = n.new("FunctionNodeCompare")
    differs.data_type, differs.operation = "INT", "NOT_EQUAL"
    link(size.outputs["Point Count"], differs.inputs[2])
    link(gi.outputs[VERTICES], differs.inputs[3])
    unset = n.new("FunctionNodeCompare")
    unset.data_type, unset.operation = "INT", "EQUAL"
    link(gi.outputs[VERTICES], unset.inputs[2])
    broken = n.new("FunctionNodeBooleanMath")
    broken.operation = "NIMPLY"   # differs and not unset
    link(differs.outputs["Result"], broken.inputs[0])
    link(unset.outputs["Result"], broken.inputs[1])
    flag = broken.outputs["Boolean"]
    if hasattr(bpy.types, "GeometryNodeWarning"):
        warning = n.new("GeometryNodeWarning")
        warning.warning_type = "ERROR"
        warning.inputs["Message"].default_value = "The mesh's vertex count changed since the bind: rebind (left undeformed)"
        link(flag, warning.inputs["Show"])
        flag = warning.outputs["Show"]
    keep = n.new("ShaderNodeMath")
    keep.operation = "SUBTRACT"
    keep.inputs[0].default_value = 1.0
    link(flag, keep.inputs[1])
    both = n.new("ShaderNodeMath")
    both.operation = "MULTIPLY"
    link(gain.outputs["Value"], both.inputs[0])
    link(keep.outputs["Value"], both.inputs[1])
    return both


def arrange(tree, columns: int, dx: int, dy: int) -> None:
    """The nodes laid out in rows of ``columns``, in the order they were made (for a reader only)."""
    for i, node in enumerate(tree.nodes):
        node.location = (dx * (i % columns), -dy * (i // columns))


def attribute_name(tree, namespace, kind: str, number=None):
    """The Namespace socket's prefix + ``kind`` (+ the integer socket ``number``) as a string: Join Strings
    joins in the reverse of link order, so the number is linked first, then the kind, then the namespace."""
    n, link = tree.nodes, tree.links.new
    join = n.new("GeometryNodeStringJoin")
    if number is not None:
        to_str = n.new("FunctionNodeValueToString")
        link(number, to_str.inputs["Value"])
        link(to_str.outputs["String"], join.inputs["Strings"])
    pre = n.new("FunctionNodeInputString")
    pre.string = kind
    link(pre.outputs["String"], join.inputs["Strings"])
    link(namespace, join.inputs["Strings"])
    return join.outputs["String"]


def named(tree, data_type, name=None, name_socket=None):
    """A Named Attribute node of ``tree`` (a fixed name, or one from a socket), its Attribute output."""
    node = tree.nodes.new("GeometryNodeInputNamedAttribute")
    node.data_type = data_type
    if name_socket is not None:
        tree.links.new(name_socket, node.inputs["Name"])
    else:
        node.inputs["Name"].default_value = name
    return node.outputs["Attribute"]


def object_geometry(tree, object_socket, space: str):
    """An Object Info node of the object at ``object_socket`` in ``space``: its Geometry output."""
    info = tree.nodes.new("GeometryNodeObjectInfo")
    info.transform_space = space
    tree.links.new(object_socket, info.inputs["Object"])
    return info.outputs["Geometry"]


def sample_index(tree, geometry, value, index, domain: str = "POINT", data_type: str = "FLOAT_VECTOR"):
    """A Sample Index node: ``value`` (a field of ``geometry`` on ``domain``) at ``index`` (a socket, or a
    fixed int), its Value output."""
    node = tree.nodes.new("GeometryNodeSampleIndex")
    node.data_type, node.domain = data_type, domain
    tree.links.new(geometry, node.inputs["Geometry"])
    tree.links.new(value, node.inputs["Value"])
    if isinstance(index, int):
        node.inputs["Index"].default_value = index
    else:
        tree.links.new(index, node.inputs["Index"])
    return node.outputs["Value"]


def store_vector(tree, geometry, name, value, domain: str = "POINT"):
    node = tree.nodes.new("GeometryNodeStoreNamedAttribute")
    node.data_type, node.domain = "FLOAT_VECTOR", domain
    tree.links.new(geometry, node.inputs["Geometry"])
    node.inputs["Name"].default_value = name
    tree.links.new(value, node.inputs["Value"])
    return node.outputs["Geometry"]


def constant(tree, value: float):
    node = tree.nodes.new("ShaderNodeValue")
    node.outputs[0].default_value = value
    return node.outputs[0]


def math(tree):
    """fmath(op, a, b=None): a Math node of ``tree`` on these sockets, its output."""
    def fmath(op, a, b=None):
        node = tree.nodes.new("ShaderNodeMath")
        node.operation = op
        tree.links.new(a, node.inputs[0])
        if b is not None:
            tree.links.new(b, node.inputs[1])
        return node.outputs["Value"]
    return fmath


def vector_math(tree):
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


def balanced_sum(terms, vmath):
    """Σ terms as a tree of pairwise additions (depth log2 of the count)."""
    while len(terms) > 1:
        terms = [vmath("ADD", terms[i], terms[i + 1]) if i + 1 < len(terms) else terms[i] for i in range(0, len(terms), 2)]
    return terms[0]
