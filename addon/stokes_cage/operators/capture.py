"""Performance-capture operators: Generate Cage and Fit Cage to Sequence (in the worker thread), and the
cage-motion edits (squash and stretch, exaggeration, smoothing). What they write is capture.py's."""
import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from .. import capture, core, names, nodes, scene_io, shapekeys, storage, worker
from ..utils.frames import diagonal
from .frame_range import BoundMeshFrameRange


class _OnMesh:
    """The operators that act on the active mesh (a mesh to put a cage around, or a cage)."""

    @classmethod
    def poll(cls, context):
        o = context.active_object
        return o is not None and o.type == "MESH"

    def no_motion(self, cage, what=""):
        """The edits' refusal of a cage without a fitted motion (``what``: the data they looked for)."""
        self.report({"ERROR"}, f"{cage.name} has no fitted motion{what}: run Fit Cage to Sequence on its mesh first")
        return {"CANCELLED"}


class OBJECT_OT_stokes_cage_generate(_OnMesh, worker.Worker, bpy.types.Operator):
    """Build a closed cage around the active mesh (any mesh: open, several pieces), ready to bind"""

    bl_idname = "object.stokes_cage_generate"
    bl_label = "Generate Cage"
    bl_options = {"REGISTER", "UNDO"}
    verb = "generating a cage"

    target_vertices: IntProperty(name="Target Vertices", description="Vertices of the cage (about)",
                                 default=100, min=8, max=1000)
    offset: FloatProperty(name="Offset", description="Distance of the cage from the mesh, as a fraction of "
                          "the mesh's bounding-box diagonal", default=0.03, min=0.002, max=0.5, precision=3)

    def prepare(self, context):
        self._obj = context.active_object
        self._points = scene_io.mesh_points(self._obj)
        if len(self._points) == 0:
            return f"{self._obj.name} has no vertices to put a cage around"
        self._offset = self.offset * diagonal(self._points)
        if self._offset <= 0:
            return f"{self._obj.name} has no extent (all its vertices coincide): nothing to put a cage around"
        return None

    def work(self, progress):
        self._result = core.generate_cage(self._points, None, self.target_vertices, self._offset, progress=progress,
                                        report=True)

    def apply(self, context):
        v, f, rep = self._result
        cage = capture.add_generated_cage(context, self._obj, v, f)
        for w in rep.get("warnings", []):
            self.report({"WARNING"}, w)
        self.report({"INFO"}, f"{cage.name}: {rep['vertices']} vertices, {rep['faces']} faces, genus {rep['genus']}, "
                              f"clearance {100 * rep['clearance_over_diagonal']:.1f}% of the diagonal, "
                              f"{rep['seconds']:.2f} s")
        return {"FINISHED"}


class OBJECT_OT_stokes_cage_fit_sequence(BoundMeshFrameRange, worker.Worker, bpy.types.Operator):
    """Fit a keyframed cage animation to the captured sequence of the active (bound) mesh; editing the cage
    then edits the capture"""

    bl_idname = "object.stokes_cage_fit_sequence"
    bl_label = "Fit Cage to Sequence"
    bl_options = {"REGISTER", "UNDO"}
    verb = "fitting the cage"

    source: EnumProperty(name="Source", default="MODIFIERS", items=[
        ("MODIFIERS", "Mesh Cache / Alembic", "What the mesh's own modifiers play over the frame range "
         "(Mesh Cache with PC2 or MDD, Mesh Sequence Cache with Alembic)"),
        ("OBJ_FOLDER", "OBJ Folder", "One OBJ file per frame, same vertex order, sorted by file name")])
    directory: StringProperty(name="Folder", subtype="DIR_PATH")
    regularization: FloatProperty(name="Regularization", description="Pull of each cage pose towards the rest "
                                  "cage's shape (relative; 0 = a pure least-squares fit)",
                                  default=1e-4, min=0.0, max=1.0, precision=6)

    def prepare(self, context):
        obj = context.active_object
        meta = storage.metadata(obj)
        cage = bpy.data.objects.get(meta.get("cage", ""))
        if cage is None:
            return f"the cage '{meta.get('cage')}' of {obj.name} no longer exists: bind again"
        problem = storage.binding_problem(obj, meta)   # first: a newer add-on's binding says so
        if problem:
            return f"{obj.name}: {problem}"
        problem = storage.sequence_problem(meta)   # the fit solves a linear system in the cage
        if problem:
            return f"{obj.name} {problem}"
        c = len(cage.data.vertices)
        self._obj, self._cage = obj, cage
        self._weights = storage.read_dense_weights(obj, meta)
        self._m = scene_io.cage_to_mesh_matrix(obj, cage)
        basis = np.empty(c * 3)
        cage.data.vertices.foreach_get("co", basis)
        self._rest_cage = basis.reshape(-1, 3) @ self._m[:3, :3].T + self._m[:3, 3]
        self._cage_faces = [list(p.vertices) for p in cage.data.polygons]
        self._rest_term = storage.read_rest(obj, meta)
        try:
            if self.source == "OBJ_FOLDER":
                self._frames = scene_io.read_obj_folder(self.directory, len(obj.data.vertices))
            else:
                if self.frame_end < self.frame_start:
                    return "End frame is before start frame"
                self._frames = scene_io.read_sequence_from_modifiers(context, obj, self.frame_start, self.frame_end)
        except ValueError as e:
            return str(e)
        return None

    def work(self, progress):
        if not progress(0.0):
            raise core.Cancelled("cancelled")
        self._fit = core.fit_cage_sequence(self._weights, self._frames, rest_cage=self._rest_cage,
                                         cage_faces=self._cage_faces, regularization=self.regularization)
        if not progress(1.0):
            raise core.Cancelled("cancelled")

    def apply(self, context):
        cages, residuals = self._fit
        rep = self._fit.report
        disabled = capture.write_fit(context, self._obj, self._cage, self._m, cages, residuals, self._rest_term,
                                     self.frame_start, rep)
        if disabled:
            self.report({"INFO"}, f"Switched off {', '.join(disabled)}: the cage animation plays the capture now")
        self.report({"INFO"}, f"Fitted {len(cages)} frames in {rep['seconds']:.2f} s: encoding error RMS up to "
                              f"{max(rep['rms']):.1e}, max {max(rep['max']):.1e} of the diagonal; "
                              f"{rep['cage_vertices']} cage vertices for {rep['mesh_vertices']} "
                              f"({100 * (1 - rep['reduction']):.1f}% reduction)")
        return {"FINISHED"}


class _EditOperator(_OnMesh):
    keyframe: BoolProperty(name="Insert Keyframe", description="Key the value at the current frame",
                           default=False)

    def _set(self, context, name, value):
        cage = context.active_object
        mod, tree = capture.ensure_edit_modifier(cage)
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
        mod, tree = capture.ensure_edit_modifier(cage)
        mod[nodes.input_identifier(tree, "Axis")] = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}[self.axis]
        if self.pivot == "CURSOR":
            mod[nodes.input_identifier(tree, "Pivot")] = tuple(cage.matrix_world.inverted() @ context.scene.cursor.location)
        cage, mod = self._set(context, "Stretch", self.stretch)
        vol = capture.volume_change(context, cage, mod)
        self.report({"INFO"}, f"Stretch {self.stretch:g} along {self.axis}" + (f": {vol}" if vol else ""))
        return {"FINISHED"}


class OBJECT_OT_stokes_cage_exaggerate(_EditOperator, bpy.types.Operator):
    """Exaggerate (factor > 1) or damp (< 1) the cage motion about its average pose over the fitted frames"""

    bl_idname = "object.stokes_cage_exaggerate"
    bl_label = "Exaggerate Motion"
    bl_options = {"REGISTER", "UNDO"}

    factor: FloatProperty(name="Factor", default=1.5, min=0.0, max=10.0)

    def execute(self, context):
        if names.MEAN_ATTRIBUTE not in context.active_object.data.attributes:
            return self.no_motion(context.active_object)
        self._set(context, "Exaggerate", self.factor)
        self.report({"INFO"}, f"Cage motion scaled by {self.factor:g} about its average pose")
        return {"FINISHED"}


class OBJECT_OT_stokes_cage_smooth_motion(_OnMesh, bpy.types.Operator):
    """Smooth the fitted cage trajectory over time (Gaussian, sigma in frames): removes capture jitter"""

    bl_idname = "object.stokes_cage_smooth_motion"
    bl_label = "Smooth Cage Motion"
    bl_options = {"REGISTER", "UNDO"}

    sigma: FloatProperty(name="Sigma (frames)", description="Width of the Gaussian over time: jitter shorter than "
                         "this is smoothed away", default=1.5, min=0.1, max=50.0)

    def execute(self, context):
        cage = context.active_object
        frames, co = shapekeys.read_frame_keys(cage, names.CAGE_KEYS)
        if len(frames) < 2:
            return self.no_motion(cage, f" ('{names.CAGE_KEYS} <frame>' shape keys)")
        smooth = core.smooth_trajectory(co, self.sigma)
        with scene_io.object_mode(context):  # shape keys written in Edit Mode would be lost on leaving it
            shapekeys.set_frame_keys(cage, names.CAGE_KEYS, smooth)
            if names.MEAN_ATTRIBUTE in cage.data.attributes:
                capture.set_mean_pose(cage, smooth.mean(axis=0))
        moved = float(np.abs(smooth - co).max())
        self.report({"INFO"}, f"Smoothed {len(frames)} frames (largest change {moved:.3g})")
        return {"FINISHED"}


classes = (OBJECT_OT_stokes_cage_generate, OBJECT_OT_stokes_cage_fit_sequence, OBJECT_OT_stokes_cage_squash_stretch,
           OBJECT_OT_stokes_cage_exaggerate, OBJECT_OT_stokes_cage_smooth_motion)
