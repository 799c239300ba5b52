"""Live evaluation cost of the Geometry Nodes deformer against Blender's Mesh Deform, same process,
same mesh and cage, and the time to bake 100 frames to shape keys.

    .venv/bin/python scripts/bench_live.py [--data ../shared/data/armadillo]

Cases: the armadillo (15,002 x 110) and a 50k-vertex UV sphere in a 98-vertex box cage. Per case: the
mean modifier `execution_time` over 20 cage edits for our deformer (dense weights) and for Mesh Deform
(bound at precision 5), each timed with the other hidden. Prints a Markdown table and writes
bench_out/bench_live.json.
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from harness.blender import bpy
from harness.paths import ARMADILLO, BENCH_OUT
from harness.sandbox import install_extension
from harness.scene_data import mesh_object, select_for_bind, set_positions
from harness.shapes import box_cage
from harness.timing import cage_stretch, modifier_times


def exec_time(ob, cage, co, n=20):
    """Mean execution time (s) of ob's first modifier over n edits of the cage."""
    times = modifier_times(ob, cage_stretch(cage, co), n)
    set_positions(cage, co)
    return float(np.mean(times[2:]))


def case(name, mv, mf, cv, cf, resolution, storage="DENSE"):
    bpy.ops.wm.read_homefile(use_empty=True)
    mesh = mesh_object(name, mv, mf)
    twin = mesh_object(name + " (Mesh Deform)", mv, mf)
    cage = mesh_object("Cage", cv, cf)
    select_for_bind(mesh, cage)
    t = time.perf_counter()
    assert bpy.ops.object.stokes_cage_bind(resolution=resolution, storage=storage, top_k=16) == {"FINISHED"}
    bind_s = time.perf_counter() - t
    md = twin.modifiers.new("md", "MESH_DEFORM")
    md.object = cage
    md.precision = 5
    bpy.context.view_layer.objects.active = twin
    t = time.perf_counter()
    with bpy.context.temp_override(object=twin, active_object=twin):
        bpy.ops.object.meshdeform_bind(modifier="md")
    bpy.context.view_layer.update()
    md_bind_s = time.perf_counter() - t
    # Each timed alone: with both visible the depsgraph evaluates them in parallel on the 2 cores and the
    # faster one looks slower.
    twin.hide_viewport = True
    ours = exec_time(mesh, cage, cv)
    twin.hide_viewport, mesh.hide_viewport = False, True
    theirs = exec_time(twin, cage, cv)
    twin.hide_viewport, mesh.hide_viewport = True, False
    # Bake 100 frames of an animated cage.
    scene = bpy.context.scene
    for f, s in ((1, 1.0), (100, 1.3)):
        cage.scale = (1.0, 1.0, s)
        cage.keyframe_insert("scale", frame=f)
    bpy.context.view_layer.objects.active = mesh
    t = time.perf_counter()
    assert bpy.ops.object.stokes_cage_bake(frame_start=1, frame_end=100, target="SHAPE_KEYS") == {"FINISHED"}
    bake_s = time.perf_counter() - t
    scene.frame_set(50)
    t = time.perf_counter()
    for f in range(1, 101):
        scene.frame_set(f)
    playback = (time.perf_counter() - t) / 100
    return {"case": name + (" top-16" if storage == "TOPK" else " dense"), "vertices": len(mv), "cage_vertices": len(cv), "bind_s": bind_s,
            "gn_eval_ms": 1e3 * ours, "mesh_deform_eval_ms": 1e3 * theirs, "mesh_deform_bind_p5_s": md_bind_s,
            "bake_100_s": bake_s, "baked_playback_ms_per_frame": 1e3 * playback}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ARMADILLO)
    ap.add_argument("--json", type=Path, default=BENCH_OUT / "bench_live.json")
    a = ap.parse_args()
    install_extension()
    import stokes_cage as sc
    rows = []
    mv, mf = sc.load_obj(a.data / "mesh.obj")
    cv, cf = sc.load_obj(a.data / "cage.obj")
    rows.append(case("armadillo", mv, mf, cv, cf, 48))
    rows.append(case("armadillo", mv, mf, cv, cf, 48, "TOPK"))
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=256, ring_count=196, radius=1.0)
    sph = bpy.context.active_object
    sv = np.array([v.co[:] for v in sph.data.vertices])
    sf = [list(p.vertices) for p in sph.data.polygons]
    bv, bf = box_cage(sv.min(0) - 0.1, sv.max(0) + 0.1, segs=(4, 4, 4))
    rows.append(case("sphere 50k", sv, sf, bv, bf, 32))
    rows.append(case("sphere 50k", sv, sf, bv, bf, 32, "TOPK"))
    print("| case | vertices | cage | ours: GN ms/update | Mesh Deform ms/update | our bind s | Mesh Deform bind (p5) s | bake 100 frames s | baked playback ms/frame |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['case']} | {r['vertices']:,} | {r['cage_vertices']} | {r['gn_eval_ms']:.1f} | {r['mesh_deform_eval_ms']:.1f} | "
              f"{r['bind_s']:.1f} | {r['mesh_deform_bind_p5_s']:.1f} | {r['bake_100_s']:.2f} | {r['baked_playback_ms_per_frame']:.1f} |")
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps(rows, indent=1))
