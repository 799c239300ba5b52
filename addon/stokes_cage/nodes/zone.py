"""The deformers of weights stored per vertex (dense and Top K storage): one fixed tree serves every cage
size. A Repeat Zone runs once per cage point (Top K: K times), reads the weight attribute of that cage
vertex (``<namespace>w_<i>``; Top K: the j-th index ``i_<j>`` and weight ``t_<j>``), names built at run
time, samples the evaluated cage position (Object Info in relative space: shape keys, armatures, hooks,
transforms and live Edit Mode all count) and accumulates Σ w_i c'_i as a field. The offset form
p' = p + (Σ w c' − Σ w c_rest) keeps the rest pose exact."""
from . import attribute_name, interface, named, object_geometry, offset_by, sample_index, tree, vector_math
from ..names import REST, TOPK_INDEX, TOPK_TREE_NAME, TOPK_WEIGHT, TREE_NAME, WEIGHT

TREE_VERSION = 3
# Top K's extra input: how many (index, weight) pairs each vertex holds.
K_INPUT = ("K", "NodeSocketInt", 16, 1, 64)


def ensure_tree(topk: bool = False):
    """The shared deformer tree, built once per .blend: dense (the zone over the cage points, weight
    ``w_<i>``) or Top K (K times, index ``i_<j>`` and weight ``t_<j>``, the cage sampled at a per-point index)."""
    made, current = tree(TOPK_TREE_NAME if topk else TREE_NAME, TREE_VERSION)
    if current:
        return made
    interface(made, extra=[K_INPUT] if topk else ())
    n, link = made.nodes, made.links.new
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    cage = object_geometry(made, gi.outputs["Cage"], "RELATIVE")
    size = n.new("GeometryNodeAttributeDomainSize")
    size.component = "MESH"
    link(cage, size.inputs["Geometry"])

    rin, rout = n.new("GeometryNodeRepeatInput"), n.new("GeometryNodeRepeatOutput")
    rin.pair_with_output(rout)
    rout.repeat_items.clear()
    rout.repeat_items.new("VECTOR", "Sum")
    rout.repeat_items.new("INT", "Index")
    link(gi.outputs["K"] if topk else size.outputs["Point Count"], rin.inputs["Iterations"])
    index, namespace = rin.outputs["Index"], gi.outputs["Namespace"]

    weight = named(made, "FLOAT", name_socket=attribute_name(made, namespace, TOPK_WEIGHT if topk else WEIGHT, index))
    at = named(made, "INT", name_socket=attribute_name(made, namespace, TOPK_INDEX, index)) if topk else index
    position = n.new("GeometryNodeInputPosition").outputs["Position"]
    vmath = vector_math(made)
    link(vmath("ADD", rin.outputs["Sum"], vmath("SCALE", sample_index(made, cage, position, at), scale=weight)),
         rout.inputs["Sum"])
    inc = n.new("ShaderNodeMath")
    inc.operation = "ADD"
    inc.inputs[1].default_value = 1.0
    link(index, inc.inputs[0])
    link(inc.outputs["Value"], rout.inputs["Index"])

    rest = named(made, "FLOAT_VECTOR", name_socket=attribute_name(made, namespace, REST))
    offset_by(made, gi, go, vmath("SUBTRACT", rout.outputs["Sum"], rest))
    return made
