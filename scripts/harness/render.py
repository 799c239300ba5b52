"""The demos' pictures: a stage framed on a model (floor, sun, camera, Cycles on the CPU), Suzanne, and a
contact sheet of rendered frames; used by the demos and by the comparison's pictures."""
import numpy as np

from harness.blender import bpy


def suzanne():
    """Suzanne, subdivided twice (applied) and smooth-shaded, as the active object."""
    bpy.ops.mesh.primitive_monkey_add(size=2.0)
    ob = bpy.context.active_object
    ob.name = "Suzanne"
    mod = ob.modifiers.new("sub", "SUBSURF")
    mod.levels = 2
    bpy.ops.object.modifier_apply(modifier=mod.name)
    ob.rotation_euler = (0.0, 0.0, 0.0)
    bpy.ops.object.shade_smooth()
    return ob



def world_box(obj, frames=None):
    """The world-space bounding box (lo, hi) of obj as evaluated at each of `frames` (its rest shape if
    None), so that a camera framed on it sees every pose, not only the first."""
    scene = bpy.context.scene
    keep = scene.frame_current
    boxes = []
    for f in frames or [None]:
        if f is not None:
            scene.frame_set(f)
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()) if f is not None else obj
        co = np.empty(3 * len(ev.data.vertices), dtype=np.float32)
        ev.data.vertices.foreach_get("co", co)
        m = np.array(obj.matrix_world)
        w = co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]
        boxes.append((w.min(0), w.max(0)))
    scene.frame_set(keep)
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)



def stage(scene, target, size, frames=None):
    """A floor under the model, a sun, and a camera framing it in every one of `frames` (default: as it is)."""
    lo, hi = world_box(target, frames)
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    bpy.ops.mesh.primitive_plane_add(size=radius * 12, location=(centre[0], centre[1], lo[2] - 0.02 * radius))
    floor = bpy.context.active_object
    floor.name = "Floor"
    mat = bpy.data.materials.new("Floor")
    mat.diffuse_color = (0.6, 0.6, 0.62, 1.0)
    floor.data.materials.append(mat)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (0.7, 0.2, 0.8)
    scene.collection.objects.link(sun)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.render.resolution_x, scene.render.resolution_y = size
    frame_camera(cam, lo, hi, size)
    scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 16
    scene.cycles.seed = 1
    scene.render.resolution_percentage = 100
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0.35, 0.4, 0.5)



def frame_camera(cam, lo, hi, size, elevation=0.35, margin=1.4):
    """Points the camera at the box lo..hi from the front (-Y), a little above, at the distance where the
    box's own width and height fill the picture (with a margin), whatever the model's proportions."""
    centre, ext = (lo + hi) / 2, hi - lo
    aspect = size[0] / size[1]
    half = np.arctan(cam.data.sensor_width / 2 / cam.data.lens)          # the wider side sees the sensor width
    half_w, half_h = (half, np.arctan(np.tan(half) / aspect)) if aspect >= 1 else (np.arctan(np.tan(half) * aspect), half)
    d = margin * max(ext[0] / 2 / np.tan(half_w), ext[2] / 2 / np.tan(half_h)) + ext[1] / 2
    d = d / np.cos(np.arctan(elevation))
    cam.location = (centre[0], centre[1] - d, centre[2] + elevation * d)
    cam.rotation_euler = look_at(centre - np.array(cam.location))



def look_at(direction):
    """The rotation (Euler) that points a camera (-Z) along `direction`, Y up."""
    from mathutils import Vector
    return Vector(direction).to_track_quat("-Z", "Y").to_euler()



def contact_sheet(paths, out, cols=4):
    """The PNGs at `paths` tiled `cols` to a row, first top-left, saved as the PNG `out`."""
    imgs = []
    for p in paths:
        im = bpy.data.images.load(str(p))
        w, h = im.size
        px = np.array(im.pixels[:], dtype=np.float32).reshape(h, w, 4)
        imgs.append(px)
        bpy.data.images.remove(im)
    h, w, _ = imgs[0].shape
    rows = (len(imgs) + cols - 1) // cols
    sheet = np.ones((rows * h, cols * w, 4), dtype=np.float32)
    for i, px in enumerate(imgs):
        r, c = divmod(i, cols)
        # Image rows run bottom-up: the first frame goes to the top-left.
        sheet[(rows - 1 - r) * h:(rows - r) * h, c * w:(c + 1) * w] = px
    im = bpy.data.images.new("sheet", cols * w, rows * h, alpha=True)
    im.pixels[:] = sheet.ravel()
    im.filepath_raw = str(out)
    im.file_format = "PNG"
    im.save()

