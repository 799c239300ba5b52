"""The Linux module's answers on one model, for the Windows module to be compared with under Wine
(tests/platforms/test_same_as_linux.py).

    .venv/bin/python scripts/platforms/reference.py OUT.npz [--model DIR]

Binds the shipped armadillo (../shared/data/armadillo; the project's stand-in where that is absent) with
every method and form, and with the direct solver, and runs bad inputs whose errors must read the same.
Writes the inputs, the options, every binding's arrays and every error's kind and message into OUT.npz.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
from harness.paths import ROOT  # noqa: E402

import stokes_cage as sc  # noqa: E402

# (name, bind options). Resolutions are low enough for the Windows run to bind them all in about a minute;
# the closed forms are exact at any resolution, the solvers' agreement does not depend on it.
CASES = [
    ("projected_harmonic-dense", dict(method="projected_harmonic", resolution=40)),
    ("projected_harmonic-grid", dict(method="projected_harmonic", resolution=40, form="grid")),
    ("stokes-dense", dict(method="stokes", resolution=32)),
    ("stokes-grid", dict(method="stokes", resolution=32, form="grid")),
    ("stokes-clamped", dict(method="stokes", resolution=32, boundary="clamped")),
    ("stokes-free", dict(method="stokes", resolution=24, boundary="free")),
    ("harmonic-dense", dict(method="harmonic", resolution=40)),
    ("stokes-direct", dict(method="stokes", resolution=20, solver="direct")),
    ("mvc-dense", dict(method="mvc")),
    ("green-dense", dict(method="green")),
    ("green-grid", dict(method="green", resolution=40, form="grid")),
]


def model(folder=None):
    """(cage vertices, cage faces, points, where from): the armadillo, or the stand-in of it."""
    real = ROOT.parent / "shared" / "data" / "armadillo"
    d = Path(folder) if folder else real
    if not (d / "cage.obj").exists():
        from standin import write_standins
        d = write_standins(ROOT / "target" / "standin") / "armadillo"
    cage, faces = sc.load_obj(d / "cage.obj")
    pts, _ = sc.load_obj(d / "mesh.obj")
    return cage, faces, pts, d


def arrays(b: sc.Binding) -> dict:
    """A binding's arrays by name (the dense weights always; the grid's and the face terms' when it has them)."""
    out = {"weights": b.weights, "outside": np.asarray(b.outside)}
    if b.grid is not None:
        out |= {"corners": b.grid.corners, "coefficients": b.grid.coefficients, "node_weights": b.grid.node_weights}
    if b.faces is not None:
        out["face_weights"] = b.faces.weights
    return out


def bad_inputs(cage, faces, pts):
    """(name, callable) pairs that must fail with StokesCageError (the same kind and message everywhere)."""
    open_faces = [f for f in faces][:-1]
    return [
        ("open cage", lambda: sc.bind(cage, open_faces, pts, method="mvc")),
        ("resolution", lambda: sc.bind(cage, faces, pts, resolution=3)),
        ("method", lambda: sc.bind(cage, faces, pts, method="biharmonic-ish")),
        ("nan point", lambda: sc.bind(cage, faces, np.vstack([pts[:5], [[np.nan, 0, 0]]]), method="mvc")),
        ("budget", lambda: sc.bind(cage, faces, pts, resolution=64, memory_budget=1 << 20)),
        ("outside", lambda: sc.bind(cage, faces, pts + 1e3, method="mvc", outside="refuse")),
        ("missing file", lambda: sc.load_obj(Path("no such folder") / "cage.obj")),
    ]


def errors(cage, faces, pts) -> list:
    out = []
    for name, call in bad_inputs(cage, faces, pts):
        try:
            call()
        except sc.StokesCageError as e:
            out.append({"name": name, "kind": e.kind, "message": str(e)})
        else:
            raise SystemExit(f"{name}: expected a StokesCageError, got a result")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("--model", help="a folder with mesh.obj and cage.obj (default: the armadillo)")
    a = ap.parse_args()
    cage, faces, pts, where = model(a.model)
    saved = {"cage": cage, "points": pts, "faces": np.array(json.dumps(faces)),
             "cases": np.array(json.dumps(CASES)), "model": np.array(str(where))}
    for name, opts in CASES:
        t = time.perf_counter()
        b = sc.bind(cage, faces, pts, **opts)
        print(f"  {name}: {time.perf_counter() - t:.2f} s", file=sys.stderr)
        saved |= {f"{name}/{k}": v for k, v in arrays(b).items()}
    saved["errors"] = np.array(json.dumps(errors(cage, faces, pts)))
    a.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(a.out, **saved)
    print(f"wrote {a.out}: {len(CASES)} bindings of {where.name} ({len(pts)} points, {len(cage)} cage vertices), "
          f"{len(json.loads(str(saved['errors'])))} errors", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
