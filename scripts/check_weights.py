"""The weights of every bind choice on the shipped models, as fingerprints: to show a refactor changed no bit.

    .venv/bin/python scripts/check_weights.py --write FILE [--model NAME ...] [--case NAME ...] [--twice]
    .venv/bin/python scripts/check_weights.py --check FILE [--model NAME ...] [--case NAME ...]

Binds each shipped model (../shared/data: armadillo, arm, botijo, cactus, sphere) with every case: the
platforms' reference list (scripts/platforms/reference.py's CASES: every method, form, boundary and the
direct solver, at the resolutions the Windows comparison uses), then the choices it leaves out (the Jacobi
solver, on a small grid; every outside rule for each method, on the mesh grown about its centre (GROW) so
that some of it lies outside the cage). Each binding's arrays (dense
weights, the outside flags, the grid's corners, coefficients and node weights, the face terms: reference.py's
``arrays``) are recorded by shape, dtype and the SHA-256 of their bytes; a bind that fails is recorded by its
error's kind and message (outside "refuse" on a model with points outside its cage).

--write FILE writes that record as JSON; --check FILE binds the cases FILE has (or those --model and
--case pick) and prints one line each, exiting 1 if any array or error differs. --twice binds every case a
second time in the same process and exits 1 if the two differ (run --write twice for two processes).
"""
import argparse
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from harness.paths import DATA
from platforms.reference import CASES, arrays

import stokes_cage as sc

MODELS = ["armadillo", "arm", "botijo", "cactus", "sphere"]
# What reference.py's list does not choose: the third solver, and each outside rule where it matters: the
# shipped meshes lie inside their cages, so these cases grow the mesh about its centre by GROW, enough
# that some points lie outside (the sphere's coarse cage leaves room: 1.15 puts none of it outside).
GROW = {"armadillo": 1.15, "arm": 1.15, "botijo": 1.15, "cactus": 1.15, "sphere": 1.5}
EXTRA = [("stokes-jacobi", dict(method="stokes", resolution=16, solver="jacobi"))]
EXTRA += [(f"{m}-{rule}-grown", dict(method=m, outside=rule, grown=True, **({"resolution": 24} if m != "mvc" else {})))
          for m in ("projected_harmonic", "stokes", "harmonic", "mvc", "green") for rule in ("deform", "fixed", "refuse")]
ALL_CASES = dict(CASES + EXTRA)


def fingerprint(model, cage, faces, points, options) -> dict:
    """{array name: {"shape", "dtype", "sha256"}} of the binding, or {"error": kind, "message"}."""
    options = dict(options)
    if options.pop("grown", False):
        centre = (points.min(0) + points.max(0)) / 2
        points = centre + GROW[model] * (points - centre)
    try:
        b = sc.bind(cage, faces, points, **options)
    except sc.StokesCageError as e:
        return {"error": e.kind, "message": str(e)}
    return {name: {"shape": list(np.shape(a)), "dtype": str(np.asarray(a).dtype),
                   "sha256": hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()}
            for name, a in arrays(b).items()}


def load(model: str):
    folder = DATA / model
    if not (folder / "cage.obj").exists():
        raise SystemExit(f"{folder} not found: this checks the shipped models (../shared/data)")
    cage, faces = sc.load_obj(folder / "cage.obj")
    points, _ = sc.load_obj(folder / "mesh.obj")
    return cage, faces, points


def run(models, cases, reference=None, twice=False) -> tuple:
    """Binds every (model, case): ({"model/case": fingerprint}, the keys that differ from ``reference``
    (or, with ``twice``, between two binds))."""
    got, bad = {}, []
    for model in models:
        cage, faces, points = load(model)
        for case in cases:
            key = f"{model}/{case}"
            t = time.perf_counter()
            got[key] = fingerprint(model, cage, faces, points, ALL_CASES[case])
            verdict = ""
            if twice:
                same = fingerprint(model, cage, faces, points, ALL_CASES[case]) == got[key]
                verdict = "same twice" if same else "DIFFERS between two binds"
            elif reference is not None:
                same = reference.get(key) == got[key]
                verdict = "same" if same else "DIFFERS from the reference" if key in reference else "NOT IN the reference"
            if verdict and not same:
                bad.append(key)
            what = got[key].get("error") or ", ".join(f"{n} {tuple(v['shape'])}" for n, v in got[key].items())
            print(f"{key}: {what} ({time.perf_counter() - t:.1f} s) {verdict}", flush=True)
    return got, bad


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", type=Path, metavar="FILE", help="write the fingerprints as JSON")
    mode.add_argument("--check", type=Path, metavar="FILE", help="compare with the fingerprints in FILE")
    ap.add_argument("--model", nargs="+", choices=MODELS, metavar="NAME", help="these models only (default: every one)")
    ap.add_argument("--case", nargs="+", choices=sorted(ALL_CASES), metavar="NAME",
                    help=f"these cases only (default: every one): {', '.join(ALL_CASES)}")
    ap.add_argument("--twice", action="store_true", help="bind each case twice in this process; 1 if they differ")
    a = ap.parse_args()
    if a.check:
        reference = json.loads(a.check.read_text())["cases"]
        keys = [k for k in reference if (not a.model or k.split("/")[0] in a.model)
                and (not a.case or k.split("/")[1] in a.case)]
        models = list(dict.fromkeys(k.split("/")[0] for k in keys))
        cases = list(dict.fromkeys(k.split("/")[1] for k in keys))
        _, bad = run(models, cases, reference)
        print(f"{len(bad)} of {len(keys)} cases differ from {a.check}" + (f": {', '.join(bad)}" if bad else ""))
        return 1 if bad else 0
    got, bad = run(a.model or MODELS, a.case or list(ALL_CASES), twice=a.twice)
    # The commit of the checkout the module was installed from (its venv lies in it), else this one's.
    where = Path(sc.__file__).parent
    commit = subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    a.write.parent.mkdir(parents=True, exist_ok=True)
    a.write.write_text(json.dumps(dict(written_by=dict(commit=commit, stokes_cage=str(Path(sc.__file__).parent),
                                                       cases=ALL_CASES), cases=got), indent=1) + "\n")
    print(f"wrote {len(got)} cases into {a.write}" + (f"; {len(bad)} differ between two binds: {', '.join(bad)}" if bad else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
