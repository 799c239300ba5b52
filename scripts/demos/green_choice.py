"""The choice between the default (projected harmonic) and Green coordinates, as figures and a picture:
docs/green_choice.png (one armadillo pose under both, coloured by where each shears) and a table printed
as Markdown.

    .venv/bin/python scripts/green_choice.py [--data ../shared/data] [--out docs/green_choice.png] [--size 300]

Per shipped model: bending and shear over its poses (offset form, as Blender draws it), and under the
squash and stretch the capture tools apply (stretch 1.5 along the model's up axis, 1/sqrt(1.5) across:
volume-preserving, an affine map) how far each deformer lands from that exact map and how much the
enclosed volume changes (closed meshes only); and each bind's time (the default at resolution 64), in
this process. Green coordinates keep detail best in the poses; only the exact default follows a squash
and stretch exactly.
"""
import argparse
from pathlib import Path

import numpy as np

from bench.mesh_measures import conformal_distortion, diagonal, interior_edges, pose_metrics, triangles
from harness.models import load_model
from harness.paths import DATA, DOCS
from harness.timing import Cost

STRETCH = 1.5


def _volume(v, tris):
    """The enclosed volume of a closed triangle mesh; NaN for an open one (its signed volume means nothing)."""
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    if (np.unique(edges, axis=0, return_counts=True)[1] != 2).any():
        return float("nan")
    a, b, c = (v[tris[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def figures(sc, folder):
    mv, mf, cv, cf, poses = load_model(folder)
    diag, tris = diagonal(mv), triangles(mf)
    edges = interior_edges(tris)
    binds, seconds = {}, {}
    for name, kw in (("default", dict(resolution=64)), ("green", dict(method="green", outside="fixed"))):
        with Cost() as cost:
            binds[name] = sc.bind(cv, cf, mv, **kw)
        seconds[name] = cost.seconds
    squashed = sc.squash_stretch(cv[None], STRETCH, axis=1)[0]   # the models are y-up
    centre = cv.mean(0)
    exact = centre + (mv - centre) * np.array([1 / np.sqrt(STRETCH), STRETCH, 1 / np.sqrt(STRETCH)])
    rows = {}
    for name, b in binds.items():
        posed = [sc.deform(b, co, rest_points=mv, rest_cage=cv) for _, co in poses]
        m = [pose_metrics(mv, p, tris, edges, diag) for p in posed]
        s = sc.deform(b, squashed, rest_points=mv, rest_cage=cv)
        rows[name] = {"bending": float(np.mean([x["dihedral_rms_deg"] for x in m])),
                      "shear": float(np.mean([x["conformal_rms"] for x in m])),
                      "squash_error": float(np.abs(s - exact).max() / diag),
                      "squash_volume": _volume(s, tris) / _volume(mv, tris) - 1.0,
                      "posed": posed, "outside": int(b.outside.sum()), "bind_s": seconds[name]}
    return mv, mf, poses, rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--out", type=Path, default=DOCS / "green_choice.png")
    ap.add_argument("--size", type=int, default=300)
    a = ap.parse_args()
    import stokes_cage as sc
    print("| model | deformer | bending (deg) | shear | squash and stretch: off the exact map / diagonal | volume change | bind s |")
    print("|---|---|---|---|---|---|---|")
    keep = None
    for folder in sorted(p for p in a.data.iterdir() if (p / "cage.obj").exists()):
        mv, mf, poses, rows = figures(sc, folder)
        for name, r in rows.items():
            label = "projected harmonic (default)" if name == "default" else "Green coordinates"
            volume = "open mesh" if np.isnan(r["squash_volume"]) else f"{100 * r['squash_volume']:+.2f}%"
            print(f"| {folder.name} | {label} | {r['bending']:.2f} | {r['shear']:.3f} | {r['squash_error']:.1e} | "
                  f"{volume} | {r['bind_s']:.2f} |")
        if folder.name == "armadillo":
            keep = (mv, mf, poses, rows)
    if keep is None:
        return 0
    from bench.compare_pictures import Renderer, _grid, _matplotlib
    mv, mf, poses, rows = keep
    k = [n for n, _ in poses].index("cage_deformed_05") if "cage_deformed_05" in [n for n, _ in poses] else 0
    matplotlib, plt = _matplotlib()
    tris = triangles(mf)
    cmap, norm = matplotlib.colormaps["magma_r"], matplotlib.colors.Normalize(0.0, 1.0)
    r = Renderer("armadillo", mv, mf, a.size)
    images, titles = [], []
    for name, label in (("default", "projected harmonic (default)"), ("green", "Green coordinates")):
        p = rows[name]["posed"][k]
        per_tri = conformal_distortion(mv, p, tris)
        per_vertex = np.zeros(len(mv))
        np.add.at(per_vertex, tris.ravel(), np.repeat(per_tri, 3))
        per_vertex /= np.maximum(np.bincount(tris.ravel(), minlength=len(mv)), 1)
        images.append(r.render(p, cmap(norm(per_vertex))[:, :3]))
        titles.append(f"{label}\nbending {rows[name]['bending']:.2f} deg, shear {rows[name]['shear']:.3f}")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    _grid(plt, [images], titles, None, a.out,
          colorbar=(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), "conformal distortion"),
          suptitle=f"armadillo, {poses[k][0]}: where each deformer shears", panel=3.2)
    print(f"wrote {a.out}")
    return 0
