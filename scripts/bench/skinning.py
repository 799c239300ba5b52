"""Skin weights for game engines against the number of influences, on every shipped model.

    .venv/bin/python scripts/bench_skinning.py [--resolution 64] [--update-docs]

For each model in ../shared/data: Stokes bind (mean value data), then stokes_cage.fit_skinning over the rest
pose and every shipped cage pose with 4 and 8 influences, against cutting the dense weights to their 4 or 8
largest (renormalised), the naive export. Errors are |skinned - live deformer| over the bounding-box
diagonal, RMS and max over vertices and poses. On the armadillo (10 poses) the fit is also made on the rest
and the first 5 poses and measured on the other 5 (held out): how it does on poses it never saw.
Then the bone budget (the default bind, projected harmonic at the same resolution; rest and every pose; 4
influences and a static root, as the armature bake fits): one translation bone per cage vertex against
32 and 64 rigid bones and as many rigid bones as cage vertices (`max_bones`), the figures being the fit
report's rms_all and max_all (against the cage deformation) and its bone count.
Writes bench_out/skinning.{json,md}; --update-docs rewrites both tables in docs/skinning.md.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import stokes_cage as sc

from harness.doc_section import update_section
from harness.models import load_model
from harness.paths import BENCH_OUT, DATA, DOCS
BEGIN, END = "<!-- skinning:begin -->", "<!-- skinning:end -->"
BUDGET_BEGIN, BUDGET_END = "<!-- skinning-budget:begin -->", "<!-- skinning-budget:end -->"


def errors(w, skinned, live, diag):
    e = np.linalg.norm(skinned - live, axis=-1) / diag
    return float(np.sqrt((e ** 2).mean())), float(e.max())


def truncated(w, k):
    idx = np.argsort(-w, axis=1)[:, :k]
    s = np.clip(np.take_along_axis(w, idx, 1), 0, None)
    return idx, s / s.sum(1, keepdims=True)


def frames_of(folder: Path):
    """The model's mesh vertices, cage, its shipped poses and the frames fitted over (rest, then every pose)."""
    mv, _, cv, cf, poses = load_model(folder)
    poses = np.array([p for _, p in poses])
    return mv, cv, cf, poses, np.concatenate([cv[None], poses])


def model_rows(folder: Path, resolution: int, ks=(4, 8)):
    mv, cv, cf, poses, frames = frames_of(folder)
    w = sc.bind(cv, cf, mv, method="stokes", resolution=resolution).weights   # the figures in docs/skinning.md
    diag = float(np.linalg.norm(mv.max(0) - mv.min(0)))
    live = sc.deform(w, frames, rest_points=mv, rest_cage=cv)
    rows = []
    for k in ks:
        t = time.perf_counter()
        idx, s, rep = sc.fit_skinning(w, frames, cv, max_influences=k, rest_points=mv)
        seconds = time.perf_counter() - t
        row = dict(model=folder.name, vertices=len(mv), cage=len(cv), poses=len(poses), k=k,
                   fit=errors(w, sc.skin(mv, idx, s, frames, cv), live, diag),
                   truncated=errors(w, sc.skin(mv, *truncated(w, k), frames, cv), live, diag), seconds=seconds)
        if len(poses) >= 10:
            seen, unseen = frames[:6], frames[6:]
            idx, s, _ = sc.fit_skinning(w, seen, cv, max_influences=k, rest_points=mv)
            row["held_out"] = errors(w, sc.skin(mv, idx, s, unseen, cv), live[6:], diag)
            row["held_out_truncated"] = errors(w, sc.skin(mv, *truncated(w, k), unseen, cv), live[6:], diag)
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def markdown(rows, resolution):
    L = ["| model | vertices | cage | poses | influences | fitted RMS | fitted max | top-k cut RMS | top-k cut max | fit s |",
         "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['model']} | {r['vertices']:,} | {r['cage']} | {r['poses']} | {r['k']} | {r['fit'][0]:.1e} | "
                 f"{r['fit'][1]:.1e} | {r['truncated'][0]:.1e} | {r['truncated'][1]:.1e} | {r['seconds']:.1f} |")
    held = [r for r in rows if "held_out" in r]
    for r in held:
        L.append(f"| {r['model']}, held out | | | 5 unseen | {r['k']} | {r['held_out'][0]:.1e} | {r['held_out'][1]:.1e} | "
                 f"{r['held_out_truncated'][0]:.1e} | {r['held_out_truncated'][1]:.1e} | |")
    L.append("")
    L.append(f"(Errors over the bounding-box diagonal against the live deformer, Stokes coordinates at resolution "
             f"{resolution}; `.venv/bin/python scripts/bench_skinning.py --update-docs`. \"Held out\": fitted on the "
             "rest and the first 5 armadillo poses, measured on the other 5.)")
    return "\n".join(L) + "\n"


def budget_rows(folder: Path, resolution: int, k=4, budgets=(32, 64)):
    mv, cv, cf, poses, frames = frames_of(folder)
    w = sc.bind(cv, cf, mv, resolution=resolution).weights          # the add-on's default
    rows = []
    for bones in (None, *[b for b in budgets if b < len(cv)], len(cv)):
        fit = sc.fit_skinning(w, frames, cv, max_influences=k, static_bone=True, rest_points=mv, max_bones=bones)
        rep = fit.report
        row = dict(model=folder.name, vertices=len(mv), cage=len(cv), poses=len(poses), k=k,
                   rig="translation" if bones is None else "rigid", bones=rep["bones"], rms=rep["rms_all"],
                   max=rep["max_all"], seconds=rep["seconds"])
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def budget_markdown(rows, resolution):
    L = ["| model | vertices | cage | poses | rig | bones | RMS | max | fit s |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        what = "one translation bone per cage vertex" if r["rig"] == "translation" else "rigid, `max_bones`"
        L.append(f"| {r['model']} | {r['vertices']:,} | {r['cage']} | {r['poses']} | {what} | {r['bones']} | "
                 f"{r['rms']:.1e} | {r['max']:.1e} | {r['seconds']:.1f} |")
    L.append("")
    L.append(f"(The fit report's `rms_all` and `max_all` over the bounding-box diagonal, against the cage deformation, "
             f"over the rest pose and every shipped pose; the default bind at resolution {resolution}, 4 influences, "
             "the bones counting the static root; `.venv/bin/python scripts/bench_skinning.py --update-docs`.)")
    return "\n".join(L) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--out", type=Path, default=BENCH_OUT)
    ap.add_argument("--update-docs", "--update-docs", dest="update_docs", action="store_true",
                    help="rewrite the table in docs/skinning.md")
    a = ap.parse_args()
    models = sorted(p for p in a.data.iterdir() if (p / "cage.obj").exists())
    rows = [r for m in models for r in model_rows(m, a.resolution)]
    budget = [r for m in models for r in budget_rows(m, a.resolution)]
    md, budget_md = markdown(rows, a.resolution), budget_markdown(budget, a.resolution)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "skinning.json").write_text(json.dumps({"influences": rows, "budget": budget}, indent=1))
    (a.out / "skinning.md").write_text(md + "\n" + budget_md)
    print(md + "\n" + budget_md)
    if a.update_docs:
        update_section(BEGIN, END, md, DOCS / "skinning.md")
        update_section(BUDGET_BEGIN, BUDGET_END, budget_md, DOCS / "skinning.md")
