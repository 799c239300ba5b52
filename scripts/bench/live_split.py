"""Where the grid deformer's live update goes: the node pass (D_j = Σ_l u_l(j) c'_l − rest_j over the M grid
nodes) against the vertex pass (each vertex gathers its 8 nodes), and how each grows with the vertices N,
the cage vertices C and the resolution.

    .venv/bin/python scripts/bench_live_split.py [--data ../shared/data/armadillo] [--update-docs]

Per case, in one process: the mean modifier `execution_time` over 12 cage edits of the grid tree as bound
("full"); of the same tree with its vertex pass cut to one gather ("node pass"); and with its node pass
replaced by D read from an object that holds only D ("gather"); and with no offset at all ("empty": the
Set Position any Geometry Nodes deformer pays). The two parts run partly in parallel on the machine's
cores, so they need not add up to the full update. Cases: the armadillo at resolutions 32,
48 and 64; split once (60k vertices) and twice (240k) at 64 in its own cage; and split twice in a
generated 300-vertex cage. Prints a Markdown table; --update-docs writes it into docs/benchmarks.md.
"""
import argparse
from pathlib import Path

import numpy as np

from harness.blender import bpy
from harness.doc_section import update_section
from harness.paths import ARMADILLO, DOCS
from harness.sandbox import install_extension
from harness.scene_data import mesh_object, select_for_bind
from bench.live import exec_time, subdivide


BEGIN, END = "<!-- live-split:begin -->", "<!-- live-split:end -->"


def split(name, mv, mf, cv, cf, resolution):
    bpy.ops.wm.read_homefile(use_empty=True)
    mesh, cage = mesh_object(name, mv, mf), mesh_object("Cage", cv, cf)
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=resolution, storage="GRID") == {"FINISHED"}
    meta = dict(mesh["stokes_cage"])
    row = {"case": name, "vertices": len(mv), "cage_vertices": len(cv), "resolution": resolution,
           "nodes": meta["grid_nodes"], "full_ms": 1e3 * exec_time(mesh, cage, cv, n=12)}
    core = bpy.data.node_groups[f"Stokes Cage Deformer (Grid) Core {len(cv)}"]
    setpos = next(n for n in core.nodes if n.bl_idname == "GeometryNodeSetPosition")
    full_offset = next(link for link in core.links if link.to_socket == setpos.inputs["Offset"]).from_socket
    store = next(n for n in core.nodes if n.bl_idname == "GeometryNodeStoreNamedAttribute"
                 and n.inputs["Name"].default_value == ".sc_d")      # D on the nodes (not the cage's lanes)
    # Node pass: the offset is D at node 0 only, so the vertex pass is one constant gather.
    one = core.nodes.new("GeometryNodeSampleIndex")
    one.data_type, one.domain = "FLOAT_VECTOR", "POINT"
    core.links.new(store.outputs["Geometry"], one.inputs["Geometry"])
    d = core.nodes.new("GeometryNodeInputNamedAttribute")
    d.data_type = "FLOAT_VECTOR"
    d.inputs["Name"].default_value = store.inputs["Name"].default_value
    core.links.new(d.outputs["Attribute"], one.inputs["Value"])
    core.links.new(one.outputs["Value"], setpos.inputs["Offset"])
    row["node_pass_ms"] = 1e3 * exec_time(mesh, cage, cv, n=12)
    # Gather: the 8 gathers read D from an object that holds only D, no node pass. (Gathering from the nodes
    # object itself costs more the more weights it holds: 15 ms against 6 at 240k x 300, measured; the
    # shipped tree gathers from the node pass's own output, which pays that once, in the node pass.)
    bare_mesh = bpy.data.meshes.new("D only")
    bare_mesh.vertices.add(meta["grid_nodes"])
    bare_mesh.attributes.new(store.inputs["Name"].default_value, "FLOAT_VECTOR", "POINT").data.foreach_set(
        "vector", np.zeros(3 * meta["grid_nodes"], dtype=np.float32))
    bare = bpy.data.objects.new("D only", bare_mesh)
    bare_info = core.nodes.new("GeometryNodeObjectInfo")
    bare_info.transform_space = "ORIGINAL"
    bare_info.inputs["Object"].default_value = bare
    for link in list(core.links):
        if link.from_node == store and link.to_node.bl_idname == "GeometryNodeSampleIndex" and link.to_node != one:
            core.links.new(bare_info.outputs["Geometry"], link.to_socket)
    core.links.new(full_offset, setpos.inputs["Offset"])
    row["gather_ms"] = 1e3 * exec_time(mesh, cage, cv, n=12)
    # Empty: Set Position with no offset, what any Geometry Nodes deformer of this mesh costs at least.
    core.links.remove(next(link for link in core.links if link.to_socket == setpos.inputs["Offset"]))
    row["empty_ms"] = 1e3 * exec_time(mesh, cage, cv, n=12)
    print(row, flush=True)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ARMADILLO)
    ap.add_argument("--update-docs", action="store_true", help="write the table into docs/benchmarks.md")
    a = ap.parse_args()
    install_extension()
    import stokes_cage as sc
    mv, mf = sc.load_obj(a.data / "mesh.obj")
    cv, cf = sc.load_obj(a.data / "cage.obj")
    rows = [split("armadillo", mv, mf, cv, cf, res) for res in (32, 48, 64)]
    v4, f4 = subdivide(mv, mf)
    rows.append(split("armadillo x4", v4, f4, cv, cf, 64))
    v16, f16 = subdivide(v4, f4)
    rows.append(split("armadillo x16", v16, f16, cv, cf, 64))
    gv, gf = sc.generate_cage(v16, f16, target_vertices=300)
    rows.append(split("armadillo x16, generated cage", v16, f16, gv, gf, 64))
    table = ["| case | vertices N | cage C | resolution | nodes M | full ms | node pass ms | gather ms | empty ms |",
             "|---|---|---|---|---|---|---|---|---|"]
    table += [f"| {r['case']} | {r['vertices']:,} | {r['cage_vertices']} | {r['resolution']} | {r['nodes']:,} | "
              f"{r['full_ms']:.2f} | {r['node_pass_ms']:.2f} | {r['gather_ms']:.2f} | {r['empty_ms']:.2f} |" for r in rows]
    print("\n".join(table))
    if a.update_docs:
        update_section(BEGIN, END, "\n".join(table) + "\n", DOCS / "benchmarks.md")


if __name__ == "__main__":
    main()
