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
PAPER_ARMADILLO = {"vertices": 15002, "faces": 30000, "cage_vertices": 110, "cage_faces": 216, "grid": 90,
                   "max": 6.9909, "min": 0.0894, "avg": 2.1562}
DOCS_BEGIN, DOCS_END = "<!-- compare:begin -->", "<!-- compare:end -->"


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


def _row(entry, deformer, boundary=None, grid=None, precision=None):
    for r in entry["rows"]:
        if r["deformer"] == deformer and "error" not in r and (boundary is None or r.get("boundary") == boundary) \
                and (grid is None or r.get("grid") == grid) and (precision is None or r.get("precision") == precision):
            return r
    return None


def targets(result):
    """The issue's targets, each with the measured numbers and whether it holds."""
    out = []
    arm = result["models"].get("armadillo")
    if arm:
        ours64, md6 = _row(arm, "Stokes", "mvc", 64), _row(arm, "Mesh Deform", precision=6)
        if ours64 and md6:
            out.append({"target": "armadillo bind, Stokes 64 vs Mesh Deform p6: no slower, no more memory",
                        "measured": f"{ours64['bind_s']:.2f} s / {ours64['peak_rss_mb']:.0f} MB vs "
                                    f"{md6['bind_s']:.2f} s / {md6['peak_rss_mb']:.0f} MB",
                        "met": ours64["bind_s"] <= md6["bind_s"] and ours64["peak_rss_mb"] <= md6["peak_rss_mb"]})
        ours128, md7 = _row(arm, "Stokes", "mvc", 128), _row(arm, "Mesh Deform", precision=7)
        if ours128:
            if md7:
                out.append({"target": "armadillo bind, Stokes 128 at least 7x faster than Mesh Deform p7",
                            "measured": f"{ours128['bind_s']:.1f} s vs {md7['bind_s']:.1f} s "
                                        f"({md7['bind_s'] / ours128['bind_s']:.1f}x); memory {ours128['peak_rss_mb']:.0f} "
                                        f"vs {md7['peak_rss_mb']:.0f} MB",
                            "met": md7["bind_s"] >= 7 * ours128["bind_s"]})
            else:
                out.append({"target": "armadillo bind, Stokes 128 within 60 s (Mesh Deform p7 skipped)",
                            "measured": f"{ours128['bind_s']:.1f} s", "met": ours128["bind_s"] <= 60})
    worst = max(((r["affine"]["max"], n, r["grid"]) for n, e in result["models"].items() for r in e["rows"]
                 if r["deformer"] == "Stokes" and r.get("boundary") == "mvc" and "error" not in r), default=None)
    if worst:
        out.append({"target": "mean value boundary data: affine test error below 1e-5 of the diagonal at every resolution",
                    "measured": f"worst {worst[0]:.1e} ({worst[1]}, resolution {worst[2]})", "met": worst[0] < 1e-5})
    out += fidelity_targets(result)
    out += green_targets(result)
    for n, e in result["models"].items():
        live = e.get("live") or {}
        md = [v for k, v in live.items() if k.startswith("mesh_deform")]
        if "ours_grid_ms" in live and md:
            best = live.get("mesh_deform_p6_ms", md[-1])
            out.append({"target": f"{n}: live update (grid storage, the default) at most 2x Mesh Deform p6's",
                        "measured": f"grid {live['ours_grid_ms']:.2f} ms (dense {live['ours_dense_ms']:.2f}, top-16 "
                                    f"{live['ours_top16_ms']:.2f}) vs "
                                    + ", ".join(f"{k[12:-3]} {v:.2f} ms" for k, v in live.items() if k.startswith("mesh_deform")),
                        "met": live["ours_grid_ms"] <= 2 * best})
        if "ours_grid_ms" in live and "green_grid_ms" in live:
            out.append({"target": f"{n}: Green coordinates' live update at most 2x the default's (each grid storage)",
                        "measured": f"Green {live['green_grid_ms']:.2f} ms (dense {live['green_dense_ms']:.2f}) vs default "
                                    f"{live['ours_grid_ms']:.2f} ms ({live['green_grid_ms'] / live['ours_grid_ms']:.2f}x)",
                        "met": live["green_grid_ms"] <= 2 * live["ours_grid_ms"]})
    return out


def _pose_means(r):
    ps = [p for p in r.get("poses", []) if p["finite"]]
    return (float(np.mean([p["dihedral_rms_deg"] for p in ps])), float(np.mean([p["conformal_rms"] for p in ps]))) if ps else None


def fidelity_targets(result, grid=64):
    """The fidelity issue's targets: the default (projected harmonic) against libigl's and Mesh Deform's
    figures on the armadillo, against Mesh Deform on every model; Stokes free against libigl."""
    out = []
    LIBIGL = (3.27, 0.390)      # libigl at 159k tets (the figures); MD's conformal 0.382 likewise
    MD_CONFORMAL = 0.382
    for n, e in result["models"].items():
        ph, md = _row(e, "Projected Harmonic", grid=grid), _row(e, "Mesh Deform", precision=6)
        if not (ph and md and _pose_means(ph) and _pose_means(md)):
            continue
        (pd, pc), (mdd, mdc) = _pose_means(ph), _pose_means(md)
        exact = ph["affine"]["max"] < 1e-5
        if n == "armadillo":
            out.append({"target": f"armadillo, default (projected harmonic, {grid}): exact, bending <= {LIBIGL[0]} deg, "
                                  f"conformal <= {MD_CONFORMAL}",
                        "measured": f"affine {ph['affine']['max']:.0e}, {pd:.2f} deg, {pc:.3f} (Mesh Deform p6 here: "
                                    f"{mdd:.2f} deg, {mdc:.3f})",
                        "met": exact and pd <= LIBIGL[0] and pc <= MD_CONFORMAL})
        out.append({"target": f"{n}: default no worse than Mesh Deform p6 in bending and conformal distortion",
                    "measured": f"{pd:.2f} deg / {pc:.3f} vs {mdd:.2f} deg / {mdc:.3f}",
                    "met": exact and pd <= mdd and pc <= mdc})
    arm = result["models"].get("armadillo")
    free, igl = (_row(arm, "Stokes", "free", grid), _row(arm, "libigl biharmonic")) if arm else (None, None)
    if free and _pose_means(free):
        fd, fc = _pose_means(free)
        out.append({"target": f"armadillo, Stokes free ({grid}): libigl's figures ({LIBIGL[0]} deg, {LIBIGL[1]}), exact",
                    "measured": f"{fd:.2f} deg, {fc:.3f}, affine {free['affine']['max']:.0e}"
                                + (" (libigl here, {}: {:.2f} deg, {:.3f})".format(igl["grid"], *_pose_means(igl)) if igl else ""),
                    "met": fd <= LIBIGL[0] and fc <= LIBIGL[1] and free["affine"]["max"] < 1e-5})
        if igl:
            out.append({"target": "armadillo, Stokes free binds at least 50x faster than libigl",
                        "measured": f"{free['bind_s']:.1f} s vs {igl['bind_s']:.1f} s ({igl['bind_s'] / free['bind_s']:.1f}x; "
                                    f"{free['unknowns']:,} grid nodes vs {igl['nodes']:,} tet nodes)",
                        "met": igl["bind_s"] >= 50 * free["bind_s"]})
    return out


def green_targets(result):
    """The Green coordinates issue's targets: on the armadillo's poses bending <= 2.05 deg and shear <= 0.235,
    rest reproduction within 1e-8 of the diagonal, the bind within 2 s; and on every model beside the default
    and Mesh Deform p6 (a comparison, not a target: Green coordinates are not affine)."""
    out = []
    for n, e in result["models"].items():
        g = _row(e, "Green")
        if not (g and _pose_means(g)):
            continue
        gd, gc = _pose_means(g)
        if n == "armadillo":
            out.append({"target": "armadillo, Green coordinates: bending <= 2.05 deg, conformal <= 0.235, rest within "
                                  "1e-8 of the diagonal, bind <= 2 s",
                        "measured": f"{gd:.2f} deg, {gc:.3f}, rest {g['table1']['max']:.0e}, bind {g['bind_s']:.2f} s",
                        "met": gd <= 2.05 and gc <= 0.235 and g["table1"]["max"] <= 1e-8 and g["bind_s"] <= 2.0})
    return out


def md7_reason(result):
    """Why precision 7 was skipped, with the cost measured on a model where it ran, if any."""
    for n, e in result["models"].items():
        r = _row(e, "Mesh Deform", precision=7)
        if r:
            return (f"precision 7 runs only for --md7 models; it took {r['bind_s']:.0f} s and "
                    f"{r['peak_rss_mb'] / 1024:.1f} GB on the {n} here")
    return "precision 7 runs only for --md7 models (it took 442 s and 5 GB on the armadillo in blender.md)"


def _data(r):
    """What the row's coordinates are pinned to on the cage."""
    if r["deformer"] == "Mesh Deform":
        return "hat (offset)"
    if r["deformer"] in ("Harmonic", "Projected Harmonic"):
        return "hat"
    if r["deformer"] == "libigl biharmonic":
        return "free (tet mesh)"
    if r["deformer"] == "Green":
        return "closed form (+ faces)"
    return r.get("boundary") or ""


def _f(x, spec=".1e"):
    return "" if x is None else format(x, spec)


def markdown(result, a):
    L = [f"Produced by `{result['command']}` on {result['date']} ({result['cpus']} CPUs). Errors and distances are "
         "fractions of the mesh's bounding-box diagonal; memory is the peak resident set of the bind's own process "
         "above its size before the bind.", ""]
    L += ["### Bind and reproduction", "",
          "| model | deformer | data | grid | bind s | peak MB | Table 1 RMS | min | max | affine max | affine RMS |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, e in result["models"].items():
        for r in e["rows"]:
            if "error" in r:
                L.append(f"| {n} | {r['deformer']} | {r.get('boundary') or ''} | {r.get('grid') or ''} | failed: "
                         f"{r['error'].splitlines()[-1][:80] if r['error'] else ''} | | | | | | |")
                continue
            md = r["deformer"] == "Mesh Deform"
            grid = f"p{r['precision']} ({r['grid']})" if md else (r["grid"] or "none")
            data = _data(r)
            t1 = r.get("table1")
            L.append(f"| {n} | {r['deformer']} | {data} | {grid} | {r['bind_s']:.2f} | {_f(r['peak_rss_mb'], '.0f')} | "
                     f"{_f(t1 and t1['rms'])} | {_f(t1 and t1['min'])} | {_f(t1 and t1['max'])} | "
                     f"{r['affine']['max']:.1e} | {r['affine']['rms']:.1e} |")
        if e.get("md7_skipped"):
            L.append(f"| {n} | Mesh Deform | | p7 | skipped: {md7_reason(result)} | | | | | | |")
    L += ["", "### Poses (offset form, as Blender draws them)", "",
          "| model | deformer | data | grid | poses finite | dihedral change RMS, mean over poses (deg) | worst pose (deg) | "
          "conformal distortion RMS, mean over poses | worst pose | locality: mean fraction moved | max |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, e in result["models"].items():
        for r in e["rows"]:
            if "error" in r or not r.get("poses"):
                continue
            ps = r["poses"]
            fin = sum(p["finite"] for p in ps)
            d = [p["dihedral_rms_deg"] for p in ps if p["finite"]]
            c = [p["conformal_rms"] for p in ps if p["finite"]]
            grid = f"p{r['precision']}" if r["deformer"] == "Mesh Deform" else (r["grid"] or "none")
            L.append(f"| {n} | {r['deformer']} | {_data(r)} | {grid} | {fin}/{len(ps)} | {np.mean(d):.2f} | {max(d):.2f} | "
                     f"{np.mean(c):.3f} | {max(c):.3f} | {r['locality_mean']:.2f} | {r['locality_max']:.2f} |")
    L += ["", f"### Live evaluation in Blender (ms per update; ours bound at {a.live_resolution})", ""]
    if result.get("live_command"):
        L += [f"(Measured again by `{result['live_command']}`, each deformer alone in a fresh scene.)", ""]
    L += [
          "| model | vertices | cage | ours, grid (default) | ours, dense | ours, top-16 | Green, grid | Green, dense | "
          + " | ".join(f"Mesh Deform p{p}" for p in ([p for p in a.md_precisions if p >= 5] or a.md_precisions)) + " |",
          "|---|---|---|---|---|---|---|---|" + "---|" * len([p for p in a.md_precisions if p >= 5] or a.md_precisions)]
    for n, e in result["models"].items():
        live = e.get("live") or {}
        if "ours_grid_ms" not in live:
            continue
        md = [f"{v:.2f}" for k, v in live.items() if k.startswith("mesh_deform")]
        green = " | ".join(f"{live[k]:.2f}" if k in live else "-" for k in ("green_grid_ms", "green_dense_ms"))
        L.append(f"| {n} | {e['vertices']:,} | {e['cage_vertices']} | {live['ours_grid_ms']:.2f} | "
                 f"{live['ours_dense_ms']:.2f} | {live['ours_top16_ms']:.2f} | {green} | " + " | ".join(md) + " |")
    arm = result["models"].get("armadillo")
    if arm and a.paper_grid:
        L += ["", "### Beside the paper's Table 1 (armadillo)", ""]
        diag = arm["diagonal"]
        P = PAPER_ARMADILLO
        L += ["| | vertices | cage | grid | RMSE max | min | avg | max / diag | min / diag | avg / diag |",
              "|---|---|---|---|---|---|---|---|---|---|",
              f"| paper | {P['vertices']:,} | {P['cage_vertices']}/{P['cage_faces']} | 90³ | {P['max']} | {P['min']} | "
              f"{P['avg']} | {P['max'] / diag:.2e} | {P['min'] / diag:.2e} | {P['avg'] / diag:.2e} |"]
        for b in ("clamped", "mvc"):
            r = _row(arm, "Stokes", b, a.paper_grid)
            if r:
                t = r["table1"]
                L.append(f"| ours, {b} data | {arm['vertices']:,} | {arm['cage_vertices']}/{arm['cage_faces']} | "
                         f"{a.paper_grid}³ | {t['max'] * diag:.4f} | {t['min'] * diag:.4f} | {t['rms'] * diag:.4f} | "
                         f"{t['max']:.2e} | {t['min']:.2e} | {t['rms']:.2e} |")
        L += ["", f"The paper calls its numbers normalised by the diagonal but gives no unit. Read as model units "
              f"(this armadillo's diagonal is {diag:.2f}), they match our clamped-data run on the same grid: the "
              "first three number columns are model units, the last three fractions of the diagonal. With mean "
              "value boundary data the identity is reproduced to round-off."]
    L += ["", "### Targets", "", "| target | measured | met |", "|---|---|---|"]
    for t in result["targets"]:
        L.append(f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else '**no**'} |")
    return "\n".join(L) + "\n"


def update_docs(md, section="compare"):
    """Rewrites the block between <!-- SECTION:begin --> and <!-- SECTION:end --> in docs/comparison.md."""
    from harness.doc_section import update_section
    begin, end = (DOCS_BEGIN, DOCS_END) if section == "compare" else (f"<!-- {section}:begin -->", f"<!-- {section}:end -->")
    update_section(begin, end, md, DOCS / "comparison.md")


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
