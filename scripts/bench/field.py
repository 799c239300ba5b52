"""Field storage (a cage's deformation field, looked up per point) against grid storage (per vertex) and
Blender's Mesh Deform, same process, same mesh and cage.

    .venv/bin/python scripts/bench_field.py [--data ../shared/data/armadillo] [--rounds 20]
    .venv42/bin/python scripts/bench_field.py              # Blender 4.2 LTS: field against grid
    .venv/bin/python scripts/bench_field.py --scaling      # the field's update on 1 and 2 cores (taskset)

Cases: the armadillo split twice (every triangle into four at its edge midpoints: 240,002 vertices) in a
generated 300-vertex cage at resolution 64, bound with Field, with Grid and with Mesh Deform (precision 5);
then the same cage with two objects, that mesh and the armadillo split once (60,002 vertices), both on one
field, against each bound alone with Grid. All of them live in one scene on one cage and are timed in turn
within each round (the other cases' modifiers off), so this machine's drift hits every case alike. Per
case: the update's cost (medians over 20 rounds of the modifiers' ``execution_time`` summed, the field's
helper included, and of it the helper's node pass), the size of a .blend holding only the bound object(s)
and what they reference, and the bind (the 60k one's extends the field the 240k one made).
``--loop S`` binds the 240k field and edits the cage for S seconds, for a profiler. ``--scaling`` runs the 240k field and Mesh Deform under ``taskset -c 0`` and ``-c 0,1`` (and more cores
where the machine has them) in fresh processes. Prints Markdown and writes bench_out/bench_field.json.
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from harness.blender import bpy
from harness.markdown import table
from harness.paths import ARMADILLO, BENCH_OUT
from harness.sandbox import install_extension
from harness.scene_data import bind_mesh_deform, evaluated_positions, mesh_object, set_positions
from harness.timing import cage_stretch

from bench.live import saved_mb, subdivide

RESOLUTION = 64


def update_cost(objects, cage, co, rounds):
    """Medians over ``rounds`` cage edits of the modifiers' execution_time summed over ``objects`` and the
    field helpers they read, and of the helpers' alone (the node pass), in ms."""
    edit = cage_stretch(cage, co)
    total, passes = [], []
    for k in range(rounds + 2):
        edit(k)
        dg = bpy.context.evaluated_depsgraph_get()
        dg.update()
        ours = sum(m.execution_time for o in objects for m in o.evaluated_get(dg).modifiers)
        helper = sum(m.execution_time for o in helpers_of(objects) for m in o.evaluated_get(dg).modifiers)
        if k >= 2:
            total.append(ours + helper)
            passes.append(helper)
    set_positions(cage, co)
    return 1e3 * float(np.median(total)), 1e3 * float(np.median(passes))


def helpers_of(objects):
    names = {o.get("stokes_cage", {}).get("field") for o in objects} - {None}
    return [bpy.data.objects[n] for n in names]


def scene(meshes, cv, cf):
    bpy.ops.wm.read_homefile(use_empty=True)
    objs = [mesh_object(name, v, f) for name, v, f in meshes]
    cage = mesh_object("Cage", cv, cf)
    return objs, cage


def bind(objs, cage, storage):
    bpy.ops.object.select_all(action="DESELECT")
    for o in list(objs) + [cage]:
        o.select_set(True)
    bpy.context.view_layer.objects.active = cage
    t = time.perf_counter()
    assert bpy.ops.object.stokes_cage_bind(resolution=RESOLUTION, storage=storage) == {"FINISHED"}
    return time.perf_counter() - t


def saved_all_mb(objs, path):
    bpy.data.libraries.write(str(path), set(objs), fake_user=True)
    size = path.stat().st_size / 2 ** 20
    path.unlink()
    return size


def ours(meshes, cv, cf, storage, rounds, tmp):
    """Bind every mesh of ``meshes`` to the cage with ``storage`` (all at once: a field shares one)."""
    objs, cage = scene(meshes, cv, cf)
    bind_s = bind(objs, cage, storage)
    mod_ms, pass_ms = update_cost(objs, cage, cv, rounds)
    return dict(storage=storage, bind_s=bind_s, update_ms=mod_ms, field_pass_ms=pass_ms, saved_mb=saved_all_mb(objs, tmp),
                nodes=sum(int(o["stokes_cage"].get("grid_nodes", 0)) for o in objs)
                or int(helpers_of(objs)[0]["stokes_cage_field"]["nodes"]))


def mesh_deform(name, v, f, cv, cf, rounds, tmp):
    objs, cage = scene([(name, v, f)], cv, cf)
    twin = objs[0]
    bind_s = bind_mesh_deform(twin, cage, 5)
    mod_ms, _ = update_cost([twin], cage, cv, rounds)
    return dict(storage="MESH_DEFORM", bind_s=bind_s, update_ms=mod_ms, saved_mb=saved_mb(twin, tmp))


def models(data):
    import stokes_cage as sc
    mv, mf = sc.load_obj(data / "mesh.obj")
    once = subdivide(mv, mf)
    twice = subdivide(*once)
    cv, cf = sc.generate_cage(*twice, target_vertices=300)[:2]
    return once, twice, cv, cf


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ARMADILLO)
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--json", type=Path, default=BENCH_OUT / "bench_field.json")
    ap.add_argument("--scaling", action="store_true", help="the 240k update on 1, 2, ... cores (fresh processes)")
    ap.add_argument("--rest-edit", action="store_true",
                    help="only Edit Rest Cage's re-solve: the armadillo (15k) bound at 64, its cage edited")
    ap.add_argument("--one", choices=("FIELD", "GRID", "MESH_DEFORM"), help=argparse.SUPPRESS)
    ap.add_argument("--loop", type=float, metavar="SECONDS",
                    help="bind the 240k case with Field, print its PID and READY, then edit the cage for this "
                         "long (for perf record -p PID)")
    a = ap.parse_args()
    if a.scaling:
        return scaling(a)
    module = install_extension()
    if a.rest_edit:
        return rest_edit_cost(module, a.data, a.rounds)
    once, twice, cv, cf = models(a.data)
    tmp = BENCH_OUT / "bench_field_size.blend"
    tmp.parent.mkdir(parents=True, exist_ok=True)
    big = ("armadillo x16", *twice)
    if a.loop:
        objs, cage = scene([big], cv, cf)
        bind(objs, cage, "FIELD")
        edit = cage_stretch(cage, cv)
        print(f"PID {os.getpid()} READY", flush=True)
        t, k = time.perf_counter(), 0
        while time.perf_counter() - t < a.loop:
            edit(k)
            bpy.context.evaluated_depsgraph_get().update()
            k += 1
        print(f"{k} updates", flush=True)
        return 0
    if a.one:   # one row, for --scaling's subprocesses
        row = mesh_deform(*big, cv, cf, a.rounds, tmp) if a.one == "MESH_DEFORM" else ours([big], cv, cf, a.one, a.rounds, tmp)
        print("ROW " + json.dumps(row))
        return 0
    rows = interleaved(big, ("armadillo x4", *once), cv, cf, a.rounds, tmp)
    report(rows, a.json, bpy.app.version_string)
    return 0


def interleaved(big, small, cv, cf, rounds, tmp):
    """Every case in one scene on one cage, timed in turn within each round (the others' modifiers off, the
    same cage edit), so that the machine's drift hits all alike: the 240k mesh with Field, with Grid and with
    Mesh Deform, the 240k and 60k meshes on one field, the 60k alone with Grid."""
    bpy.ops.wm.read_homefile(use_empty=True)
    cage = mesh_object("Cage", cv, cf)
    objs = {key: mesh_object(f"{name} {key}", v, f) for key, (name, v, f) in
            [("field", big), ("grid", big), ("md", big), ("field small", small), ("grid small", small)]}
    binds = {"field": bind([objs["field"]], cage, "FIELD"), "grid": bind([objs["grid"]], cage, "GRID"),
             "field small": bind([objs["field small"]], cage, "FIELD"),   # extends the same field
             "grid small": bind([objs["grid small"]], cage, "GRID")}
    has_md = hasattr(bpy.types, "MeshDeformModifier")
    if has_md:
        binds["md"] = bind_mesh_deform(objs["md"], cage, 5)
    else:
        bpy.data.objects.remove(objs.pop("md"))
    helper = helpers_of([objs["field"]])[0]
    # (case, storage, the objects whose modifiers it times, the binds it took)
    cases = [("240k", "FIELD", ["field"], ["field"]), ("240k", "GRID", ["grid"], ["grid"]),
             ("240k", "MESH_DEFORM", ["md"], ["md"]),
             ("240k + 60k, one cage", "FIELD", ["field", "field small"], ["field", "field small"]),
             ("60k alone", "GRID", ["grid small"], ["grid small"])]
    cases = [c for c in cases if all(k in objs for k in c[2])]
    every = list(objs.values()) + [helper]
    edit = cage_stretch(cage, cv)
    totals, passes = [[] for _ in cases], [[] for _ in cases]
    for k in range(rounds + 2):
        for i, (_, storage, keys, _) in enumerate(cases):
            users = [objs[key] for key in keys]
            on = {o.name for o in users} | ({helper.name} if storage == "FIELD" else set())
            for o in every:
                for m in o.modifiers:
                    m.show_viewport = o.name in on
            edit(k)
            dg = bpy.context.evaluated_depsgraph_get()
            dg.update()
            if k >= 2:
                own = sum(m.execution_time for o in users for m in o.evaluated_get(dg).modifiers)
                field_pass = sum(m.execution_time for m in helper.evaluated_get(dg).modifiers) if storage == "FIELD" else 0.0
                totals[i].append(1e3 * (own + field_pass))
                passes[i].append(1e3 * field_pass)
    for o in every:
        for m in o.modifiers:
            m.show_viewport = True
    set_positions(cage, cv)
    rows = []
    for (case, storage, keys, bound), total, field_pass in zip(cases, totals, passes):
        users = [objs[key] for key in keys]
        nodes = (int(helper["stokes_cage_field"]["nodes"]) if storage == "FIELD"
                 else sum(int(o.get("stokes_cage", {}).get("grid_nodes", 0)) for o in users))
        rows.append(dict(case=case, storage=storage, update_ms=float(np.median(total)),
                         field_pass_ms=float(np.median(field_pass)), saved_mb=saved_all_mb(users, tmp),
                         bind_s=sum(binds[key] for key in bound), nodes=nodes))
    return rows


def rest_edit_cost(module, data, rounds):
    """Edit Rest Cage on the armadillo as shipped (15,002 vertices) bound at RESOLUTION: each round moves one
    cage vertex by 1% of the diagonal and calls ``rest_edit.update`` (what the debounce timer calls), timed;
    the mesh must stay at rest to 1e-6 of the diagonal while the field holds."""
    import importlib
    import stokes_cage as sc
    rest_edit = importlib.import_module(module + ".rest_edit")
    mv, mf = sc.load_obj(data / "mesh.obj")
    cv, cf = sc.load_obj(data / "cage.obj")
    (ob,), cage = scene([("armadillo", mv, mf)], cv, cf)
    bind_s = bind([ob], cage, "FIELD")
    bpy.context.view_layer.objects.active = cage
    assert bpy.ops.object.stokes_cage_edit_rest() == {"FINISHED"} and rest_edit.is_editing(cage)
    diag = float(np.linalg.norm(mv.max(0) - mv.min(0)))
    rng = np.random.default_rng(1)
    seconds, solves, drift = [], [], 0.0
    for k in range(rounds):
        co = np.array([v.co for v in cage.data.vertices])
        co[rng.integers(len(co))] += 0.01 * diag * rng.standard_normal(3) / np.sqrt(3)
        set_positions(cage, co)
        t = time.perf_counter()
        got = rest_edit.update(bpy.context, cage)
        seconds.append(time.perf_counter() - t)
        solves.append(got["seconds"])
        bpy.context.evaluated_depsgraph_get().update()
        drift = max(drift, float(np.abs(evaluated_positions(ob) - mv).max()) / diag)
    out = dict(vertices=len(mv), cage_vertices=len(cv), resolution=RESOLUTION, bind_s=bind_s,
               update_s_median=float(np.median(seconds)), update_s_max=float(np.max(seconds)),
               of_it_solve_and_write_s=float(np.median(solves)), at_rest_drift=drift)
    print(f"Blender {bpy.app.version_string}, {os.cpu_count()} cores: Edit Rest Cage on the armadillo "
          f"({len(mv):,} vertices, {len(cv)}-vertex cage, resolution {RESOLUTION}), {rounds} edits: update "
          f"median {out['update_s_median']:.2f} s, max {out['update_s_max']:.2f} s (bind {bind_s:.2f} s); "
          f"the mesh at rest to {drift:.1e} of the diagonal")
    path = BENCH_OUT / "bench_field_rest_edit.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    return 0


def report(rows, json_path, version):
    by = {(r["case"], r["storage"]): r for r in rows}
    grid = by[("240k", "GRID")]
    md = by.get(("240k", "MESH_DEFORM"))
    print(f"Blender {version}, {os.cpu_count()} cores\n")
    print(table(["case", "storage", "update ms", "of it the field's pass", ".blend MB", "bind s", "field/grid nodes"],
                [[r["case"], r["storage"], f"{r['update_ms']:.2f}", f"{r.get('field_pass_ms', 0):.2f}", f"{r['saved_mb']:.1f}",
                  f"{r['bind_s']:.2f}", f"{r.get('nodes', 0):,}" if r.get("nodes") else ""] for r in rows]))
    field = by[("240k", "FIELD")]
    print()
    if md:
        print(f"240k field / Mesh Deform p5: update {field['update_ms'] / md['update_ms']:.2f}x, "
              f"file {field['saved_mb'] / md['saved_mb']:.2f}x, bind {field['bind_s']:.2f} s against {md['bind_s']:.2f} s")
    print(f"240k field / grid: update {field['update_ms'] / grid['update_ms']:.2f}x, file "
          f"{field['saved_mb'] / grid['saved_mb']:.2f}x, bind {field['bind_s'] / grid['bind_s']:.2f}x")
    both = by[("240k + 60k, one cage", "FIELD")]
    separate = grid["update_ms"] + by[("60k alone", "GRID")]["update_ms"]
    print(f"two objects on one field: {both['update_ms']:.2f} ms against {separate:.2f} ms bound alone with grid "
          f"({both['update_ms'] / separate:.2f}x)")
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(dict(blender=version, rows=rows), indent=1))


def scaling(a):
    """Fresh processes under taskset: each prints its row."""
    cores = [c for c in (1, 2, 4, 8, 16) if c <= os.cpu_count()]
    out = {}
    for kind in ("FIELD", "MESH_DEFORM"):
        for c in cores:
            cmd = ["taskset", "-c", f"0-{c - 1}", sys.executable, sys.argv[0], "--one", kind, "--rounds", str(a.rounds),
                   "--data", str(a.data)]
            text = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            out[(kind, c)] = json.loads(next(line[4:] for line in text.splitlines() if line.startswith("ROW ")))
            print(kind, c, out[(kind, c)], flush=True)
    print(table(["cores"] + [f"{k} ms (speed-up)" for k in ("FIELD", "MESH_DEFORM")],
                [[c] + [f"{out[(k, c)]['update_ms']:.2f} ({out[(k, 1)]['update_ms'] / out[(k, c)]['update_ms']:.2f}x)"
                        for k in ("FIELD", "MESH_DEFORM")] for c in cores]))
    path = BENCH_OUT / "bench_field_scaling.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({f"{k} {c}": v for (k, c), v in out.items()}, indent=1))
    return 0
