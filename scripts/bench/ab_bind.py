"""Times the Stokes bind of the armadillo with two builds side by side, alternating, each bind in a fresh
process: the installed wheel ("new") against another build ("old"), given as a folder that holds a
`stokes_cage` package (for a commit: build its wheel, then `pip install --no-deps --target DIR WHEEL`).
The machine's speed drifts between runs, so only an alternating comparison in one run shows a change of
10% or less.

    .venv/bin/python scripts/ab_bind.py --old /tmp/oldpkg --resolutions 64 128 --repeats 2
"""
import argparse
import os
import subprocess
import sys
from pathlib import Path

from harness.paths import ARMADILLO

ONE_BIND = r'''
import sys, time, stokes_cage as sc
data, res = sys.argv[1], int(sys.argv[2])
cv, cf = sc.load_obj(f"{data}/cage.obj"); mv, _ = sc.load_obj(f"{data}/mesh.obj")
t = time.perf_counter(); b = sc.bind(cv, cf, mv, method="stokes", resolution=res); wall = time.perf_counter() - t
solve = {s["name"]: s["seconds"] for s in b.report["stages"]}["solve"]
print(f"bind {wall:.2f} s, solve {solve:.2f} s, {b.report['iterations_max']} CG iterations")
'''


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--old", type=Path, required=True, help="folder holding the other build's stokes_cage package")
    ap.add_argument("--data", type=Path, default=ARMADILLO)
    ap.add_argument("--resolutions", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    for res in a.resolutions:
        for _ in range(a.repeats):
            for name, extra in (("old", {"PYTHONPATH": str(a.old)}), ("new", {})):
                out = subprocess.run([sys.executable, "-c", ONE_BIND, str(a.data), str(res)], capture_output=True,
                                     text=True, env={**os.environ, **extra})
                if out.returncode != 0:
                    print(out.stderr[-2000:], file=sys.stderr)
                    return 1
                print(f"{res} {name}: {out.stdout.strip()}", flush=True)
    return 0
