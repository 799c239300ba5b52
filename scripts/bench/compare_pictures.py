"""Pictures for the comparison (scripts/compare.py): Cycles renders of meshes composed with matplotlib.

make_all(result, keep, args) writes, into args.docs:
  compare_poses.png   one deformed pose per model, ours (Stokes) vs Mesh Deform vs Mean Value
  compare_weight.png  the weight of one handle on the armadillo, Stokes vs Harmonic vs Mean Value
  compare_error.png   per-vertex error, colour-coded like the paper's Figures 4 and 7
  compare_bind.png    bind time and peak memory against grid size, ours vs Mesh Deform
  compare_conformal.png  where each deformer shears: conformal distortion on the posed armadillo
"""
from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

import numpy as np

from bench.mesh_measures import R_AFFINE, conformal_distortion, diagonal, triangles

ROTATION_Z = {"armadillo": np.pi}   # turns the model to face the camera (the models are y-up)


def _matplotlib():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return matplotlib, plt


class Renderer:
    """One scene per model: camera and light framed on the rest mesh; meshes swapped in per render."""

    def __init__(self, name, rest, faces, size):
        from harness.blender import bpy
        from harness.render import stage
        bpy.ops.wm.read_homefile(use_empty=True)
        self.bpy, self.faces, self.size = bpy, [tuple(f) for f in faces], size
        s = 2.0 / np.linalg.norm(rest.max(0) - rest.min(0))
        self.transform = dict(scale=(s, s, s), rotation_euler=(np.pi / 2, 0.0, ROTATION_Z.get(name, 0.0)))
        self.ob = self._object(rest)
        bpy.context.view_layer.update()
        scene = bpy.context.scene
        stage(scene, self.ob, (size, size))
        scene.view_settings.view_transform = "Standard"   # colour maps as drawn, not tone-mapped
        scene.render.film_transparent = False
        self.tmp = Path(tempfile.mkdtemp(prefix="stokes_pictures_"))
        atexit.register(shutil.rmtree, self.tmp, ignore_errors=True)   # the rendered tiles: gone with the run
        self.count = 0

    def _object(self, verts):
        from harness.scene_data import mesh_object
        ob = mesh_object("model", verts, self.faces)
        ob.data.shade_smooth()
        ob.scale, ob.rotation_euler = self.transform["scale"], self.transform["rotation_euler"]
        return ob

    def render(self, verts, colors=None):
        """PNG of the mesh with these vertex positions; colors (N, 3) in sRGB, else plain clay."""
        bpy = self.bpy
        old = self.ob
        self.ob = self._object(verts)
        bpy.data.objects.remove(old)
        mat = bpy.data.materials.new("m")
        mat.use_nodes = True
        bsdf = mat.node_tree.nodes["Principled BSDF"]
        bsdf.inputs["Roughness"].default_value = 0.7
        if colors is None:
            bsdf.inputs["Base Color"].default_value = (0.62, 0.5, 0.42, 1.0)
        else:
            lin = np.clip(colors, 0, 1) ** 2.2   # attributes hold linear colour
            attr = self.ob.data.color_attributes.new("viz", "FLOAT_COLOR", "POINT")
            attr.data.foreach_set("color", np.c_[lin, np.ones(len(lin))].astype(np.float32).ravel())
            node = mat.node_tree.nodes.new("ShaderNodeAttribute")
            node.attribute_name = "viz"
            mat.node_tree.links.new(node.outputs["Color"], bsdf.inputs["Base Color"])
        self.ob.data.materials.append(mat)
        self.count += 1
        path = self.tmp / f"r{self.count:03d}.png"
        bpy.context.scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        return path


def _pick_pose(name, poses):
    names = [n for n, _ in poses]
    if not names:
        return None
    return names.index("cage_deformed_05") if "cage_deformed_05" in names else 0


def _grid(plt, images, titles, row_labels, path, colorbar=None, suptitle=None, panel=2.6):
    import matplotlib.image as mpimg
    rows, cols = len(images), len(images[0])
    fig, axes = plt.subplots(rows, cols, figsize=(panel * cols + (0.6 if colorbar else 0), panel * rows + 0.5),
                             squeeze=False)
    for i in range(rows):
        for j in range(cols):
            ax = axes[i][j]
            ax.imshow(mpimg.imread(images[i][j]))
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(titles[j], fontsize=9)
            if j == 0 and row_labels:
                ax.set_ylabel(row_labels[i], fontsize=9)
    if colorbar:
        mappable, label = colorbar
        fig.colorbar(mappable, ax=axes, fraction=0.03, pad=0.02, label=label)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def make_all(result, keep, a):
    matplotlib, plt = _matplotlib()
    a.docs.mkdir(parents=True, exist_ok=True)
    made = []
    size = a.picture_size
    models = [m for m in a.picture_models if m in keep and "mesh_deform" in keep[m]] or \
        [m for m in keep if "mesh_deform" in keep[m]][:1]
    res = a.picture_resolution
    # 1. The same pose, three deformers.
    rows, labels = [], []
    for m in models:
        mv, mf, cv, poses = keep[m]["model"]
        k = _pick_pose(m, poses)
        if k is None:
            continue
        r = Renderer(m, mv, mf, size)
        rows.append([r.render(keep[m][("stokes", "mvc")][1][k]), r.render(keep[m]["mesh_deform"][1][k]),
                     r.render(keep[m][("mvc", None)][1][k])])
        labels.append(f"{m}, {poses[k][0]}")
    if rows:
        made.append(_grid(plt, rows, [f"Stokes (ours, {res}³)", f"Mesh Deform (p{a.picture_md})", "Mean Value"],
                          labels, a.docs / "compare_poses.png"))
    if not models:
        return made
    m = models[0]
    mv, mf, cv, poses = keep[m]["model"]
    diag = diagonal(mv)
    # 2. The weight of the handle that moves most in the pictured pose.
    k = _pick_pose(m, poses)
    handle = int(np.argmax(np.linalg.norm(poses[k][1] - cv, axis=1))) if k is not None else 0
    ws = [keep[m][key][0][:, handle] for key in (("stokes", "mvc"), ("harmonic", "mvc"), ("mvc", None))]
    top = max(np.abs(w).max() for w in ws)
    # Symmetric log scale: the small far-field weights, and their sign, are what tell the methods apart.
    norm = matplotlib.colors.SymLogNorm(linthresh=1e-3, vmin=-top, vmax=top, base=10)
    cmap = matplotlib.colormaps["RdBu_r"]
    # Larger panels than the others: harmonic weights are local, so all their colour sits on one hand,
    # which small panels shrink to a few pixels (the panel then looked blank).
    big = Renderer(m, mv, mf, int(size * 1.5))
    imgs = [big.render(mv, cmap(norm(w))[:, :3]) for w in ws]
    names = [f"Stokes ({res}³)", f"Harmonic ({res}³)", "Mean Value"]
    made.append(_grid(plt, [imgs], [f"{n}\nmax {w.max():.2f}, min {w.min():.1e}" for n, w in zip(names, ws)], None,
                      a.docs / "compare_weight.png", panel=3.6,
                      colorbar=(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), f"weight of cage vertex {handle}"),
                      suptitle=f"{m}: weight of the handle that moves most in {poses[k][0] if k is not None else 'the pose'} "
                               "(log scale both ways; blue: negative)"))
    # 3. Error, colour-coded (log scale): the paper's identity measure and the affine test.
    r = Renderer(m, mv, mf, size)
    ident_clamped = np.linalg.norm(keep[m][("stokes", "clamped")][0] @ cv - mv, axis=1) / diag
    ident_mvc = np.linalg.norm(keep[m][("stokes", "mvc")][0] @ cv - mv, axis=1) / diag
    aff_md = np.linalg.norm(keep[m]["mesh_deform"][0] - mv @ R_AFFINE.T, axis=1) / diag
    w = keep[m][("stokes", "mvc")][0]
    aff_ours = np.linalg.norm(mv + w @ (cv @ R_AFFINE.T - cv) - mv @ R_AFFINE.T, axis=1) / diag
    enorm = matplotlib.colors.LogNorm(vmin=1e-6, vmax=max(3e-2, ident_clamped.max()))
    ecmap = matplotlib.colormaps["inferno"]
    errs = [ident_clamped, ident_mvc, aff_md, aff_ours]
    imgs = [r.render(mv, ecmap(enorm(np.maximum(e, 1e-6)))[:, :3]) for e in errs]
    made.append(_grid(plt, [imgs], [f"identity, Stokes clamped\nmax {errs[0].max():.1e}",
                                    f"identity, Stokes mean value\nmax {errs[1].max():.1e}",
                                    f"affine test, Mesh Deform p{a.picture_md}\nmax {errs[2].max():.1e}",
                                    f"affine test, Stokes (ours)\nmax {errs[3].max():.1e}"], None,
                      a.docs / "compare_error.png",
                      colorbar=(matplotlib.cm.ScalarMappable(norm=enorm, cmap=ecmap), "error / diagonal"),
                      suptitle=f"{m}: per-vertex error (like the paper's Figures 4 and 7)"))
    # 4. Where each deformer shears: per-vertex mean of its triangles' conformal distortion in the pose.
    if k is not None:
        tris = triangles(mf)
        keys = [(("projected_harmonic", "mvc"), f"Projected Harmonic ({res}³)"), (("stokes", "mvc"), f"Stokes ({res}³)"),
                (("stokes", "free"), f"Stokes, free ({res}³)"), (("libigl", None), "libigl biharmonic"),
                ("mesh_deform", f"Mesh Deform (p{a.picture_md})")]
        keys = [(key, label) for key, label in keys if key in keep[m]]
        cnorm = matplotlib.colors.Normalize(vmin=0.0, vmax=1.0)
        ccmap = matplotlib.colormaps["magma"]
        imgs, titles = [], []
        for key, label in keys:
            posed = keep[m][key][1][k]
            c = conformal_distortion(mv, posed, tris)
            per_vertex = np.zeros(len(mv))
            count = np.zeros(len(mv))
            for j in range(3):
                np.add.at(per_vertex, tris[:, j], c)
                np.add.at(count, tris[:, j], 1.0)
            imgs.append(r.render(posed, ccmap(cnorm(per_vertex / np.maximum(count, 1)))[:, :3]))
            titles.append(f"{label}\nRMS {np.sqrt((c ** 2).mean()):.3f}")
        made.append(_grid(plt, [imgs], titles, None, a.docs / "compare_conformal.png",
                          colorbar=(matplotlib.cm.ScalarMappable(norm=cnorm, cmap=ccmap), "σ1/σ2 − 1"),
                          suptitle=f"{m}, {poses[k][0]}: conformal distortion (0: the triangle only rotated and scaled)"))
    # 5. Bind time and memory against the grid.
    e = result["models"][m]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(8, 3.2))
    for label, pick, style in (("Stokes (ours)", lambda r: r["deformer"] == "Stokes" and r.get("boundary") == "mvc", "o-"),
                               ("Harmonic (ours)", lambda r: r["deformer"] == "Harmonic", "s-"),
                               ("Mesh Deform", lambda r: r["deformer"] == "Mesh Deform", "^-")):
        rows_ = sorted((r["grid"], r["bind_s"], r["peak_rss_mb"]) for r in e["rows"] if "error" not in r and pick(r))
        if rows_:
            g, t, mem = zip(*rows_)
            ax1.plot(g, t, style, label=label)
            ax2.plot(g, mem, style, label=label)
    for ax, yl in ((ax1, "bind time (s)"), (ax2, "peak memory (MB)")):
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("grid cells per axis")
        ax.set_ylabel(yl)
        ax.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=8)
    fig.suptitle(f"{m} ({e['vertices']:,} vertices, cage {e['cage_vertices']}): bind cost, "
                 f"{result['cpus']} CPUs", fontsize=10)
    fig.tight_layout()
    fig.savefig(a.docs / "compare_bind.png", dpi=80)
    plt.close(fig)
    made.append(a.docs / "compare_bind.png")
    return made
