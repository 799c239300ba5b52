"""Performance-capture demo, headless: a captured-looking sequence is encoded by a generated cage, edited
with a volume-preserving squash and stretch (plus a little exaggeration), and rendered before and after.

    .venv/bin/python scripts/capture_demo.py                  # the embedded default: a swaying Suzanne
    .venv/bin/python scripts/capture_demo.py --data ../shared/data/armadillo

The default capture is made here: subdivided Suzanne bent, swayed and nodded by a smooth procedural
motion (not a cage motion, so the cage can only approximate it and the residual carries the rest), with a
little per-vertex jitter, played by a Mesh Cache modifier from a PC2 file like a real capture. With --data,
the model is driven through its shipped cage poses instead. Every step uses the extension's operators:
Generate Cage, Bind, Fit Cage to Sequence, Squash and Stretch (keyed), Exaggerate Motion.

Writes out/capture/sheet.png (top row: the capture; bottom row: edited), cage.png (the generated cage
around the rest pose), the frames, capture.blend, the edited capture for game engines as rig.glb (baked
to an armature within a budget of 64 bones, 4 influences) and shapekeys.glb (a shape-key bake of the same frames), and report.json
(fit error, times, the volume of the mesh per frame, captured and edited, and both exports' error and size).
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from harness.blender import bpy
from harness.paths import OUT
from harness.render import contact_sheet, stage, suzanne
from harness.sandbox import scene_with_extension
from harness.scene_data import evaluated_positions, mesh_object


def procedural_capture(v, frames, seed=0):
    """A smooth non-cage motion of the points v (N, 3), z up: sway, bend, nod and breathe, plus jitter."""
    lo, hi = v.min(0), v.max(0)
    h = (v[:, 2] - lo[2]) / (hi[2] - lo[2])                      # 0 at the bottom, 1 at the top
    out = []
    rng = np.random.default_rng(seed)
    for f in range(frames):
        t = 2 * np.pi * f / frames
        p = v.copy()
        bend = 0.35 * np.sin(t) * h ** 2                          # sway sideways, more at the top
        p[:, 0] += bend * (hi[2] - lo[2]) * 0.6
        nod = 0.25 * np.sin(2 * t) * np.clip(h - 0.5, 0, None)    # the upper half nods forward
        p[:, 1] -= nod * (hi[2] - lo[2])
        p *= 1 + 0.03 * np.sin(3 * t)                             # breathing
        out.append(p + 2e-4 * (hi - lo).max() * rng.standard_normal(p.shape))
    return np.array(out)


def cage_pose_capture(data, mv, frames, seed=0):
    import stokes_cage as sc
    cv, cf = sc.load_obj(data / "cage.obj")
    keys = np.array([cv] + [sc.load_obj(p)[0] for p in sorted(data.glob("cage_deformed_*.obj"))] + [cv])
    w = sc.bind(cv, cf, mv, method="mvc").weights
    t = np.linspace(0, len(keys) - 1, frames)
    i = np.minimum(t.astype(int), len(keys) - 2)
    a = (t - i)[:, None, None]
    poses = (1 - a) * keys[i] + a * keys[i + 1]
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    return np.einsum("nc,fcd->fnd", w, poses) + 2e-4 * diag * np.random.default_rng(seed).standard_normal((frames, len(mv), 3))


BONE_BUDGET = 64   # bones per skinned mesh, the root included: what game pipelines allow a character


def export_for_engines(scene, mesh, frames: int, out: Path) -> dict:
    """The edited capture for a game engine: baked to a rig (at most BONE_BUDGET rigid bones, 4 influences
    per vertex) and written as rig.glb,
    beside a shape-key bake of the same frames written as shapekeys.glb. Errors are against the live edited
    result over the diagonal; the rig carries the cage's motion only (the capture's per-frame detail, the
    residual shape keys, stays behind), the shape-key bake everything."""
    from bl_ext.user_default.stokes_cage import shapekeys
    live = []
    for f in range(1, frames + 1):
        scene.frame_set(f)
        live.append(evaluated_positions(mesh))
    live = np.array(live)
    diag = float(np.linalg.norm(live[0].max(0) - live[0].min(0)))

    def errors(got):
        e = np.linalg.norm(np.asarray(got) - live, axis=2) / diag
        return {"rms": float(np.sqrt((e ** 2).mean())), "max": float(e.max())}

    def play(ob):
        out_frames = []
        for f in range(1, frames + 1):
            scene.frame_set(f)
            out_frames.append(evaluated_positions(ob))
        return out_frames

    def export(objects, path, **kw):
        bpy.ops.object.select_all(action="DESELECT")
        for ob in objects:
            ob.select_set(True)
        assert bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLB", use_selection=True,
                                         export_animations=True, **kw) == {"FINISHED"}
        return path.stat().st_size

    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    t = time.perf_counter()
    assert bpy.ops.object.stokes_cage_bake(target="ARMATURE", frame_start=1, frame_end=frames, max_influences=4,
                                           max_bones=BONE_BUDGET) == {"FINISHED"}
    bake_s = time.perf_counter() - t
    baked = dict(mesh["stokes_cage"]["rig"])
    rig = bpy.data.objects[baked["rig"]]
    keys = list(mesh.data.shape_keys.key_blocks) if mesh.data.shape_keys else []
    for kb in keys:       # what rig.glb carries: the rest mesh skinned by the rig, no per-frame detail
        kb.mute = True
    rig_only = errors(play(mesh))
    for kb in keys:
        kb.mute = False
    rig_bytes = export([mesh, rig], out / "rig.glb", export_morph=False)
    copy = bpy.data.objects.new("Capture (shape keys)", mesh.data.copy())
    scene.collection.objects.link(copy)
    if copy.data.shape_keys is not None:
        copy.shape_key_clear()
    for group in list(copy.vertex_groups):
        copy.vertex_groups.remove(group)
    shapekeys.write_frame_keys(copy, "Frame", live, 1)
    keys_only = errors(play(copy))
    keys_bytes = export([copy], out / "shapekeys.glb")
    bpy.data.objects.remove(copy)
    return {"bake_s": bake_s, "influences": 4, "bones": len(rig.data.bones), "bone_budget": BONE_BUDGET,
            "rig_fit": {"rms": baked["rms"], "max": baked["max"]},   # the rig against the cage deformation
            "rig_glb": {"bytes": rig_bytes, **rig_only}, "shapekeys_glb": {"bytes": keys_bytes, **keys_only}}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, help="a model folder (mesh.obj, cage.obj, cage_deformed_*.obj)")
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--shown", type=int, default=6, help="frames in the contact sheet")
    ap.add_argument("--stretch", type=float, default=1.45)
    ap.add_argument("--resolution", type=int, default=40)
    ap.add_argument("--size", type=int, nargs=2, default=[240, 240])
    ap.add_argument("--out", type=Path, default=OUT / "capture")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    scene = scene_with_extension()
    import stokes_cage as sc
    from bl_ext.user_default.stokes_cage.utils.pc2 import write_pc2
    if a.data:
        mv, mf = sc.load_obj(a.data / "mesh.obj")
        frames = cage_pose_capture(a.data, mv, a.frames)
        mesh = mesh_object("Capture", mv, mf)
        s = 2.0 / np.linalg.norm(mv.max(0) - mv.min(0))
        mesh.scale = (s, s, s)
        mesh.rotation_euler = (1.5708, 0.0, 3.14159)
        axis = "Y"   # the model's own up axis (y-up data)
    else:
        mesh = suzanne()
        mesh.name = "Capture"
        mv = np.array([v.co[:] for v in mesh.data.vertices])
        mf = [list(p.vertices) for p in mesh.data.polygons]
        frames = procedural_capture(mv, a.frames)
        axis = "Z"
    pc2 = a.out / "capture.pc2"
    write_pc2(str(pc2), frames.astype(np.float32), 1)
    cache = mesh.modifiers.new("Capture", "MESH_CACHE")
    cache.cache_format = "PC2"
    cache.filepath = str(pc2)
    cache.frame_start = 1          # PC2 frame 0 plays at scene frame 1
    scene.frame_start, scene.frame_end = 1, a.frames
    bpy.context.view_layer.update()

    timing = {}
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    t = time.perf_counter()
    assert bpy.ops.object.stokes_cage_generate(target_vertices=100) == {"FINISHED"}
    timing["generate_s"] = time.perf_counter() - t
    cage = bpy.context.active_object
    t = time.perf_counter()
    assert bpy.ops.object.stokes_cage_bind(resolution=a.resolution) == {"FINISHED"}
    timing["bind_s"] = time.perf_counter() - t
    bpy.context.view_layer.objects.active = mesh
    t = time.perf_counter()
    assert bpy.ops.object.stokes_cage_fit_sequence(source="MODIFIERS", frame_start=1, frame_end=a.frames) == {"FINISHED"}
    timing["fit_s"] = time.perf_counter() - t
    fit_meta = dict(mesh["stokes_cage_capture"])

    shown = np.linspace(1, a.frames, a.shown).round().astype(int)
    stage(scene, mesh, tuple(a.size))
    # The generated cage around the rest pose, drawn as a wireframe on a copy: a Wireframe modifier on
    # the cage itself would change its vertices, which the deformer samples by index.
    scene.frame_set(1)
    shown_cage = bpy.data.objects.new("Cage (wireframe)", cage.data.copy())
    scene.collection.objects.link(shown_cage)
    shown_cage.matrix_world = cage.matrix_world
    if shown_cage.data.shape_keys is not None:
        shown_cage.shape_key_clear()
    wire = shown_cage.modifiers.new("wire", "WIREFRAME")
    wire.thickness = 0.006 / max(cage.scale)
    mat = bpy.data.materials.new("cage wire")
    mat.diffuse_color = (0.9, 0.35, 0.05, 1.0)
    mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.9, 0.35, 0.05, 1.0)
    shown_cage.data.materials.clear()
    shown_cage.data.materials.append(mat)
    scene.render.filepath = str(a.out / "cage.png")
    bpy.ops.render.render(write_still=True)
    bpy.data.objects.remove(shown_cage)
    cage.hide_render = True

    def volumes():
        out = []
        for f in range(1, a.frames + 1):
            scene.frame_set(f)
            out.append(float(sc.mesh_volume(evaluated_positions(mesh), mf)))
        return np.array(out)

    def render_row(tag):
        paths = []
        for f in shown:
            scene.frame_set(int(f))
            path = a.out / f"{tag}_{f:03d}.png"
            scene.render.filepath = str(path)
            bpy.ops.render.render(write_still=True)
            paths.append(path)
        return paths

    before, vol_before = render_row("captured"), volumes()
    # The edit: stretch along the up axis, keyed (1 -> s -> 1/s -> 1), and the motion exaggerated 1.3x.
    bpy.context.view_layer.objects.active = cage
    for f, s in ((1, 1.0), (a.frames // 3, a.stretch), (2 * a.frames // 3, 1 / a.stretch), (a.frames, 1.0)):
        scene.frame_set(f)
        assert bpy.ops.object.stokes_cage_squash_stretch(stretch=s, axis=axis, keyframe=True) == {"FINISHED"}
    vol_stretched = volumes()
    assert bpy.ops.object.stokes_cage_exaggerate(factor=1.3) == {"FINISHED"}
    after, vol_after = render_row("edited"), volumes()
    contact_sheet(before + after, a.out / "sheet.png", cols=len(shown))
    bpy.ops.wm.save_as_mainfile(filepath=str(a.out / "capture.blend"))
    engine = export_for_engines(scene, mesh, a.frames, a.out)
    # Volume is only meaningful for a closed mesh: every edge on exactly two faces.
    edges = np.sort(np.concatenate([np.c_[f, np.roll(f, -1)] for f in map(np.array, mf)]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    report = {"mesh_vertices": len(mv), "cage_vertices": len(cage.data.vertices), "frames": a.frames,
              "fit": fit_meta, **timing, "total_s": time.perf_counter() - t0, "mesh_closed": bool(np.all(counts == 2)),
              "volume_captured": vol_before.tolist(), "volume_squash_stretch": vol_stretched.tolist(),
              "volume_edited": vol_after.tolist(),
              "volume_change_squash_stretch_max": float(np.abs(vol_stretched / vol_before - 1).max()),
              "volume_change_with_exaggeration_max": float(np.abs(vol_after / vol_before - 1).max()),
              "shown_frames": shown.tolist(), "engine_export": engine}
    (a.out / "report.json").write_text(json.dumps(report, indent=1))
    print(f"capture: {len(mv):,} vertices, cage {report['cage_vertices']}, {a.frames} frames; fit RMS up to "
          f"{fit_meta['rms_max']:.1e} of the diagonal; squash and stretch keeps the volume within "
          f"{100 * report['volume_change_squash_stretch_max']:.2f}% (exaggerated: "
          f"{100 * report['volume_change_with_exaggeration_max']:.2f}%; mesh closed: {report['mesh_closed']}); wrote {a.out / 'sheet.png'} in {report['total_s']:.1f} s")
    r, k = engine["rig_glb"], engine["shapekeys_glb"]
    print(f"for engines: rig.glb ({engine['bones']} bones within a budget of {engine['bone_budget']}, 4 per vertex) {r['bytes'] / 1e6:.2f} MB, RMS {r['rms']:.1e} / "
          f"max {r['max']:.1e} of the diagonal (the rig against the cage deformation alone: RMS {engine['rig_fit']['rms']:.1e}); "
          f"shapekeys.glb {k['bytes'] / 1e6:.2f} MB, max {k['max']:.1e}")
