"""Live evaluation cost of the Geometry Nodes deformer against Blender's Mesh Deform, same process,
same mesh and cage, and the time to bake 100 frames to shape keys.

    .venv/bin/python scripts/bench_live.py [--data ../shared/data/armadillo] [--production] [--only armadillo]
    taskset -c 0 .venv/bin/python scripts/bench_live.py --only armadillo     # the same on one core

Cases: the armadillo (15,002 x 110) and a 50k-vertex UV sphere in a 98-vertex box cage, each with dense,
grid and top-16 storage, and the armadillo bound with Green coordinates (through the grid, and dense); with --production also the armadillo split twice (every triangle into four at its
edge midpoints: 240,002 vertices) in a generated 300-vertex cage, dense and grid, and Green coordinates through the grid. Per case: the mean
modifier `execution_time` over 20 cage edits for our deformer and for Mesh Deform (precision 5, and 6 on
the plain armadillo), each timed with the other hidden; the size of a .blend holding only the mesh (and
what it references: the cage, the grid nodes) for each; and, except for the production case, the time to
bake 100 frames. Prints a Markdown table and writes bench_out/bench_live.json.
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from harness.blender import bpy
from harness.markdown import table
from harness.paths import ARMADILLO, BENCH_OUT
from harness.sandbox import install_extension
from harness.scene_data import bind_mesh_deform, mesh_object, select_for_bind, set_positions
from harness.shapes import box_cage
from harness.timing import cage_stretch, modifier_times


def exec_time(ob, cage, co, n=20):
    """Mean execution time (s) of ob's first modifier over n edits of the cage."""
    times = modifier_times(ob, cage_stretch(cage, co), n)
    set_positions(cage, co)
    return float(np.mean(times[2:]))


def saved_mb(ob, path):
    """Size of a .blend holding only this object and what it references."""
    bpy.data.libraries.write(str(path), {ob}, fake_user=True)
    size = path.stat().st_size / 2 ** 20
    path.unlink()
    return size


def subdivide(v, f):
    """Every triangle into four at its edge midpoints (shared midpoints once)."""
    f = np.asarray(f)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    uniq, inv = np.unique(edges, axis=0, return_inverse=True)
    mid = len(v) + inv.reshape(3, -1).T          # (F, 3): midpoints of edges 01, 12, 20
    v = np.vstack([v, (v[uniq[:, 0]] + v[uniq[:, 1]]) / 2])
    a, b, c = f.T
    ab, bc, ca = mid.T
    return v, np.concatenate([np.stack(t, 1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])


def case(name, mv, mf, cv, cf, resolution, storage="DENSE", precisions=(5,), bake=True, method=None):
    bpy.ops.wm.read_homefile(use_empty=True)
    mesh = mesh_object(name, mv, mf)
    twin = mesh_object(name + " (Mesh Deform)", mv, mf)
    cage = mesh_object("Cage", cv, cf)
    select_for_bind(mesh, cage)
    t = time.perf_counter()
    extra = dict(method=method, outside="FIXED") if method else {}
    assert bpy.ops.object.stokes_cage_bind(resolution=resolution, storage=storage, top_k=16, **extra) == {"FINISHED"}
    bind_s = time.perf_counter() - t
    twin.hide_viewport = True
    ours = exec_time(mesh, cage, cv)
    twin.hide_viewport = False
    tmp = BENCH_OUT / "bench_live_size.blend"
    tmp.parent.mkdir(parents=True, exist_ok=True)
    row = {"case": f"{name} {'Green coordinates, ' if method == 'GREEN' else ''}{STORAGE_NAMES[storage]}", "vertices": len(mv), "cage_vertices": len(cv), "bind_s": bind_s,
           "gn_eval_ms": 1e3 * ours, "saved_mb": saved_mb(mesh, tmp)}
    for precision in precisions:
        # A fresh modifier per precision: rebinding a bound one only toggles it off until the next update.
        for old in list(twin.modifiers):
            twin.modifiers.remove(old)
        twin.hide_viewport, mesh.hide_viewport = False, True   # a hidden object is not evaluated: no bind
        md_bind_s = bind_mesh_deform(twin, cage, precision)
        # Each timed alone: with both visible the depsgraph evaluates them in parallel on the 2 cores and the
        # faster one looks slower.
        theirs = exec_time(twin, cage, cv)
        twin.hide_viewport, mesh.hide_viewport = True, False
        row.update({f"mesh_deform_p{precision}_eval_ms": 1e3 * theirs, f"mesh_deform_bind_p{precision}_s": md_bind_s,
                    f"mesh_deform_p{precision}_saved_mb": saved_mb(twin, tmp)})
    if bake:
        # Bake 100 frames of an animated cage.
        scene = bpy.context.scene
        for f, s in ((1, 1.0), (100, 1.3)):
            cage.scale = (1.0, 1.0, s)
            cage.keyframe_insert("scale", frame=f)
        bpy.context.view_layer.objects.active = mesh
        t = time.perf_counter()
        assert bpy.ops.object.stokes_cage_bake(frame_start=1, frame_end=100, target="SHAPE_KEYS") == {"FINISHED"}
        row["bake_100_s"] = time.perf_counter() - t
        scene.frame_set(50)
        t = time.perf_counter()
        for f in range(1, 101):
            scene.frame_set(f)
        row["baked_playback_ms_per_frame"] = 1e3 * (time.perf_counter() - t) / 100
    return row


STORAGE_NAMES = {"DENSE": "dense", "GRID": "grid", "TOPK": "top-16"}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ARMADILLO)
    ap.add_argument("--json", type=Path, default=BENCH_OUT / "bench_live.json")
    ap.add_argument("--production", action="store_true",
                    help="also the armadillo split twice (240,002 vertices) in a generated 300-vertex cage")
    ap.add_argument("--only", choices=("armadillo", "sphere", "production"),
                    help="just this case (e.g. under taskset, to see what the cores are worth)")
    a = ap.parse_args()
    install_extension()
    import stokes_cage as sc
    rows = []
    mv, mf = sc.load_obj(a.data / "mesh.obj")
    cv, cf = sc.load_obj(a.data / "cage.obj")
    if a.production or a.only == "production":
        pv, pf = subdivide(*subdivide(mv, mf))
        gv, gf = sc.generate_cage(pv, pf, target_vertices=300)
        for storage in ("GRID", "DENSE") if a.only in (None, "production") else ():
            rows.append(case("armadillo x16", pv, pf, gv, gf, 64, storage, precisions=(5,), bake=False))
            print(rows[-1], flush=True)
        if a.only in (None, "production"):   # Green coordinates through the grid, against the default above
            rows.append(case("armadillo x16", pv, pf, gv, gf, 64, "GRID", precisions=(5,), bake=False, method="GREEN"))
            print(rows[-1], flush=True)
    for storage in ("DENSE", "GRID", "TOPK") if a.only in (None, "armadillo") else ():
        rows.append(case("armadillo", mv, mf, cv, cf, 48, storage, precisions=(5, 6)))
        print(rows[-1], flush=True)
    if a.only in (None, "armadillo"):    # Green coordinates (their own storage), against the default above
        rows.append(case("armadillo", mv, mf, cv, cf, 48, "GRID", precisions=(5, 6), method="GREEN"))
        rows.append(case("armadillo", mv, mf, cv, cf, 48, "DENSE", precisions=(5, 6), method="GREEN"))
        print(rows[-1], flush=True)
    for storage in ("DENSE", "GRID", "TOPK") if a.only in (None, "sphere") else ():
        rows.append(sphere_case(storage))
        print(rows[-1], flush=True)
    report(rows, a.json)


def sphere_case(storage):
    """The 50k-vertex UV sphere in a 98-vertex box cage at resolution 32."""
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=256, ring_count=196, radius=1.0)
    sph = bpy.context.active_object
    sv = np.array([v.co[:] for v in sph.data.vertices])
    sf = [list(p.vertices) for p in sph.data.polygons]
    bv, bf = box_cage(sv.min(0) - 0.1, sv.max(0) + 0.1, segs=(4, 4, 4))
    return case("sphere 50k", sv, sf, bv, bf, 32, storage)


def report(rows, json_path):
    header = ["case", "vertices", "cage", "ours: GN ms/update", "Mesh Deform p5 ms/update", "ratio",
              ".blend MB (ours / Mesh Deform p5)", "our bind s", "Mesh Deform bind (p5) s", "bake 100 frames s"]
    print(table(header, [[r["case"], f"{r['vertices']:,}", r["cage_vertices"], f"{r['gn_eval_ms']:.2f}",
                          f"{r['mesh_deform_p5_eval_ms']:.2f}", f"{r['gn_eval_ms'] / r['mesh_deform_p5_eval_ms']:.2f}",
                          f"{r['saved_mb']:.1f} / {r['mesh_deform_p5_saved_mb']:.1f}", f"{r['bind_s']:.1f}",
                          f"{r['mesh_deform_bind_p5_s']:.1f}", f"{r['bake_100_s']:.2f}" if "bake_100_s" in r else None]
                         for r in rows]))
    for r in rows:
        if "mesh_deform_p6_eval_ms" in r:
            print(f"{r['case']}: ours {r['gn_eval_ms']:.2f} ms against Mesh Deform p6 {r['mesh_deform_p6_eval_ms']:.2f} ms "
                  f"({r['gn_eval_ms'] / r['mesh_deform_p6_eval_ms']:.2f}x)")
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(rows, indent=1))
