"""The field's lookup as a volume grid (Blender 5.0's grid nodes) against the shipped gather tree, same
process, same bind: the lead issue 41 asked to measure before choosing.

    .venv/bin/python scripts/bench_field_grid_lead.py [--data ../shared/data/armadillo] [--rounds 20]

The lead: a second modifier on the field's helper builds a vector grid aligned with the box of nodes each
evaluation (Volume Cube over the box, Grid Voxelize, since a constant cube is stored as tiles and Field to
Grid would then give one value per tile; Field to Grid gathering D from the box; NaN at nodes the field
lacks and as background, so a point whose cell misses a corner samples NaN and stays put); each object
takes one trilinear Sample Grid of it at its own positions (Object Info's relative transform carries the
grid's transform), maps the result back and keeps points whose sample is finite. It is checked against the
gather tree's result before it is timed. Rows: the gather tree (the storage as shipped), the lead, and the
lead's Sample Grid alone (its per-point floor: one Set Position by the raw sample). Prints Markdown and
writes bench_out/bench_field_grid_lead.json.
"""
import argparse
import json
import os

import numpy as np

from harness.blender import bpy
from harness.markdown import table
from harness.paths import ARMADILLO, BENCH_OUT
from harness.sandbox import install_extension
from harness.scene_data import evaluated_positions
from harness.timing import cage_stretch

from bench.field import bind, models, scene, update_cost

NAN = float("nan")
DISPLACEMENT, TABLE = ".sc_fd", ".sc_f"   # names.FIELD_DISPLACEMENT, names.FIELD_TABLE: the box's D and table


def _node(tree, kind, **props):
    node = tree.nodes.new(kind)
    for key, value in props.items():
        setattr(node, key, value)
    return node


def _group(name, inputs):
    tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
    for sock_name, sock_type in [("Geometry", "NodeSocketGeometry")] + inputs:
        tree.interface.new_socket(sock_name, in_out="INPUT", socket_type=sock_type)
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    return tree, tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")


def volume_tree(dims):
    """The helper's second modifier: its box and the vector grid "D" on the box's nodes (voxel (i, j, k)
    centred on box node (i, j, k))."""
    t, gi, go = _group("Grid lead: volume", [])
    link = t.links.new
    cube = _node(t, "GeometryNodeVolumeCube")
    cube.inputs["Min"].default_value = (0.0, 0.0, 0.0)
    cube.inputs["Max"].default_value = tuple(float(d - 1) for d in dims)   # voxel centres span [min, max]
    for axis, d in zip("XYZ", dims):
        cube.inputs[f"Resolution {axis}"].default_value = int(d)
    topology = _node(t, "GeometryNodeGetNamedGrid", data_type="FLOAT")
    topology.inputs["Name"].default_value = "density"
    link(cube.outputs["Volume"], topology.inputs["Volume"])
    voxels = _node(t, "GeometryNodeGridVoxelize", data_type="FLOAT")
    link(topology.outputs["Grid"], voxels.inputs["Grid"])
    to_grid = _node(t, "GeometryNodeFieldToGrid", data_type="FLOAT")
    to_grid.grid_items.new("VECTOR", "D")
    link(voxels.outputs["Grid"], to_grid.inputs["Topology"])

    index = _node(t, "GeometryNodeInputVoxelIndex")

    def fmath(op, a, b):
        node = _node(t, "ShaderNodeMath", operation=op)
        for k, v in enumerate((a, b)):
            if isinstance(v, float):
                node.inputs[k].default_value = v
            else:
                link(v, node.inputs[k])
        return node.outputs[0]
    flat = fmath("ADD", index.outputs["X"], fmath("MULTIPLY", float(dims[0]), fmath(
        "ADD", index.outputs["Y"], fmath("MULTIPLY", float(dims[1]), index.outputs["Z"]))))

    def gather(data_type, name):
        read = _node(t, "GeometryNodeInputNamedAttribute", data_type=data_type)
        read.inputs["Name"].default_value = name
        sample = _node(t, "GeometryNodeSampleIndex", data_type=data_type, domain="POINT")
        link(gi.outputs["Geometry"], sample.inputs["Geometry"])
        link(read.outputs["Attribute"], sample.inputs["Value"])
        link(flat, sample.inputs["Index"])
        return sample.outputs[0]
    missing = _node(t, "FunctionNodeCompare", data_type="INT", operation="LESS_THAN")
    link(gather("INT", TABLE), missing.inputs[2])
    missing.inputs[3].default_value = 0
    value = _node(t, "GeometryNodeSwitch", input_type="VECTOR")
    link(missing.outputs["Result"], value.inputs["Switch"])
    link(gather("FLOAT_VECTOR", DISPLACEMENT), value.inputs["False"])
    value.inputs["True"].default_value = (NAN, NAN, NAN)
    link(value.outputs["Output"], to_grid.inputs["D"])
    background = _node(t, "GeometryNodeSetGridBackground", data_type="VECTOR")
    link(to_grid.outputs["D"], background.inputs["Grid"])
    background.inputs["Background"].default_value = (NAN, NAN, NAN)
    store = _node(t, "GeometryNodeStoreNamedGrid", data_type="VECTOR_FLOAT")
    store.inputs["Name"].default_value = "D"
    link(cube.outputs["Volume"], store.inputs["Volume"])
    link(background.outputs["Grid"], store.inputs["Grid"])
    drop = _node(t, "GeometryNodeGetNamedGrid", data_type="FLOAT")
    drop.inputs["Name"].default_value = "density"
    drop.inputs["Remove"].default_value = True
    link(store.outputs["Volume"], drop.inputs["Volume"])
    join = _node(t, "GeometryNodeJoinGeometry")
    link(drop.outputs["Volume"], join.inputs["Geometry"])
    link(gi.outputs["Geometry"], join.inputs["Geometry"])
    link(join.outputs["Geometry"], go.inputs["Geometry"])
    return t


def lookup_tree(bare=False):
    """Each object's deformer: p' = p + T·D(p) where D(p) is finite (T: the helper's transform relative to
    the object, which Object Info applies to the grid's transform too). ``bare``: p + D(p), the sample
    alone."""
    t, gi, go = _group("Grid lead: lookup" + (" (bare)" if bare else ""), [("Field", "NodeSocketObject")])
    link = t.links.new
    info = _node(t, "GeometryNodeObjectInfo", transform_space="RELATIVE")
    link(gi.outputs["Field"], info.inputs["Object"])
    grid = _node(t, "GeometryNodeGetNamedGrid", data_type="VECTOR")
    grid.inputs["Name"].default_value = "D"
    link(info.outputs["Geometry"], grid.inputs["Volume"])
    sample = _node(t, "GeometryNodeSampleGrid", data_type="VECTOR")
    link(grid.outputs["Grid"], sample.inputs["Grid"])
    link(_node(t, "GeometryNodeInputPosition").outputs["Position"], sample.inputs["Position"])
    move = _node(t, "GeometryNodeSetPosition")
    link(gi.outputs["Geometry"], move.inputs["Geometry"])
    if bare:
        link(sample.outputs["Value"], move.inputs["Offset"])
    else:
        back = _node(t, "FunctionNodeTransformDirection")
        link(sample.outputs["Value"], back.inputs["Direction"])
        link(info.outputs["Transform"], back.inputs["Transform"])
        length = _node(t, "ShaderNodeVectorMath", operation="LENGTH")
        link(sample.outputs["Value"], length.inputs[0])
        finite = _node(t, "FunctionNodeCompare", data_type="FLOAT", operation="LESS_THAN")   # NaN compares false
        link(length.outputs["Value"], finite.inputs[0])
        finite.inputs[1].default_value = 1e30
        offset = _node(t, "GeometryNodeSwitch", input_type="VECTOR")
        link(finite.outputs["Result"], offset.inputs["Switch"])
        link(back.outputs["Direction"], offset.inputs["True"])
        link(offset.outputs["Output"], move.inputs["Offset"])
    link(move.outputs["Geometry"], go.inputs["Geometry"])
    return t


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=type(ARMADILLO), default=ARMADILLO)
    ap.add_argument("--rounds", type=int, default=20)
    a = ap.parse_args()
    if not hasattr(bpy.types, "GeometryNodeSampleGrid"):
        print(f"Blender {bpy.app.version_string} has no grid nodes (5.0 has): nothing to compare")
        return 0
    install_extension()
    _, twice, cv, cf = models(a.data)
    (ob,), cage = scene([("armadillo x16", *twice)], cv, cf)
    bind([ob], cage, "FIELD")
    helper = bpy.data.objects[ob["stokes_cage"]["field"]]
    dims = [int(d) for d in helper["stokes_cage_field"]["dims"]]
    diag = float(np.linalg.norm(twice[0].max(0) - twice[0].min(0)))
    rows = []
    pose = cage_stretch(cage, cv.copy())

    def posed_result():
        pose(3)
        bpy.context.evaluated_depsgraph_get().update()
        return evaluated_positions(ob)
    gather = posed_result()
    rows.append(dict(variant="gather tree (shipped)", **_cost(ob, helper, cage, cv, a.rounds), error=0.0))
    helper.modifiers.new("Grid lead", "NODES").node_group = volume_tree(dims)
    modifier = ob.modifiers[0]
    for bare in (False, True):
        modifier.node_group = lookup_tree(bare)
        field_input = next(i.identifier for i in modifier.node_group.interface.items_tree if i.name == "Field")
        modifier[field_input] = helper
        err = float(np.abs(posed_result() - gather).max() / diag) if not bare else float("nan")
        rows.append(dict(variant="grid lead" + (": Sample Grid alone" if bare else ""),
                         **_cost(ob, helper, cage, cv, a.rounds), error=err))
    print(f"Blender {bpy.app.version_string}, {os.cpu_count()} cores; 240,002 points, box {dims} "
          f"({int(np.prod(dims)):,} voxels), {int(helper['stokes_cage_field']['nodes']):,} field nodes\n")
    print(table(["variant", "update ms", "helper ms", "per-point ms", "max |diff| / diagonal"],
                [[r["variant"], f"{r['update_ms']:.2f}", f"{r['helper_ms']:.2f}", f"{r['update_ms'] - r['helper_ms']:.2f}",
                  "" if r["error"] != r["error"] else f"{r['error']:.1e}"] for r in rows]))
    assert rows[1]["error"] < 1e-5, "the grid lead does not match the gather tree: it is not a fair comparison"
    path = BENCH_OUT / "bench_field_grid_lead.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(dict(blender=bpy.app.version_string, dims=dims, rows=rows), indent=1))
    return 0


def _cost(ob, helper, cage, cv, rounds):
    update, helper_ms = update_cost([ob], cage, cv, rounds)
    return dict(update_ms=update, helper_ms=helper_ms)
