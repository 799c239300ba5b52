"""Bake to a game-engine skeleton: the rig reproduces the live deformer, carries at most k non-negative
weights per vertex, survives glTF and FBX round trips, and Unbind and undo take it all away."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import stokes_cage as sc  # noqa: E402

from helpers import (blob_scene, clean_scene, draw_panel, evaluated_positions, key_cage_poses, mesh_object,  # noqa: E402
                     select_for_bind, undo_context)


def world_positions(ob):
    m = np.array(ob.matrix_world)
    return evaluated_positions(ob) @ m[:3, :3].T + m[:3, 3]


def frames_of(ob, frames, world=True):
    out = []
    for f in frames:
        bpy.context.scene.frame_set(f)
        out.append(world_positions(ob) if world else evaluated_positions(ob))
    bpy.context.scene.frame_set(frames[0])
    return np.array(out)


def our_groups(mesh, prefix):
    """Per vertex: {group name: weight} of the groups the bake made."""
    names = {g.index: g.name for g in mesh.vertex_groups if g.name.startswith(prefix)}
    return [{names[g.group]: g.weight for g in v.groups if g.group in names} for v in mesh.data.vertices]


def bake_rig(mesh, start, end, k, max_bones=0):
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_bake(target="ARMATURE", frame_start=start, frame_end=end,
                                           max_influences=k, max_bones=max_bones) == {"FINISHED"}
    return bpy.data.objects[mesh["stokes_cage"]["rig"]["rig"]]


@pytest.fixture()
def blob(extension):
    return blob_scene()


@pytest.mark.parametrize("storage_kind", ["DENSE", "GRID", "GREEN"])
def test_armature_bake_on_a_primitive_reproduces_the_live_deformer(blob, storage_kind):
    """Green coordinates, not linear in the cage, are fitted to their own deformed frames (their face terms
    included); the last check's truncated weights are then their vertex terms alone."""
    mesh, cage = blob
    select_for_bind(mesh, cage)
    kind = dict(method="GREEN", outside="FIXED") if storage_kind == "GREEN" else dict(storage=storage_kind)
    assert bpy.ops.object.stokes_cage_bind(resolution=24, **kind) == {"FINISHED"}
    frames = [1, 2, 3, 4]
    live = frames_of(mesh, frames, world=False)
    rig = bake_rig(mesh, 1, 4, k=4)
    assert rig.type == "ARMATURE" and rig.name == "Box Rig" and mesh.parent == rig
    assert len(rig.data.bones) == len(cage.data.vertices) + 1          # one per cage vertex and the root
    assert not mesh.modifiers["StokesCage Box"].show_viewport           # switched off, not removed
    assert [m.type for m in mesh.modifiers] == ["NODES", "ARMATURE"]
    assert any(str(t).startswith("Rig Box Rig: 4 bones per vertex") for t in draw_panel(mesh))
    baked = frames_of(mesh, frames, world=False)
    diag = np.linalg.norm(live[0].max(0) - live[0].min(0))
    err = np.linalg.norm(baked - live, axis=2) / diag
    meta = mesh["stokes_cage"]["rig"]
    # The bake's own report (mesh-local space, like this check) says the same.
    assert abs(np.sqrt((err ** 2).mean()) - meta["rms"]) < 1e-4 and abs(err.max() - meta["max"]) < 1e-4
    assert err[0].max() < 1e-5                                          # the rest frame is exact
    groups = our_groups(mesh, "Box.")
    assert all(0 < len(g) <= 4 for g in groups)
    sums = np.array([sum(g.values()) for g in groups])
    assert np.abs(sums - 1).max() < 1e-5 and min(min(g.values()) for g in groups) > 0
    # The rig is exactly linear blend skinning of those groups with bones that follow the cage vertices.
    from bl_ext.user_default.stokes_cage import scene_io, storage
    rest = np.array(list(mesh["stokes_cage"]["rest_cage"])).reshape(-1, 3)
    cages = np.array(scene_io.read_frames(bpy.context, 1, 4, lambda f: scene_io.evaluated_cage_points(bpy.context, mesh, cage)))
    names = [b.name for b in rig.data.bones if b.name != "Box.root"]
    assert names == [f"Box.{j:03d}" for j in range(len(cage.data.vertices))]
    dense = np.array([[g.get(n, 0.0) for n in names] for g in groups])
    skinned = live[0] + np.einsum("nj,fjd->fnd", dense, cages - rest[None])
    assert np.abs(skinned - baked).max() < 1e-5 * diag
    # Fitted weights beat the dense weights cut to their 4 largest (what a naive export would do).
    w = storage.read_dense_weights(mesh.data, dict(mesh["stokes_cage"]))
    top = np.argsort(-w, axis=1)[:, :4]
    cut = np.zeros_like(w)
    np.put_along_axis(cut, top, np.take_along_axis(w, top, 1), 1)
    cut /= cut.sum(1, keepdims=True)
    truncated = np.linalg.norm(live[0] + np.einsum("nj,fjd->fnd", cut, cages - rest[None]) - live, axis=2) / diag
    assert np.sqrt((err ** 2).mean()) < 0.7 * np.sqrt((truncated ** 2).mean()), (err, truncated)


def test_a_rig_within_a_bone_budget_rotates_its_bones_and_reproduces_its_fit(blob):
    """max_bones=6: six bones (the root among them), each keyed with a rotation and a location, readable
    names; the rig plays exactly the fit's linear blend skinning, within the fit's reported error of the
    live deformer, and the rest frame is exact."""
    mesh, cage = blob
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=24) == {"FINISHED"}
    frames = [1, 2, 3, 4]
    live = frames_of(mesh, frames, world=False)
    rig = bake_rig(mesh, 1, 4, k=3, max_bones=6)
    assert len(rig.data.bones) == 6 and "Box.root" in rig.data.bones
    from bl_ext.user_default.stokes_cage.rig import BANDS
    for b in [b for b in rig.data.bones if b.name != "Box.root"]:
        cage_name, band, number, *side = b.name.split(".")
        assert cage_name == "Box" and band in BANDS and number.isdigit() and side in ([], ["L"], ["R"]), b.name
    bpy.context.scene.frame_set(3)
    turned = [pb for pb in rig.pose.bones if abs(pb.rotation_quaternion.angle) > 1e-3]
    assert turned, "a rigid rig's bones rotate"
    baked = frames_of(mesh, frames, world=False)
    diag = np.linalg.norm(live[0].max(0) - live[0].min(0))
    err = np.linalg.norm(baked - live, axis=2) / diag
    meta = mesh["stokes_cage"]["rig"]
    assert meta["bones"] == 6
    assert abs(np.sqrt((err ** 2).mean()) - meta["rms"]) < 1e-4 and abs(err.max() - meta["max"]) < 1e-4
    assert err[0].max() < 1e-5 and meta["rms"] < 2e-2
    groups = our_groups(mesh, "Box.")
    assert all(0 < len(g) <= 3 for g in groups) and min(min(g.values()) for g in groups) > 0
    assert np.abs(np.array([sum(g.values()) for g in groups]) - 1).max() < 1e-5


@pytest.mark.parametrize("max_bones", [0, 6])
def test_armature_bake_survives_gltf_and_fbx_round_trips(blob, tmp_path, max_bones):
    mesh, cage = blob
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=24) == {"FINISHED"}
    rig = bake_rig(mesh, 1, 4, k=4, max_bones=max_bones)
    frames = [1, 2, 3, 4]
    baked = frames_of(mesh, frames)
    diag = np.linalg.norm(baked[0].max(0) - baked[0].min(0))
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    rig.select_set(True)
    glb, fbx = tmp_path / "blob.glb", tmp_path / "blob.fbx"
    assert bpy.ops.export_scene.gltf(filepath=str(glb), export_format="GLB", use_selection=True,
                                     export_animations=True) == {"FINISHED"}
    assert bpy.ops.export_scene.fbx(filepath=str(fbx), use_selection=True, object_types={"ARMATURE", "MESH"},
                                    add_leaf_bones=False, bake_anim=True, bake_anim_simplify_factor=0.0) == {"FINISHED"}
    for path, load in ((glb, lambda p: bpy.ops.import_scene.gltf(filepath=p)),
                       (fbx, lambda p: bpy.ops.import_scene.fbx(filepath=p))):
        clean_scene()
        assert load(str(path)) == {"FINISHED"}
        imported = [o for o in bpy.data.objects if o.type == "MESH" and o.find_armature() is not None]
        assert len(imported) == 1, [o.name for o in bpy.data.objects]
        got = frames_of(imported[0], frames)
        # The importer may split vertices along seams: match each to the baked rest position it sits on.
        from mathutils import kdtree
        tree = kdtree.KDTree(len(baked[0]))
        for i, p in enumerate(baked[0]):
            tree.insert(p, i)
        tree.balance()
        nearest = [tree.find(p) for p in got[0]]
        assert max(d for _, _, d in nearest) < 1e-5 * diag
        order = np.array([i for _, i, _ in nearest])
        assert len(np.unique(order)) == len(baked[0])
        err = np.linalg.norm(got - baked[:, order], axis=2).max() / diag
        assert err < 1e-3, f"{path.suffix}: {err:.2e} of the diagonal"


def test_unbind_removes_the_rig_and_undo_restores_the_bake(blob):
    from bl_ext.user_default.stokes_cage import scene_io
    mesh, cage = blob
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    before = (np.array(mesh.matrix_world), mesh.parent, [m.name for m in mesh.modifiers], len(mesh.vertex_groups))
    live = frames_of(mesh, [1, 3])
    with undo_context():
        bpy.ops.ed.undo_push(message="bound")
        rig = bake_rig(mesh, 1, 4, k=4)
        rig_name = rig.name
        bpy.ops.ed.undo_push(message="Bake")
        bpy.ops.ed.undo()
        mesh = bpy.data.objects["Blob"]
        assert rig_name not in bpy.data.objects and "rig" not in mesh["stokes_cage"]
        assert mesh.parent is None and len(mesh.vertex_groups) == 0 and mesh.modifiers[0].show_viewport
        np.testing.assert_allclose(frames_of(mesh, [1, 3]), live, atol=1e-6)
    # Bake again (twice: the second replaces the first), then unbind: nothing of the bake is left.
    bake_rig(mesh, 1, 4, k=4)
    bake_rig(mesh, 1, 4, k=8)
    assert sum(o.type == "ARMATURE" for o in bpy.data.objects) == 1
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"}
    assert not any(o.type == "ARMATURE" for o in bpy.data.objects) and not bpy.data.armatures
    after = (np.array(mesh.matrix_world), mesh.parent, [m.name for m in mesh.modifiers], len(mesh.vertex_groups))
    np.testing.assert_allclose(after[0], before[0], atol=1e-6)
    assert after[1] is None and after[2] == [] and after[3] == 0
    assert scene_io.our_modifiers(mesh) == []


def test_armature_bake_of_the_armadillo_meets_the_engine_budget(extension, shipped):
    """The issue's figure: rest and 4 shipped poses, 4 influences, RMS <= 5e-3 and max <= 5e-2 of the diagonal."""
    clean_scene()
    mv, mf = sc.load_obj(shipped / "armadillo" / "mesh.obj")
    cv, cf = sc.load_obj(shipped / "armadillo" / "cage.obj")
    poses = [cv] + [sc.load_obj(p)[0] for p in sorted((shipped / "armadillo").glob("cage_deformed_*.obj"))[:4]]
    mesh, cage = mesh_object("Armadillo", mv, mf), mesh_object("Cage", cv, cf)
    key_cage_poses(cage, poses)
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=48) == {"FINISHED"}
    frames = list(range(1, 6))
    live = frames_of(mesh, frames, world=False)
    rig = bake_rig(mesh, 1, 5, k=4)
    baked = frames_of(mesh, frames, world=False)
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    err = np.linalg.norm(baked - live, axis=2) / diag
    rms, mx = np.sqrt((err ** 2).mean()), err.max()
    print(f"armadillo, 4 influences: RMS {rms:.2e}, max {mx:.2e} of the diagonal")
    assert rms <= 5e-3 and mx <= 5e-2
    assert len(rig.data.bones) == 111
    groups = our_groups(mesh, "Cage.")
    assert max(len(g) for g in groups) <= 4 and min(min(g.values()) for g in groups) >= 0
    assert np.abs(np.array([sum(g.values()) for g in groups]) - 1).max() < 1e-5


def test_strength_and_mask_bake_onto_the_static_root(blob):
    """A deformer at half strength and masked to one side: the rig reproduces it, the masked-out side rests
    on the root bone (which never moves)."""
    from bl_ext.user_default.stokes_cage import nodes
    mesh, cage = blob
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    co = np.array([v.co for v in mesh.data.vertices])
    left = np.flatnonzero(co[:, 0] < 0)
    group = mesh.vertex_groups.new(name="Left")
    group.add(left.tolist(), 1.0, "REPLACE")
    mod = mesh.modifiers[0]
    mod[nodes.input_identifier(mod.node_group, "Strength")] = 0.5
    ident = nodes.input_identifier(mod.node_group, "Mask")
    mod[ident + "_use_attribute"] = True
    mod[ident + "_attribute_name"] = "Left"
    mesh.update_tag()
    frames = [1, 2, 3, 4]
    live = frames_of(mesh, frames, world=False)
    right = np.setdiff1d(np.arange(len(co)), left)
    assert np.abs(live[:, right] - co[right]).max() < 1e-6 and np.abs(live[:, left] - co[left]).max() > 1e-2
    bake_rig(mesh, 1, 4, k=4)
    baked = frames_of(mesh, frames, world=False)
    diag = np.linalg.norm(co.max(0) - co.min(0))
    assert np.abs(baked - live).max() <= mesh["stokes_cage"]["rig"]["max"] * diag * 1.01 + 1e-6 * diag
    assert np.abs(baked[:, right] - co[right]).max() < 1e-5 * diag          # still, as the live deformer left them
    groups = our_groups(mesh, "Box.")
    assert all(g.get("Box.root", 0.0) == pytest.approx(1.0) for g in (groups[i] for i in right))
    assert all(g.get("Box.root", 0.0) < 0.75 for g in (groups[i] for i in left))


def test_a_binding_made_before_the_rest_cage_was_stored_still_bakes(blob):
    """Bindings from before this version have no rest cage in their metadata: it is recovered from the
    stored rest term Σ w c by least squares, and the rig matches the live deformer as closely."""
    mesh, cage = blob
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    stored = np.array(list(mesh["stokes_cage"]["rest_cage"])).reshape(-1, 3)
    del mesh["stokes_cage"]["rest_cage"]
    from bl_ext.user_default.stokes_cage import rig, storage
    meta = storage.metadata(mesh)
    recovered = rig.bind_rest_cage(mesh, meta, storage.read_dense_weights(mesh.data, meta))
    diag = np.linalg.norm(stored.max(0) - stored.min(0))
    assert np.abs(recovered - stored).max() < 1e-4 * diag        # float32 attributes limit it
    live = frames_of(mesh, [1, 2, 3, 4], world=False)
    bake_rig(mesh, 1, 4, k=4)
    baked = frames_of(mesh, [1, 2, 3, 4], world=False)
    assert np.abs(baked - live).max() <= mesh["stokes_cage"]["rig"]["max"] * np.linalg.norm(live[0].max(0) - live[0].min(0)) * 1.01 + 1e-5
