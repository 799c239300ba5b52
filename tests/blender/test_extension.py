"""The extension end to end in headless Blender: bind, live deformer, unbind, bake, save and reopen."""
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import stokes_cage as sc  # noqa: E402

DATA = Path(__file__).resolve().parents[3] / "shared" / "data"


from helpers import (assert_bake_plays_back_live, evaluated_positions, key_cage_scale, mesh_object,  # noqa: E402
                     picture, select_for_bind, set_cage, undo_context)


def snapshot(ob):
    me = ob.data
    co = np.empty(len(me.vertices) * 3, dtype=np.float32)
    me.vertices.foreach_get("co", co)
    return (co.tobytes(), sorted(a.name for a in me.attributes), [m.name for m in ob.modifiers], sorted(ob.keys()))


def test_extension_is_enabled(extension):
    import addon_utils
    assert addon_utils.check(extension) == (True, True)


def test_live_deformer_matches_native_deform_for_every_pose(armadillo, data):
    mesh, cage, mv, cv, cf = armadillo
    # Give the cage its own object transform A on top of the mesh's (its data pre-multiplied by A^-1, so
    # it still encloses the mesh): the bind and the deformer must both work in the mesh's local space.
    from mathutils import Matrix
    A = Matrix.Translation((0.4, -0.2, 0.1)) @ Matrix.Rotation(0.7, 4, "Z") @ Matrix.Scale(1.7, 4)
    Ainv = np.array(A.inverted())

    def to_cage_data(points):
        return points @ Ainv[:3, :3].T + Ainv[:3, 3]

    cage.matrix_world = mesh.matrix_world @ A
    set_cage(cage, to_cage_data(cv))
    bpy.context.view_layer.update()
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=32, storage="GRID") == {"FINISHED"}   # per vertex
    assert mesh.modifiers[0].type == "NODES" and mesh.modifiers[0].name == "StokesCage Cage"
    meta = dict(mesh["stokes_cage"])
    assert meta["cage_vertices"] == len(cv) and meta["mesh_vertices"] == len(mv)
    from bl_ext.user_default.stokes_cage import storage
    assert meta["storage"] == "GRID"
    w = storage.read_dense_weights(mesh.data, storage.metadata(mesh))  # interpolated from the grid nodes
    np.testing.assert_allclose(w.sum(1), 1.0, atol=1e-5)
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    # Rest pose: the deformer leaves the mesh where it was.
    assert np.abs(evaluated_positions(mesh) - mv).max() < 1e-5 * diag
    poses = sorted((data / "armadillo").glob("cage_deformed_*.obj"))
    assert len(poses) == 10
    for p in poses:
        pose = sc.load_obj(p)[0]  # in the mesh's local space
        set_cage(cage, to_cage_data(pose))
        expected = sc.deform(w, pose, rest_points=mv, rest_cage=cv)
        err = np.abs(evaluated_positions(mesh) - expected).max() / diag
        assert err < 1e-5, f"{p.name}: GN result off native deform by {err:.2e} of the diagonal"
        assert np.abs(expected - mv).max() > 1e-3 * diag


@pytest.mark.parametrize("method", ["PROJECTED_HARMONIC", "STOKES"])
def test_bind_in_blender_matches_the_native_bind_of_the_float64_data(armadillo, data, method):
    """The cage reaches the bind through float32 vertices and two object transforms; the weights move
    continuously with the cage, so the deformation still equals the one bound from the float64 files."""
    mesh, cage, mv, cv, cf = armadillo
    from mathutils import Matrix
    A = Matrix.Translation((0.4, -0.2, 0.1)) @ Matrix.Rotation(0.7, 4, "Z") @ Matrix.Scale(1.7, 4)
    Ainv = np.array(A.inverted())
    cage.matrix_world = mesh.matrix_world @ A
    set_cage(cage, cv @ Ainv[:3, :3].T + Ainv[:3, 3])
    bpy.context.view_layer.update()
    select_for_bind(mesh, cage)
    # Per-vertex storage binds in the mesh's space (the field binds in the cage's: test_field_storage.py).
    assert bpy.ops.object.stokes_cage_bind(resolution=48, method=method, storage="GRID") == {"FINISHED"}
    reference = sc.bind(cv, cf, mv, method=method.lower(), resolution=48).weights   # the float64 data, no transforms
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    for p in sorted((data / "armadillo").glob("cage_deformed_*.obj")):
        pose = sc.load_obj(p)[0]
        set_cage(cage, pose @ Ainv[:3, :3].T + Ainv[:3, 3])
        expected = sc.deform(reference, pose, rest_points=mv, rest_cage=cv)
        err = np.abs(evaluated_positions(mesh) - expected).max() / diag
        assert err < 1e-5, f"{p.name}: bound in Blender off the float64 bind by {err:.2e} of the diagonal"


def test_unbind_restores_the_mesh_bit_for_bit(armadillo):
    mesh, cage, *_ = armadillo
    before = snapshot(mesh)
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    assert snapshot(mesh) != before
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"}
    assert snapshot(mesh) == before


def test_failed_bind_leaves_the_mesh_unchanged(armadillo):
    mesh, cage, mv, cv, cf = armadillo
    open_cage = mesh_object("OpenCage", cv, cf[1:])
    open_cage.matrix_world = cage.matrix_world
    before = snapshot(mesh)
    select_for_bind(mesh, open_cage)
    with pytest.raises(RuntimeError, match="not closed"):
        bpy.ops.object.stokes_cage_bind(resolution=16)
    assert snapshot(mesh) == before


def test_bake_to_shape_keys_equals_the_live_result(armadillo):
    mesh, cage, mv, cv, cf = armadillo
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    # Animate the cage: a scale squash and a shape key that pulls one side.
    cage.shape_key_add(name="Basis")
    kb = cage.shape_key_add(name="Pull")
    co = cv.copy()
    co[cv[:, 0] > np.median(cv[:, 0])] += [10.0, 0.0, 5.0]
    kb.data.foreach_set("co", co.astype(np.float32).ravel())
    for f, v in ((1, 0.0), (4, 1.0)):
        kb.value = v
        kb.keyframe_insert("value", frame=f)
    key_cage_scale(cage, {1: (0.01, 0.01, 0.01), 4: (0.013, 0.013, 0.01)})
    assert_bake_plays_back_live(mesh, 1, 4)
    assert "stokes_cage" in mesh  # the live binding stays


def test_saved_file_evaluates_the_same_without_the_extension(armadillo, tmp_path, data):
    mesh, cage, mv, cv, cf = armadillo
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    set_cage(cage, sc.load_obj(data / "armadillo" / "cage_deformed_03.obj")[0])
    here = evaluated_positions(mesh)
    path = tmp_path / "bound.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    out = tmp_path / "positions.npy"
    script = textwrap.dedent(f"""
        import bpy, numpy as np, addon_utils
        bpy.ops.wm.open_mainfile(filepath={str(path)!r})
        assert not any(m.__name__.endswith("stokes_cage") for m in addon_utils.modules() if addon_utils.check(m.__name__)[1])
        ob = bpy.data.objects["Armadillo"]
        dg = bpy.context.evaluated_depsgraph_get()
        me = ob.evaluated_get(dg).data
        a = np.empty(len(me.vertices) * 3, dtype=np.float32)
        me.attributes["position"].data.foreach_get("vector", a)
        np.save({str(out)!r}, a.reshape(-1, 3))
    """)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "fresh_user"))
    subprocess.run([sys.executable, "-c", script], check=True, env=env, capture_output=True)
    there = np.load(out).astype(np.float64)
    np.testing.assert_array_equal(there, here)


def _render(scene, path):
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return picture(path)[..., :3]


def _stage(scene, target):
    from mathutils import Vector
    co = np.array([target.matrix_world @ v.co for v in target.data.vertices])
    lo, hi = co.min(0), co.max(0)
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (0.7, 0.2, 0.8)
    scene.collection.objects.link(sun)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = Vector(centre) + Vector((0.0, -3.0 * radius, 0.8 * radius))
    cam.rotation_euler = (Vector(centre) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 8
    scene.cycles.seed = 3
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 96, 72, 100


def test_rendered_frames_match_the_expected_geometry(armadillo, data, tmp_path):
    mesh, cage, mv, cv, cf = armadillo
    scene = bpy.context.scene
    cage.hide_render = True
    _stage(scene, mesh)
    unbound = _render(scene, tmp_path / "unbound.png")
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    rest = _render(scene, tmp_path / "rest.png")
    # The rest pose is the unbound mesh to float32 round-off: no pixel off by more than 0.05 (a few of the
    # PNG's levels, what a sub-ulp move of an edge can change in an anti-aliased pixel; 0.024 seen in
    # Blender for Windows under Wine, below 0.02 on Linux), the threshold the posed comparison below uses.
    assert np.abs(rest - unbound).max() < 0.05, "the rest pose must render like the unbound mesh"
    from bl_ext.user_default.stokes_cage import storage
    w = storage.read_weights(mesh.data, len(cv)).astype(np.float64)
    pose = sc.load_obj(data / "armadillo" / "cage_deformed_02.obj")[0]
    set_cage(cage, pose)
    posed = _render(scene, tmp_path / "posed.png")
    moved = np.abs(posed - rest).max(axis=2) > 0.05
    assert moved.mean() > 0.01, "the posed frame should differ where the cage moved"
    # The same picture from a plain mesh whose vertices were set to the expected positions.
    twin = mesh_object("Twin", sc.deform(w, pose, rest_points=mv, rest_cage=cv), [list(p.vertices) for p in mesh.data.polygons])
    twin.matrix_world = mesh.matrix_world
    mesh.hide_render = True
    expected = _render(scene, tmp_path / "expected.png")
    diff = np.abs(posed - expected).max(axis=2)
    assert (diff > 0.05).mean() < 0.002, f"posed render differs from the expected mesh in {(diff > 0.05).mean():.2%} of pixels"


def test_armature_and_shape_keys_on_the_cage_drive_the_mesh(armadillo):
    mesh, cage, mv, cv, cf = armadillo
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    from bl_ext.user_default.stokes_cage import storage
    w = storage.read_weights(mesh.data, len(cv)).astype(np.float64)
    # A shape key on the cage.
    cage.shape_key_add(name="Basis")
    kb = cage.shape_key_add(name="Lift")
    lifted = cv + np.where(cv[:, 2:3] > np.median(cv[:, 2]), [0.0, 0.0, 8.0], 0.0)
    kb.data.foreach_set("co", lifted.astype(np.float32).ravel())
    kb.value = 1.0
    # An armature bending the upper half of the cage.
    arm_data = bpy.data.armatures.new("Rig")
    rig = bpy.data.objects.new("Rig", arm_data)
    bpy.context.scene.collection.objects.link(rig)
    rig.matrix_world = cage.matrix_world
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    bone = arm_data.edit_bones.new("Bone")
    bone.head = (0.0, 0.0, float(np.median(cv[:, 2])))
    bone.tail = (0.0, 0.0, float(cv[:, 2].max()))
    bpy.ops.object.mode_set(mode="OBJECT")
    group = cage.vertex_groups.new(name="Bone")
    upper = [i for i in range(len(cv)) if cv[i, 2] > np.median(cv[:, 2])]
    group.add(upper, 1.0, "REPLACE")
    mod = cage.modifiers.new("Armature", "ARMATURE")
    mod.object = rig
    rig.pose.bones["Bone"].rotation_mode = "XYZ"
    rig.pose.bones["Bone"].rotation_euler = (0.5, 0.0, 0.0)
    bpy.context.view_layer.update()
    cage_now = evaluated_positions(cage)
    assert np.abs(cage_now - cv).max() > 5.0
    expected = sc.deform(w, cage_now, rest_points=mv, rest_cage=cv)
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    assert np.abs(evaluated_positions(mesh) - expected).max() < 1e-5 * diag


def test_top_k_storage_deforms_with_the_renormalised_sparse_weights(armadillo, data):
    mesh, cage, mv, cv, cf = armadillo
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC", storage="TOPK", top_k=8) == {"FINISHED"}
    names = {a.name for a in mesh.data.attributes}
    assert {f".sc_i_{j}" for j in range(8)} <= names and ".sc_w_0" not in names
    w = np.asarray(sc.bind(cv, cf, mv, method="mvc").weights)
    from bl_ext.user_default.stokes_cage.utils.topk import top_k
    idx, t = top_k(w, 8)
    sparse = np.zeros_like(w)
    np.put_along_axis(sparse, idx, t, axis=1)
    pose = sc.load_obj(data / "armadillo" / "cage_deformed_05.obj")[0]
    set_cage(cage, pose)
    expected = sc.deform(sparse, pose, rest_points=mv, rest_cage=cv)
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    assert np.abs(evaluated_positions(mesh) - expected).max() < 1e-5 * diag


def test_cancel_mid_bind_writes_nothing(armadillo):
    mesh, cage, *_ = armadillo
    from bl_ext.user_default.stokes_cage import binding, scene_io
    before = snapshot(mesh)
    co, faces = scene_io.evaluated_cage_local(bpy.context, mesh, cage)
    job = binding.BindJob(mesh, cage, scene_io.mesh_points(mesh), co, faces,
                             dict(method="stokes", resolution=48, boundary="mvc", tol=1e-10))
    seen = []

    def progress(f):
        seen.append(f)
        return f < 0.3  # the user presses Esc part-way through the solve

    with pytest.raises(sc.Cancelled):
        binding.compute([job], progress)
    assert max(seen) > 0.1
    with pytest.raises(RuntimeError, match="nothing was written"):
        binding.apply_all([job], {})
    assert snapshot(mesh) == before


def test_open_cage_error_selects_the_edge(armadillo):
    mesh, cage, mv, cv, cf = armadillo
    open_cage = mesh_object("OpenCage", cv, cf[1:])
    select_for_bind(mesh, open_cage)
    with pytest.raises(RuntimeError, match="selected on the cage"):
        bpy.ops.object.stokes_cage_bind(resolution=16)
    sel = [v.index for v in open_cage.data.vertices if v.select]
    assert set(sel) == set(cf[0]), "the hole's boundary loop (the missing triangle) is selected"


def test_strength_scales_the_offset_and_pc2_bake_plays_back(armadillo, data, tmp_path):
    mesh, cage, mv, cv, cf = armadillo
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    pose = sc.load_obj(data / "armadillo" / "cage_deformed_04.obj")[0]
    set_cage(cage, pose)
    full = evaluated_positions(mesh)
    from bl_ext.user_default.stokes_cage import nodes
    mod = mesh.modifiers[0]
    mod[nodes.input_identifier(mod.node_group, "Strength")] = 0.5
    mesh.data.update()
    half = evaluated_positions(mesh)
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    assert np.abs(half - (mv + 0.5 * (full - mv))).max() < 1e-5 * diag
    mod[nodes.input_identifier(mod.node_group, "Strength")] = 1.0
    mesh.data.update()
    # Animate the cage between rest and the pose, bake to a PC2 cache, and play it back.
    cage.shape_key_add(name="Basis")
    kb = cage.shape_key_add(name="Pose")
    kb.data.foreach_set("co", pose.astype(np.float32).ravel())
    set_cage(cage, cv)
    for f, v in ((1, 0.0), (3, 1.0)):
        kb.value = v
        kb.keyframe_insert("value", frame=f)
    scene = bpy.context.scene
    live = []
    for f in (1, 2, 3):
        scene.frame_set(f)
        live.append(evaluated_positions(mesh))
    bpy.context.view_layer.objects.active = mesh
    cache = tmp_path / "anim.pc2"
    assert bpy.ops.object.stokes_cage_bake(frame_start=1, frame_end=3, target="CACHE", filepath=str(cache)) == {"FINISHED"}
    assert cache.stat().st_size == 32 + 3 * len(mv) * 12
    assert mesh.modifiers[-1].type == "MESH_CACHE" and not mesh.modifiers[0].show_viewport
    for f in (1, 2, 3):
        scene.frame_set(f)
        assert np.abs(evaluated_positions(mesh) - live[f - 1]).max() < 1e-6 * diag


def test_rebind_is_asked_for_when_the_cage_changes(armadillo):
    mesh, cage, mv, cv, cf = armadillo
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    from bl_ext.user_default.stokes_cage import storage
    assert storage.binding_problem(mesh) is None
    import bmesh
    bm = bmesh.new()
    bm.from_mesh(cage.data)
    bmesh.ops.subdivide_edges(bm, edges=bm.edges[:3], cuts=1)
    bm.to_mesh(cage.data)
    bm.free()
    problem = storage.binding_problem(mesh)
    assert problem is not None and "rebind" in problem and str(len(cv)) in problem
    evaluated_positions(mesh)  # evaluating the stale binding must not crash


def test_undo_reverts_bind_unbind_and_bake(armadillo):
    """In background mode Blender makes no undo step after an operator by itself, so the steps the UI
    makes for operators with the UNDO flag are pushed here by hand; what is tested is that every change
    the operators make lives in undoable data and comes back exactly."""
    from bl_ext.user_default.stokes_cage.operators import bake, bind
    for op in (bind.OBJECT_OT_stokes_cage_bind, bind.OBJECT_OT_stokes_cage_unbind,
               bake.OBJECT_OT_stokes_cage_bake):
        assert {"REGISTER", "UNDO"} <= set(op.bl_options)
    mesh, cage, mv, cv, cf = armadillo
    before = snapshot(mesh)
    with undo_context():
        bpy.ops.ed.undo_push(message="scene built")
        select_for_bind(mesh, cage)
        assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
        bpy.ops.ed.undo_push(message="Bind to Cage")
        bound = snapshot(bpy.data.objects["Armadillo"])
        assert bound != before
        # Bake, then undo it: the shape keys go, the binding stays.
        bpy.context.view_layer.objects.active = bpy.data.objects["Armadillo"]
        assert bpy.ops.object.stokes_cage_bake(frame_start=1, frame_end=2) == {"FINISHED"}
        bpy.ops.ed.undo_push(message="Bake")
        assert bpy.data.objects["Armadillo"].data.shape_keys is not None
        bpy.ops.ed.undo()
        mesh = bpy.data.objects["Armadillo"]
        assert mesh.data.shape_keys is None and snapshot(mesh) == bound
        assert mesh.modifiers[0].show_viewport
        # Unbind, then undo it: the binding is back.
        bpy.ops.object.select_all(action="DESELECT")
        mesh.select_set(True)
        bpy.context.view_layer.objects.active = mesh
        assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"}
        bpy.ops.ed.undo_push(message="Unbind")
        assert snapshot(bpy.data.objects["Armadillo"]) == before
        bpy.ops.ed.undo()
        assert snapshot(bpy.data.objects["Armadillo"]) == bound
        # Undo the bind itself: the unbound mesh, bit for bit.
        bpy.ops.ed.undo()
        assert snapshot(bpy.data.objects["Armadillo"]) == before


def test_vertex_group_mask_limits_the_deformation(armadillo, data):
    mesh, cage, mv, cv, cf = armadillo
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    group = mesh.vertex_groups.new(name="Left")
    left = np.flatnonzero(mv[:, 0] < np.median(mv[:, 0]))
    group.add(left.tolist(), 1.0, "REPLACE")
    from bl_ext.user_default.stokes_cage import nodes
    mod = mesh.modifiers[0]
    ident = nodes.input_identifier(mod.node_group, "Mask")
    mod[ident + "_use_attribute"] = True
    mod[ident + "_attribute_name"] = "Left"
    mesh.data.update()
    set_cage(cage, sc.load_obj(data / "armadillo" / "cage_deformed_06.obj")[0])
    moved = np.linalg.norm(evaluated_positions(mesh) - mv, axis=1)
    right = np.setdiff1d(np.arange(len(mv)), left)
    assert moved[right].max() < 1e-4 and moved[left].max() > 1.0


def test_vertices_outside_a_tight_cage_refuse_or_stay_fixed(armadillo, data):
    mesh, cage, mv, cv, cf = armadillo
    centre = cv.mean(0)
    tight = centre + 0.8 * (cv - centre)  # shrunk: some of the mesh now pokes out
    set_cage(cage, tight)
    before = snapshot(mesh)
    select_for_bind(mesh, cage)
    with pytest.raises(RuntimeError, match="lie outside the cage"):
        bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC", outside="REFUSE")
    assert snapshot(mesh) == before
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC", outside="FIXED") == {"FINISHED"}
    out = sc.bind(tight, cf, mv, method="mvc").outside
    assert 0 < out.sum() < len(mv)
    set_cage(cage, tight * 1.1)
    moved = np.linalg.norm(evaluated_positions(mesh) - mv, axis=1)
    assert moved[out].max() < 1e-4 and moved[~out].max() > 1.0


def test_shape_keys_and_modifiers_on_the_mesh_and_format_versions(armadillo, data):
    mesh, cage, mv, cv, cf = armadillo
    # A shape key on the mesh (applied before modifiers) and a modifier after ours.
    mesh.shape_key_add(name="Basis")
    kb = mesh.shape_key_add(name="Bulge")
    bulged = mv * [1.02, 1.0, 1.0]
    kb.data.foreach_set("co", bulged.astype(np.float32).ravel())
    kb.value = 1.0
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    mesh.modifiers.new("Smooth", "SMOOTH").factor = 0.0  # below the deformer, a no-op deformation
    assert mesh.modifiers[0].name.startswith("StokesCage")
    from bl_ext.user_default.stokes_cage import storage
    w = storage.read_weights(mesh.data, len(cv)).astype(np.float64)
    pose = sc.load_obj(data / "armadillo" / "cage_deformed_07.obj")[0]
    set_cage(cage, pose)
    expected = bulged + sc.deform(w, pose - cv)  # offset form on top of the shape-keyed positions
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    assert np.abs(evaluated_positions(mesh) - expected).max() < 1e-5 * diag
    # A binding written by a newer format is detected and explained.
    meta = dict(mesh["stokes_cage"])
    meta["format"] = storage.FORMAT + 1
    mesh["stokes_cage"] = meta
    assert "newer" in storage.binding_problem(mesh)


def test_loose_vertices_and_open_meshes_bind(extension, data):
    bpy.ops.wm.read_homefile(use_empty=True)
    mv, mf = sc.load_obj(data / "cactus" / "mesh.obj")  # open, three pieces
    cv, cf = sc.load_obj(data / "cactus" / "cage.obj")
    loose = np.vstack([mv, mv.mean(0)])  # plus one vertex that belongs to no face
    mesh = mesh_object("Cactus", loose, mf)
    cage = mesh_object("CactusCage", cv, cf)
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=24) == {"FINISHED"}
    pose = sc.load_obj(data / "cactus" / "cage_deformed_01.obj")[0]
    set_cage(cage, pose)
    got = evaluated_positions(mesh)
    assert np.isfinite(got).all() and np.abs(got - loose).max() > 1e-3
