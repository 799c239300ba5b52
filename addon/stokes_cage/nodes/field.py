"""The field deformers: a cage's deformation field, evaluated once per cage, and the lookup each bound
object does at its points.

The field tree runs on the cage's hidden helper (storages/field.py): D_j = Σ_l u_l(j) c'_l − Σ_l u_l(j) c_l
at every field node j (the helper's edges; the grid deformers' node pass, three cage vertices per
multiply-add, in parts that Blender evaluates in parallel), then copied onto the box of nodes (the helper's
vertices) through each one's table entry. Its Hold input zeroes D (Edit Rest Cage: the cage's mesh is
being edited, the objects stay at rest).

The deformer tree runs on each bound object, any geometry with points: x = T⁻¹ p in grid coordinates
(T: the helper's transform relative to the object, so the object may move through the field), cell
floor(x) and the fractions, the 8 corners' D gathered from the box and mixed trilinearly (7 mixes), mapped
back by T's linear part: p' = p + T (Σ_k t_k D_k) where the cell is covered, else p. Only Vector Math does
the per-point arithmetic where it can (Blender runs it on whole spans; its Transform and Mix nodes go
element by element, about 3x the cost): T by one multiply-add when it only scales along the axes and
moves, the mixes as a + t (b − a). No attribute of the binding is stored on the object. The lookup reads ``FIELD_REST_POSITION`` where an earlier field deformer
left it, so layered cages add their offsets instead of composing.
"""
from . import faces
from . import (arrange, constant, forward, forwarding, interface, math, named, object_geometry, sample_index, socket, store_vector,
               tree, vector_math)
from .lanes import CAGE_LANES, DISPLACEMENT, cage_lanes, node_pass
from ..names import (FIELD_COVERED, FIELD_DEFORMER_NAME, FIELD_DISPLACEMENT, FIELD_REST_POSITION, FIELD_TABLE,
                     FIELD_TREE_NAME, GREEN_FACE_LANES, GRID_LANES, NAMESPACE, REST)

FIELD_TREE_VERSION = 2
DEFORMER_VERSION = 4
# The deformer's input naming the cage's field helper, and the field tree's hold switch.
FIELD_HELPER = ("Field", "The hidden object holding the cage's deformation field (set by Bind)")
HOLD = "Hold"
LAYERED = ("Layered", "NodeSocketBool", False, None, None)


def ensure_field_tree(cage_vertices: int, triangles=None):
    """The field tree for cages of this size (the helper's modifier): Geometry (the helper), Cage, Hold;
    with ``triangles``, Green coordinates' face terms too, D_j += Σ_t ψ_t(j) (s_t n'_t − n_t), and a Faces
    input naming the field's hidden triangles mesh (faces.py)."""
    size = f"{cage_vertices}" if triangles is None else f"{cage_vertices}x{triangles}"
    made, current = tree(f"{FIELD_TREE_NAME} {size}", FIELD_TREE_VERSION)
    if current:
        return made
    core, core_current = tree(f"{FIELD_TREE_NAME} Core {size}", FIELD_TREE_VERSION)
    if not core_current:
        _field_core(core, cage_vertices, triangles)
    _field_interface(made, triangles)
    return forward(made, core)


def _field_interface(made, triangles) -> None:
    socket(made, "Geometry", "INPUT", "NodeSocketGeometry")
    socket(made, "Cage", "INPUT", "NodeSocketObject")
    if triangles is not None:
        socket(made, faces.FACES_HELPER[0], "INPUT", "NodeSocketObject").description = faces.FACES_HELPER[1]
    socket(made, HOLD, "INPUT", "NodeSocketBool", False).description = (
        "Keep every bound object at rest (Edit Rest Cage: the cage's mesh is the new rest shape)")
    socket(made, "Geometry", "OUTPUT", "NodeSocketGeometry")


def _field_core(made, cage_vertices: int, triangles) -> None:
    _field_interface(made, triangles)
    gi, go = made.nodes.new("NodeGroupInput"), made.nodes.new("NodeGroupOutput")
    vmath = vector_math(made)
    if triangles is None:
        cage = object_geometry(made, gi.outputs["Cage"], "RELATIVE")   # in the helper's (grid) space
        terms = [(cage_lanes(made, cage), cage_vertices, NAMESPACE + GRID_LANES, CAGE_LANES, "POINT")]
    else:   # the cage and its triangles in the helper's space too: the face weights are in cell units
        vertex_lanes, face_lanes, _ = faces.stretched_normals(made, gi)
        terms = [(vertex_lanes, cage_vertices, NAMESPACE + GRID_LANES, CAGE_LANES, "POINT"),
                 (face_lanes, triangles, NAMESPACE + GREEN_FACE_LANES, faces.FACE_LANES, "FACE")]
    displaced = node_pass(made, gi.outputs["Geometry"], terms, NAMESPACE + REST, on="EDGE")
    held = math(made)("SUBTRACT", constant(made, 1.0), gi.outputs[HOLD])   # scaled on the nodes, not the box
    on_box = sample_index(made, displaced, vmath("SCALE", named(made, "FLOAT_VECTOR", DISPLACEMENT), scale=held),
                          named(made, "INT", FIELD_TABLE), domain="EDGE")   # -1: out of range, zero
    made.links.new(store_vector(made, displaced, FIELD_DISPLACEMENT, on_box), go.inputs["Geometry"])
    arrange(made, 10, 220, 240)


def ensure_deformer():
    """The one deformer tree every field binding uses, whatever the cage."""
    made, current = tree(FIELD_DEFORMER_NAME, DEFORMER_VERSION)
    if current:
        return made
    core, core_current = tree(f"{FIELD_DEFORMER_NAME} Core", DEFORMER_VERSION)
    if not core_current:
        _deformer_core(core)
    forwarding(made, core, FIELD_HELPER, extra=[LAYERED], guard=False)
    return made


def _deformer_core(made) -> None:
    interface(made, FIELD_HELPER, extra=[LAYERED], guard=False)
    n, link = made.nodes, made.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    fmath, vmath = math(made), vector_math(made)

    relative = n.new("GeometryNodeObjectInfo")   # its Transform: the helper's space in the object's
    relative.transform_space = "RELATIVE"
    link(gi.outputs[FIELD_HELPER[0]], relative.inputs["Object"])
    field = object_geometry(made, gi.outputs[FIELD_HELPER[0]], "ORIGINAL")   # untransformed: box coordinates
    transform = relative.outputs["Transform"]
    invert = n.new("FunctionNodeInvertMatrix")
    link(transform, invert.inputs["Matrix"])

    # The lookup position: what an earlier field deformer saw, else where the point arrives.
    earlier = n.new("GeometryNodeInputNamedAttribute")
    earlier.data_type = "FLOAT_VECTOR"
    earlier.inputs["Name"].default_value = FIELD_REST_POSITION
    choose = n.new("GeometryNodeSwitch")
    choose.input_type = "VECTOR"
    link(earlier.outputs["Exists"], choose.inputs["Switch"])
    link(n.new("GeometryNodeInputPosition").outputs["Position"], choose.inputs["False"])
    link(earlier.outputs["Attribute"], choose.inputs["True"])
    p0 = choose.outputs["Output"]
    to_grid = n.new("FunctionNodeTransformPoint")
    link(p0, to_grid.inputs["Vector"])
    link(invert.outputs["Matrix"], to_grid.inputs["Transform"])
    # The common case, the object in the cage's frame up to a move and a scale along the axes: one
    # multiply-add per point each way instead of a matrix (Blender's Transform nodes cost 3x a vector op).
    aligned, inv_scale, inv_shift, scale = _axis_aligned(made, transform, invert.outputs["Matrix"])
    fast = n.new("ShaderNodeVectorMath")
    fast.operation = "MULTIPLY_ADD"
    link(p0, fast.inputs[0])
    link(inv_scale, fast.inputs[1])
    link(inv_shift, fast.inputs[2])
    x = _switch(made, aligned, to_grid.outputs["Vector"], fast.outputs["Vector"])

    # The box: its last node's coordinates are its dimensions minus one (single values, computed once).
    size = n.new("GeometryNodeAttributeDomainSize")
    size.component = "MESH"
    link(field, size.inputs["Geometry"])
    last_index = fmath("SUBTRACT", size.outputs["Point Count"], None)
    last_index.node.inputs[1].default_value = 1.0
    last_vector = sample_index(made, field, n.new("GeometryNodeInputPosition").outputs["Position"], last_index)
    last = n.new("ShaderNodeSeparateXYZ")
    link(last_vector, last.inputs[0])
    nx = fmath("ADD", last.outputs[0], None)
    nx.node.inputs[1].default_value = 1.0
    ny = fmath("ADD", last.outputs[1], None)
    ny.node.inputs[1].default_value = 1.0
    nxy = fmath("MULTIPLY", nx, ny)
    strides = n.new("ShaderNodeCombineXYZ")
    strides.inputs[0].default_value = 1.0
    link(nx, strides.inputs[1])
    link(nxy, strides.inputs[2])

    # Per point, as few nodes as the lookup allows (each costs a pass over the points).
    cell = vmath("FLOOR", x)
    f = n.new("ShaderNodeSeparateXYZ")
    link(vmath("SUBTRACT", x, cell), f.inputs[0])
    above = n.new("FunctionNodeCompare")   # 0 <= cell < last on every axis
    above.data_type, above.mode, above.operation = "VECTOR", "ELEMENT", "GREATER_EQUAL"
    link(cell, above.inputs[4])
    below = n.new("FunctionNodeCompare")
    below.data_type, below.mode, below.operation = "VECTOR", "ELEMENT", "LESS_THAN"
    link(cell, below.inputs[4])
    link(last_vector, below.inputs[5])
    key = vmath("DOT_PRODUCT", cell, strides.outputs["Vector"])
    covered = n.new("GeometryNodeSampleIndex")
    covered.data_type, covered.domain = "BOOLEAN", "POINT"
    link(field, covered.inputs["Geometry"])
    link(named(made, "BOOLEAN", FIELD_COVERED), covered.inputs["Value"])
    link(key, covered.inputs["Index"])
    ok = n.new("FunctionNodeBooleanMath")
    ok.operation = "AND"
    link(above.outputs["Result"], ok.inputs[0])
    link(below.outputs["Result"], ok.inputs[1])
    ok_all = n.new("FunctionNodeBooleanMath")
    ok_all.operation = "AND"
    link(ok.outputs["Boolean"], ok_all.inputs[0])
    link(covered.outputs["Value"], ok_all.inputs[1])

    d = named(made, "FLOAT_VECTOR", FIELD_DISPLACEMENT)
    # Corner k at (k & 1, k >> 1 & 1, k >> 2 & 1): each key one addition from an earlier one.
    keys = [key]
    for k in range(1, 8):
        low = k & -k   # the lowest set bit: corner k is corner k - low moved along that axis
        if low == 1:
            step = fmath("ADD", keys[k - 1], None)
            step.node.inputs[1].default_value = 1.0
        else:
            step = fmath("ADD", keys[k - low], nx if low == 2 else nxy)
        keys.append(step)
    corners = [sample_index(made, field, d, at) for at in keys]

    # a + t (b - a) in Vector Math, which Blender runs on whole spans (its Mix node goes element by
    # element, 3x the cost), the fraction t broadcast to a vector once per axis.
    def spread(axis):
        node = n.new("ShaderNodeCombineXYZ")
        for k in range(3):
            link(f.outputs[axis], node.inputs[k])
        return node.outputs["Vector"]
    tx, ty, tz = spread(0), spread(1), spread(2)

    def mix(a, b, t):
        node = n.new("ShaderNodeVectorMath")
        node.operation = "MULTIPLY_ADD"
        link(vmath("SUBTRACT", b, a), node.inputs[0])
        link(t, node.inputs[1])
        link(a, node.inputs[2])
        return node.outputs["Vector"]
    along_x = [mix(corners[2 * i], corners[2 * i + 1], tx) for i in range(4)]
    along_y = [mix(along_x[0], along_x[1], ty), mix(along_x[2], along_x[3], ty)]
    moved = mix(along_y[0], along_y[1], tz)
    back = n.new("FunctionNodeTransformDirection")
    link(moved, back.inputs["Direction"])
    link(transform, back.inputs["Transform"])
    back = _switch(made, aligned, back.outputs["Direction"], vmath("MULTIPLY", moved, scale))

    gain = fmath("MULTIPLY", fmath("MULTIPLY", gi.outputs["Strength"], gi.outputs["Mask"]), ok_all.outputs["Boolean"])
    # Layered: the lookup position is kept for the next field deformer, stored before the points move.
    keep = n.new("GeometryNodeSwitch")
    keep.input_type = "GEOMETRY"
    link(gi.outputs[LAYERED[0]], keep.inputs["Switch"])
    link(gi.outputs["Geometry"], keep.inputs["False"])
    link(store_vector(made, gi.outputs["Geometry"], FIELD_REST_POSITION, p0), keep.inputs["True"])
    setpos = n.new("GeometryNodeSetPosition")
    link(keep.outputs["Output"], setpos.inputs["Geometry"])
    link(vmath("SCALE", back, scale=gain), setpos.inputs["Offset"])
    link(setpos.outputs["Geometry"], go.inputs["Geometry"])
    arrange(made, 12, 220, 240)


def _switch(made, condition, when_false, when_true):
    """A vector Switch on a single value (Blender then evaluates only the branch it picks)."""
    node = made.nodes.new("GeometryNodeSwitch")
    node.input_type = "VECTOR"
    made.links.new(condition, node.inputs["Switch"])
    made.links.new(when_false, node.inputs["False"])
    made.links.new(when_true, node.inputs["True"])
    return node.outputs["Output"]


def _axis_aligned(made, transform, inverse):
    """Whether ``transform`` (a single matrix) only scales along the axes and moves, and then the inverse's
    diagonal and translation and its own diagonal as vectors (single values)."""
    n, link = made.nodes, made.links.new
    fmath = math(made)
    parts = n.new("FunctionNodeSeparateMatrix")
    link(transform, parts.inputs["Matrix"])
    off = [parts.outputs[f"Column {c + 1} Row {r + 1}"] for c in range(3) for r in range(3) if r != c]
    total = fmath("ABSOLUTE", off[0])
    for o in off[1:]:
        total = fmath("ADD", total, fmath("ABSOLUTE", o))
    aligned = n.new("FunctionNodeCompare")
    aligned.data_type, aligned.operation = "FLOAT", "EQUAL"
    aligned.inputs["Epsilon"].default_value = 0.0
    link(total, aligned.inputs[0])
    inv = n.new("FunctionNodeSeparateMatrix")
    link(inverse, inv.inputs["Matrix"])

    def vector(sep, sockets):
        v = n.new("ShaderNodeCombineXYZ")
        for k, name in enumerate(sockets):
            link(sep.outputs[name], v.inputs[k])
        return v.outputs["Vector"]
    diagonal = [f"Column {k + 1} Row {k + 1}" for k in range(3)]
    shift = [f"Column 4 Row {k + 1}" for k in range(3)]
    return aligned.outputs["Result"], vector(inv, diagonal), vector(inv, shift), vector(parts, diagonal)
