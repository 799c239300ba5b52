"""How exact Green coordinates are through the grid (``bind(method="green", form="grid")``): the closed
form at the grid nodes of the points' cells, interpolated trilinearly per point.

    .venv/bin/python scripts/green_grid.py [--data ../shared/data] [--resolutions 32 48 64]

Per shipped model and resolution: the nodes the binding holds (against the points), how far the
interpolated deformation lands from the closed form's over the model's poses (offset form, as Blender draws
it; max and RMS over the poses' points, in units of the mesh diagonal), bending and shear as the comparison
measures them (mean over the poses) beside the closed form's, and each bind's time, in this process. Rest
reproduction and Σφ = 1 are exact either way (trilinear interpolation reproduces affine functions); Green
coordinates are smooth inside the cage but not trilinear, so the interpolation strays most where they
bend fastest, near the cage. Prints a Markdown table and writes bench_out/green_grid.json.
"""
import argparse
import json
from pathlib import Path

import numpy as np

from bench.mesh_measures import diagonal, interior_edges, pose_metrics, triangles
from harness.models import load_model
from harness.paths import BENCH_OUT, DATA
from harness.timing import Cost

MODELS = ("armadillo", "arm", "botijo", "cactus", "sphere")


def model_rows(sc, folder, resolutions):
    mv, mf, cv, cf, poses = load_model(folder)
    diag, tris = diagonal(mv), triangles(mf)
    edges = interior_edges(tris)

    def measured(b):
        posed = [sc.deform(b, co, rest_points=mv, rest_cage=cv) for _, co in poses]
        m = [pose_metrics(mv, p, tris, edges, diag) for p in posed]
        return posed, float(np.mean([x["dihedral_rms_deg"] for x in m])), float(np.mean([x["conformal_rms"] for x in m]))

    with Cost() as cost:
        exact = sc.bind(cv, cf, mv, method="green", outside="fixed")
    posed, bending, shear = measured(exact)
    rows = [{"model": folder.name, "form": "closed form", "points": len(mv), "nodes": 0, "max_error": 0.0,
             "rms_error": 0.0, "bending": bending, "shear": shear, "bind_s": cost.seconds}]
    for r in resolutions:
        with Cost() as cost:
            b = sc.bind(cv, cf, mv, method="green", outside="fixed", form="grid", resolution=r)
        grid_posed, bending, shear = measured(b)
        err = np.concatenate([np.linalg.norm(a - g, axis=1) for a, g in zip(posed, grid_posed)]) / diag
        rest = np.abs(sc.deform(b, cv) - mv)[~b.outside].max() / diag
        rows.append({"model": folder.name, "form": f"grid {r}", "points": len(mv), "nodes": len(b.grid.node_weights),
                     "max_error": float(err.max()), "rms_error": float(np.sqrt((err ** 2).mean())), "bending": bending,
                     "shear": shear, "bind_s": cost.seconds, "rest_error": float(rest)})
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--resolutions", type=int, nargs="+", default=[32, 48, 64])
    ap.add_argument("--json", type=Path, default=BENCH_OUT / "green_grid.json")
    a = ap.parse_args()
    import stokes_cage as sc
    rows = []
    for name in MODELS:
        if (a.data / name / "cage.obj").exists():
            rows += model_rows(sc, a.data / name, a.resolutions)
    print("| model | Green coordinates | nodes / points | max error | RMS error | bending (deg) | shear | bind (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        nodes = f"{r['nodes']:,} / {r['points']:,}" if r["nodes"] else f"- / {r['points']:,}"
        err = "-" if not r["nodes"] else f"{r['max_error']:.1e}"
        rms = "-" if not r["nodes"] else f"{r['rms_error']:.1e}"
        print(f"| {r['model']} | {r['form']} | {nodes} | {err} | {rms} | {r['bending']:.2f} | {r['shear']:.3f} | {r['bind_s']:.2f} |")
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps(rows, indent=1))
    worst_rest = max(r.get("rest_error", 0.0) for r in rows)
    print(f"\nrest reproduction of every grid form: {worst_rest:.1e} of the diagonal (at most)")
    return 0
