"""Bind (in a worker thread: progress, Esc, nothing written unless every mesh bound), Cancel, Unbind."""
import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from .. import binding, core, scene_io, storage, storages, worker

# Menus, defaults and ranges come from the core's own tables (native/src/method.rs, options.rs): a method
# or a choice added there shows up here with nothing to copy.
METHODS = core.enum_items(core.METHODS)
BOUNDARY = core.enum_items(core.OPTIONS["boundary"]["choices"])
OUTSIDE = core.enum_items(core.OPTIONS["outside"]["choices"])


def _option(name):
    o = core.OPTIONS[name]
    return dict(name=o["label"], description=o["description"])


class OBJECT_OT_stokes_cage_cancel(bpy.types.Operator):
    """Cancel the running bind (nothing is written)"""

    bl_idname = "object.stokes_cage_cancel"
    bl_label = "Cancel Bind"

    def execute(self, context):
        worker.request_cancel()
        return {"FINISHED"}


class OBJECT_OT_stokes_cage_bind(worker.Worker, bpy.types.Operator):
    """Bind the selected objects (meshes, curves, point clouds, Grease Pencil) to the active cage (projected harmonic coordinates by default, or Stokes)"""

    bl_idname = "object.stokes_cage_bind"
    bl_label = "Bind to Cage"
    bl_options = {"REGISTER", "UNDO"}
    verb = "binding"

    method: EnumProperty(name="Coordinates", items=METHODS, default=METHODS[0][0])
    resolution: IntProperty(**_option("resolution"), **core.value_range("resolution"))
    tolerance: FloatProperty(**_option("tol"), **core.value_range("tol"), precision=12)
    boundary: EnumProperty(**_option("boundary"), items=BOUNDARY, default=BOUNDARY[0][0])
    storage: EnumProperty(name="Storage", items=storages.menu(), default=storages.DEFAULT.tag)
    top_k: IntProperty(name="Top K", description="Weights kept per vertex with top-k storage",
                       default=16, min=4, max=32)
    outside: EnumProperty(**_option("outside"), items=OUTSIDE, default=OUTSIDE[0][0])

    # The properties the panel shows only where the method takes that core option (storage, top_k and
    # outside are always shown).
    _per_method = {"resolution": "resolution", "tolerance": "tol", "boundary": "boundary"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "method")
        info = core.method_info(self.method)
        layout.label(text=info["when"], icon="INFO")
        applies = info["options"]   # only what changes this method's weights
        for prop, option in self._per_method.items():
            if option in applies:
                layout.prop(self, prop)
        layout.prop(self, "storage")
        for prop in storages.get(self.storage).options:
            layout.prop(self, prop)
        layout.prop(self, "outside")

    @classmethod
    def poll(cls, context):
        cage = context.active_object
        kinds = storages.object_types()
        return (cage is not None and cage.type == "MESH"
                and any(o.type in kinds and o != cage for o in context.selected_objects))

    def prepare(self, context):
        cage = context.active_object
        info = core.method_info(self.method)
        kind = storages.for_bind(self.storage, info, self.outside)
        kwargs = dict(method=self.method.lower(), resolution=self.resolution, boundary=self.boundary.lower(),
                      tol=self.tolerance, outside=self.outside.lower(),   # the core's names: lower-case
                      form=kind.form(info))
        targets = [o for o in context.selected_objects if o != cage and o.type in storages.object_types()]
        cannot = [o.name for o in targets if o.type not in kind.object_types]
        if cannot:
            return (f"{', '.join(cannot)}: {kind.label} storage binds meshes only; bind them with Field storage "
                    "(the default; it takes Projected Harmonic, Harmonic, Stokes or Green coordinates with outside Deform)")
        for o in targets:
            why = scene_io.unbindable(o) or (None if scene_io.point_count(o) else f"'{o.name}' has no points to bind")
            if why:
                return why
        self._jobs = []
        if kind.per_cage:
            self._jobs.append(storages.field.FieldJob(context, cage, targets, kwargs, self._options()))
            return None
        for obj in targets:
            co, faces = scene_io.evaluated_cage_local(context, obj, cage)
            self._jobs.append(binding.BindJob(obj, cage, scene_io.mesh_points(obj), co, faces, kwargs, kind.tag))
        return None

    def _options(self) -> dict:
        return dict(method=self.method, resolution=self.resolution, boundary=self.boundary,
                    tolerance=self.tolerance, storage=self.storage, top_k=self.top_k, outside=self.outside)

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
        binding.apply_all(self._jobs, self._options())
        for j in self._jobs:
            for w in j.warnings:
                self.report({"WARNING"}, f"{j.obj.name}: {w}")
        secs = sum(j.seconds for j in self._jobs)
        count = sum(len(j.objects) for j in self._jobs)
        self.report({"INFO"}, f"Bound {count} object(s) to {context.active_object.name} in {secs:.1f} s")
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
