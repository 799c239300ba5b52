"""The influence display on the armadillo, headless: docs/influence.png.

    .venv/bin/python scripts/influence_picture.py [--data ../shared/data/armadillo] [--out docs/influence.png]

Binds the armadillo to its shipped cage, then runs Show Influence for one cage vertex at the right hand,
for one at the left foot, and for the cage's selection of its top vertices, head and raised hands (what an artist sees while
selecting in Edit Mode), rendered with Workbench in Attribute colouring (red: the vertex pulls the mesh
along, white: no effect, blue: it pushes the other way), the cage drawn as a wireframe and the chosen
cage vertices as dots.
"""
import argparse
import tempfile
from pathlib import Path

import numpy as np

from harness.blender import bpy
from harness.models import load_model
from harness.paths import ARMADILLO, DOCS
from harness.render import contact_sheet, look_at, stage
from harness.sandbox import scene_with_extension
from harness.scene_data import mesh_object, select_for_bind


def wire_copy(cage, thickness):
    shown = bpy.data.objects.new("Cage (wireframe)", cage.data.copy())
    bpy.context.scene.collection.objects.link(shown)
    shown.matrix_world = cage.matrix_world
    wire = shown.modifiers.new("wire", "WIREFRAME")
    wire.thickness = thickness
    return shown


def dots(cage, vertices, radius):
    out = []
    m = cage.matrix_world
    for v in vertices:
        bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=m @ cage.data.vertices[int(v)].co)
        out.append(bpy.context.active_object)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ARMADILLO)
    ap.add_argument("--out", type=Path, default=DOCS / "influence.png")
    ap.add_argument("--size", type=int, nargs=2, default=[340, 380])
    a = ap.parse_args()
    scene = scene_with_extension()
    mv, mf, cv, cf, _ = load_model(a.data)
    mesh, cage = mesh_object("Armadillo", mv, mf), mesh_object("Cage", cv, cf)
    s = 2.0 / np.linalg.norm(mv.max(0) - mv.min(0))
    for ob in (mesh, cage):
        ob.scale = (s, s, s)
        ob.rotation_euler = (1.5708, 0.0, 3.14159)   # y-up data, facing the camera
    bpy.context.view_layer.update()
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=48) == {"FINISHED"}
    stage(scene, mesh, tuple(a.size))
    bpy.data.objects.remove(bpy.data.objects["Floor"])
    co = np.array([mesh.matrix_world @ v.co for v in mesh.data.vertices])
    centre, radius = (co.min(0) + co.max(0)) / 2, np.linalg.norm(co.max(0) - co.min(0)) / 2
    scene.camera.location = centre + np.array([0.0, -2.6, 0.5]) * radius      # closer than the demo's framing
    scene.camera.rotation_euler = look_at(centre - np.array(scene.camera.location))
    scene.display.shading.background_type = "VIEWPORT"
    scene.display.shading.background_color = (0.92, 0.92, 0.94)
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "VERTEX"       # the active colour attribute: the influence ramp
    cage.hide_render = True
    # Right hand: the cage vertex nearest the mesh's extreme in +x; left foot: lowest in y at -x; head: top.
    hand = int(np.argmin(np.linalg.norm(cv - mv[np.argmax(mv[:, 0])], axis=1)))
    low = mv[mv[:, 1] < np.percentile(mv[:, 1], 3)]
    foot = int(np.argmin(np.linalg.norm(cv - low[np.argmin(low[:, 0])], axis=1)))
    head = np.flatnonzero(cv[:, 1] > cv[:, 1].max() - 0.12 * (cv[:, 1].max() - cv[:, 1].min()))
    wire = wire_copy(cage, 0.004 / s)
    paths = []
    for tag, vertices in (("hand", [hand]), ("foot", [foot]), ("top", head)):
        bpy.ops.object.select_all(action="DESELECT")
        if len(vertices) == 1:
            mesh.select_set(True)
            bpy.context.view_layer.objects.active = mesh
            assert bpy.ops.object.stokes_cage_show_influence(cage_vertex=int(vertices[0])) == {"FINISHED"}
        else:
            # As an artist does it: select on the cage in Edit Mode; the display follows the selection.
            cage.select_set(True)
            bpy.context.view_layer.objects.active = cage
            bpy.ops.object.mode_set(mode="EDIT")
            import bmesh
            bm = bmesh.from_edit_mesh(cage.data)
            for v in bm.verts:
                v.select = v.index in set(vertices.tolist())
            bmesh.update_edit_mesh(cage.data)
            assert bpy.ops.object.stokes_cage_show_influence(cage_vertex=-1) == {"FINISHED"}
            bpy.ops.object.mode_set(mode="OBJECT")
        marks = dots(cage, vertices, 0.02)
        path = Path(tempfile.gettempdir()) / f"influence_{tag}.png"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True)
        paths.append(path)
        for m in marks:
            bpy.data.objects.remove(m)
    bpy.data.objects.remove(wire)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    contact_sheet(paths, a.out, cols=len(paths))
    try:  # a palette PNG is a quarter of the size (Pillow comes with matplotlib, which the tests install)
        from PIL import Image
        Image.open(a.out).convert("RGB").quantize(256).save(a.out, optimize=True)
    except ImportError:
        pass
    print(f"wrote {a.out} (cage vertices {hand} and {foot}, and the {len(head)} top vertices)")
