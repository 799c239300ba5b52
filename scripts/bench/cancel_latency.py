"""How fast a bind stops when cancelled, at several points of its progress (armadillo, resolution 128).

    .venv/bin/python scripts/cancel_latency.py [--resolution 128]

Prints, per requested cancel point, the stage it fell in and the seconds from the callback returning
False to the Cancelled exception.
"""
import argparse
import time
from pathlib import Path

import stokes_cage as sc

from harness.paths import ARMADILLO


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--data", type=Path, default=ARMADILLO)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--at", type=float, nargs="+", default=[0.0, 0.02, 0.1, 0.149, 0.16, 0.5, 0.9])
    a = ap.parse_args()
    cv, cf = sc.load_obj(a.data / "cage.obj")
    mv, _ = sc.load_obj(a.data / "mesh.obj")
    print("| cancel at | stage | latency s |")
    print("|---|---|---|")
    worst = 0.0
    for target in a.at:
        state = {}

        def progress(f):
            if f >= target and "t" not in state:
                state["t"], state["f"] = time.perf_counter(), f
                return False
            return True

        try:
            sc.bind(cv, cf, mv, resolution=a.resolution, progress=progress)
            print(f"| {target} | (finished first) | - |")
            continue
        except sc.Cancelled:
            dt = time.perf_counter() - state["t"]
        f = state["f"]
        stage = "voxelize" if f < 0.03 else "boundary" if f < 0.15 else "solve" if f < 0.98 else "sample"
        worst = max(worst, dt)
        print(f"| {target} | {stage} ({f:.3f}) | {dt:.3f} |", flush=True)
    print(f"worst latency: {worst:.3f} s")
