"""Bake the live deformation over a frame range: shape keys, a PC2 cache, or an armature with fitted skin
weights for game engines (the fit runs in the worker thread)."""
import bpy
import numpy as np
from bpy.props import EnumProperty, IntProperty, StringProperty

from .. import bake, core, rig, scene_io, storage, worker
from .frame_range import BoundMeshFrameRange


class OBJECT_OT_stokes_cage_bake(BoundMeshFrameRange, worker.Worker, bpy.types.Operator):
    """Bake the live cage deformation of the active mesh over a frame range (shape keys or a PC2 cache)"""

    bl_idname = "object.stokes_cage_bake"
    bl_label = "Bake Cage Deformation"
    bl_options = {"REGISTER", "UNDO"}
    verb = "fitting skin weights"

    target: EnumProperty(name="Target", items=[
        ("SHAPE_KEYS", "Shape Keys", "One shape key per frame, keyed"),
        ("CACHE", "Point Cache", "A PC2 file played by a Mesh Cache modifier"),
        ("ARMATURE", "Armature", "A rig (one bone per cage vertex, or rigid bones within a bone budget), keyed per "
         "frame, and fitted skin weights (vertex groups): exports to glTF and FBX for game engines")],
        default="SHAPE_KEYS")
    filepath: StringProperty(name="Cache File", subtype="FILE_PATH", default="//stokes_cage.pc2")
    cage: StringProperty(name="Cage", description="Armature target: the binding to bake (its cage's name; "
                         "empty: the first). Shape keys and caches bake what the mesh shows, every binding")
    max_influences: IntProperty(name="Influences", description="Bones per vertex for the armature bake "
                                "(game engines take 4, some 8)", default=4, min=1, max=16)
    max_bones: IntProperty(name="Bone Budget", description="Armature target: at most this many bones, the root "
                           "included, each rotating and moving (rigid bones fitted to the deformation); 0: one "
                           "translating bone per cage vertex", default=0, min=0, max=1024)

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "target")
        row = layout.row(align=True)
        row.prop(self, "frame_start")
        row.prop(self, "frame_end")
        if self.target == "CACHE":
            layout.prop(self, "filepath")
        elif self.target == "ARMATURE":
            layout.prop(self, "max_influences")
            layout.prop(self, "max_bones")

    def prepare(self, context):
        obj = self._obj = context.active_object
        if self.frame_end < self.frame_start:
            return "End frame is before start frame"
        if obj.type != "MESH":
            return (f"{obj.name} is a {obj.type.replace('GREASEPENCIL', 'Grease Pencil').title()} object: a bake writes "
                    "shape keys, a PC2 cache or an armature's vertex groups, which only meshes hold (its live "
                    "deformer renders without the add-on as it is)")
        meta = self._meta = storage.metadata(obj, self.cage or None)
        if meta is None:
            return f"{obj.name} is not bound to '{self.cage}'"
        mod = self._mod = obj.modifiers.get(meta.get("modifier", ""))
        if mod is None:
            return "The Stokes Cage modifier is missing: rebind first"
        self._fit = None
        if self.target == "ARMATURE":
            return self._prepare_armature(obj, meta, mod)
        return None

    def _prepare_armature(self, obj, meta, mod):
        problem = storage.binding_problem(obj, meta)
        if problem:
            return f"{obj.name}: {problem}"
        self._cage = bpy.data.objects[meta["cage"]]
        # Face terms (Green coordinates) are not linear in the cage: the fit gets the binding's own offsets
        # per frame (work), and its vertex terms only for its pull.
        self._faces = storage.read_face_terms(obj, meta)
        weights = self._weights = storage.read_dense_weights(obj, meta)
        self._rest = rig.bind_rest_cage(obj, meta, weights)
        # The deformer's Strength and Mask scale its offsets: scaled rows put the rest on the static bone.
        self._gain = rig.deformer_gain(obj, mod)
        self._scaled = weights * self._gain[:, None]
        self._points = scene_io.mesh_points(obj)
        return None

    def read(self, context):
        # Frame by frame between Esc checks: every frame evaluates the deformer. The armature bake reads the
        # cage; the others what the mesh shows. Everything is read before anything is written: adding shape
        # keys inside the loop would slow every frame_set.
        obj = self._obj
        if self.target == "ARMATURE":
            frame = lambda f: scene_io.evaluated_cage_points(context, obj, self._cage)  # noqa: E731
        else:
            frame = scene_io.evaluated_positions_reader(context, obj)
        self._read = []
        return scene_io.frames_read(context, self.frame_start, self.frame_end, frame, self._read)

    def work(self, progress):
        if self.target != "ARMATURE":
            self._frames = np.array(self._read, dtype=np.float32)   # writing them is apply's
            return
        self._cages = np.array(self._read)
        targets = None
        if self._faces is not None:
            phi, faces = self._weights, self._faces
            rest_faces = faces.vectors(self._rest)
            targets = np.stack([phi @ (c - self._rest) + faces.weights @ (faces.vectors(c) - rest_faces)
                                for c in self._cages]) * self._gain[None, :, None]
        self._fit = core.fit_skinning(self._scaled, self._cages, self._rest, max_influences=self.max_influences,
                                    static_bone=True, rest_points=self._points, progress=progress,
                                    max_bones=self.max_bones or None, targets=targets)

    def report_failure(self, error):
        if isinstance(error, ValueError):   # a frame whose vertex count differs: a modifier adds or removes some
            error = f"{error}; only deformations can be baked"
        self.report({"ERROR"}, f"{self._obj.name}: {error}")

    def apply(self, context):
        obj = self._obj
        if self.target == "ARMATURE":
            baked = bake.install_rig(context, obj, self._meta, self._mod, self._meta["cage"], self._rest, self._cages,
                                     self.frame_start, self.frame_end, self._fit, self.max_influences)
            report = self._fit.report
            self.report({"INFO"}, f"Baked {len(self._cages)} frames of {obj.name} to {baked['rig']} "
                                  f"({len(baked['groups'])} bones, {self.max_influences} per vertex): RMS "
                                  f"{report['rms_all']:.1e}, max {report['max_all']:.1e} of the diagonal")
            return {"FINISHED"}
        bake.switch_off_deformers(obj)
        if self.target == "CACHE":
            bake.bake_cache(obj, self.filepath, self._frames, self.frame_start)
        else:
            bake.bake_shape_keys(obj, self._frames, self.frame_start)
        self.report({"INFO"}, f"Baked {len(self._frames)} frames of {obj.name}")
        return {"FINISHED"}


classes = (OBJECT_OT_stokes_cage_bake,)
