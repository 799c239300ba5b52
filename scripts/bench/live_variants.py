"""Where the live deformer's time goes: variants of the exact dense deformer timed against Mesh Deform.

    .venv/bin/python scripts/bench_live_variants.py [--data ../shared/data/armadillo] [--resolution 48]

One Blender process, the armadillo (15,002 vertices, 110 cage vertices) bound once with the default method;
every variant deforms a copy of the mesh by the same weights and is timed alone (the others hidden, so the
depsgraph does not evaluate them in parallel) by its modifier's `execution_time` over 20 cage edits:
- `shipped`: the add-on's dense tree (nodes/zone.py): a Repeat Zone over the cage points, per point one FLOAT weight
  attribute, SCALE of the sampled cage point and ADD (two field passes per handle);
- `lanes`: three handles per FLOAT_VECTOR attribute, one MULTIPLY_ADD per handle into three per-axis
  accumulators (one field pass per handle), summed by three dot products at the end;
- `transform point`: three handles per FLOAT_VECTOR attribute through Transform Point with a matrix of three
  sampled cage points, plus ADD;
- `unrolled`: no zone, one SCALE/MULTIPLY_ADD node per handle with fixed attribute names;
- `armature`: Blender's Armature modifier, one bone per cage vertex, |w| / max Σ|w| as vertex-group weights
  and a still bone taking the rest (only the modifier's time; bones moved directly, not by constraints);
- `add floor`: a chain of 110 plain vector ADDs of attributes (the cheapest field pass: a lower bound for any
  tree that touches every handle once);
- Blender's Mesh Deform bound at precision 6.
Each variant's result is checked against W c' (the exact deformation of the same weights). Prints a
Markdown table and writes bench_out/bench_live_variants.json.
"""
import argparse
import json
import sys
import time
import types
from pathlib import Path

from harness.blender import bpy
import bmesh  # noqa: E402  (after bpy, which provides it)
import numpy as np

import stokes_cage as sc

from harness.paths import ARMADILLO, BENCH_OUT, ROOT
from harness.scene_data import evaluated_positions, mesh_object, set_positions
from harness.timing import cage_stretch, modifier_times

# The add-on's modules without installing it (its package name is taken by the native module).
_pkg = types.ModuleType("stokes_cage_addon")
_pkg.__path__ = [str(ROOT / "addon" / "stokes_cage")]
sys.modules["stokes_cage_addon"] = _pkg
import stokes_cage_addon.attributes as attributes  # noqa: E402
import stokes_cage_addon.nodes as nodes  # noqa: E402
import stokes_cage_addon.nodes.zone as zone  # noqa: E402
from stokes_cage_addon.names import NAMESPACE, REST, WEIGHT  # noqa: E402


def new_tree(name):
    tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Cage", in_out="INPUT", socket_type="NodeSocketObject")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    n = tree.nodes
    gi, go = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    info = n.new("GeometryNodeObjectInfo")
    info.transform_space = "RELATIVE"
    tree.links.new(gi.outputs["Cage"], info.inputs["Object"])
    return tree, gi, go, info, n.new("GeometryNodeInputPosition")


def cage_point(tree, info, pos, index):
    s = tree.nodes.new("GeometryNodeSampleIndex")
    s.data_type, s.domain = "FLOAT_VECTOR", "POINT"
    tree.links.new(info.outputs["Geometry"], s.inputs["Geometry"])
    tree.links.new(pos.outputs["Position"], s.inputs["Value"])
    s.inputs["Index"].default_value = index
    return s.outputs["Value"]


def attribute(tree, name, kind="FLOAT_VECTOR"):
    a = tree.nodes.new("GeometryNodeInputNamedAttribute")
    a.data_type = kind
    a.inputs["Name"].default_value = name
    return a.outputs["Attribute"]


def vmath(tree, op, *inputs):
    m = tree.nodes.new("ShaderNodeVectorMath")
    m.operation = op
    for k, x in enumerate(inputs):
        if isinstance(x, tuple):
            m.inputs[k].default_value = x
        else:
            tree.links.new(x, m.inputs[k])
    return m.outputs["Value" if op == "DOT_PRODUCT" else "Vector"]


def finish(tree, gi, go, total, offset=True):
    """Set Position: Offset = total − rest (offset form) or Position = total."""
    if offset:
        total = vmath(tree, "SUBTRACT", total, attribute(tree, ".sc_rest"))
    sp = tree.nodes.new("GeometryNodeSetPosition")
    tree.links.new(gi.outputs["Geometry"], sp.inputs["Geometry"])
    tree.links.new(total, sp.inputs["Offset" if offset else "Position"])
    tree.links.new(sp.outputs["Geometry"], go.inputs["Geometry"])
    return tree


def lanes_tree(groups):
    tree, gi, go, info, pos = new_tree("lanes")
    acc = [None] * 3
    for g in range(groups):
        w = attribute(tree, f".lv_{g}")
        seps = []
        for j in range(3):
            sep = tree.nodes.new("ShaderNodeSeparateXYZ")
            tree.links.new(cage_point(tree, info, pos, 3 * g + j), sep.inputs[0])
            seps.append(sep)
        for axis in range(3):
            comb = tree.nodes.new("ShaderNodeCombineXYZ")
            for j in range(3):
                tree.links.new(seps[j].outputs[axis], comb.inputs[j])
            c = comb.outputs[0]
            acc[axis] = vmath(tree, "MULTIPLY", w, c) if acc[axis] is None else vmath(tree, "MULTIPLY_ADD", w, c, acc[axis])
    comb = tree.nodes.new("ShaderNodeCombineXYZ")
    for axis in range(3):
        tree.links.new(vmath(tree, "DOT_PRODUCT", acc[axis], (1.0, 1.0, 1.0)), comb.inputs[axis])
    return finish(tree, gi, go, comb.outputs[0])


def transform_point_tree(groups):
    tree, gi, go, info, pos = new_tree("transform point")
    total = None
    for g in range(groups):
        cm = tree.nodes.new("FunctionNodeCombineMatrix")
        for c in range(3):
            sep = tree.nodes.new("ShaderNodeSeparateXYZ")
            tree.links.new(cage_point(tree, info, pos, 3 * g + c), sep.inputs[0])
            for r in range(3):
                tree.links.new(sep.outputs[r], cm.inputs[4 * c + r])
        tp = tree.nodes.new("FunctionNodeTransformPoint")
        tree.links.new(attribute(tree, f".lv_{g}"), tp.inputs["Vector"])
        tree.links.new(cm.outputs[0], tp.inputs["Transform"])
        total = tp.outputs[0] if total is None else vmath(tree, "ADD", total, tp.outputs[0])
    return finish(tree, gi, go, total)


def unrolled_tree(handles):
    tree, gi, go, info, pos = new_tree("unrolled")
    total = None
    for h in range(handles):
        w, c = attribute(tree, f".sc_w_{h}", "FLOAT"), cage_point(tree, info, pos, h)
        if total is None:
            m = tree.nodes.new("ShaderNodeVectorMath")
            m.operation = "SCALE"
            tree.links.new(c, m.inputs[0])
            tree.links.new(w, m.inputs["Scale"])
            total = m.outputs["Vector"]
        else:
            total = vmath(tree, "MULTIPLY_ADD", c, w, total)
    return finish(tree, gi, go, total)


def add_floor_tree(handles, groups):
    tree, gi, go, _, _ = new_tree("add floor")
    total = None
    for h in range(handles):
        a = attribute(tree, f".lv_{h % groups}")
        total = a if total is None else vmath(tree, "ADD", total, a)
    return finish(tree, gi, go, total, offset=False)


def armature_rig(ob, cage_v, W):
    """One bone per cage vertex at its rest position, plus a still bone for the rest of each vertex's weight."""
    arm = bpy.data.armatures.new("rig")
    rig = bpy.data.objects.new("rig", arm)
    bpy.context.scene.collection.objects.link(rig)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    L = len(cage_v)
    for j in range(L + 1):
        b = arm.edit_bones.new(f"b{j}")
        h = cage_v[j % L]
        b.head, b.tail = h, (h[0], h[1], h[2] + 0.05)
    bpy.ops.object.mode_set(mode="OBJECT")
    for j in range(L + 1):
        ob.vertex_groups.new(name=f"b{j}")
    A = np.abs(W)
    smax = A.sum(1).max() * (1 + 1e-6)
    bm = bmesh.new()
    bm.from_mesh(ob.data)
    dl = bm.verts.layers.deform.verify()
    for v in bm.verts:
        d, row = v[dl], A[v.index] / smax
        for j in np.nonzero(row > 0)[0].tolist():
            d[j] = float(row[j])
        d[L] = float(1.0 - A[v.index].sum() / smax)
    bm.to_mesh(ob.data)
    bm.free()
    ob.modifiers.new("armature", "ARMATURE").object = rig
    return rig


def timed(ob, edit, reps=20):
    return 1e3 * float(np.median(modifier_times(ob, edit, reps)[3:]))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ARMADILLO)
    ap.add_argument("--resolution", type=int, default=48)
    ap.add_argument("--rounds", type=int, default=3, help="timing rounds over all variants (the median is kept)")
    ap.add_argument("--json", type=Path, default=BENCH_OUT / "bench_live_variants.json")
    a = ap.parse_args()
    mv, mf = sc.load_obj(a.data / "mesh.obj")
    cv, cf = sc.load_obj(a.data / "cage.obj")
    W = sc.bind(cv, cf, mv, resolution=a.resolution).weights
    n, L = W.shape
    G = -(-L // 3)
    Wp = np.zeros((n, 3 * G))
    Wp[:, :L] = W
    bpy.ops.wm.read_homefile(use_empty=True)
    cage = mesh_object("Cage", cv, cf)

    def mesh(name, scalar=False, vector=False):
        ob = mesh_object(name, mv, mf)
        if scalar:   # dense storage's layout: a FLOAT per cage vertex, and the rest term
            attributes.write_columns(ob.data, W, NAMESPACE + WEIGHT)
        attributes.write_vector(ob.data, NAMESPACE + REST, W @ cv)
        for g in range(G if vector else 0):
            ob.data.attributes.new(f".lv_{g}", "FLOAT_VECTOR", "POINT").data.foreach_set(
                "vector", np.ascontiguousarray(Wp[:, 3 * g:3 * g + 3], dtype=np.float32).ravel())
        return ob

    def gn(ob, tree):
        mod = ob.modifiers.new("deform", "NODES")
        mod.node_group = tree
        mod[nodes.input_identifier(tree, "Cage")] = cage
        return ob

    variants = {
        "shipped (repeat zone, 2 passes per handle)": gn(mesh("shipped", scalar=True), zone.ensure_tree()),
        "lanes (MULTIPLY_ADD, 1 pass per handle)": gn(mesh("lanes", vector=True), lanes_tree(G)),
        "transform point (3 handles per node)": gn(mesh("tp", vector=True), transform_point_tree(G)),
        "unrolled (MULTIPLY_ADD per handle)": gn(mesh("unrolled", scalar=True), unrolled_tree(L)),
        "add floor (110 plain ADDs)": gn(mesh("floor", vector=True), add_floor_tree(L, G)),
    }
    md = mesh("Mesh Deform")
    m = md.modifiers.new("md", "MESH_DEFORM")
    m.object, m.precision = cage, 6
    bpy.context.view_layer.objects.active = md
    t0 = time.perf_counter()
    with bpy.context.temp_override(object=md, active_object=md):
        bpy.ops.object.meshdeform_bind(modifier="md")
    md_bind = time.perf_counter() - t0
    arm_ob = mesh("armature")
    rig = armature_rig(arm_ob, cv, W)

    pose, _ = sc.load_obj(a.data / "cage_deformed_03.obj")
    diag = float(np.linalg.norm(mv.max(0) - mv.min(0)))
    set_positions(cage, pose)
    errors = {k: float(np.abs(evaluated_positions(ob) - W @ pose).max() / diag) for k, ob in variants.items()
              if not k.startswith("add floor")}
    errors["Mesh Deform p6"] = float(np.abs(evaluated_positions(md) - W @ pose).max() / diag)
    set_positions(cage, cv)

    cage_edit = cage_stretch(cage, cv)

    def bone_edit(k):
        for j, pb in enumerate(rig.pose.bones[:L]):
            pb.location = (0.0, 0.0, 0.01 * (k % 5) * (j % 3))

    everything = list(variants.values()) + [md, arm_ob]
    runs = {k: [] for k in list(variants) + ["Mesh Deform p6", "armature (modifier only)"]}
    for _ in range(a.rounds):
        for name, ob, edit in [(k, ob, cage_edit) for k, ob in variants.items()] + [
                ("Mesh Deform p6", md, cage_edit), ("armature (modifier only)", arm_ob, bone_edit)]:
            for o in everything:
                o.hide_viewport = o is not ob
            runs[name].append(timed(ob, edit))
        set_positions(cage, cv)
    ms = {k: float(np.median(v)) for k, v in runs.items()}
    base = ms["Mesh Deform p6"]
    print(f"armadillo, {n:,} vertices, {L} cage vertices; weights from the default bind at {a.resolution}; "
          f"Mesh Deform bound at precision 6 in {md_bind:.1f} s")
    print("| variant | ms per update | x Mesh Deform p6 | max error / diagonal against W c' |")
    print("|---|---|---|---|")
    for k, v in ms.items():
        e = errors.get(k)
        print(f"| {k} | {v:.2f} | {v / base:.1f} | {'' if e is None else format(e, '.1e')} |")
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps({"ms": ms, "runs": runs, "errors": errors, "vertices": n, "handles": L}, indent=1))
