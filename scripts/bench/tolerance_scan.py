"""How far the Stokes weights at a loose tolerance lie from a tol=1e-13 solve, for every shipped model:
the measurement behind the default tolerance (issue 15 requires 1e-6 in every weight at the default).

    .venv/bin/python scripts/tolerance_scan.py --resolutions 64 128 --tolerances 1e-8 3e-8 1e-7 3e-7
"""
import argparse
from pathlib import Path

import numpy as np
import stokes_cage as sc

from harness.paths import DATA


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--resolutions", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--tolerances", type=float, nargs="+", default=[1e-8, 3e-8, 1e-7, 3e-7])
    a = ap.parse_args()
    models = sorted(p for p in a.data.iterdir() if (p / "cage.obj").exists() and (p / "mesh.obj").exists())
    for res in a.resolutions:
        for model in models:
            cv, cf = sc.load_obj(model / "cage.obj")
            mv, _ = sc.load_obj(model / "mesh.obj")
            tight = sc.bind(cv, cf, mv, method="stokes", resolution=res, tol=1e-13)
            cells = []
            for tol in a.tolerances:
                b = sc.bind(cv, cf, mv, method="stokes", resolution=res, tol=tol)
                cells.append(f"tol {tol:.0e}: {b.report['iterations_max']} it, max |dw| "
                             f"{np.abs(b.weights - tight.weights).max():.1e}")
                del b
            print(f"{model.name} {res} (1e-13: {tight.report['iterations_max']} it) | " + " | ".join(cells), flush=True)
            del tight
