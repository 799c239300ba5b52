"""Side-by-side evaluation: our Stokes, Harmonic and Mean Value coordinates against Blender's Mesh Deform
(harmonic coordinates on its own grid), on every model in ../shared/data, from one command.

    .venv/bin/python scripts/compare.py --update-docs          # the full run (about half an hour)
    .venv/bin/python scripts/compare.py --models sphere --resolutions 12 --md-precisions 3 --md7 \\
        --picture-size 96 --out /tmp/cmp                         # the reduced run the tests use

Run it with a Python that has bpy (the .venv that `scripts/test.sh` makes). Each bind runs in its own
process, so its time and peak resident memory (VmHWM minus the resident set just before the bind) are
measured the same way for both deformers; the measures that need Blender's evaluation (Mesh Deform's poses,
the live evaluation time) run in Blender in the same worker or the same process as ours.

Measured per model:
  - bind time and peak memory; ours at --resolutions, Mesh Deform at --md-precisions (grid 2^p + 2 cells),
    precision 7 only for the models named by --md7 (333 s and 4.9 GB on the armadillo here);
  - the paper's Table 1 measure |p - sum_l w_l c_l| / diagonal (RMS, min, max), for mean value and clamped
    boundary data (Mesh Deform stores an offset, so only the affine test applies to it);
  - the affine test: cage rotated 90 degrees about z and scaled 1.3x, distance of the deformed mesh from the
    same map of the rest mesh / diagonal (max, RMS); ours both as raw coordinates and in the offset form the
    Blender deformer evaluates;
  - each shipped pose (offset form, as drawn in Blender): finite, smoothness = RMS change of the dihedral
    angles across edges against the rest mesh (degrees; rigid motions and uniform scaling change nothing),
    locality = fraction of vertices moving more than 1e-3 of the diagonal when one cage vertex moves by 0.1
    of the diagonal (mean and max over cage vertices);
  - conformal distortion: RMS over triangles of sigma1 / sigma2 - 1 of each triangle's deformation gradient in
    its own plane (0 for a map that only rotates and scales it), mean over poses;
  - live evaluation time per frame in Blender (the modifier's execution_time, median of 30 cage edits);
  - a peer row: libigl's biharmonic coordinates on a TetGen mesh of the cage (scripts/peer_libigl.py, run in
    .venv-peers, which this script makes with the libigl and tetgen wheels from PyPI; --no-libigl skips it).
Writes OUT/compare.json and OUT/compare.md; with pictures (the default) docs-style images in --docs.
"""
from __future__ import annotations

import argparse
import atexit
import json
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from harness.models import load_model
from bench.mesh_measures import R_AFFINE, diagonal, interior_edges, pose_metrics, stats, triangles
from bench.compare_report import markdown, targets, update_docs
from harness.paths import BENCH_OUT, DATA, DOCS, ROOT, SCRIPTS
from harness.timing import Cost, cage_stretch, modifier_times

OURS = (("projected_harmonic", "mvc"), ("stokes", "mvc"), ("stokes", "clamped"), ("stokes", "free"), ("harmonic", "mvc"))
NAMES = {"stokes": "Stokes", "harmonic": "Harmonic", "projected_harmonic": "Projected Harmonic", "mvc": "Mean Value",
         "green": "Green"}
PEERS = ROOT / ".venv-peers"
# About this many nodes in libigl's TetGen mesh (30k nodes and 159k tets on the armadillo: 50 s here).
LIBIGL_NODES = 30000
MOVE = 0.1        # locality: the cage vertex moves this much of the diagonal ...
MOVED = 1e-3      # ... and a mesh vertex counts as moved beyond this much of it


# ---------------------------------------------------------------------------------------------- helpers

def worker(task: dict, timeout: float):
    """Runs one task in a fresh process of this Python; returns its JSON result (or an error entry)."""
    try:
        out = subprocess.run([sys.executable, str(SCRIPTS / "compare.py"), "--worker", json.dumps(task)], capture_output=True,
                             text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"over the {timeout:.0f} s time limit"}
    for line in out.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {"error": (out.stderr or out.stdout)[-1500:]}


# ---------------------------------------------------------------------------------------------- workers

def work_ours(t):
    import stokes_cage as sc
    mv, mf, cv, cf, _ = load_model(Path(t["model"]))
    # Green coordinates have no extension past the cage: points outside stay fixed (counted in "outside").
    with Cost() as cost:
        b = sc.bind(cv, cf, mv, method=t["method"], resolution=t.get("resolution") or 64,
                    boundary=t.get("boundary") or "mvc", outside="fixed" if t["method"] == "green" else "deform")
    if b.faces is not None:
        np.savez(t["weights"], weights=np.asarray(b.weights), psi=b.faces.weights, triangles=b.faces.triangles)
    else:
        np.savez(t["weights"], weights=np.asarray(b.weights))
    r = b.report
    return {"bind_s": cost.seconds, "peak_rss_mb": cost.peak_mb, "heap_peak_mb": r.get("peak_bytes", 0) / 2 ** 20,
            "unknowns": r.get("unknowns"), "iterations": r.get("iterations_max"),
            "outside": int(np.asarray(b.outside).sum())}


def _blender_objects(mv, mf, cv, cf):
    from harness.blender import bpy
    from harness.scene_data import mesh_object
    bpy.ops.wm.read_homefile(use_empty=True)
    return mesh_object("mesh", mv, mf), mesh_object("cage", cv, cf)


def _md_bind(mesh, cage, precision):
    from harness.blender import bpy
    mod = mesh.modifiers.new("md", "MESH_DEFORM")
    mod.object = cage
    mod.precision = precision
    bpy.context.view_layer.objects.active = mesh
    with bpy.context.temp_override(object=mesh, active_object=mesh):
        bpy.ops.object.meshdeform_bind(modifier=mod.name)
    bpy.context.view_layer.update()
    return mod


def work_md(t):
    from harness.scene_data import evaluated_positions, set_positions
    mv, mf, cv, cf, poses = load_model(Path(t["model"]))
    mesh, cage = _blender_objects(mv, mf, cv, cf)
    with Cost() as cost:
        _md_bind(mesh, cage, t["precision"])
    diag = diagonal(mv)
    rest = evaluated_positions(mesh)
    set_positions(cage, cv @ R_AFFINE.T)
    affine_co = evaluated_positions(mesh)
    affine = np.linalg.norm(affine_co - mv @ R_AFFINE.T, axis=1) / diag
    posed = []
    for _, co in poses:
        set_positions(cage, co)
        posed.append(evaluated_positions(mesh))
    moved = []
    for l in range(len(cv)):
        co = cv.copy()
        co[l, 0] += MOVE * diag
        set_positions(cage, co)
        moved.append(float((np.linalg.norm(evaluated_positions(mesh) - rest, axis=1) > MOVED * diag).mean()))
    set_positions(cage, cv)
    np.savez(t["poses"], poses=np.array(posed) if posed else np.zeros((0,) + mv.shape), affine=affine_co)
    return {"bind_s": cost.seconds, "peak_rss_mb": cost.peak_mb, "rest_max": float(np.linalg.norm(rest - mv, axis=1).max() / diag),
            "affine": stats(affine), "locality": moved}


def _exec_ms(ob, cage, cv, n=30):
    """Median execution time (ms) of ob's first modifier over n cage edits."""
    from harness.scene_data import set_positions
    times = modifier_times(ob, cage_stretch(cage, cv), n)
    set_positions(cage, cv)
    return 1e3 * float(np.median(times[3:]))


# Bind options of the live section's Green coordinates rows (points outside the cage stay fixed).
GREEN = dict(method="GREEN", outside="FIXED")


def work_live(t):
    """Live evaluation of our deformer (grid, the default; dense; top-16), of Green coordinates (through the
    grid, the add-on's default storage for them; dense) and of Mesh Deform, same process, same mesh and cage,
    each timed alone (a fresh scene each)."""
    from harness.blender import bpy
    from harness.sandbox import install_extension
    from harness.scene_data import select_for_bind
    install_extension()
    mv, mf, cv, cf, _ = load_model(Path(t["model"]))
    out = {}
    for storage, key, extra in (("GRID", "ours_grid_ms", {}), ("DENSE", "ours_dense_ms", {}), ("TOPK", "ours_top16_ms", {}),
                                ("GRID", "green_grid_ms", GREEN), ("DENSE", "green_dense_ms", GREEN)):
        mesh, cage = _blender_objects(mv, mf, cv, cf)
        select_for_bind(mesh, cage)
        res = bpy.ops.object.stokes_cage_bind(resolution=t["resolution"], storage=storage, top_k=16, **extra)
        if res != {"FINISHED"}:
            return {"error": f"bind {storage} failed"}
        out[key] = _exec_ms(mesh, cage, cv)
    for p in t["precisions"]:
        mesh, cage = _blender_objects(mv, mf, cv, cf)
        _md_bind(mesh, cage, p)
        out[f"mesh_deform_p{p}_ms"] = _exec_ms(mesh, cage, cv)
    return out


# ------------------------------------------------------------------------------------------------ main

def measure_ours(weights, mv, cv, poses, tris, edges, diag, faces=None):
    """The measures computed from the weights: raw coordinates and the offset form Blender evaluates. With
    ``faces`` (Green coordinates' stokes_cage.FaceTerms) each pose adds its face terms, psi F(c')."""
    w = weights

    def face(co):
        return faces.weights @ faces.vectors(co) if faces is not None else 0.0
    ident = np.linalg.norm(w @ cv + face(cv) - mv, axis=1) / diag
    target = mv @ R_AFFINE.T
    raw = np.linalg.norm(w @ (cv @ R_AFFINE.T) + face(cv @ R_AFFINE.T) - target, axis=1) / diag
    offset = np.linalg.norm(mv + w @ (cv @ R_AFFINE.T - cv) + face(cv @ R_AFFINE.T) - face(cv) - target, axis=1) / diag
    posed = [mv + w @ (co - cv) + face(co) - face(cv) for _, co in poses]
    frac = (np.abs(w) * MOVE > MOVED).mean(axis=0)
    return ({"table1": stats(ident), "affine": stats(raw), "affine_offset": stats(offset),
             "locality_mean": float(frac.mean()), "locality_max": float(frac.max()),
             "poses": [dict(pose=n, **pose_metrics(mv, p, tris, edges, diag)) for (n, _), p in zip(poses, posed)]},
            posed)


def run(a):
    models = [m for m in (a.models or sorted(p.name for p in a.data.iterdir() if (p / "cage.obj").exists()))]
    a.out.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix="stokes_compare_"))
    atexit.register(shutil.rmtree, scratch, ignore_errors=True)   # weights and posed arrays: gone with the run
    result = {"machine": os.uname().nodename, "cpus": os.cpu_count(), "date": time.strftime("%Y-%m-%d %H:%M"),
              "command": " ".join([Path(sys.executable).name] + sys.argv), "models": {}}
    keep = {}   # arrays the pictures need: model -> deformer -> (weights or posed arrays)
    for name in models:
        folder = a.data / name
        mv, mf, cv, cf, poses = load_model(folder)
        diag, tris = diagonal(mv), triangles(mf)
        edges = interior_edges(tris)
        entry = {"vertices": len(mv), "faces": len(mf), "cage_vertices": len(cv), "cage_faces": len(cf),
                 "diagonal": diag, "poses": [n for n, _ in poses], "rows": []}
        keep[name] = {"model": (mv, mf, cv, poses)}
        print(f"== {name}: {len(mv):,} vertices, cage {len(cv)}/{len(cf)}, {len(poses)} poses", flush=True)
        grids = [(m, b, r) for r in a.resolutions for m, b in OURS]
        if name == "armadillo" and a.paper_grid:
            grids += [("stokes", b, a.paper_grid) for b in ("mvc", "clamped")]
        grids += [("mvc", None, None), ("green", None, None)]
        for method, boundary, res in grids:
            wpath = scratch / f"{name}_{method}_{boundary}_{res}.npz"
            r = worker({"kind": "ours", "model": str(folder), "method": method, "boundary": boundary,
                        "resolution": res, "weights": str(wpath)}, a.timeout)
            row = {"deformer": NAMES[method],
                   "boundary": boundary, "grid": res, **r}
            if "error" not in r:
                saved = np.load(wpath)
                w = saved["weights"]
                from stokes_cage import FaceTerms
                faces = FaceTerms(saved["psi"], saved["triangles"], cv) if "psi" in saved else None
                m, posed = measure_ours(w, mv, cv, poses, tris, edges, diag, faces)
                row.update(m)
                if (method, boundary, res) in (("stokes", "mvc", a.picture_resolution), ("harmonic", "mvc", a.picture_resolution),
                                               ("mvc", None, None), ("stokes", "clamped", a.picture_resolution),
                                               ("projected_harmonic", "mvc", a.picture_resolution),
                                               ("stokes", "free", a.picture_resolution)):
                    keep[name][(method, boundary)] = (w, posed)
                wpath.unlink()
            entry["rows"].append(row)
            print(f"  {row['deformer']:10s} {boundary or '':7s} {res or '':>4}: " + (
                f"{r['bind_s']:7.2f} s {r['peak_rss_mb']:7.0f} MB  table1 rms {row['table1']['rms']:.1e}  "
                f"affine {row['affine']['max']:.1e}" if "error" not in r else "ERROR " + r["error"][-300:]), flush=True)
        if a.libigl:
            row = libigl_row(folder, scratch, a, mv, cv, poses, tris, edges, diag, keep[name])
            entry["rows"].append(row)
            print("  libigl biharmonic: " + (f"{row['bind_s']:7.2f} s, {row['nodes']} nodes" if "error" not in row
                                             else "ERROR " + row["error"][-300:]), flush=True)
        precisions = list(a.md_precisions) + ([7] if name in a.md7 and 7 not in a.md_precisions else [])
        for p in precisions:
            ppath = scratch / f"{name}_md{p}.npz"
            r = worker({"kind": "md", "model": str(folder), "precision": p, "poses": str(ppath)}, a.timeout)
            row = {"deformer": "Mesh Deform", "precision": p, "grid": 2 ** p + 2, **r}
            if "error" not in r:
                saved = np.load(ppath)
                posed = list(saved["poses"])
                row["poses"] = [dict(pose=n, **pose_metrics(mv, q, tris, edges, diag)) for (n, _), q in zip(poses, posed)]
                loc = np.array(r.pop("locality"))
                row.update(locality_mean=float(loc.mean()), locality_max=float(loc.max()))
                if p == a.picture_md:
                    keep[name]["mesh_deform"] = (saved["affine"], posed)
                ppath.unlink()
            entry["rows"].append(row)
            print(f"  Mesh Deform p{p} ({2 ** p + 2}): " + (
                f"{r['bind_s']:7.2f} s {r['peak_rss_mb']:7.0f} MB  affine {r['affine']['max']:.1e}"
                if "error" not in r else "ERROR " + r["error"][-300:]), flush=True)
        if 7 not in precisions:
            entry["md7_skipped"] = ("precision 7 runs only for --md7 models: it took 442 s and 5 GB on the "
                                    "armadillo, so five models would take most of an hour")
        if a.live:
            entry["live"] = worker({"kind": "live", "model": str(folder), "resolution": a.live_resolution,
                                    "precisions": [p for p in a.md_precisions if p >= 5] or list(a.md_precisions)}, a.timeout)
            print(f"  live: {entry['live']}", flush=True)
        result["models"][name] = entry
    result["targets"] = targets(result)
    (a.out / "compare.json").write_text(json.dumps(result, indent=1))
    md = markdown(result, a)
    (a.out / "compare.md").write_text(md)
    print(md)
    with open(a.out / "picture_data.pkl", "wb") as fh:   # lets --pictures-only redraw without rerunning
        pickle.dump(keep, fh)
    if a.pictures:
        draw(result, keep, a)
    if a.update_docs:
        update_docs(md, a.section)
    print(f"wrote {a.out / 'compare.json'} and {a.out / 'compare.md'}")
    return result


def peer_python():
    """.venv-peers with libigl and tetgen (the comparison's own peers, not the product's dependencies)."""
    py = PEERS / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(PEERS)], check=True)
    if subprocess.run([str(py), "-c", "import igl, tetgen"], capture_output=True).returncode != 0:
        subprocess.run([str(py), "-m", "pip", "install", "-q", "libigl>=2.6", "tetgen>=0.8", "numpy"], check=True)
    return py


def libigl_row(folder, scratch, a, mv, cv, poses, tris, edges, diag, keep):
    wpath = scratch / f"{folder.name}_libigl.npy"
    row = {"deformer": "libigl biharmonic", "boundary": None, "grid": None}
    try:
        out = subprocess.run([str(peer_python()), str(SCRIPTS / "peer_libigl.py"), str(folder), str(wpath),
                              "--nodes", str(a.libigl_nodes)], capture_output=True, text=True, timeout=a.timeout)
    except (subprocess.SubprocessError, OSError) as e:
        return {**row, "error": f"libigl peer failed: {e}"}
    line = next((ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")), None)
    if line is None:
        return {**row, "error": (out.stderr or out.stdout)[-1500:]}
    r = json.loads(line[7:])
    w = np.load(wpath)
    m, posed = measure_ours(w, mv, cv, poses, tris, edges, diag)
    keep[("libigl", None)] = (w, posed)
    wpath.unlink()
    return {**row, **r, "peak_rss_mb": None, "grid": f"{r['nodes'] // 1000}k nodes", **m}


def draw(result, keep, a):
    from bench import compare_pictures
    made = compare_pictures.make_all(result, keep, a)
    result["pictures"] = [str(p) for p in made]
    (a.out / "compare.json").write_text(json.dumps(result, indent=1))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--models", nargs="+", help="folders under --data (default: every model there)")
    ap.add_argument("--resolutions", type=int, nargs="+", default=[32, 64, 128])
    ap.add_argument("--paper-grid", type=int, default=90, help="extra armadillo run on the paper's grid (0: none)")
    ap.add_argument("--md-precisions", type=int, nargs="+", default=[4, 5, 6])
    ap.add_argument("--md7", nargs="*", default=["armadillo"], help="models that also get Mesh Deform precision 7")
    ap.add_argument("--timeout", type=float, default=900, help="seconds per bind before it counts as failed")
    ap.add_argument("--no-live", dest="live", action="store_false")
    ap.add_argument("--no-libigl", dest="libigl", action="store_false", help="skip the libigl peer row")
    ap.add_argument("--libigl-nodes", type=int, default=LIBIGL_NODES, help="about how many nodes libigl's tet mesh has")
    ap.add_argument("--live-resolution", type=int, default=64)
    ap.add_argument("--no-pictures", dest="pictures", action="store_false")
    ap.add_argument("--picture-resolution", type=int, default=64, help="our grid in the pictures")
    ap.add_argument("--picture-md", type=int, default=6, help="Mesh Deform precision in the pictures")
    ap.add_argument("--picture-size", type=int, default=300)
    ap.add_argument("--picture-models", nargs="+", default=["armadillo", "cactus", "botijo"])
    ap.add_argument("--pictures-only", action="store_true", help="redraw the pictures from the last run in --out")
    ap.add_argument("--from-json", action="store_true", help="rewrite the Markdown (and docs/comparison.md) from the last run")
    ap.add_argument("--live-only", action="store_true",
                    help="measure the live evaluation again (a quiet machine matters most there) into the last run")
    ap.add_argument("--out", type=Path, default=BENCH_OUT / "compare")
    ap.add_argument("--docs", type=Path, default=DOCS, help="where the pictures go")
    ap.add_argument("--update-docs", "--update-docs", dest="update_docs", action="store_true",
                    help="rewrite the tables in docs/comparison.md")
    ap.add_argument("--section", default="compare",
                    help="which marked block of docs/comparison.md --update-docs rewrites (compare: the full run; "
                         "fidelity: the run at one grid with the fidelity rows)")
    a = ap.parse_args()
    if a.worker:
        t = json.loads(a.worker)
        r = {"ours": work_ours, "md": work_md, "live": work_live}[t["kind"]](t)
        print("RESULT " + json.dumps(r), flush=True)
        return
    if a.resolutions and a.picture_resolution not in a.resolutions:
        a.picture_resolution = a.resolutions[min(1, len(a.resolutions) - 1)]
    if a.picture_md not in a.md_precisions:
        a.picture_md = a.md_precisions[-1]
    if not (a.data / "MANIFEST.json").exists() and not a.models:
        raise SystemExit(f"no data at {a.data}: pass --data (the models of ../shared/data)")
    if a.from_json or a.live_only:
        result = json.loads((a.out / "compare.json").read_text())
        if a.live_only:
            for name in result["models"]:
                result["models"][name]["live"] = worker(
                    {"kind": "live", "model": str(a.data / name), "resolution": a.live_resolution,
                     "precisions": [p for p in a.md_precisions if p >= 5] or list(a.md_precisions)}, a.timeout)
                print(f"{name} live: {result['models'][name]['live']}", flush=True)
            result["targets"] = targets(result)
            result["live_command"] = " ".join([Path(sys.executable).name] + sys.argv)
            (a.out / "compare.json").write_text(json.dumps(result, indent=1))
        md = markdown(result, a)
        (a.out / "compare.md").write_text(md)
        if a.update_docs:
            update_docs(md, a.section)
        print(md)
        return
    if a.pictures_only:
        with open(a.out / "picture_data.pkl", "rb") as fh:
            draw(json.loads((a.out / "compare.json").read_text()), pickle.load(fh), a)
        return
    run(a)
