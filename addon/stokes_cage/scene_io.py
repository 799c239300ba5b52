"""Reading scene data into NumPy and writing small things back: mesh and evaluated cage positions in the
mesh's space, per-frame evaluation, captured sequences, our modifiers and their order, the selection of a
problem on the cage. Operators call these; the weights themselves are storage.py's."""
import contextlib
from pathlib import Path

import bpy
import numpy as np

from . import core, names
from .utils import frames as frame_utils
from .utils import problem


@contextlib.contextmanager
def naming(obj):
    """Operators called inside (mode_set) act on obj, whatever the caller's context or selection: a context
    override names it as the active, selected and edited object, and the view layer's active object (which
    Edit Mode's entry reads instead of the context) is obj until the block ends, then what it was."""
    view_layer = bpy.context.view_layer
    keep = view_layer.objects.active
    view_layer.objects.active = obj
    try:
        with bpy.context.temp_override(active_object=obj, object=obj, selected_objects=[obj],
                                       selected_editable_objects=[obj]):
            yield
    finally:
        view_layer.objects.active = keep


@contextlib.contextmanager
def object_mode(context):
    """Object Mode for the duration, then the mode each object was in before. Binds, bakes and captures
    write mesh data, which Edit Mode (or a paint mode) would overwrite on leaving it; the switch goes
    through overrides, so the selection and the active object are not touched."""
    others = [o for o in context.view_layer.objects if o.mode != "OBJECT"]
    modes = [(o, o.mode) for o in others]
    for o, _ in modes:
        with naming(o):
            bpy.ops.object.mode_set(mode="OBJECT")
    try:
        yield
    finally:
        for o, mode in modes:
            if o.name in context.view_layer.objects and o.mode == "OBJECT":
                with naming(o):
                    bpy.ops.object.mode_set(mode=mode)


def mesh_points(mesh_obj) -> np.ndarray:
    """The mesh's own vertex positions (N, 3) float64, its local space."""
    return object_points(mesh_obj)


def point_owners(obj) -> list:
    """What holds obj's points, in the order ``object_points`` reads them: its data (a mesh, a Curves
    object, a point cloud), or a Grease Pencil's drawings, every layer's every keyframe's, each once
    (Geometry Nodes deform the drawing the current frame shows, so a binding covers them all)."""
    if obj.type != "GREASEPENCIL":
        return [obj.data]
    seen, owners = set(), []
    for layer in obj.data.layers:
        for frame in layer.frames:
            drawing = frame.drawing
            if drawing is not None and drawing.as_pointer() not in seen:
                seen.add(drawing.as_pointer())
                owners.append(drawing)
    return owners


def unbindable(obj):
    """Why obj's points cannot be looked up where Geometry Nodes sees them, or None. A Grease Pencil
    layer's own transform (or parent) moves its strokes after the modifiers, which see them in the
    layer's space, not the object's."""
    if obj.type != "GREASEPENCIL":
        return None
    moved_layers = [l.name for l in obj.data.layers
                    if l.parent is not None or not np.allclose(np.array(l.matrix_local), np.eye(4), atol=1e-9)]
    if moved_layers:
        return (f"layer(s) {', '.join(moved_layers)} of '{obj.name}' have a transform or a parent of their own "
                "(Layer > Transform, Relations): the deformer sees strokes in their layer's space; reset it, or "
                "move the object instead")
    return None


def object_points(obj, space=None) -> np.ndarray:
    """The object's own points (N, 3) float64 in its local space, or in the object ``space``'s: a mesh's
    vertices, a Curves object's control points, a point cloud's points, a Grease Pencil's stroke points
    (``point_owners``; the "position" attribute every one of them has)."""
    parts = []
    for owner in point_owners(obj):
        co = np.empty(3 * _points_of(owner), dtype=np.float32)
        if len(co):
            owner.attributes["position"].data.foreach_get("vector", co)
        parts.append(co.reshape(-1, 3))
    co = (np.vstack(parts) if parts else np.empty((0, 3), np.float32)).astype(np.float64)
    return co if space is None else moved(co, obj, space)


def moved(points, source, space) -> np.ndarray:
    """Points (N, 3) in object ``source``'s local space, in object ``space``'s. Objects of one transform
    (the cage read in its own space, a cage made over its mesh) share a space exactly: inverse @ matrix
    would round the points by ~1e-7, enough to move a grid's frame by half a cell where the cage's extent
    is a tie (grid_frame's cell count rounds)."""
    points = np.asarray(points, dtype=np.float64)
    if source.matrix_world == space.matrix_world:
        return points
    m = cage_to_mesh_matrix(space, source)
    return points @ m[:3, :3].T + m[:3, 3]


def point_count(obj) -> int:
    """How many points ``object_points`` gives, without reading them."""
    return sum(_points_of(o) for o in point_owners(obj))


def _points_of(owner) -> int:
    """How many points one owner (``point_owners``) holds: an empty drawing may have no position yet."""
    position = owner.attributes.get("position")
    return 0 if position is None else len(position.data)


def write_point_colors(obj, name: str, colors: np.ndarray) -> None:
    """Stores colors (N, 4), one per ``object_points`` row, as the color attribute ``name`` on each owner of
    obj's points (``point_owners``), made where missing."""
    start = 0
    for owner in point_owners(obj):
        n = _points_of(owner)
        attribute = owner.attributes.get(name) or owner.attributes.new(name, "FLOAT_COLOR", "POINT")
        attribute.data.foreach_set("color", np.ascontiguousarray(colors[start:start + n], np.float32).ravel())
        start += n


def remove_point_attribute(obj, name: str) -> None:
    """Removes the attribute ``name`` from every owner of obj's points, where it is."""
    for owner in point_owners(obj):
        attribute = owner.attributes.get(name)
        if attribute is not None:
            owner.attributes.remove(attribute)


def evaluated_cage_points(context, mesh_obj, cage_obj) -> np.ndarray:
    """Evaluated cage vertices (C, 3) in the mesh's local space, as the deformer's Object Info (relative)
    sees them."""
    ev = cage_obj.evaluated_get(context.evaluated_depsgraph_get())
    return object_points(ev, mesh_obj)


def evaluated_cage_local(context, mesh_obj, cage_obj):
    """Cage vertices in the mesh's local space and the cage's faces (index lists)."""
    ev = cage_obj.evaluated_get(context.evaluated_depsgraph_get())
    return evaluated_cage_points(context, mesh_obj, cage_obj), [list(p.vertices) for p in ev.data.polygons]


def cage_to_mesh_matrix(mesh_obj, cage_obj) -> np.ndarray:
    """4x4 from the cage's local space to the mesh's."""
    return np.array(mesh_obj.matrix_world.inverted() @ cage_obj.matrix_world)


def frames_read(context, frame_start: int, frame_end: int, read, out: list):
    """Appends read(frame) to `out` for every frame in the range, one frame per step of this generator,
    which yields the fraction done: the worker's main-thread phase runs it between Esc checks. The current
    frame is restored when it ends, fails or is closed (a cancel)."""
    scene = context.scene
    keep = scene.frame_current
    frames = frame_utils.frame_range(frame_start, frame_end)
    try:
        for k, f in enumerate(frames):
            scene.frame_set(f)
            out.append(read(f))
            yield (k + 1) / len(frames)
    finally:
        scene.frame_set(keep)


def read_frames(context, frame_start: int, frame_end: int, read) -> list:
    """[read(frame) for every frame in the range], with progress; the current frame is restored."""
    wm, out = context.window_manager, []
    wm.progress_begin(0, 100)
    try:
        for fraction in frames_read(context, frame_start, frame_end, read, out):
            wm.progress_update(int(100 * fraction))
    finally:
        wm.progress_end()
    return out


def evaluated_positions_reader(context, obj):
    """read(frame) for frames_read: obj's evaluated vertex positions (its local space), (N, 3) float32;
    ValueError naming the frame whose vertex count is not the mesh's."""
    n = len(obj.data.vertices)

    def read(f):
        ev = obj.evaluated_get(context.evaluated_depsgraph_get()).data
        frame_utils.check_vertex_count(f"frame {f}", len(ev.vertices), n)
        co = np.empty((n, 3), dtype=np.float32)
        ev.attributes["position"].data.foreach_get("vector", co.reshape(-1))
        return co

    return read


def evaluated_frames(context, obj, frame_start: int, frame_end: int) -> np.ndarray:
    """obj's evaluated vertex positions (its local space) for each frame, (F, N, 3) float32; the current
    frame is restored. Raises ValueError naming the first frame whose vertex count is not the mesh's."""
    frames = read_frames(context, frame_start, frame_end, evaluated_positions_reader(context, obj))
    return np.array(frames, dtype=np.float32).reshape(-1, len(obj.data.vertices), 3)


def read_sequence_from_modifiers(context, obj, frame_start, frame_end) -> np.ndarray:
    """The object's evaluated vertex positions (its local space) per frame, with our deformers switched off:
    what Mesh Cache (PC2/MDD), Mesh Sequence Cache (Alembic) or any other deforming modifier plays."""
    state = [(m, m.show_viewport) for m in our_modifiers(obj)]
    try:
        for m, _ in state:
            m.show_viewport = False
        return evaluated_frames(context, obj, frame_start, frame_end).astype(np.float64)
    finally:
        for m, s in state:
            m.show_viewport = s


def read_obj_folder(directory, n: int) -> np.ndarray:
    """One OBJ per frame, sorted by file name, as (F, n, 3); ValueError naming a file that does not match."""
    files = sorted(Path(bpy.path.abspath(directory)).glob("*.obj"))
    if not files:
        raise ValueError(f"no .obj files in {directory}")
    frames = []
    for p in files:
        v, _ = core.load_obj(p)
        frame_utils.check_vertex_count(p.name, len(v), n)
        frames.append(v)
    return np.array(frames)


def our_modifiers(obj) -> list:
    """The Stokes Cage deformer modifiers on obj (dense or top-k tree)."""
    return [m for m in obj.modifiers if m.type == "NODES" and m.node_group is not None
            and m.node_group.name.startswith(names.TREE_NAME)]


def move_modifier(obj, mod, index: int) -> None:
    if hasattr(obj.modifiers, "move"):
        obj.modifiers.move(list(obj.modifiers).index(mod), index)
    else:  # Blender 4.2
        with bpy.context.temp_override(object=obj):
            bpy.ops.object.modifier_move_to_index(modifier=mod.name, index=index)


def select_problem(cage, error) -> bool:
    """Selects the edge or face a StokesCageError names on the cage (its ``edge``, ``face`` and, for a hole,
    ``vertices`` fields), for Edit Mode. True if it did."""
    me = cage.data
    edges = np.empty(2 * len(me.edges), dtype=np.int32)
    me.edges.foreach_get("vertices", edges)
    masks = problem.selection(error, len(me.vertices), edges.reshape(-1, 2), [list(p.vertices) for p in me.polygons])
    if masks is None:
        return False
    # Through the selection attributes: setting .select element by element creates them mid-iteration,
    # which crashed Blender 5.0.
    for name, domain, values in zip((".select_vert", ".select_edge", ".select_poly"), ("POINT", "EDGE", "FACE"), masks):
        attr = me.attributes.get(name) or me.attributes.new(name, "BOOLEAN", domain)
        if attr.data_type != "BOOLEAN" or len(attr.data) != len(values):
            continue  # seen in 5.0 for .select_edge after from_pydata; selected vertices still show the edge
        attr.data.foreach_set("value", values.tolist())
    me.update()
    return True
