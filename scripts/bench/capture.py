"""Performance-capture benchmark: cage generation time and the sequence fit time, one run.

    .venv/bin/python scripts/bench_capture.py [--data ../shared/data]

- Generate Cage (target 100 vertices, default offset) on a 50k-vertex bumpy sphere and, with the data,
  on every shipped model;
- Fit Cage to Sequence: 150 frames of a 10k-vertex mesh with its 100-vertex generated cage (Stokes weights
  at resolution 32), frames made by a smooth random cage motion plus noise.
Prints a Markdown table and writes bench_out/bench_capture.json.
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

import stokes_cage as sc

from harness.paths import BENCH_OUT, DATA


def bumpy_sphere(n, seed=0):
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = i * 2.399963229728653
    s = np.sqrt(1 - z * z)
    p = np.c_[s * np.cos(phi), s * np.sin(phi), z]
    r = 1 + 0.08 * np.sin(5 * p[:, 0]) * np.sin(4 * p[:, 1]) + 0.3 * (p[:, 2] > 0.6) * (p[:, 2] - 0.6)
    return p * r[:, None] * np.array([1.0, 0.8, 1.4])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--json", type=Path, default=BENCH_OUT / "bench_capture.json")
    a = ap.parse_args()
    gen = []
    shapes = [("bumpy sphere 50k (points only)", bumpy_sphere(50000), None)]
    if (a.data / "MANIFEST.json").exists():
        shapes += [(m, *sc.load_obj(a.data / m / "mesh.obj")) for m in ("armadillo", "arm", "botijo", "cactus", "sphere")]
    for name, v, f in shapes:
        t = time.perf_counter()
        cv, cf, rep = sc.generate_cage(v, f, 100, report=True)
        gen.append({"mesh": name, "vertices": len(v), "seconds": time.perf_counter() - t, **{k: rep[k] for k in (
            "vertices", "faces", "genus", "components", "clearance_over_diagonal", "level_set_vertices")}})
        gen[-1]["mesh_vertices"] = len(v)
        print(f"generate {name}: {len(v):,} -> {rep['vertices']} vertices in {gen[-1]['seconds']:.2f} s", flush=True)

    v = bumpy_sphere(10000)
    cv, cf = sc.generate_cage(v, None, 100)
    t = time.perf_counter()
    w = sc.bind(cv, cf, v, resolution=32).weights
    bind_s = time.perf_counter() - t
    rng = np.random.default_rng(0)
    F = a.frames
    tt = np.linspace(0, 2 * np.pi, F)[:, None, None]
    amp, ph = rng.normal(0, 0.05, cv.shape), rng.uniform(0, 2 * np.pi, cv.shape)
    cages = cv[None] + amp[None] * np.sin(tt + ph[None])
    frames = np.einsum("nc,fcd->fnd", w, cages) + 1e-3 * rng.standard_normal((F, len(v), 3))
    t = time.perf_counter()
    fit = sc.fit_cage_sequence(w, frames, rest_cage=cv, cage_faces=cf)
    fit_s = time.perf_counter() - t
    fitrow = {"frames": F, "mesh_vertices": len(v), "cage_vertices": len(cv), "bind_s": bind_s, "fit_s": fit_s,
              "native_fit_s": fit.report["seconds"], "rms_max": max(fit.report["rms"]),
              "cage_error_rms": float(np.sqrt(((fit.cages - cages) ** 2).sum(-1).mean()))}
    print("\n| mesh | mesh vertices | cage vertices | faces | genus | pieces | clearance / diag | seconds |")
    print("|---|---|---|---|---|---|---|---|")
    for g in gen:
        print(f"| {g['mesh']} | {g['mesh_vertices']:,} | {g['vertices']} | {g['faces']} | {g['genus']} | {g['components']} | "
              f"{g['clearance_over_diagonal']:.3f} | {g['seconds']:.2f} |")
    print(f"\nFit: {F} frames of {len(v):,} vertices with a {len(cv)}-vertex cage: {fit_s:.2f} s "
          f"(native {fitrow['native_fit_s']:.2f} s); encoding RMS up to {fitrow['rms_max']:.1e} of the diagonal")
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps({"generate": gen, "fit": fitrow}, indent=1))
