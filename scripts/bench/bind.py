"""Bind benchmark on ../shared/data/armadillo (15,002 points, 110 handles), all figures from one run.

    .venv/bin/python scripts/bench_bind.py [--resolutions 32 48 64 96 128] [--blender-python PY]

For each resolution: our Stokes bind (multigrid, mean value and clamped boundary data) and harmonic
coordinates on the same grid: time per stage, peak heap, unknowns, iterations, final residual, the paper's
Table 1 measure (RMS and max of |p - sum_l w_l c_l| over the bounding-box diagonal) and the affine test
(cage rotated 90 degrees and scaled 1.3x). Damped Jacobi runs at 24^3 on the armadillo (to the tolerance)
and on a cube cage filling its box (capped; time to the tolerance extrapolated from its late rate). With --blender-python (a Python that has bpy),
Blender's Mesh Deform is timed in the same run at precisions 4 to 6 (its grid: 2^p + 2 cells).
A million-point bind (--million-points, jittered copies of the armadillo's vertices in mesh order, so
neighbouring points are neighbours as in a dense mesh) times the per-point stages at resolution 64:
validation (which points lie outside the cage) and sampling (trilinear weights and the polish).
--tolerance-check RES [RES ...] binds every model beside --data (../shared/data/*) with Stokes at each
resolution at the default tolerance and at 1e-13, and prints the largest change of any weight and both
iteration counts: the default must stay within 1e-6 of the tight solve.
Prints a Markdown table and writes JSON (--json).
Mesh Deform's memory is the growth of the process's resident set across the bind (it keeps its bind data).
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import stokes_cage as sc

from harness.markdown import table
from harness.paths import ARMADILLO, BENCH_OUT, SCRIPTS
R90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) * 1.3


def measures(w, cage, mesh):
    diag = np.linalg.norm(mesh.max(0) - mesh.min(0))
    e = np.linalg.norm(sc.deform(w, cage) - mesh, axis=1) / diag
    a = np.linalg.norm(sc.deform(w, cage @ R90.T) - mesh @ R90.T, axis=1) / diag
    return {"table1_rms": float(np.sqrt((e ** 2).mean())), "table1_max": float(e.max()),
            "table1_min": float(e.min()), "affine_max": float(a.max()), "affine_rms": float(np.sqrt((a ** 2).mean()))}


def run(cage_v, cage_f, mesh_v, **kw):
    t0 = time.perf_counter()
    b = sc.bind(cage_v, cage_f, mesh_v, **kw)
    wall = time.perf_counter() - t0
    r = b.report
    row = {k: kw.get(k) for k in ("method", "resolution", "boundary", "solver")}
    row.update(wall_s=wall, stages={s["name"]: s["seconds"] for s in r["stages"]},
               peak_mb=r["peak_bytes"] / 2 ** 20, unknowns=r["unknowns"], interior=r["interior_nodes"],
               iterations=r["iterations_max"], residual=r["rel_residual_max"],
               solved_defect=r.get("linear_precision_defect") if r.get("polished") else None)
    row.update(measures(b.weights, cage_v, mesh_v))
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ARMADILLO)
    ap.add_argument("--resolutions", type=int, nargs="*", default=[32, 48, 64, 96, 128],
                    help="resolutions of the per-resolution table (none: skip it)")
    ap.add_argument("--jacobi-resolution", type=int, default=24, help="0: skip the Jacobi comparison")
    ap.add_argument("--jacobi-sweeps", type=int, default=20000)
    ap.add_argument("--jacobi-cube-sweeps", type=int, default=4000)
    ap.add_argument("--blender-python", help="a Python with bpy, to time Mesh Deform in the same run")
    ap.add_argument("--md-precisions", type=int, nargs="+", default=[4, 5, 6])
    ap.add_argument("--million-points", type=int, default=1_000_000, help="points of the many-point bind (0: skip)")
    ap.add_argument("--tolerance-check", type=int, nargs="*", default=[], metavar="RES",
                    help="resolutions at which every model's default-tolerance weights are compared with tol=1e-13")
    ap.add_argument("--json", type=Path, default=BENCH_OUT / "bench_bind.json")
    a = ap.parse_args()

    cage_v, cage_f = sc.load_obj(a.data / "cage.obj")
    mesh_v, _ = sc.load_obj(a.data / "mesh.obj")
    rows = []
    for res in a.resolutions:
        for kw in (dict(method="stokes", boundary="mvc"), dict(method="stokes", boundary="clamped"),
                   dict(method="harmonic", boundary="mvc")):
            row = run(cage_v, cage_f, mesh_v, resolution=res, solver="multigrid", **kw)
            rows.append(row)
            print(f"{row['method']:8s} {row['boundary']:7s} res {res:3d}: {row['wall_s']:7.2f} s, "
                  f"{row['peak_mb']:7.1f} MB, {row['iterations']} it, residual {row['residual']:.1e}", flush=True)

    # Jacobi against the fast solver at 24^3, same tolerance: on the armadillo (run to the tolerance; its
    # limbs are a few voxels thick there, which suits Jacobi) and on a cube cage that fills its 24^3 box
    # (capped, time to the tolerance extrapolated from the rate over the second half of the run).
    jr = a.jacobi_resolution
    tol = sc.DEFAULT_TOL
    cube_v = np.array([[(i & 1), (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)
    cube_f = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    cube_p = np.random.default_rng(0).uniform(0.05, 0.95, (2000, 3))
    jacobi = []
    for name, (cv_, cf_, mv_, cap) in ({"armadillo": (cage_v, cage_f, mesh_v, a.jacobi_sweeps),
                                        "cube": (cube_v, cube_f, cube_p, a.jacobi_cube_sweeps)} if jr else {}).items():
        fast = run(cv_, cf_, mv_, resolution=jr, solver="multigrid", method="stokes", boundary="mvc")
        jac = run(cv_, cf_, mv_, resolution=jr, solver="jacobi", method="stokes", boundary="mvc", max_iterations=cap)
        reached = jac["residual"]
        solve = jac["stages"]["solve"]
        extrap = solve
        if reached > tol:
            # Asymptotic rate from the second half of the run (rerun to half the cap), then the sweeps
            # still needed at that rate; optimistic for Jacobi, whose rate keeps slowing.
            half = run(cv_, cf_, mv_, resolution=jr, solver="jacobi", method="stokes", boundary="mvc",
                       max_iterations=cap // 2)
            rate = math.log(half["residual"] / reached) / (jac["iterations"] - half["iterations"])
            more = math.log(reached / tol) / rate
            extrap = solve * (jac["iterations"] + more) / jac["iterations"]
        row = {"model": name, "resolution": jr, "interior": jac["interior"], "sweeps": jac["iterations"],
               "residual_reached": reached, "solve_s": solve, "extrapolated_solve_s_to_tol": extrap, "tol": tol,
               "fast_solve_s": fast["stages"]["solve"], "fast_iterations": fast["iterations"],
               "speedup": extrap / fast["stages"]["solve"]}
        jacobi.append(row)
        print(f"jacobi {name} at {jr}: {row['sweeps']} sweeps -> residual {reached:.2e} in {solve:.1f} s; "
              f"to {tol:.0e}: {extrap:.0f} s; multigrid {row['fast_solve_s']:.3f} s; speedup {row['speedup']:.0f}x", flush=True)

    many = []
    if a.million_points:
        rng = np.random.default_rng(0)
        reps = -(-a.million_points // len(mesh_v))
        diag = np.linalg.norm(mesh_v.max(0) - mesh_v.min(0))
        pts = np.repeat(mesh_v, reps, axis=0)[:a.million_points] + rng.normal(scale=2e-3 * diag, size=(a.million_points, 3))
        for method in ("projected_harmonic", "stokes"):
            for form in ("dense", "grid"):
                t0 = time.perf_counter()
                b = sc.bind(cage_v, cage_f, pts, method=method, resolution=64, form=form)
                wall = time.perf_counter() - t0
                st = {s["name"]: s["seconds"] for s in b.report["stages"]}
                # What the binding keeps: the (N, C) matrix, or the grid form's four arrays (as it stores them).
                kept = sum(x.nbytes for k, x in b.to_arrays().items() if k not in ("outside", "report"))
                many.append({"method": method, "form": form, "points": a.million_points, "wall_s": wall, "stages": st,
                             "outside": b.report["points_outside_cage"], "peak_mb": b.report["peak_bytes"] / 2 ** 20,
                             "kept_mb": kept / 2 ** 20, "grid_nodes": b.report["grid_nodes"]})
                print(f"{method} ({form}) with {a.million_points:,} points at 64: {wall:.2f} s; validate "
                      f"{st['validate']:.2f} s, sample {st['sample']:.2f} s; peak {many[-1]['peak_mb']:.0f} MB, "
                      f"keeps {many[-1]['kept_mb']:.0f} MB", flush=True)
                del b

    tolerance = []
    for res in a.tolerance_check:
        for model in sorted(p for p in a.data.parent.iterdir() if (p / "cage.obj").exists() and (p / "mesh.obj").exists()):
            cv_, cf_ = sc.load_obj(model / "cage.obj")
            mv_, _ = sc.load_obj(model / "mesh.obj")
            loose = sc.bind(cv_, cf_, mv_, method="stokes", resolution=res)
            tight = sc.bind(cv_, cf_, mv_, method="stokes", resolution=res, tol=1e-13)
            row = {"model": model.name, "resolution": res, "handles": len(cv_), "tol": tol,
                   "iterations": loose.report["iterations_max"], "iterations_1e-13": tight.report["iterations_max"],
                   "max_weight_change": float(np.abs(loose.weights - tight.weights).max()),
                   "pou_before_polish": loose.report["partition_of_unity_error"]}
            tolerance.append(row)
            print(f"tolerance {model.name} at {res}: {row['iterations']} it against {row['iterations_1e-13']}, "
                  f"max |dw| {row['max_weight_change']:.1e}", flush=True)
            del loose, tight

    md = []
    if a.blender_python:
        out = subprocess.run([a.blender_python, str(SCRIPTS / "bench_meshdeform.py"), str(a.data / "mesh.obj"),
                              str(a.data / "cage.obj"), *map(str, a.md_precisions)], capture_output=True, text=True)
        md = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
        if not md:
            print("Mesh Deform timing failed:\n" + out.stderr[-2000:], file=sys.stderr)

    print()
    header = ["method", "data", "res", "bind s", "voxel s", "boundary s", "solve s", "peak MB", "unknowns", "CG it",
              "residual", "solved defect", "Table 1 RMS", "Table 1 max", "affine max"]
    ours = [[r["method"], r["boundary"] if r["method"] == "stokes" else "hat", r["resolution"], f"{r['wall_s']:.2f}",
             f"{r['stages']['voxelize']:.2f}", f"{r['stages']['boundary']:.2f}", f"{r['stages']['solve']:.2f}",
             f"{r['peak_mb']:.0f}", f"{r['unknowns']:,}", r["iterations"], f"{r['residual']:.1e}",
             "" if r["solved_defect"] is None else format(r["solved_defect"], ".1e"), f"{r['table1_rms']:.2e}",
             f"{r['table1_max']:.2e}", f"{r['affine_max']:.2e}"] for r in rows]
    theirs = [["Blender Mesh Deform", "hat", f"p{m['precision']} ({m['grid']} cells)", f"{m['bind_s']:.2f}", None, None,
               None, f"+{m['rss_after_mb'] - m['rss_before_mb']:.0f} (RSS growth)", None, None, None, None, None, None,
               f"{m['affine_max']:.2e}"] for m in md]
    print(table(header, ours + theirs))
    for m in many:
        st = m["stages"]
        print(f"{m['points']:,} points, {m['method']} ({m['form']}), resolution 64: bind {m['wall_s']:.2f} s (validate {st['validate']:.2f} s, "
              f"voxelize {st['voxelize']:.2f} s, solve {st['solve']:.2f} s, sample {st['sample']:.2f} s), peak {m['peak_mb']:.0f} MB, "
              f"keeps {m['kept_mb']:.0f} MB" + (f" ({m['grid_nodes']:,} nodes)" if m["form"] == "grid" else ""))
    for method in ("projected_harmonic", "stokes"):
        d, g = ([m for m in many if m["method"] == method and m["form"] == f] for f in ("dense", "grid"))
        if d and g:
            print(f"{method}: grid form peak / dense peak = {g[0]['peak_mb'] / d[0]['peak_mb']:.2f}, "
                  f"kept {g[0]['kept_mb'] / d[0]['kept_mb']:.3f}")
    print()
    for j in jacobi:
        print(f"Damped Jacobi (omega 0.8), {j['model']} at {j['resolution']} ({j['interior']:,} interior nodes): "
              f"{j['sweeps']} sweeps reached {j['residual_reached']:.2e} in {j['solve_s']:.1f} s"
              + (f", {j['extrapolated_solve_s_to_tol']:.0f} s to {j['tol']:.0e} extrapolated" if j['residual_reached'] > j['tol'] else "")
              + f"; multigrid {j['fast_solve_s']:.3f} s ({j['fast_iterations']} CG iterations): {j['speedup']:.0f}x faster")
    if tolerance:
        print()
        print(table(["model", "res", "handles", f"CG it at {tol:.0e}", "at 1e-13", "max weight change",
                     "max abs(sum of weights - 1) before the polish"],
                    [[t["model"], t["resolution"], t["handles"], t["iterations"], t["iterations_1e-13"],
                      f"{t['max_weight_change']:.1e}", f"{t['pou_before_polish']:.1e}"] for t in tolerance]))
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps({"rows": rows, "jacobi": jacobi, "many_points": many, "tolerance": tolerance, "mesh_deform": md}, indent=1))
    print(f"wrote {a.json}")
