"""The demos' pictures: a stage framed on a model (floor, sun, camera, Cycles on the CPU), Suzanne, a
three-quarter camera framed on every posed vertex, a cage drawn as a wireframe, and a contact sheet of
rendered frames (labelled, titled); used by the demos and by the comparison's pictures."""
from pathlib import Path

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



def stage(scene, target, size, frames=None, floor_scale=12.0):
    """A floor under the model (`floor_scale` times its radius across), a sun, and a camera framing it in
    every one of `frames` (default: as it is)."""
    lo, hi = world_box(target, frames)
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    bpy.ops.mesh.primitive_plane_add(size=radius * floor_scale, location=(centre[0], centre[1], lo[2] - 0.02 * radius))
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


def posed_points(obj, frames):
    """obj's evaluated (deformed) vertices in world space at each of `frames`: a list of (N, 3) arrays."""
    scene = bpy.context.scene
    keep = scene.frame_current
    out = []
    for f in frames:
        scene.frame_set(f)
        ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        co = np.empty(3 * len(ev.data.vertices), dtype=np.float32)
        ev.data.attributes["position"].data.foreach_get("vector", co)
        m = np.array(ev.matrix_world)
        out.append(co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3])
    scene.frame_set(keep)
    return out


def three_quarter_view(rest, azimuth=35.0, elevation=22.0):
    """The unit vector from a model towards the camera: square to the broad side of its rest box (so its
    longer horizontal axis runs across the frame), turned `azimuth` degrees towards its front (-Y, where
    the demos put a model's face) and raised `elevation` degrees."""
    ext = rest.max(0) - rest.min(0)
    if ext[0] >= ext[1]:       # wide along x: the broad side is the front, turned a little to the side
        square, turn = np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    else:                      # long along y (an animal facing -y): its flank, turned towards its head
        square, turn = np.array([-1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0])
    az, el = np.radians(azimuth), np.radians(elevation)
    level = np.cos(az) * square + np.sin(az) * turn
    return np.cos(el) * level + np.array([0.0, 0.0, np.sin(el)])


def frame_points(cam, posed, size, view, fill=0.78, least=0.56, most=0.86):
    """Aims `cam` along -`view` at the centre of every pose's points and sets its distance and lens shift so
    that the box of all of them, as projected (not their 3D box: its corners lie outside the silhouette),
    fills `fill` of the frame in its larger direction, centred. Where some pose alone would then fill less
    than `least` (poses that lean opposite ways widen the box of all of them), the camera comes closer,
    until the box of all of them fills `most` at the closest. Returns the distance."""
    pts = np.concatenate(posed)
    target = (pts.min(0) + pts.max(0)) / 2
    cam.rotation_euler = look_at(-np.asarray(view))
    rot = np.array(cam.rotation_euler.to_matrix())
    rel = pts - target
    across, up, back = rel @ rot[:, 0], rel @ rot[:, 1], rel @ rot[:, 2]
    w, h = size
    t = cam.data.sensor_width / 2 / cam.data.lens   # sensor fit AUTO: the larger side spans the sensor width
    tx, ty = (t, t * h / w) if w >= h else (t * w / h, t)
    ends = np.cumsum([0] + [len(p) for p in posed])
    poses = [slice(a, b) for a, b in zip(ends[:-1], ends[1:])]

    def box(d, which=slice(None)):                   # tangent-plane box of the points seen from distance d
        x, y = across[which] / (d - back[which]), up[which] / (d - back[which])
        return x.min(), x.max(), y.min(), y.max()

    def filled(d, which=slice(None)):
        x0, x1, y0, y1 = box(d, which)
        return max((x1 - x0) / (2 * tx), (y1 - y0) / (2 * ty))

    def distance(fills, target):
        """Where `fills` (falling as the camera backs off) reaches `target`: bisected between just beyond
        the nearest point and far enough."""
        near = back.max() + 1e-6 * np.ptp(pts, axis=0).max()
        far = near + 1.0
        while fills(far) > target:
            far = near + 2 * (far - near)
        lo, hi = near, far
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if fills(mid) > target else (lo, mid)
        return hi

    d = distance(filled, fill)
    if min(filled(d, p) for p in poses) < least:
        d = max(distance(lambda e: min(filled(e, p) for p in poses), least), distance(filled, most))
    near = back.max()
    x0, x1, y0, y1 = box(d)
    cam.location = target + d * np.asarray(view)
    # Shift is in units of the frame's larger side (2t in the tangent plane): it centres the box.
    cam.data.shift_x, cam.data.shift_y = (x0 + x1) / 2 / (2 * t), (y0 + y1) / 2 / (2 * t)
    cam.data.clip_start = min(cam.data.clip_start, 0.1 * (d - near))
    cam.data.clip_end = max(cam.data.clip_end, 20 * (d + np.ptp(pts, axis=0).max()))
    return d


def frame_fill(scene, cam, pts):
    """Where `pts` (M, 3) fall in the camera's frame: (x0, x1, y0, y1) of their box, 0 to 1 from the
    bottom-left corner (bpy_extras' world_to_camera_view, for many points at once)."""
    m = np.array(cam.matrix_world.normalized().inverted())
    co = pts @ m[:3, :3].T + m[:3, 3]
    frame = [np.array(v) for v in cam.data.view_frame(scene=scene)[:3]]
    # The view frame lies at depth -frame.z; scaled to each point's depth it bounds what the camera sees.
    s = co[:, 2] / frame[0][2]
    x = (co[:, 0] - frame[2][0] * s) / ((frame[1][0] - frame[2][0]) * s)
    y = (co[:, 1] - frame[1][1] * s) / ((frame[0][1] - frame[1][1]) * s)
    return x.min(), x.max(), y.min(), y.max()


def light_from(sun, view, turn=40.0, height=50.0):
    """Turns the sun so it lights what the camera along -`view` sees: from `turn` degrees to the camera's
    left and `height` degrees up, so the visible side is lit and its shadow falls away from the camera."""
    from mathutils import Vector
    level = np.array([view[0], view[1], 0.0])
    level /= np.linalg.norm(level)
    left = np.array([level[1], -level[0], 0.0])       # seen from the camera, looking along -level
    a, e = np.radians(turn), np.radians(height)
    towards = np.cos(e) * (np.cos(a) * level + np.sin(a) * left) + np.array([0.0, 0.0, np.sin(e)])
    sun.rotation_euler = Vector(-towards).to_track_quat("-Z", "Y").to_euler()


def cage_wire(cage, radius, colour=(0.04, 0.08, 0.18)):
    """A separate object that draws `cage` as thin dark blue tubes, following it as it is posed (Geometry Nodes:
    Object Info of the cage, Mesh to Curve, Curve to Mesh with a circle of `radius`). The cage itself is
    left alone: the deformer samples its vertices by index, and a modifier on it would change them."""
    tree = bpy.data.node_groups.new("Cage wire", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = tree.nodes, tree.links
    info = nodes.new("GeometryNodeObjectInfo")
    info.transform_space = "RELATIVE"                 # the evaluated cage (its keys) in this object's space
    info.inputs["Object"].default_value = cage
    edges = nodes.new("GeometryNodeMeshToCurve")
    circle = nodes.new("GeometryNodeCurvePrimitiveCircle")
    circle.inputs["Resolution"].default_value = 6
    circle.inputs["Radius"].default_value = radius
    tubes = nodes.new("GeometryNodeCurveToMesh")
    paint = nodes.new("GeometryNodeSetMaterial")
    out = nodes.new("NodeGroupOutput")
    links.new(info.outputs["Geometry"], edges.inputs["Mesh"])
    links.new(edges.outputs["Curve"], tubes.inputs["Curve"])
    links.new(circle.outputs["Curve"], tubes.inputs["Profile Curve"])
    links.new(tubes.outputs["Mesh"], paint.inputs["Geometry"])
    links.new(paint.outputs["Geometry"], out.inputs[0])
    mat = bpy.data.materials.new("Cage wire")
    if mat.node_tree is None:                         # 4.2: a new material has nodes only once asked
        mat.use_nodes = True
    mat.diffuse_color = (*colour, 1.0)
    mnodes = mat.node_tree.nodes
    for n in list(mnodes):
        if n.bl_idname != "ShaderNodeOutputMaterial":
            mnodes.remove(n)
    glow = mnodes.new("ShaderNodeEmission")            # its own colour under any light: reads as a line
    glow.inputs["Color"].default_value = (*colour, 1.0)
    mat.node_tree.links.new(glow.outputs["Emission"], mnodes["Material Output"].inputs["Surface"])
    paint.inputs["Material"].default_value = mat
    wire = bpy.data.objects.new("Cage (wire)", bpy.data.meshes.new("Cage (wire)"))
    wire.modifiers.new("wire", "NODES").node_group = tree
    wire.visible_shadow = False                        # a line drawn over the render, not a solid in it
    bpy.context.scene.collection.objects.link(wire)
    return wire


def picture(path) -> np.ndarray:
    """The pixels of an image file, (height, width, 4) float32, rows bottom up as Blender keeps them.

    Packed before it is read: Blender's reader maps the file into memory, which Wine refuses ("couldn't get
    mapping", so Blender for Windows under Wine reads nothing: scripts/test_windows.sh), while a packed image
    is decoded from the bytes Blender read itself. The same decoder, so the same pixels everywhere."""
    im = bpy.data.images.load(str(path))
    try:
        im.pack()
        w, h = im.size
        return np.array(im.pixels[:], dtype=np.float32).reshape(h, w, 4)
    finally:
        bpy.data.images.remove(im)


def contact_sheet(paths, out, cols=4, labels=None, title=None):
    """The PNGs at `paths` tiled `cols` to a row, first top-left, saved as the PNG `out`. Cells the frames
    do not fill take the first frame's top-left pixel (its backdrop), not white. With `labels` (one per
    path; a newline marks where a label may break, one line where it fits) each frame gets a darker strip
    under it that names it, all in one size, so no label hides the picture; a `title` takes a line above
    the grid. Text needs blf.bind_imbuf (Blender 5.0; 4.2 has none): without it the sheet has neither.
    Returns the layout, in pixels: the tile's (w, h), the label strip's and the title's height."""
    imgs = [picture(p) for p in paths]
    h, w, _ = imgs[0].shape
    cols = min(cols, len(imgs))
    rows = (len(imgs) + cols - 1) // cols
    import blf
    if not hasattr(blf, "bind_imbuf"):                  # a Blender that cannot draw text into an image
        labels = title = None
    size, lines = _layout(labels or [], w - 8, max(8, h // 16))
    lab = max(len(x) for x in lines) * int(size * 1.25) + 6 if lines else 0
    head = max(14, h // 9) if title else 0
    cell = h + lab
    backdrop = imgs[0][-1, 0]
    sheet = np.empty((rows * cell + head, cols * w, 4), dtype=np.float32)
    sheet[:] = backdrop
    if head:
        sheet[-head:, :, :3] *= 0.55                    # a darker band the title reads on
    for i, px in enumerate(imgs):
        r, c = divmod(i, cols)
        # Image rows run bottom-up: the first frame goes to the top-left, its label strip under it.
        y = (rows - 1 - r) * cell
        sheet[y + lab:y + cell, c * w:(c + 1) * w] = px
        sheet[y:y + lab, c * w:(c + 1) * w, :3] *= 0.45
    im = bpy.data.images.new("sheet", cols * w, rows * cell + head, alpha=False)   # RGB: a smaller file
    im.pixels[:] = sheet.ravel()
    im.filepath_raw = str(out)
    im.file_format = "PNG"
    im.save()
    bpy.data.images.remove(im)
    if lines or title:
        _write_text(out, [((i % cols) * w, (rows - 1 - i // cols) * cell, size, x) for i, x in enumerate(lines)],
                    (0, rows * cell, cols * w, head, title) if title else None)
    _recompress(out)
    return {"tile": [w, h], "label": lab, "title": head, "cols": cols, "rows": rows}


def _fitted(text, width, size, font=0, smallest=7):
    """(font size, text): the largest size up to `size` (at least `smallest`) at which `text` fits in `width`
    pixels; where even the smallest is too wide, the text cut short with an ellipsis until it fits, so that
    it never runs into the next tile."""
    import blf
    size = max(size, smallest)
    while True:
        blf.size(font, size)
        if blf.dimensions(font, text)[0] <= width or size == smallest:
            break
        size -= 1
    cut = text
    while cut and blf.dimensions(font, text)[0] > width:
        cut = cut[:-1].rstrip()
        text = cut + "\u2026"
    return size, text


def _layout(labels, width, size, readable=10):
    """(font size, the lines of each label): every label on one line (its newlines as ", ") at the largest
    size up to `size` at which all fit `width`, if that is at least `readable` (or `size`, when smaller);
    else broken at its newlines, at the largest size at which every line fits (cut short where none does)."""
    if not labels:
        return size, []
    one = [text.replace("\n", ", ") for text in labels]
    together = min(_fitted(text, width, size)[0] for text in one)
    if together >= min(size, readable) and all(_fitted(text, width, together, smallest=together)[1] == text
                                                for text in one):
        return together, [[text] for text in one]
    broken = [text.split("\n") for text in labels]
    apart = min(_fitted(line, width, size)[0] for lines in broken for line in lines)
    return apart, [[_fitted(line, width, apart, smallest=apart)[1] for line in lines] for lines in broken]


def _write_text(path, tiles, title):
    """Draws each tile's label (on the dark strip under it) and the title into the PNG at `path`, with
    Blender's own font and text drawing (blf into an image buffer: no GPU, no extra package)."""
    import blf
    import imbuf
    # From its bytes, not its path: imbuf.load maps the file, which Wine refuses (see `picture`).
    font, buf = 0, imbuf.load_from_buffer(Path(path).read_bytes())
    with blf.bind_imbuf(font, buf):
        for x, y, size, lines in tiles:
            blf.size(font, size)
            step = int(size * 1.25)
            blf.color(font, 1.0, 1.0, 1.0, 1.0)
            for k, line in enumerate(reversed(lines)):
                blf.position(font, x + 4, y + 4 + k * step, 0)
                blf.draw_buffer(font, line)
        if title:
            x, y, w, h, text = title
            size, text = _fitted(text, w - 12, int(h * 0.62))
            blf.size(font, size)
            blf.color(font, 1.0, 1.0, 1.0, 1.0)
            blf.position(font, x + 6, y + (h - size) // 2 + 1, 0)
            blf.draw_buffer(font, text)
    imbuf.write(buf, filepath=str(path))


def _recompress(path):
    """Saves the PNG at `path` again as 8-bit RGB at compression 90 (imbuf writes it less compressed), through
    a scene of its own whose Standard view leaves every pixel as it is: a fifth smaller."""
    im = bpy.data.images.load(str(path))
    im.pack()                                   # read from memory, as `picture` explains
    scene = bpy.data.scenes.new("PNG")
    scene.view_settings.view_transform, scene.view_settings.look = "Standard", "None"
    settings = scene.render.image_settings
    settings.file_format, settings.color_mode, settings.color_depth, settings.compression = "PNG", "RGB", "8", 90
    im.save_render(str(path), scene=scene)
    bpy.data.scenes.remove(scene)
    bpy.data.images.remove(im)
