"""Performance-capture operators: Generate Cage, Fit Cage to Sequence, and the cage-motion edits
(squash and stretch, exaggeration, smoothing).

The fitted animation is plain data: the cage gets one shape key per frame ("Fit <frame>"), the captured
mesh one per frame with the detail the cage cannot carry ("Capture <frame>", the residual R_f, positioned
so that the live deformer's offset form gives W C_f + R_f exactly). Edits are a Geometry Nodes modifier on
the cage ("Stokes Cage Edit", every input keyframable) or, for smoothing, a rewrite of the cage keys.
"""
import threading

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from . import nodes, operators, shapekeys, storage

CAGE_PREFIX = "Fit"
MESH_PREFIX = "Capture"
CAPTURE_META = "stokes_cage_capture"
EDIT_MODIFIER = "StokesCage Edit"
SOURCE_MODIFIERS = {"MESH_CACHE", "MESH_SEQUENCE_CACHE"}


class _Worker:
    """Runs ``self._work(progress)`` in a thread from invoke (modal: progress bar, Esc cancels) or inline
    from execute; ``self._prepare(context)`` before it and ``self._apply(context)`` after it run on the main
    thread. Nothing is written unless the work finished."""

    _verb = "working"

    def _run(self, progress):
        try:
            self._work(progress)
        except Exception as e:  # reported on the main thread
            self._error = e

    def _finish(self, context):
        if self._error is not None:
            sc = operators._native()
            if isinstance(self._error, sc.Cancelled):
                self.report({"WARNING"}, f"{self.bl_label} cancelled; nothing was changed")
            else:
                self.report({"ERROR"}, str(self._error))
            return {"CANCELLED"}
        return self._apply(context)

    def execute(self, context):
        self._error = None
        problem = self._prepare(context)
        if problem:
            self.report({"ERROR"}, problem)
            return {"CANCELLED"}
        self._run(None)
        return self._finish(context)

    def invoke(self, context, event):
        self._error = None
        problem = self._prepare(context)
        if problem:
            self.report({"ERROR"}, problem)
            return {"CANCELLED"}
        operators._cancel_requested = False
        self._cancel, self._fraction = False, 0.0

        def progress(f):
            self._fraction = f
            return not self._cancel

        self._thread = threading.Thread(target=self._run, args=(progress,), daemon=True)
        self._thread.start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 100)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC" or operators._cancel_requested:
            self._cancel = True
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}
        wm = context.window_manager
        if self._thread.is_alive():
            wm.progress_update(int(100 * self._fraction))
            wm.stokes_cage_progress = max(self._fraction, 1e-3)
            if context.workspace is not None:
                context.workspace.status_text_set(
                    f"Stokes Cage: {self._verb} {100 * self._fraction:.0f}% (Esc to cancel)")
            return {"RUNNING_MODAL"}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        wm.stokes_cage_progress = 0.0
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        return self._finish(context)


def _diagonal(co):
    return float(np.linalg.norm(co.max(0) - co.min(0))) if len(co) else 0.0


class OBJECT_OT_stokes_cage_generate(_Worker, bpy.types.Operator):
    """Build a closed cage around the active mesh (any mesh: open, several pieces), ready to bind"""

    bl_idname = "object.stokes_cage_generate"
    bl_label = "Generate Cage"
    bl_options = {"REGISTER", "UNDO"}
    _verb = "generating a cage"

    target_vertices: IntProperty(name="Target Vertices", description="Vertices of the cage (about)",
                                 default=100, min=8, max=1000)
    offset: FloatProperty(name="Offset", description="Distance of the cage from the mesh, as a fraction of "
                          "the mesh's bounding-box diagonal", default=0.03, min=0.002, max=0.5, precision=3)

    @classmethod
    def poll(cls, context):
        o = context.active_object
        return o is not None and o.type == "MESH" and context.mode == "OBJECT"

    def _prepare(self, context):
        self._obj = context.active_object
        self._points = operators.mesh_points(self._obj)
        if len(self._points) == 0:
            return f"{self._obj.name} has no vertices to put a cage around"
        self._offset = self.offset * _diagonal(self._points)
        if self._offset <= 0:
            return f"{self._obj.name} has no extent (all its vertices coincide): nothing to put a cage around"
        return None

    def _work(self, progress):
        sc = operators._native()
        self._result = sc.generate_cage(self._points, None, self.target_vertices, self._offset, progress=progress,
                                        report=True)

    def _apply(self, context):
        v, f, rep = self._result
        obj = self._obj
        me = bpy.data.meshes.new(f"{obj.name} Cage")
        me.from_pydata([tuple(x) for x in v], [], [tuple(int(i) for i in t) for t in f])
        me.update()
        cage = bpy.data.objects.new(f"{obj.name} Cage", me)
        for coll in obj.users_collection:
            coll.objects.link(cage)
        cage.matrix_world = obj.matrix_world
        cage.display_type = "WIRE"
        cage.hide_render = True
        for o in context.selected_objects:
            o.select_set(False)
        obj.select_set(True)
        cage.select_set(True)
        context.view_layer.objects.active = cage   # ready for Bind: the mesh selected, the cage active
        for w in rep.get("warnings", []):
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"{cage.name}: {rep['vertices']} vertices, {rep['faces']} faces, genus {rep['genus']}, "
                              f"clearance {100 * rep['clearance_over_diagonal']:.1f}% of the diagonal, "
                              f"{rep['seconds']:.2f} s")
        return {"FINISHED"}


def _cage_to_mesh_matrix(mesh, cage):
    return np.array(mesh.matrix_world.inverted() @ cage.matrix_world)


def _read_obj_folder(directory, n):
    from pathlib import Path
    sc = operators._native()
    files = sorted(Path(bpy.path.abspath(directory)).glob("*.obj"))
    if not files:
        raise ValueError(f"no .obj files in {directory}")
    frames = []
    for p in files:
        v, _ = sc.load_obj(p)
        if len(v) != n:
            raise ValueError(f"{p.name} has {len(v)} vertices, the template has {n}: every frame must be the "
                             "same mesh (same vertex count and order)")
        frames.append(v)
    return np.array(frames)


def read_sequence_from_modifiers(context, obj, frame_start, frame_end):
    """The object's evaluated vertex positions (its local space) per frame, with our deformer switched off:
    what Mesh Cache (PC2/MDD), Mesh Sequence Cache (Alembic) or any other deforming modifier plays."""
    state = [(m, m.show_viewport) for m in operators.our_modifiers(obj)]
    try:
        for m, _ in state:
            m.show_viewport = False
        return operators.evaluated_frames(context, obj, frame_start, frame_end).astype(np.float64)
    finally:
        for m, s in state:
            m.show_viewport = s


class OBJECT_OT_stokes_cage_fit_sequence(_Worker, bpy.types.Operator):
    """Fit a keyframed cage animation to the captured sequence of the active (bound) mesh; editing the cage
    then edits the capture"""

    bl_idname = "object.stokes_cage_fit_sequence"
    bl_label = "Fit Cage to Sequence"
    bl_options = {"REGISTER", "UNDO"}
    _verb = "fitting the cage"

    source: EnumProperty(name="Source", default="MODIFIERS", items=[
        ("MODIFIERS", "Mesh Cache / Alembic", "What the mesh's own modifiers play over the frame range "
         "(Mesh Cache with PC2 or MDD, Mesh Sequence Cache with Alembic)"),
        ("OBJ_FOLDER", "OBJ Folder", "One OBJ file per frame, same vertex order, sorted by file name")])
    directory: StringProperty(name="Folder", subtype="DIR_PATH")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=250)
    regularization: FloatProperty(name="Regularization", description="Pull of each cage pose towards the rest "
                                  "cage's shape (relative; 0 = a pure least-squares fit)",
                                  default=1e-4, min=0.0, max=1.0, precision=6)

    @classmethod
    def poll(cls, context):
        o = context.active_object
        return o is not None and storage.is_bound(o) and context.mode == "OBJECT"

    def _prepare(self, context):
        obj = context.active_object
        meta = storage.metadata(obj)
        cage = bpy.data.objects.get(meta.get("cage", ""))
        if cage is None:
            return f"the cage '{meta.get('cage')}' of {obj.name} no longer exists: bind again"
        if meta.get("storage") == "TOPK" or f"{meta['prefix']}w_0" not in obj.data.attributes:
            return f"{obj.name} is bound with Top K storage: rebind with Dense storage to fit a sequence"
        problem = storage.binding_problem(obj, meta)
        if problem:
            return f"{obj.name}: {problem}"
        c = len(cage.data.vertices)
        self._obj, self._cage = obj, cage
        self._weights = storage.read_weights(obj.data, c, meta["prefix"]).astype(np.float64)
        m = _cage_to_mesh_matrix(obj, cage)
        basis = np.empty(c * 3)
        cage.data.vertices.foreach_get("co", basis)
        self._m = m
        self._rest_cage = basis.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
        self._cage_faces = [list(p.vertices) for p in cage.data.polygons]
        rest = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
        obj.data.attributes[meta["prefix"] + "rest"].data.foreach_get("vector", rest)
        self._rest_term = rest.reshape(-1, 3).astype(np.float64)
        self._start = self.frame_start
        try:
            if self.source == "OBJ_FOLDER":
                self._frames = _read_obj_folder(self.directory, len(obj.data.vertices))
            else:
                if self.frame_end < self.frame_start:
                    return "End frame is before start frame"
                self._frames = read_sequence_from_modifiers(context, obj, self.frame_start, self.frame_end)
        except ValueError as e:
            return str(e)
        return None

    def _work(self, progress):
        sc = operators._native()
        if progress is not None and not progress(0.0):
            raise sc.Cancelled("cancelled")
        self._fit = sc.fit_cage_sequence(self._weights, self._frames, rest_cage=self._rest_cage,
                                         cage_faces=self._cage_faces, regularization=self.regularization)
        if progress is not None and not progress(1.0):
            raise sc.Cancelled("cancelled")

    def _apply(self, context):
        obj, cage = self._obj, self._cage
        cages, residuals = self._fit
        rep = self._fit.report
        # Cage poses, back in the cage's own space.
        inv = np.linalg.inv(self._m)
        local = cages @ inv[:3, :3].T + inv[:3, 3]
        shapekeys.write_frame_keys(cage, CAGE_PREFIX, local, self._start)
        mean = cage.data.attributes.get(nodes.MEAN_ATTRIBUTE) or cage.data.attributes.new(
            nodes.MEAN_ATTRIBUTE, "FLOAT_VECTOR", "POINT")
        mean.data.foreach_set("vector", local.mean(axis=0).astype(np.float32).ravel())
        # The mesh: the deformer adds W C'_f - rest term to the shape-keyed positions, so key f holds
        # R_f + rest term and the unedited cage gives back the captured frame.
        shapekeys.write_frame_keys(obj, MESH_PREFIX, residuals + self._rest_term[None], self._start)
        disabled = []
        for m in obj.modifiers:
            if m.type in SOURCE_MODIFIERS and (m.show_viewport or m.show_render):
                m.show_viewport = m.show_render = False
                disabled.append(m.name)
        meta = storage.metadata(obj)
        mod = obj.modifiers.get(meta.get("modifier", ""))
        if mod is not None:
            mod.show_viewport = mod.show_render = True
        obj[CAPTURE_META] = {"frame_start": self._start, "frames": len(cages), "cage": cage.name,
                             "rms_max": max(rep["rms"]), "max_max": max(rep["max"]), "reduction": rep["reduction"],
                             "disabled_modifiers": disabled}
        cage[CAPTURE_META] = {"frame_start": self._start, "frames": len(cages), "mesh": obj.name}
        context.scene.frame_start, context.scene.frame_end = self._start, self._start + len(cages) - 1
        if disabled:
            self.report({"INFO"}, f"Switched off {', '.join(disabled)}: the cage animation plays the capture now")
        self.report({"INFO"}, f"Fitted {len(cages)} frames in {rep['seconds']:.2f} s: encoding error RMS up to "
                              f"{max(rep['rms']):.1e}, max {max(rep['max']):.1e} of the diagonal; "
                              f"{rep['cage_vertices']} cage vertices for {rep['mesh_vertices']} "
                              f"({100 * (1 - rep['reduction']):.1f}% reduction)")
        return {"FINISHED"}

    def invoke(self, context, event):
        self.frame_start, self.frame_end = context.scene.frame_start, context.scene.frame_end
        return context.window_manager.invoke_props_dialog(self)


def ensure_edit_modifier(cage):
    tree = nodes.ensure_edit_tree()
    mod = cage.modifiers.get(EDIT_MODIFIER)
    if mod is None:
        mod = cage.modifiers.new(EDIT_MODIFIER, "NODES")
        mod.node_group = tree
        co = np.empty(len(cage.data.vertices) * 3)
        cage.data.vertices.foreach_get("co", co)
        mod[nodes.input_identifier(tree, "Pivot")] = tuple(co.reshape(-1, 3).mean(0))
    return mod, tree


def _bound_meshes(cage):
    return [o for o in bpy.data.objects if storage.metadata(o, cage.name) is not None]


def _volume_now(context, obj):
    sc = operators._native()
    ev = obj.evaluated_get(context.evaluated_depsgraph_get()).data
    co = np.empty(len(ev.vertices) * 3, dtype=np.float32)
    ev.vertices.foreach_get("co", co)
    return float(sc.mesh_volume(co.reshape(-1, 3).astype(np.float64), [list(p.vertices) for p in ev.polygons]))


def volume_change(context, cage, mod) -> str:
    """Volume of each bound mesh at the current frame with the edit against without it (closed meshes)."""
    parts = []
    for obj in _bound_meshes(cage):
        v1 = _volume_now(context, obj)
        mod.show_viewport = False
        v0 = _volume_now(context, obj)
        mod.show_viewport = True
        if abs(v0) > 0:
            parts.append(f"{obj.name} volume {100 * (v1 / v0 - 1):+.2f}%")
    return "; ".join(parts)


class _EditOperator:
    keyframe: BoolProperty(name="Insert Keyframe", description="Key the value at the current frame",
                           default=False)

    @classmethod
    def poll(cls, context):
        o = context.active_object
        return o is not None and o.type == "MESH" and context.mode == "OBJECT"

    def _set(self, context, name, value):
        cage = context.active_object
        mod, tree = ensure_edit_modifier(cage)
        ident = nodes.input_identifier(tree, name)
        mod[ident] = value
        if self.keyframe:
            mod.keyframe_insert(f'["{ident}"]', frame=context.scene.frame_current)
        cage.update_tag()
        context.view_layer.update()
        return cage, mod


class OBJECT_OT_stokes_cage_squash_stretch(_EditOperator, bpy.types.Operator):
    """Volume-preserving squash and stretch of the cage motion: stretch along an axis, 1/sqrt(stretch)
    across it, about a pivot (keyframable)"""

    bl_idname = "object.stokes_cage_squash_stretch"
    bl_label = "Squash and Stretch"
    bl_options = {"REGISTER", "UNDO"}

    stretch: FloatProperty(name="Stretch", default=1.3, min=0.05, max=20.0)
    axis: EnumProperty(name="Axis", default="Z", items=[("X", "X", ""), ("Y", "Y", ""), ("Z", "Z", "")])
    pivot: EnumProperty(name="Pivot", default="CENTER", items=[
        ("CENTER", "Cage Center", "The centroid of the cage's rest vertices"),
        ("CURSOR", "3D Cursor", "The 3D cursor")])

    def execute(self, context):
        cage = context.active_object
        mod, tree = ensure_edit_modifier(cage)
        mod[nodes.input_identifier(tree, "Axis")] = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}[self.axis]
        if self.pivot == "CURSOR":
            mod[nodes.input_identifier(tree, "Pivot")] = tuple(cage.matrix_world.inverted() @ context.scene.cursor.location)
        cage, mod = self._set(context, "Stretch", self.stretch)
        vol = volume_change(context, cage, mod)
        self.report({"INFO"}, f"Stretch {self.stretch:g} along {self.axis}" + (f": {vol}" if vol else ""))
        return {"FINISHED"}


class OBJECT_OT_stokes_cage_exaggerate(_EditOperator, bpy.types.Operator):
    """Exaggerate (factor > 1) or damp (< 1) the cage motion about its average pose over the fitted frames"""

    bl_idname = "object.stokes_cage_exaggerate"
    bl_label = "Exaggerate Motion"
    bl_options = {"REGISTER", "UNDO"}

    factor: FloatProperty(name="Factor", default=1.5, min=0.0, max=10.0)

    def execute(self, context):
        cage = context.active_object
        if nodes.MEAN_ATTRIBUTE not in cage.data.attributes:
            self.report({"ERROR"}, f"{cage.name} has no fitted motion: run Fit Cage to Sequence on its mesh first")
            return {"CANCELLED"}
        self._set(context, "Exaggerate", self.factor)
        self.report({"INFO"}, f"Cage motion scaled by {self.factor:g} about its average pose")
        return {"FINISHED"}


class OBJECT_OT_stokes_cage_smooth_motion(bpy.types.Operator):
    """Smooth the fitted cage trajectory over time (Gaussian, sigma in frames): removes capture jitter"""

    bl_idname = "object.stokes_cage_smooth_motion"
    bl_label = "Smooth Cage Motion"
    bl_options = {"REGISTER", "UNDO"}

    sigma: FloatProperty(name="Sigma (frames)", default=1.5, min=0.1, max=50.0)

    @classmethod
    def poll(cls, context):
        o = context.active_object
        return o is not None and o.type == "MESH" and context.mode == "OBJECT"

    def execute(self, context):
        sc = operators._native()
        cage = context.active_object
        frames, co = shapekeys.read_frame_keys(cage, CAGE_PREFIX)
        if len(frames) < 2:
            self.report({"ERROR"}, f"{cage.name} has no fitted motion ('{CAGE_PREFIX} <frame>' shape keys): run Fit "
                                   "Cage to Sequence first")
            return {"CANCELLED"}
        smooth = sc.smooth_trajectory(co, self.sigma)
        shapekeys.set_frame_keys(cage, CAGE_PREFIX, smooth)
        mean = cage.data.attributes.get(nodes.MEAN_ATTRIBUTE)
        if mean is not None:
            mean.data.foreach_set("vector", smooth.mean(axis=0).astype(np.float32).ravel())
        moved = float(np.abs(smooth - co).max())
        self.report({"INFO"}, f"Smoothed {len(frames)} frames (largest change {moved:.3g})")
        return {"FINISHED"}


classes = (OBJECT_OT_stokes_cage_generate, OBJECT_OT_stokes_cage_fit_sequence, OBJECT_OT_stokes_cage_squash_stretch,
           OBJECT_OT_stokes_cage_exaggerate, OBJECT_OT_stokes_cage_smooth_motion)
