"""Bind (in a worker thread: progress, Esc, nothing written unless every mesh bound), Cancel, Unbind."""
import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from .. import binding, scene_io, storage, worker

METHODS = [("PROJECTED_HARMONIC", "Projected Harmonic",
            "Harmonic coordinates made exactly affine: the smoothest deformation measured (bends and shears least)"),
           ("STOKES", "Stokes", "Biharmonic Stokes coordinates, the paper's method (exactly linearly precise)"),
           ("HARMONIC", "Harmonic", "Harmonic coordinates on the same grid (what Mesh Deform computes)"),
           ("MVC", "Mean Value", "Mean value coordinates: closed form, no grid, fastest")]
BOUNDARY = [("MVC", "Mean Value Slopes", "Exactly linearly precise: affine cage motions move the mesh affinely"),
            ("CLAMPED", "Clamped", "Zero slope at the cage (the paper's no-slip reading)"),
            ("FREE", "Free", "Nothing imposed on the cage faces, only the cage vertices (exact; one direct solve)")]


class OBJECT_OT_stokes_cage_cancel(bpy.types.Operator):
    """Cancel the running bind (nothing is written)"""

    bl_idname = "object.stokes_cage_cancel"
    bl_label = "Cancel Bind"

    def execute(self, context):
        worker.request_cancel()
        return {"FINISHED"}


class OBJECT_OT_stokes_cage_bind(worker.Worker, bpy.types.Operator):
    """Bind the selected meshes to the active cage (projected harmonic coordinates by default, or Stokes)"""

    bl_idname = "object.stokes_cage_bind"
    bl_label = "Bind to Cage"
    bl_options = {"REGISTER", "UNDO"}
    verb = "binding"

    method: EnumProperty(name="Coordinates", items=METHODS, default="PROJECTED_HARMONIC")
    resolution: IntProperty(name="Resolution", description="Grid cells along the cage's longest axis",
                            default=64, min=16, max=256)
    tolerance: FloatProperty(name="Tolerance", description="Relative residual of every solve",
                             default=1e-8, min=1e-14, max=1e-3, precision=12)  # stokes_cage.DEFAULT_TOL
    boundary: EnumProperty(name="Boundary Data", items=BOUNDARY, default="MVC")
    storage: EnumProperty(name="Storage", items=[("DENSE", "Dense", "Every weight (exact)"),
                                                 ("TOPK", "Top K", "The K largest weights per vertex, renormalised "
                                                  "(faster playback with many cage vertices)")], default="DENSE")
    top_k: IntProperty(name="Top K", description="Weights kept per vertex with top-k storage",
                       default=16, min=4, max=32)
    outside: EnumProperty(name="Outside Vertices", default="DEFORM", items=[
        ("DEFORM", "Deform", "Extend the weights outside the cage (finite, sum to one, continuous)"),
        ("FIXED", "Leave Fixed", "Vertices outside the cage do not move: the natural choice for a small cage "
         "over part of the mesh (a face, a hand), layered over a body cage"),
        ("REFUSE", "Refuse", "Stop with an error if any vertex lies outside the cage")])

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "method")
        if self.method != "MVC":
            layout.prop(self, "resolution")
            layout.prop(self, "tolerance")
        if self.method == "STOKES":
            layout.prop(self, "boundary")     # the other methods have no choice of boundary data
        layout.prop(self, "storage")
        if self.storage == "TOPK":
            layout.prop(self, "top_k")
        layout.prop(self, "outside")

    @classmethod
    def poll(cls, context):
        cage = context.active_object
        return (cage is not None and cage.type == "MESH"
                and any(o.type == "MESH" and o is not cage for o in context.selected_objects))

    def prepare(self, context):
        cage = context.active_object
        kwargs = dict(method=self.method.lower(), resolution=self.resolution, boundary=self.boundary.lower(),
                      tol=self.tolerance, outside=self.outside.lower())
        self._jobs = []
        for obj in context.selected_objects:
            if obj.type != "MESH" or obj is cage:
                continue
            co, faces = scene_io.evaluated_cage_local(context, obj, cage)
            self._jobs.append(binding.BindJob(obj, cage, scene_io.mesh_points(obj), co, faces, kwargs))
        return None

    def work(self, progress):
        binding.compute(self._jobs, progress)

    def status(self):
        k = min(int(self._fraction * len(self._jobs)), len(self._jobs) - 1)
        part = self._fraction * len(self._jobs) - k
        return f"Stokes Cage: binding {self._jobs[k].obj.name} {100 * part:.0f}% (Esc to cancel)"

    def report_failure(self, error):
        # The job that failed is the first without a result.
        job = next((j for j in self._jobs if j.result is None), self._jobs[0])
        hint = ""
        if scene_io.select_problem(job.cage, error):
            hint = " (selected on the cage: Tab into Edit Mode to see it)"
        self.report({"ERROR"}, f"{job.obj.name}: {error}{hint}")

    def apply(self, context):
        options = dict(method=self.method, resolution=self.resolution, boundary=self.boundary,
                       tolerance=self.tolerance, storage=self.storage, top_k=self.top_k, outside=self.outside)
        binding.apply_all(self._jobs, options)
        for j in self._jobs:
            for w in j.result.report.get("warnings", []):
                self.report({"WARNING"}, f"{j.obj.name}: {w}")
        secs = sum(j.result.report.get("seconds", 0.0) for j in self._jobs)
        self.report({"INFO"}, f"Bound {len(self._jobs)} mesh(es) to {context.active_object.name} in {secs:.1f} s")
        return {"FINISHED"}


class OBJECT_OT_stokes_cage_unbind(bpy.types.Operator):
    """Remove the Stokes Cage binding (modifier, weights and metadata) from the selected meshes"""

    bl_idname = "object.stokes_cage_unbind"
    bl_label = "Unbind from Cage"
    bl_options = {"REGISTER", "UNDO"}

    cage: StringProperty(name="Cage", description="Remove only the binding to this cage (empty: every binding)")

    @classmethod
    def poll(cls, context):
        return any(storage.is_bound(o) for o in context.selected_objects)

    def execute(self, context):
        n = 0
        with scene_io.object_mode(context):  # the mesh data it restores must not be Edit Mode's copy
            for o in context.selected_objects:
                if not self.cage:
                    n += storage.is_bound(o) and binding.remove_binding(o)
                elif storage.metadata(o, self.cage) is not None:
                    n += binding.remove_binding(o, storage.metadata(o, self.cage))
        if self.cage and n == 0:
            self.report({"ERROR"}, f"No selected mesh is bound to '{self.cage}'")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Unbound {n} mesh(es)" + (f" from {self.cage}" if self.cage else ""))
        return {"FINISHED"}


classes = (OBJECT_OT_stokes_cage_bind, OBJECT_OT_stokes_cage_cancel, OBJECT_OT_stokes_cage_unbind)
