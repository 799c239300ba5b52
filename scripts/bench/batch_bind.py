"""Load test: binds every model in ../shared/data at each resolution, one after the other in one
process, and prints time, peak heap, resident memory and warnings per bind. Memory must not grow from
one bind to the next (the last column: resident memory after each bind).

    .venv/bin/python scripts/batch_bind.py [--resolutions 32 48 64 96 128]
"""
import argparse
import json
import time
from pathlib import Path

import stokes_cage as sc

from harness.paths import BENCH_OUT, DATA
from harness.timing import rss_mb


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--resolutions", type=int, nargs="+", default=[32, 48, 64, 96, 128])
    ap.add_argument("--json", type=Path, default=BENCH_OUT / "batch_bind.json")
    a = ap.parse_args()
    models = sorted(p.parent for p in a.data.glob("*/cage.obj"))
    rows = []
    print("| model | vertices | cage | res | seconds | peak heap MB | RSS after MB | outside | warnings |")
    print("|---|---|---|---|---|---|---|---|---|")
    for res in a.resolutions:
        for m in models:
            cv, cf = sc.load_obj(m / "cage.obj")
            mv, _ = sc.load_obj(m / "mesh.obj")
            t = time.perf_counter()
            b = sc.bind(cv, cf, mv, resolution=res)
            dt = time.perf_counter() - t
            r = b.report
            del b
            row = {"model": m.name, "vertices": len(mv), "cage": len(cv), "resolution": res, "seconds": dt,
                   "peak_mb": r["peak_bytes"] / 2 ** 20, "rss_mb": rss_mb(), "outside": r["points_outside_cage"],
                   "warnings": r["warnings"]}
            rows.append(row)
            print(f"| {m.name} | {len(mv):,} | {len(cv)} | {res} | {dt:.2f} | {row['peak_mb']:.0f} | {row['rss_mb']:.0f} | "
                  f"{row['outside']} | {'; '.join(r['warnings']) or '-'} |", flush=True)
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps(rows, indent=1))
    # Bounded memory: resident memory stays below what the largest single bind needed, however many run.
    first = rows[len(models) - 1]["rss_mb"]
    top = max(r["rss_mb"] for r in rows)
    print(f"RSS after the first pass: {first:.0f} MB; highest after any bind: {top:.0f} MB; after all "
          f"{len(rows)} binds: {rows[-1]['rss_mb']:.0f} MB")
