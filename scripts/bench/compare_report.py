"""The comparison's report (scripts/compare.py, run by bench/compare.py): the issue's targets checked against
the measured rows, and the Markdown tables of OUT/compare.md and docs/comparison.md."""
from __future__ import annotations

import numpy as np

from harness.paths import DOCS


PAPER_ARMADILLO = {"vertices": 15002, "faces": 30000, "cage_vertices": 110, "cage_faces": 216, "grid": 90,
                   "max": 6.9909, "min": 0.0894, "avg": 2.1562}
DOCS_BEGIN, DOCS_END = "<!-- compare:begin -->", "<!-- compare:end -->"


def _row(entry, deformer, boundary=None, grid=None, precision=None):
    for r in entry["rows"]:
        if r["deformer"] == deformer and "error" not in r and (boundary is None or r.get("boundary") == boundary) \
                and (grid is None or r.get("grid") == grid) and (precision is None or r.get("precision") == precision):
            return r
    return None


def targets(result):
    """The issue's targets, each with the measured numbers and whether it holds."""
    out = []
    arm = result["models"].get("armadillo")
    if arm:
        ours64, md6 = _row(arm, "Stokes", "mvc", 64), _row(arm, "Mesh Deform", precision=6)
        if ours64 and md6:
            out.append({"target": "armadillo bind, Stokes 64 vs Mesh Deform p6: no slower, no more memory",
                        "measured": f"{ours64['bind_s']:.2f} s / {ours64['peak_rss_mb']:.0f} MB vs "
                                    f"{md6['bind_s']:.2f} s / {md6['peak_rss_mb']:.0f} MB",
                        "met": ours64["bind_s"] <= md6["bind_s"] and ours64["peak_rss_mb"] <= md6["peak_rss_mb"]})
        ours128, md7 = _row(arm, "Stokes", "mvc", 128), _row(arm, "Mesh Deform", precision=7)
        if ours128:
            if md7:
                out.append({"target": "armadillo bind, Stokes 128 at least 7x faster than Mesh Deform p7",
                            "measured": f"{ours128['bind_s']:.1f} s vs {md7['bind_s']:.1f} s "
                                        f"({md7['bind_s'] / ours128['bind_s']:.1f}x); memory {ours128['peak_rss_mb']:.0f} "
                                        f"vs {md7['peak_rss_mb']:.0f} MB",
                            "met": md7["bind_s"] >= 7 * ours128["bind_s"]})
            else:
                out.append({"target": "armadillo bind, Stokes 128 within 60 s (Mesh Deform p7 skipped)",
                            "measured": f"{ours128['bind_s']:.1f} s", "met": ours128["bind_s"] <= 60})
    worst = max(((r["affine"]["max"], n, r["grid"]) for n, e in result["models"].items() for r in e["rows"]
                 if r["deformer"] == "Stokes" and r.get("boundary") == "mvc" and "error" not in r), default=None)
    if worst:
        out.append({"target": "mean value boundary data: affine test error below 1e-5 of the diagonal at every resolution",
                    "measured": f"worst {worst[0]:.1e} ({worst[1]}, resolution {worst[2]})", "met": worst[0] < 1e-5})
    out += fidelity_targets(result)
    out += green_targets(result)
    for n, e in result["models"].items():
        live = e.get("live") or {}
        md = [v for k, v in live.items() if k.startswith("mesh_deform")]
        if "ours_grid_ms" in live and md:
            best = live.get("mesh_deform_p6_ms", md[-1])
            out.append({"target": f"{n}: live update (grid storage, the default) at most 2x Mesh Deform p6's",
                        "measured": f"grid {live['ours_grid_ms']:.2f} ms (dense {live['ours_dense_ms']:.2f}, top-16 "
                                    f"{live['ours_top16_ms']:.2f}) vs "
                                    + ", ".join(f"{k[12:-3]} {v:.2f} ms" for k, v in live.items() if k.startswith("mesh_deform")),
                        "met": live["ours_grid_ms"] <= 2 * best})
        if "ours_grid_ms" in live and "green_grid_ms" in live:
            out.append({"target": f"{n}: Green coordinates' live update at most 2x the default's (each grid storage)",
                        "measured": f"Green {live['green_grid_ms']:.2f} ms (dense {live['green_dense_ms']:.2f}) vs default "
                                    f"{live['ours_grid_ms']:.2f} ms ({live['green_grid_ms'] / live['ours_grid_ms']:.2f}x)",
                        "met": live["green_grid_ms"] <= 2 * live["ours_grid_ms"]})
    return out


def _pose_means(r):
    ps = [p for p in r.get("poses", []) if p["finite"]]
    return (float(np.mean([p["dihedral_rms_deg"] for p in ps])), float(np.mean([p["conformal_rms"] for p in ps]))) if ps else None


def fidelity_targets(result, grid=64):
    """The fidelity issue's targets: the default (projected harmonic) against libigl's and Mesh Deform's
    figures on the armadillo, against Mesh Deform on every model; Stokes free against libigl."""
    out = []
    LIBIGL = (3.27, 0.390)      # libigl at 159k tets (the figures); MD's conformal 0.382 likewise
    MD_CONFORMAL = 0.382
    for n, e in result["models"].items():
        ph, md = _row(e, "Projected Harmonic", grid=grid), _row(e, "Mesh Deform", precision=6)
        if not (ph and md and _pose_means(ph) and _pose_means(md)):
            continue
        (pd, pc), (mdd, mdc) = _pose_means(ph), _pose_means(md)
        exact = ph["affine"]["max"] < 1e-5
        if n == "armadillo":
            out.append({"target": f"armadillo, default (projected harmonic, {grid}): exact, bending <= {LIBIGL[0]} deg, "
                                  f"conformal <= {MD_CONFORMAL}",
                        "measured": f"affine {ph['affine']['max']:.0e}, {pd:.2f} deg, {pc:.3f} (Mesh Deform p6 here: "
                                    f"{mdd:.2f} deg, {mdc:.3f})",
                        "met": exact and pd <= LIBIGL[0] and pc <= MD_CONFORMAL})
        out.append({"target": f"{n}: default no worse than Mesh Deform p6 in bending and conformal distortion",
                    "measured": f"{pd:.2f} deg / {pc:.3f} vs {mdd:.2f} deg / {mdc:.3f}",
                    "met": exact and pd <= mdd and pc <= mdc})
    arm = result["models"].get("armadillo")
    free, igl = (_row(arm, "Stokes", "free", grid), _row(arm, "libigl biharmonic")) if arm else (None, None)
    if free and _pose_means(free):
        fd, fc = _pose_means(free)
        out.append({"target": f"armadillo, Stokes free ({grid}): libigl's figures ({LIBIGL[0]} deg, {LIBIGL[1]}), exact",
                    "measured": f"{fd:.2f} deg, {fc:.3f}, affine {free['affine']['max']:.0e}"
                                + (" (libigl here, {}: {:.2f} deg, {:.3f})".format(igl["grid"], *_pose_means(igl)) if igl else ""),
                    "met": fd <= LIBIGL[0] and fc <= LIBIGL[1] and free["affine"]["max"] < 1e-5})
        if igl:
            out.append({"target": "armadillo, Stokes free binds at least 50x faster than libigl",
                        "measured": f"{free['bind_s']:.1f} s vs {igl['bind_s']:.1f} s ({igl['bind_s'] / free['bind_s']:.1f}x; "
                                    f"{free['unknowns']:,} grid nodes vs {igl['nodes']:,} tet nodes)",
                        "met": igl["bind_s"] >= 50 * free["bind_s"]})
    return out


def green_targets(result):
    """The Green coordinates issue's targets: on the armadillo's poses bending <= 2.05 deg and shear <= 0.235,
    rest reproduction within 1e-8 of the diagonal, the bind within 2 s; and on every model beside the default
    and Mesh Deform p6 (a comparison, not a target: Green coordinates are not affine)."""
    out = []
    for n, e in result["models"].items():
        g = _row(e, "Green")
        if not (g and _pose_means(g)):
            continue
        gd, gc = _pose_means(g)
        if n == "armadillo":
            out.append({"target": "armadillo, Green coordinates: bending <= 2.05 deg, conformal <= 0.235, rest within "
                                  "1e-8 of the diagonal, bind <= 2 s",
                        "measured": f"{gd:.2f} deg, {gc:.3f}, rest {g['table1']['max']:.0e}, bind {g['bind_s']:.2f} s",
                        "met": gd <= 2.05 and gc <= 0.235 and g["table1"]["max"] <= 1e-8 and g["bind_s"] <= 2.0})
    return out


def md7_reason(result):
    """Why precision 7 was skipped, with the cost measured on a model where it ran, if any."""
    for n, e in result["models"].items():
        r = _row(e, "Mesh Deform", precision=7)
        if r:
            return (f"precision 7 runs only for --md7 models; it took {r['bind_s']:.0f} s and "
                    f"{r['peak_rss_mb'] / 1024:.1f} GB on the {n} here")
    return "precision 7 runs only for --md7 models (it took 442 s and 5 GB on the armadillo in blender.md)"


def _data(r):
    """What the row's coordinates are pinned to on the cage."""
    if r["deformer"] == "Mesh Deform":
        return "hat (offset)"
    if r["deformer"] in ("Harmonic", "Projected Harmonic"):
        return "hat"
    if r["deformer"] == "libigl biharmonic":
        return "free (tet mesh)"
    if r["deformer"] == "Green":
        return "closed form (+ faces)"
    return r.get("boundary") or ""


def _f(x, spec=".1e"):
    return "" if x is None else format(x, spec)


def markdown(result, a):
    L = [f"Produced by `{result['command']}` on {result['date']} ({result['cpus']} CPUs). Errors and distances are "
         "fractions of the mesh's bounding-box diagonal; memory is the peak resident set of the bind's own process "
         "above its size before the bind.", ""]
    L += ["### Bind and reproduction", "",
          "| model | deformer | data | grid | bind s | peak MB | Table 1 RMS | min | max | affine max | affine RMS |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, e in result["models"].items():
        for r in e["rows"]:
            if "error" in r:
                L.append(f"| {n} | {r['deformer']} | {r.get('boundary') or ''} | {r.get('grid') or ''} | failed: "
                         f"{r['error'].splitlines()[-1][:80] if r['error'] else ''} | | | | | | |")
                continue
            md = r["deformer"] == "Mesh Deform"
            grid = f"p{r['precision']} ({r['grid']})" if md else (r["grid"] or "none")
            data = _data(r)
            t1 = r.get("table1")
            L.append(f"| {n} | {r['deformer']} | {data} | {grid} | {r['bind_s']:.2f} | {_f(r['peak_rss_mb'], '.0f')} | "
                     f"{_f(t1 and t1['rms'])} | {_f(t1 and t1['min'])} | {_f(t1 and t1['max'])} | "
                     f"{r['affine']['max']:.1e} | {r['affine']['rms']:.1e} |")
        if e.get("md7_skipped"):
            L.append(f"| {n} | Mesh Deform | | p7 | skipped: {md7_reason(result)} | | | | | | |")
    L += ["", "### Poses (offset form, as Blender draws them)", "",
          "| model | deformer | data | grid | poses finite | dihedral change RMS, mean over poses (deg) | worst pose (deg) | "
          "conformal distortion RMS, mean over poses | worst pose | locality: mean fraction moved | max |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, e in result["models"].items():
        for r in e["rows"]:
            if "error" in r or not r.get("poses"):
                continue
            ps = r["poses"]
            fin = sum(p["finite"] for p in ps)
            d = [p["dihedral_rms_deg"] for p in ps if p["finite"]]
            c = [p["conformal_rms"] for p in ps if p["finite"]]
            grid = f"p{r['precision']}" if r["deformer"] == "Mesh Deform" else (r["grid"] or "none")
            L.append(f"| {n} | {r['deformer']} | {_data(r)} | {grid} | {fin}/{len(ps)} | {np.mean(d):.2f} | {max(d):.2f} | "
                     f"{np.mean(c):.3f} | {max(c):.3f} | {r['locality_mean']:.2f} | {r['locality_max']:.2f} |")
    L += ["", f"### Live evaluation in Blender (ms per update; ours bound at {a.live_resolution})", ""]
    if result.get("live_command"):
        L += [f"(Measured again by `{result['live_command']}`, each deformer alone in a fresh scene.)", ""]
    L += [
          "| model | vertices | cage | ours, grid (default) | ours, dense | ours, top-16 | Green, grid | Green, dense | "
          + " | ".join(f"Mesh Deform p{p}" for p in ([p for p in a.md_precisions if p >= 5] or a.md_precisions)) + " |",
          "|---|---|---|---|---|---|---|---|" + "---|" * len([p for p in a.md_precisions if p >= 5] or a.md_precisions)]
    for n, e in result["models"].items():
        live = e.get("live") or {}
        if "ours_grid_ms" not in live:
            continue
        md = [f"{v:.2f}" for k, v in live.items() if k.startswith("mesh_deform")]
        green = " | ".join(f"{live[k]:.2f}" if k in live else "-" for k in ("green_grid_ms", "green_dense_ms"))
        L.append(f"| {n} | {e['vertices']:,} | {e['cage_vertices']} | {live['ours_grid_ms']:.2f} | "
                 f"{live['ours_dense_ms']:.2f} | {live['ours_top16_ms']:.2f} | {green} | " + " | ".join(md) + " |")
    arm = result["models"].get("armadillo")
    if arm and a.paper_grid:
        L += ["", "### Beside the paper's Table 1 (armadillo)", ""]
        diag = arm["diagonal"]
        P = PAPER_ARMADILLO
        L += ["| | vertices | cage | grid | RMSE max | min | avg | max / diag | min / diag | avg / diag |",
              "|---|---|---|---|---|---|---|---|---|---|",
              f"| paper | {P['vertices']:,} | {P['cage_vertices']}/{P['cage_faces']} | 90³ | {P['max']} | {P['min']} | "
              f"{P['avg']} | {P['max'] / diag:.2e} | {P['min'] / diag:.2e} | {P['avg'] / diag:.2e} |"]
        for b in ("clamped", "mvc"):
            r = _row(arm, "Stokes", b, a.paper_grid)
            if r:
                t = r["table1"]
                L.append(f"| ours, {b} data | {arm['vertices']:,} | {arm['cage_vertices']}/{arm['cage_faces']} | "
                         f"{a.paper_grid}³ | {t['max'] * diag:.4f} | {t['min'] * diag:.4f} | {t['rms'] * diag:.4f} | "
                         f"{t['max']:.2e} | {t['min']:.2e} | {t['rms']:.2e} |")
        L += ["", f"The paper calls its numbers normalised by the diagonal but gives no unit. Read as model units "
              f"(this armadillo's diagonal is {diag:.2f}), they match our clamped-data run on the same grid: the "
              "first three number columns are model units, the last three fractions of the diagonal. With mean "
              "value boundary data the identity is reproduced to round-off."]
    L += ["", "### Targets", "", "| target | measured | met |", "|---|---|---|"]
    for t in result["targets"]:
        L.append(f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else '**no**'} |")
    return "\n".join(L) + "\n"


def update_docs(md, section="compare"):
    """Rewrites the block between <!-- SECTION:begin --> and <!-- SECTION:end --> in docs/comparison.md."""
    from harness.doc_section import update_section
    begin, end = (DOCS_BEGIN, DOCS_END) if section == "compare" else (f"<!-- {section}:begin -->", f"<!-- {section}:end -->")
    update_section(begin, end, md, DOCS / "comparison.md")
