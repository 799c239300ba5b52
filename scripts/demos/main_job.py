"""Main job: build and install the extension into a sandboxed Blender user folder, bind a mesh to a cage
with it, animate the cage and render the posed frames headless with Cycles (CPU), plus a contact sheet.
The camera looks at the model's broad side from a three-quarter view above and is framed on every posed
vertex; the cage is drawn over the render as a thin wireframe (--no-cage leaves it out).

    .venv/bin/python scripts/render_demo.py                         # Suzanne (subdivided) in a box cage
    .venv/bin/python scripts/render_demo.py --data ../shared/data/armadillo   # its cage_deformed_NN poses
    .venv/bin/python scripts/render_demo.py --data folder --up-axis Z          # a Z-up model

Writes out/frame_NNN.png, out/contact_sheet.png (each tile named, a title line), out/demo.blend (renders
on any machine, no add-on needed) and out/render_report.json (with how much of each frame the model fills).
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from harness.blender import bpy
from harness.models import load_model
from harness.paths import OUT
from harness.render import (cage_wire, contact_sheet, frame_fill, frame_points, light_from, posed_points, stage,
                            suzanne, three_quarter_view)
from harness.sandbox import scene_with_extension
from harness.scene_data import mesh_object, select_for_bind
from harness.shapes import box_cage, procedural_poses

AXES = ("X", "Y", "Z", "-X", "-Y", "-Z")


def forward_for(up: str, forward=None) -> str:
    """The forward axis to read a model with: the one given, or for an up axis alone the usual partner (-Z
    for Y up, as OBJ; -Y for Z up, as Blender; -Z for X up). Refuses, with a sentence, an up and a forward
    axis along the same line."""
    if forward is None:
        forward = "-Y" if up.lstrip("-") == "Z" else "-Z"
    if forward.lstrip("-") == up.lstrip("-"):
        raise SystemExit(f"--up-axis {up} and --forward-axis={forward} lie along the same axis: pass a forward axis "
                         f"across it (for {up} up, one of {', '.join(a for a in AXES if a.lstrip('-') != up.lstrip('-'))})")
    return forward


def data_to_scene(up: str = "Y", forward: str = "-Z"):
    """4x4 rotation from a model's own axes to the scene's (Z up, the model's front towards the camera at
    -Y), as Blender's OBJ importer reads its Up and Forward axes (OBJ's default: Y up, -Z forward)."""
    from bpy_extras.io_utils import axis_conversion
    return axis_conversion(from_forward=forward, from_up=up, to_forward="-Y", to_up="Z").to_4x4()


def key_cage_poses(cage, poses):
    """One shape key per pose, keyed so frame k shows pose k."""
    cage.shape_key_add(name="Basis")
    for k, (name, co) in enumerate(poses):
        kb = cage.shape_key_add(name=name)
        kb.data.foreach_set("co", np.ascontiguousarray(co, dtype=np.float32).ravel())
        for f in range(1, len(poses) + 1):
            kb.value = 1.0 if f == k + 1 else 0.0
            kb.keyframe_insert("value", frame=f)


def offered_methods():
    """The bind operator's methods, without installing it: its menu is the core's METHODS table upper-cased
    (addon/stokes_cage/operators/bind.py), and this is the same wheel. The run checks again against the
    installed operator itself."""
    import stokes_cage
    return [m["name"].upper() for m in stokes_cage.METHODS]


def method_label(method):
    """How the add-on's menu shows a method (the core's label: "Projected Harmonic" for PROJECTED_HARMONIC)."""
    import stokes_cage
    return next((m["label"] for m in stokes_cage.METHODS if m["name"].upper() == method), method)


def refuse_method(method, methods):
    if method is not None and method not in methods:
        raise SystemExit(f"--method {method} is not one the bind operator offers: use one of {', '.join(methods)}")


def main():
    methods = offered_methods()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, help="folder with mesh.obj, cage.obj and cage_deformed_*.obj")
    ap.add_argument("--resolution", type=int, help="grid cells along the cage's longest axis (the add-on's default)")
    ap.add_argument("--method", type=str.upper,
                    help=f"coordinates, as the bind operator names them: {', '.join(methods)} (its default: {methods[0]})")
    ap.add_argument("--size", type=int, nargs=2, default=[320, 240])
    ap.add_argument("--up-axis", default="Y", choices=AXES, help="the model's up axis (OBJ's default: Y)")
    ap.add_argument("--forward-axis", choices=AXES,
                    help="the way the model faces (OBJ's default: -Z; with --up-axis Z alone: -Y)")
    ap.add_argument("--cage", action=argparse.BooleanOptionalAction, default=True,
                    help="draw the cage over the render as a thin wireframe, posed as each frame poses it (default: on)")
    ap.add_argument("--samples", type=int, default=16, help="Cycles samples per pixel")
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args()
    a.forward_axis = forward_for(a.up_axis, a.forward_axis)
    refuse_method(a.method, methods)         # before the slow install: a typo costs nothing
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    scene = scene_with_extension()
    # The operator's own options, so the demo offers every method the add-on has and binds with its defaults.
    bind_options = {k: v for k, v in (("method", a.method), ("resolution", a.resolution)) if v is not None}
    refuse_method(a.method, bpy.ops.object.stokes_cage_bind.get_rna_type().properties["method"].enum_items.keys())
    if a.data:
        mv, mf, cv, cf, shipped = load_model(a.data)
        mesh = mesh_object(a.data.resolve().name.capitalize() or "Model", mv, mf)
        mesh.data.shade_smooth()                    # as an artist shows a scanned or sculpted model
        cage = mesh_object("Cage", cv, cf)
        from mathutils import Matrix
        s = 2.0 / np.linalg.norm(mv.max(0) - mv.min(0))
        place = Matrix.Scale(s, 4) @ data_to_scene(a.up_axis, a.forward_axis)   # a Blender-sized scene, Z up
        for ob in (mesh, cage):
            ob.matrix_world = place
        poses = [("rest", cv)] + shipped
    else:
        mesh = suzanne()
        co = np.array([v.co[:] for v in mesh.data.vertices])
        lo, hi = co.min(0), co.max(0)
        pad = 0.08 * (hi - lo).max()
        cv, cf = box_cage(lo - pad, hi + pad, segs=(3, 3, 3))
        cage = mesh_object("Cage", cv, cf)
        # procedural_poses bends and twists about z; Suzanne faces -y, so her height is z: good as is.
        poses = procedural_poses(cv)
    if not mesh.data.materials:                     # clay, so the model stands apart from the grey floor
        clay = bpy.data.materials.new("Clay")
        clay.diffuse_color = (0.78, 0.52, 0.38, 1.0)
        if clay.node_tree is None:                  # 4.2: a new material has nodes only once asked
            clay.use_nodes = True
        clay.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = clay.diffuse_color
        mesh.data.materials.append(clay)
    bpy.context.view_layer.update()
    cage.display_type = "WIRE"
    cage.hide_render = True
    select_for_bind(mesh, cage)
    tb = time.perf_counter()
    if bpy.ops.object.stokes_cage_bind(**bind_options) != {"FINISHED"}:
        raise SystemExit("bind failed")
    bind_s = time.perf_counter() - tb
    key_cage_poses(cage, poses)
    numbers = range(1, len(poses) + 1)
    scene.frame_start, scene.frame_end = 1, len(poses)
    # A floor wide enough to reach the horizon behind the model from the low three-quarter view.
    stage(scene, mesh, a.size, frames=numbers, floor_scale=60.0)
    scene.cycles.samples = a.samples
    posed = posed_points(mesh, numbers)
    view = three_quarter_view(posed[0])
    distance = frame_points(scene.camera, posed, a.size, view)
    light_from(bpy.data.objects["Sun"], view)
    binding = {k: v for k, v in mesh["stokes_cage"].to_dict().items() if k != "rest_cage"}
    if a.cage:
        # About one pixel wide at the model's distance, whatever the size of the picture.
        pixel = 2 * distance * scene.camera.data.sensor_width / 2 / scene.camera.data.lens / max(a.size)
        cage_wire(cage, 0.45 * pixel)
    frames = []
    for k, (name, _) in enumerate(poses):
        scene.frame_set(k + 1)
        path = a.out / f"frame_{k + 1:03d}.png"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        x0, x1, y0, y1 = frame_fill(scene, scene.camera, posed[k])
        frames.append({"frame": k + 1, "pose": name, "file": path.name, "box": [x0, x1, y0, y1],
                       "fill": max(x1 - x0, y1 - y0)})
        print(f"rendered {path} ({name}: the model fills {frames[-1]['fill']:.2f} of the frame)", flush=True)
    label = method_label(binding["method"])
    at = f" at resolution {binding['resolution']}" if "resolution" in binding else ""
    title = (f"{mesh.name}: {len(mesh.data.vertices):,} vertices in a {len(cage.data.vertices)}-vertex cage, "
             f"{label}{at}, bind {bind_s:.2f} s")
    sheet = contact_sheet([a.out / f["file"] for f in frames], a.out / "contact_sheet.png", title=title,
                          labels=[f"{f['pose']}\n{label}, frame {f['frame']}" for f in frames])
    bpy.ops.wm.save_as_mainfile(filepath=str(a.out / "demo.blend"))
    report = {"bind_seconds": bind_s, "total_seconds": time.perf_counter() - t0, "frames": frames,
              "contact_sheet": sheet, "mesh_object": mesh.name, "cage_object": cage.name, "cage_shown": a.cage,
              "mesh_vertices": len(mesh.data.vertices), "cage_vertices": len(cage.data.vertices),
              "binding": binding}
    (a.out / "render_report.json").write_text(json.dumps(report, indent=1))
    print(f"wrote {len(frames)} frames, {a.out / 'contact_sheet.png'} and {a.out / 'demo.blend'} "
          f"in {report['total_seconds']:.1f} s")
