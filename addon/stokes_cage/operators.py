"""Operators: bind (modal, in a worker thread, cancellable), unbind, bake."""
import threading

import bpy
import numpy as np
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from . import nodes, rig, shapekeys, storage

METHODS = [("STOKES", "Stokes", "Biharmonic Stokes coordinates (smooth, exactly linearly precise)"),
           ("HARMONIC", "Harmonic", "Harmonic coordinates on the same grid (what Mesh Deform computes)"),
           ("MVC", "Mean Value", "Mean value coordinates: closed form, no grid, fastest")]
BOUNDARY = [("MVC", "Mean Value Slopes", "Exactly linearly precise: affine cage motions move the mesh affinely"),
            ("CLAMPED", "Clamped", "Zero slope at the cage (the paper's no-slip reading)")]


def _native():
    import stokes_cage as sc  # the bundled wheel (top-level package, not this add-on)
    return sc


def modifier_name(cage) -> str:
    return f"StokesCage {cage.name}"


def evaluated_cage_points(context, mesh_obj, cage_obj) -> np.ndarray:
    """Evaluated cage vertices (C, 3) in the mesh's local space, as the deformer's Object Info (relative)
    sees them."""
    ev = cage_obj.evaluated_get(context.evaluated_depsgraph_get())
    me = ev.data
    co = np.empty(len(me.vertices) * 3, dtype=np.float32)
    me.attributes["position"].data.foreach_get("vector", co)
    m = np.array(mesh_obj.matrix_world.inverted() @ ev.matrix_world)
    return co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]


def evaluated_cage_local(context, mesh_obj, cage_obj):
    """Cage vertices in the mesh's local space and the cage's faces (index lists)."""
    ev = cage_obj.evaluated_get(context.evaluated_depsgraph_get())
    return evaluated_cage_points(context, mesh_obj, cage_obj), [list(p.vertices) for p in ev.data.polygons]


def mesh_points(mesh_obj):
    me = mesh_obj.data
    co = np.empty(len(me.vertices) * 3, dtype=np.float64)
    me.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def our_modifiers(obj) -> list:
    """The Stokes Cage deformer modifiers on obj (dense or top-k tree)."""
    return [m for m in obj.modifiers if m.type == "NODES" and m.node_group is not None
            and m.node_group.name.startswith(nodes.TREE_NAME)]


def read_frames(context, frame_start: int, frame_end: int, read) -> list:
    """[read(frame) for every frame in the range], with progress; the current frame is restored."""
    scene, wm = context.scene, context.window_manager
    keep = scene.frame_current
    out = []
    wm.progress_begin(0, frame_end - frame_start + 1)
    try:
        for k, f in enumerate(range(frame_start, frame_end + 1)):
            scene.frame_set(f)
            out.append(read(f))
            wm.progress_update(k)
    finally:
        wm.progress_end()
        scene.frame_set(keep)
    return out


def evaluated_frames(context, obj, frame_start: int, frame_end: int) -> np.ndarray:
    """obj's evaluated vertex positions (its local space) for each frame, (F, N, 3) float32; the current
    frame is restored. Raises ValueError naming the first frame whose vertex count is not the mesh's."""
    n = len(obj.data.vertices)

    def read(f):
        ev = obj.evaluated_get(context.evaluated_depsgraph_get()).data
        if len(ev.vertices) != n:
            raise ValueError(f"frame {f} has {len(ev.vertices)} vertices, the template {n}: the sequence "
                             "must keep the template's topology")
        co = np.empty((n, 3), dtype=np.float32)
        ev.attributes["position"].data.foreach_get("vector", co.reshape(-1))
        return co

    return np.array(read_frames(context, frame_start, frame_end, read), dtype=np.float32).reshape(-1, n, 3)


def run_with_progress(context, work):
    """Runs work(progress) in a thread (the native core releases the GIL) while the main thread shows its
    progress; returns its result or raises its error."""
    wm = context.window_manager
    state = {"fraction": 0.0}

    def progress(f):
        state["fraction"] = f
        return True

    def run():
        try:
            state["result"] = work(progress)
        except Exception as e:  # re-raised on the main thread
            state["error"] = e

    thread = threading.Thread(target=run, daemon=True)
    wm.progress_begin(0, 100)
    try:
        thread.start()
        while thread.is_alive():
            thread.join(0.05)
            wm.progress_update(int(100 * state["fraction"]))
    finally:
        wm.progress_end()
    if "error" in state:
        raise state["error"]
    return state["result"]


def remove_binding(obj, meta=None) -> bool:
    """Removes one binding (``meta``: its modifier, attributes, metadata and what an armature bake added),
    or with None every binding and any stray modifier or attribute of ours. True if anything was there."""
    found = False
    for m in storage.bindings(obj) if meta is None else [meta]:
        if m.get("rig") is not None:
            _hand_over_rig(obj, m)
            rig.remove_rig(obj, dict(m["rig"]))
        mod = obj.modifiers.get(m.get("modifier", ""))
        if mod is not None and mod in our_modifiers(obj):
            obj.modifiers.remove(mod)
        if m["key"] in obj:
            del obj[m["key"]]
        found = True
        if meta is not None and obj.type == "MESH":
            storage.remove_weights(obj.data, m["prefix"])
    if meta is None:
        for mod in our_modifiers(obj):
            obj.modifiers.remove(mod)
            found = True
        if obj.type == "MESH" and storage.remove_weights(obj.data):
            found = True
    return found


def _hand_over_rig(obj, meta) -> None:
    """Before a binding's rig goes: a later binding's rig that hangs under it (each rig bake makes the mesh
    its child, so two rigs chain) takes over its parent, and with it what the mesh had before either."""
    going = dict(meta["rig"])
    for other in storage.bindings(obj):
        baked = other.get("rig")
        if other["key"] == meta["key"] or baked is None or baked.get("parent") != going["rig"]:
            continue
        child = bpy.data.objects.get(baked["rig"])
        if child is not None:
            world = child.matrix_world.copy()
            child.parent = bpy.data.objects.get(going["parent"]) if going["parent"] else None
            child.matrix_world = world
        stored = obj[other["key"]]["rig"]
        for key in ("parent", "parent_type", "parent_bone", "parent_inverse"):
            stored[key] = going[key]


def move_modifier(obj, mod, index: int) -> None:
    if hasattr(obj.modifiers, "move"):
        obj.modifiers.move(list(obj.modifiers).index(mod), index)
    else:  # Blender 4.2
        with bpy.context.temp_override(object=obj):
            bpy.ops.object.modifier_move_to_index(modifier=mod.name, index=index)


def apply_binding(obj, cage, weights, cage_local, options: dict) -> None:
    """Writes a binding to this cage: in place of an earlier binding to the same cage, else beside the
    mesh's other bindings (their offsets add), in the lowest free slot."""
    slot = storage.free_slot(obj, cage.name)
    old = storage.metadata(obj, cage.name)
    if old is not None:
        remove_binding(obj, old)
    prefix = storage.namespace(slot)
    topk = options.get("storage") == "TOPK"
    if topk:
        idx, w = storage.top_k(weights, options.get("top_k", 16))
        rest = np.einsum("nk,nkd->nd", w, cage_local[idx])
        storage.write_topk(obj.data, idx, w, rest, prefix)
    else:
        storage.write_weights(obj.data, weights, weights @ cage_local, prefix)
    tree = nodes.ensure_tree(topk)
    # After the mesh's other cage deformers, before anything else: it deforms the original vertices the
    # weights were computed for (the others only add offsets).
    position = max((list(obj.modifiers).index(m) + 1 for m in our_modifiers(obj)), default=0)
    mod = obj.modifiers.new(modifier_name(cage), "NODES")
    mod.node_group = tree
    mod[nodes.input_identifier(tree, "Cage")] = cage
    mod[nodes.input_identifier(tree, "Namespace")] = prefix
    if topk:
        mod[nodes.input_identifier(tree, "K")] = int(min(options.get("top_k", 16), weights.shape[1]))
    move_modifier(obj, mod, position)
    obj[storage.meta_key(slot)] = dict(format=storage.FORMAT, cage=cage.name, modifier=mod.name, prefix=prefix,
                                       mesh_vertices=len(obj.data.vertices), cage_vertices=int(weights.shape[1]),
                                       rest_cage=np.ascontiguousarray(cage_local, dtype=np.float64).ravel().tolist(),
                                       **options)


def compute(jobs, progress=None):
    """Runs every job's bind (in the calling thread). Raises the first error; writes nothing."""
    sc = _native()
    for j in jobs:
        j.result = sc.bind(j.cage_local, j.faces, j.points, progress=progress, **j.kwargs)


def apply_all(jobs, options: dict) -> None:
    """Writes the bindings, only once every job has a result: a cancelled or failed bind changes nothing."""
    if any(j.result is None for j in jobs):
        raise RuntimeError("not every mesh has bound; nothing was written")
    for j in jobs:
        apply_binding(j.obj, j.cage, j.result.weights, j.cage_local, options)


def select_problem(cage, message: str) -> bool:
    """Selects the edge or face an error names on the cage, for Edit Mode. True if it did."""
    import re
    me = cage.data
    m = re.search(r"edge \((\d+), (\d+)\)", message)
    f = re.search(r"face (\d+)", message)
    loop = re.search(r"through vertices ([\d, ]+)", message)
    if m is None and f is None:
        return False
    # Through the selection attributes: setting .select element by element creates them mid-iteration,
    # which crashed Blender 5.0.
    n_v, n_e, n_f = len(me.vertices), len(me.edges), len(me.polygons)
    sel_v, sel_e, sel_f = np.zeros(n_v, bool), np.zeros(n_e, bool), np.zeros(n_f, bool)
    if m is not None:
        a, b = int(m.group(1)), int(m.group(2))
        if max(a, b) >= n_v:
            return False
        sel_v[[a, b]] = True
        if loop is not None:  # the whole boundary loop of a hole
            ids = [int(x) for x in loop.group(1).replace(" ", "").split(",") if x]
            sel_v[[i for i in ids if i < n_v]] = True
        ev = np.empty(2 * n_e, dtype=np.int32)
        me.edges.foreach_get("vertices", ev)
        ev = ev.reshape(-1, 2)
        sel_e[sel_v[ev[:, 0]] & sel_v[ev[:, 1]]] = True
    else:
        i = int(f.group(1))
        if i >= n_f:
            return False
        sel_f[i] = True
        sel_v[list(me.polygons[i].vertices)] = True
    for name, domain, values in ((".select_vert", "POINT", sel_v), (".select_edge", "EDGE", sel_e),
                                 (".select_poly", "FACE", sel_f)):
        attr = me.attributes.get(name) or me.attributes.new(name, "BOOLEAN", domain)
        if attr.data_type != "BOOLEAN" or len(attr.data) != len(values):
            continue  # seen in 5.0 for .select_edge after from_pydata; selected vertices still show the edge
        attr.data.foreach_set("value", values.tolist())
    me.update()
    return True


_cancel_requested = False


class OBJECT_OT_stokes_cage_cancel(bpy.types.Operator):
    """Cancel the running bind (nothing is written)"""

    bl_idname = "object.stokes_cage_cancel"
    bl_label = "Cancel Bind"

    def execute(self, context):
        global _cancel_requested
        _cancel_requested = True
        return {"FINISHED"}


class _BindJob:
    """One mesh's bind, computed in a worker thread (the native core releases the GIL)."""

    def __init__(self, obj, cage, points, cage_local, faces, kwargs):
        self.obj, self.cage, self.points, self.cage_local, self.faces = obj, cage, points, cage_local, faces
        self.kwargs, self.result, self.error, self.fraction = kwargs, None, None, 0.0


class OBJECT_OT_stokes_cage_bind(bpy.types.Operator):
    """Bind the selected meshes to the active cage with Stokes coordinates"""

    bl_idname = "object.stokes_cage_bind"
    bl_label = "Bind to Cage"
    bl_options = {"REGISTER", "UNDO"}

    method: EnumProperty(name="Coordinates", items=METHODS, default="STOKES")
    resolution: IntProperty(name="Resolution", description="Grid cells along the cage's longest axis",
                            default=64, min=16, max=256)
    tolerance: FloatProperty(name="Tolerance", description="Relative residual of every solve",
                             default=1e-10, min=1e-14, max=1e-3, precision=12)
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

    @classmethod
    def poll(cls, context):
        cage = context.active_object
        return (cage is not None and cage.type == "MESH" and context.mode == "OBJECT"
                and any(o.type == "MESH" and o is not cage for o in context.selected_objects))

    def _jobs(self, context):
        cage = context.active_object
        kwargs = dict(method=self.method.lower(), resolution=self.resolution, boundary=self.boundary.lower(),
                      tol=self.tolerance, outside=self.outside.lower())
        jobs = []
        for obj in context.selected_objects:
            if obj.type != "MESH" or obj is cage:
                continue
            co, faces = evaluated_cage_local(context, obj, cage)
            jobs.append(_BindJob(obj, cage, mesh_points(obj), co, faces, kwargs))
        return jobs

    def _run(self, job, progress):
        try:
            compute([job], progress)
        except Exception as e:  # reported on the main thread
            job.error = e

    def _finish(self, context):
        failed = [j for j in self._jobs_list if j.error is not None]
        if failed:
            sc = _native()
            e = failed[0].error
            if isinstance(e, sc.Cancelled):
                self.report({"WARNING"}, "Bind cancelled; nothing was changed")
            else:
                hint = ""
                if select_problem(failed[0].cage, str(e)):
                    hint = " (selected on the cage: Tab into Edit Mode to see it)"
                self.report({"ERROR"}, f"{failed[0].obj.name}: {e}{hint}")
            return {"CANCELLED"}
        options = dict(method=self.method, resolution=self.resolution, boundary=self.boundary,
                       tolerance=self.tolerance, storage=self.storage, top_k=self.top_k, outside=self.outside)
        apply_all(self._jobs_list, options)
        for j in self._jobs_list:
            for w in j.result.report.get("warnings", []):
                self.report({"WARNING"}, f"{j.obj.name}: {w}")
        secs = sum(j.result.report.get("seconds", 0.0) for j in self._jobs_list)
        self.report({"INFO"}, f"Bound {len(self._jobs_list)} mesh(es) to {context.active_object.name} in {secs:.1f} s")
        return {"FINISHED"}

    def execute(self, context):
        self._jobs_list = self._jobs(context)
        for j in self._jobs_list:
            self._run(j, None)
            if j.error is not None:
                break
        return self._finish(context)

    def invoke(self, context, event):
        global _cancel_requested
        _cancel_requested = False
        self._jobs_list = self._jobs(context)
        self._cancel = False
        self._index = 0
        self._thread = None
        self._timer = context.window_manager.event_timer_add(0.1, window=context.window)
        context.window_manager.modal_handler_add(self)
        context.window_manager.progress_begin(0, 100)
        return {"RUNNING_MODAL"}

    def _start_next(self):
        job = self._jobs_list[self._index]

        def progress(f, job=job):
            job.fraction = f
            return not self._cancel

        self._thread = threading.Thread(target=self._run, args=(job, progress), daemon=True)
        self._thread.start()

    def _cleanup(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        wm.stokes_cage_progress = 0.0
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == "ESC" or _cancel_requested:
            self._cancel = True
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}
        if self._thread is None:
            self._start_next()
        if self._thread.is_alive():
            job = self._jobs_list[self._index]
            done = (self._index + job.fraction) / len(self._jobs_list)
            context.window_manager.progress_update(int(100 * done))
            context.window_manager.stokes_cage_progress = done
            for area in context.screen.areas if context.screen else []:
                if area.type == "VIEW_3D":
                    area.tag_redraw()
            if context.workspace is not None:
                context.workspace.status_text_set(f"Stokes Cage: binding {job.obj.name} {100 * job.fraction:.0f}% (Esc to cancel)")
            return {"RUNNING_MODAL"}
        job = self._jobs_list[self._index]
        self._index += 1
        if job.error is None and self._index < len(self._jobs_list):
            self._thread = None
            return {"RUNNING_MODAL"}
        self._cleanup(context)
        return self._finish(context)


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
        for o in context.selected_objects:
            if not self.cage:
                n += storage.is_bound(o) and remove_binding(o)
            elif storage.metadata(o, self.cage) is not None:
                n += remove_binding(o, storage.metadata(o, self.cage))
        if self.cage and n == 0:
            self.report({"ERROR"}, f"No selected mesh is bound to '{self.cage}'")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Unbound {n} mesh(es)" + (f" from {self.cage}" if self.cage else ""))
        return {"FINISHED"}


def write_pc2(path, frames: np.ndarray, start: int) -> None:
    import struct
    f, n, _ = frames.shape
    with open(path, "wb") as fh:
        fh.write(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, n, float(start), 1.0, f))
        fh.write(np.ascontiguousarray(frames, dtype="<f4").tobytes())


class OBJECT_OT_stokes_cage_bake(bpy.types.Operator):
    """Bake the live cage deformation of the active mesh over a frame range (shape keys or a PC2 cache)"""

    bl_idname = "object.stokes_cage_bake"
    bl_label = "Bake Cage Deformation"
    bl_options = {"REGISTER", "UNDO"}

    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=250)
    target: EnumProperty(name="Target", items=[
        ("SHAPE_KEYS", "Shape Keys", "One shape key per frame, keyed"),
        ("CACHE", "Point Cache", "A PC2 file played by a Mesh Cache modifier"),
        ("ARMATURE", "Armature", "A rig with one bone per cage vertex, keyed per frame, and fitted skin weights "
         "(vertex groups): exports to glTF and FBX for game engines")], default="SHAPE_KEYS")
    filepath: StringProperty(name="Cache File", subtype="FILE_PATH", default="//stokes_cage.pc2")
    cage: StringProperty(name="Cage", description="Armature target: the binding to bake (its cage's name; "
                         "empty: the first). Shape keys and caches bake what the mesh shows, every binding")
    max_influences: IntProperty(name="Influences", description="Bones per vertex for the armature bake "
                                "(game engines take 4, some 8)", default=4, min=1, max=16)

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

    @classmethod
    def poll(cls, context):
        o = context.active_object
        return o is not None and storage.is_bound(o)

    def invoke(self, context, event):
        self.frame_start, self.frame_end = context.scene.frame_start, context.scene.frame_end
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        obj = context.active_object
        if self.frame_end < self.frame_start:
            self.report({"ERROR"}, "End frame is before start frame")
            return {"CANCELLED"}
        meta = storage.metadata(obj, self.cage or None)
        if meta is None:
            self.report({"ERROR"}, f"{obj.name} is not bound to '{self.cage}'")
            return {"CANCELLED"}
        mod = obj.modifiers.get(meta.get("modifier", ""))
        if mod is None:
            self.report({"ERROR"}, "The Stokes Cage modifier is missing: rebind first")
            return {"CANCELLED"}
        if self.target == "ARMATURE":
            return self._bake_armature(context, obj, meta, mod)
        # Read every frame first, then write: adding shape keys inside the loop slows every frame_set.
        try:
            frames = evaluated_frames(context, obj, self.frame_start, self.frame_end)
        except ValueError:
            self.report({"ERROR"}, "A modifier changes the vertex count; only deformations can be baked")
            return {"CANCELLED"}
        for m in our_modifiers(obj):  # the bake holds every binding's offsets; the bindings stay
            m.show_viewport = m.show_render = False
        if self.target == "CACHE":
            path = bpy.path.abspath(self.filepath)
            write_pc2(path, frames, self.frame_start)
            cache = obj.modifiers.new("StokesCage Cache", "MESH_CACHE")
            cache.cache_format = "PC2"
            cache.filepath = self.filepath
            cache.frame_start = self.frame_start
        else:
            shapekeys.write_frame_keys(obj, "StokesCage", frames, self.frame_start)
        self.report({"INFO"}, f"Baked {len(frames)} frames of {obj.name}")
        return {"FINISHED"}

    def _bake_armature(self, context, obj, meta, mod):
        """Fits skin weights to the cage motion over the frame range and builds the rig (see rig.py)."""
        problem = storage.binding_problem(obj, meta)
        if problem:
            self.report({"ERROR"}, f"{obj.name}: {problem}")
            return {"CANCELLED"}
        cage = bpy.data.objects[meta["cage"]]
        weights = storage.read_dense_weights(obj.data, meta)
        rest = rig.bind_rest_cage(obj, meta, weights)
        # The deformer's Strength and Mask scale its offsets: scaled rows put the rest on the static bone.
        scaled = weights * rig.deformer_gain(obj, mod)[:, None]
        cages = np.array(read_frames(context, self.frame_start, self.frame_end,
                                     lambda f: evaluated_cage_points(context, obj, cage)))
        points = mesh_points(obj)
        sc = _native()
        try:
            idx, skin, report = run_with_progress(context, lambda progress: sc.fit_skinning(
                scaled, cages, rest, max_influences=self.max_influences, static_bone=True, rest_points=points,
                progress=progress))
        except sc.StokesCageError as e:
            self.report({"ERROR"}, f"{obj.name}: {e}")
            return {"CANCELLED"}
        if meta.get("rig") is not None:
            _hand_over_rig(obj, meta)
            rig.remove_rig(obj, dict(meta["rig"]))
        bake = rig.build_rig(context, obj, cage.name, rest, cages, self.frame_start, idx, skin)
        # Right after the live deformer, where its offsets were added: later modifiers still apply on top.
        move_modifier(obj, obj.modifiers[bake["modifier"]], list(obj.modifiers).index(mod) + 1)
        mod.show_viewport = mod.show_render = False  # the binding stays; the rig plays instead
        bake.update(frame_start=self.frame_start, frame_end=self.frame_end, influences=self.max_influences,
                    rms=report["rms_all"], max=report["max_all"])
        obj[meta["key"]]["rig"] = bake
        self.report({"INFO"}, f"Baked {len(cages)} frames of {obj.name} to {bake['rig']} ({len(bake['groups'])} "
                              f"bones, {self.max_influences} per vertex): RMS {report['rms_all']:.1e}, max "
                              f"{report['max_all']:.1e} of the diagonal")
        return {"FINISHED"}


classes = (OBJECT_OT_stokes_cage_bind, OBJECT_OT_stokes_cage_cancel, OBJECT_OT_stokes_cage_unbind,
           OBJECT_OT_stokes_cage_bake)
