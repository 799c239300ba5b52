"""docs/field.png: a cage's deformation field, headless. A sphere and 200 hair strands bound to one box cage
(Field storage, resolution 24); the picture shows the cage, the field's cells (every cell whose 8 nodes
the field holds, read back from the cage's helper object), the mesh's vertices and the strands.

    .venv/bin/python scripts/field_picture.py [--out docs/field.png]
"""
import argparse
from pathlib import Path

import numpy as np

from harness.blender import bpy
from harness.paths import ROOT
from harness.sandbox import install_extension
from harness.scene_data import mesh_object
from harness.shapes import box_cage


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "field.png")
    a = ap.parse_args()
    name = install_extension()
    import importlib
    field = importlib.import_module(f"{name}.storages.field")
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.8)
    sphere = bpy.context.active_object
    cv, cf = box_cage((-1.2, -1.2, -1.2), (1.2, 1.2, 2.0), segs=(2, 2, 3))
    cage = mesh_object("Cage", cv, cf)
    rng = np.random.default_rng(3)
    roots = rng.normal(size=(200, 3))
    roots = 0.8 * roots / np.linalg.norm(roots, axis=1, keepdims=True)
    roots = roots[roots[:, 2] > 0.1][:200]
    t = np.linspace(0.0, 1.0, 6)[None, :, None]
    strands = roots[:, None, :] * (1.0 + 0.5 * t) + t * [0.0, 0.0, 0.35]
    curves = bpy.data.hair_curves.new("Hair")
    curves.add_curves([6] * len(roots))
    curves.attributes["position"].data.foreach_set("vector", strands.astype(np.float32).ravel())
    hair = bpy.data.objects.new("Hair", curves)
    bpy.context.scene.collection.objects.link(hair)
    bpy.ops.object.select_all(action="DESELECT")
    for o in (sphere, hair, cage):
        o.select_set(True)
    bpy.context.view_layer.objects.active = cage
    assert bpy.ops.object.stokes_cage_bind(resolution=24) == {"FINISHED"}
    holder = field.field_of(cage)
    f = holder["stokes_cage_field"]
    cells = field.layout_of(holder).covered_cells()
    centres = np.asarray(f["origin"]) + f["h"] * (cells + 0.5)
    draw(a.out, cv, cf, centres, f["h"], np.array([v.co for v in sphere.data.vertices]), strands, len(f["rest_cage"]) // 3)
    print(f"wrote {a.out}: {len(cells):,} cells, {int(f['nodes']):,} nodes")
    return 0


def draw(out, cv, cf, centres, h, mesh_points, strands, cage_vertices):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(7, 6), dpi=110)
    ax = fig.add_subplot(projection="3d")
    front = centres[:, 1] < 0.0   # the front half of the field, so the mesh and hair show through
    ax.scatter(*centres[front].T, s=16, marker="s", color="#2f7fc8", alpha=0.35, linewidths=0,
               label=f"field cells (front half; cell {h:.2f})")
    ax.scatter(*mesh_points.T, s=2, color="#444444", label="mesh vertices")
    for i, s in enumerate(strands):
        ax.plot(*s.T, color="#c0702a", linewidth=0.8, label="hair (200 strands)" if i == 0 else None)
    for face in cf:
        loop = cv[list(face) + [face[0]]]
        ax.plot(*loop.T, color="#202020", linewidth=1.0)
    ax.plot([], [], color="#202020", label=f"cage ({cage_vertices} vertices)")
    ax.set_box_aspect(np.ptp(cv, 0))
    ax.view_init(elev=12, azim=-60)
    ax.set_axis_off()
    ax.legend(loc="upper left", fontsize=8, frameon=False)
    ax.set_title("One field per cage: the cells around everything bound to it", fontsize=10)
    fig.tight_layout()
    fig.savefig(out)
