"""Artist tools: a cage vertex's influence shown on the mesh (stored weight, selection sum, live in Edit
Mode, gone without a trace when hidden, no change to geometry or render), and several cages layered on
one mesh (offsets add, unbinding one leaves the others exact, undo of each step)."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import stokes_cage as sc  # noqa: E402

from helpers import (blob_scene, clean_scene, draw_panel, evaluated_positions, mesh_object, picture, select_for_bind,  # noqa: E402
                     set_cage, undo_context)

INFLUENCE = "Stokes Influence"


def influence_values(mesh):
    out = np.empty(len(mesh.data.vertices), dtype=np.float32)
    mesh.data.attributes[INFLUENCE].data.foreach_get("value", out)
    return out.astype(np.float64)


def traces(mesh):
    """Everything the display could leave behind."""
    return ([a.name for a in mesh.data.attributes if a.name.startswith("Stokes Influence")],
            [m.name for m in mesh.data.materials if m is not None], [m.name for m in bpy.data.materials if "Stokes" in m.name],
            mesh.data.color_attributes.active_color.name if mesh.data.color_attributes.active_color else None)


def select_cage_vertices(cage, indices):
    import bmesh
    bm = bmesh.from_edit_mesh(cage.data)
    for v in bm.verts:
        v.select = v.index in indices
    bm.select_flush_mode()
    bmesh.update_edit_mesh(cage.data)
    bpy.context.view_layer.update()   # a depsgraph update, as a click in the viewport makes


@pytest.mark.parametrize("storage_kind", ["DENSE", "TOPK", "GRID", "GREEN"])
def test_influence_is_the_stored_weight_and_follows_the_selection(extension, storage_kind):
    from bl_ext.user_default.stokes_cage import influence, storage
    mesh, cage = blob_scene()
    select_for_bind(mesh, cage)
    # Green coordinates: grid storage (the default) with face terms; Show Influence shows their vertex terms.
    kind = dict(method="GREEN", outside="FIXED") if storage_kind == "GREEN" else dict(storage=storage_kind, top_k=6)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, **kind) == {"FINISHED"}
    stored = storage.metadata(mesh)
    assert stored["storage"] == ("GRID" if storage_kind == "GREEN" else storage_kind)
    assert ("cage_triangles" in stored) == (storage_kind == "GREEN")
    before, rest = traces(mesh), evaluated_positions(mesh)
    meta = storage.metadata(mesh)
    w = storage.read_dense_weights(mesh.data, meta)          # dense, or the top-k weights scattered back
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_show_influence(cage_vertex=5) == {"FINISHED"}
    assert np.abs(influence_values(mesh) - w[:, 5]).max() < 1e-6
    assert mesh.data.color_attributes.active_color.name == "Stokes Influence Color"
    assert mesh.data.materials[0].name == influence.MATERIAL        # the blob had no material
    # The ramp tells the signs apart: red where the weight is positive, blue where it is negative.
    col = np.empty(len(mesh.data.vertices) * 4, dtype=np.float32)
    mesh.data.attributes["Stokes Influence Color"].data.foreach_get("color", col)
    col = col.reshape(-1, 4)
    v = influence_values(mesh)
    assert np.all(col[v > 1e-3, 0] > col[v > 1e-3, 2]) and (v.min() >= -1e-3 or np.all(col[v < -1e-3, 2] > col[v < -1e-3, 0]))
    # The cage's Edit Mode selection, followed without another operator call.
    bpy.ops.object.select_all(action="DESELECT")
    cage.select_set(True)
    bpy.context.view_layer.objects.active = cage
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        select_cage_vertices(cage, {1, 4, 7})
        assert bpy.ops.object.stokes_cage_show_influence(cage_vertex=-1) == {"FINISHED"}
        assert np.abs(influence_values(mesh) - w[:, [1, 4, 7]].sum(1)).max() < 1e-6
        select_cage_vertices(cage, {2, 3, 20})
        assert np.abs(influence_values(mesh) - w[:, [2, 3, 20]].sum(1)).max() < 1e-6
        select_cage_vertices(cage, set())
        assert np.abs(influence_values(mesh)).max() == 0.0
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    assert np.array_equal(evaluated_positions(mesh), rest)     # no geometry changed
    assert bpy.ops.object.stokes_cage_hide_influence() == {"FINISHED"}
    assert traces(mesh) == before and not influence.is_shown(mesh)
    assert influence._follow not in bpy.app.handlers.depsgraph_update_post


def test_influence_renders_the_same_and_leaves_nothing_in_the_file(extension, tmp_path):
    from bl_ext.user_default.stokes_cage import influence
    mesh, cage = blob_scene()
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (1.0, -14.0, 0.5), (1.5708, 0.0, 0.0)
    scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.samples, scene.cycles.seed = 4, 3
    scene.render.resolution_x = scene.render.resolution_y = 48
    scene.frame_set(2)

    def render(name):
        scene.render.filepath = str(tmp_path / name)
        bpy.ops.render.render(write_still=True)
        return picture(tmp_path / name).ravel()

    plain = render("plain.png")
    bpy.context.view_layer.objects.active = mesh
    mesh.select_set(True)
    assert bpy.ops.object.stokes_cage_show_influence(cage_vertex=3) == {"FINISHED"}
    shown = render("shown.png")
    assert plain.std() > 0.01                                 # the blob is in the picture
    assert np.abs(shown - plain).max() < 1.5 / 255            # Cycles sees the default surface either way
    bpy.ops.object.stokes_cage_hide_influence()
    path = tmp_path / "after.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    with bpy.data.libraries.load(str(path)) as (src, _):
        assert influence.MATERIAL not in src.materials
    assert not any(a.name.startswith(INFLUENCE) for a in mesh.data.attributes)


def head_box(mv, fraction=0.25, margin=0.02):
    """An 8-vertex box cage around the top `fraction` of the mesh (by height), a little larger."""
    z = mv[:, 1]                                                 # the armadillo is y-up
    part = mv[z > z.max() - fraction * (z.max() - z.min())]
    lo, hi = part.min(0), part.max(0)
    pad = margin * np.linalg.norm(mv.max(0) - mv.min(0))
    lo, hi = lo - pad, hi + pad
    v = np.array([[(lo, hi)[(i >> a) & 1][a] for a in range(3)] for i in range(8)])
    f = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    return v, f


def body_and_head(data):
    """A clean scene: the armadillo, its cage ("Body") and a box around its head ("Head"):
    (mesh, body, head, (mv, mf), (cv, cf), (bv, bf), diagonal)."""
    clean_scene()
    mv, mf = sc.load_obj(data / "armadillo" / "mesh.obj")
    cv, cf = sc.load_obj(data / "armadillo" / "cage.obj")
    bv, bf = head_box(mv)
    mesh, body, head = mesh_object("Armadillo", mv, mf), mesh_object("Body", cv, cf), mesh_object("Head", bv, bf)
    return mesh, body, head, (mv, mf), (cv, cf), (bv, bf), np.linalg.norm(mv.max(0) - mv.min(0))


def test_two_cages_add_their_offsets_and_unbind_separately(extension, data):
    from bl_ext.user_default.stokes_cage import storage
    mesh, body, head, (mv, mf), (cv, cf), (bv, bf), diag = body_and_head(data)
    pose = sc.load_obj(data / "armadillo" / "cage_deformed_03.obj")[0]
    centre = bv.mean(0)
    head_pose = centre + (bv - centre) @ np.array([[1.2, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.9]]).T + [0.0, 0.02 * diag, 0.0]
    with undo_context():
        bpy.ops.ed.undo_push(message="scene")
        select_for_bind(mesh, body)
        assert bpy.ops.object.stokes_cage_bind(resolution=32) == {"FINISHED"}
        bpy.ops.ed.undo_push(message="bind body")
        select_for_bind(mesh, head)
        assert bpy.ops.object.stokes_cage_bind(resolution=24, outside="FIXED") == {"FINISHED"}
        bpy.ops.ed.undo_push(message="bind head")
        mesh = bpy.data.objects["Armadillo"]
        metas = storage.bindings(mesh)
        assert [(m["cage"], m["slot"], m["prefix"]) for m in metas] == [("Body", 0, ".sc_"), ("Head", 1, ".sc1_")]
        assert [m.name for m in mesh.modifiers] == ["StokesCage Body", "StokesCage Head"]
        drawn = draw_panel(mesh)
        assert "Bound to Body" in drawn and "Bound to Head" in drawn and "Unbind All" in drawn
        w_body = storage.read_dense_weights(mesh.data, metas[0])
        w_head = storage.read_dense_weights(mesh.data, metas[1])
        outside = np.abs(w_head).sum(1) == 0
        assert 0.5 < outside.mean() < 0.9                            # a local cage: most vertices left fixed
        set_cage(bpy.data.objects["Body"], pose)
        set_cage(bpy.data.objects["Head"], head_pose)
        bpy.ops.ed.undo_push(message="pose both cages")
        body_only = mv + w_body @ (pose - cv)
        both = body_only + w_head @ (head_pose - bv)
        assert np.abs(evaluated_positions(mesh) - both).max() < 1e-5 * diag
        assert np.abs(both - body_only)[~outside].max() > 1e-3 * diag   # the head cage does move the head
        # Unbind the head: the body's result, unchanged.
        bpy.ops.object.select_all(action="DESELECT")
        mesh.select_set(True)
        assert bpy.ops.object.stokes_cage_unbind(cage="Head") == {"FINISHED"}
        bpy.ops.ed.undo_push(message="unbind head")
        assert [m["cage"] for m in storage.bindings(mesh)] == ["Body"]
        assert not any(a.name.startswith(".sc1_") for a in mesh.data.attributes)
        assert np.abs(evaluated_positions(mesh) - body_only).max() < 1e-5 * diag
        # Undo the unbind: both again, posed. Undo the posing and the head's bind: the body alone.
        bpy.ops.ed.undo()
        mesh = bpy.data.objects["Armadillo"]
        assert [m["cage"] for m in storage.bindings(mesh)] == ["Body", "Head"]
        assert np.abs(evaluated_positions(mesh) - both).max() < 1e-5 * diag
        bpy.ops.ed.undo()
        bpy.ops.ed.undo()
        mesh = bpy.data.objects["Armadillo"]
        assert [m["cage"] for m in storage.bindings(mesh)] == ["Body"] and len(mesh.modifiers) == 1
        assert not any(a.name.startswith(".sc1_") for a in mesh.data.attributes)
        bpy.ops.ed.redo()
        bpy.ops.ed.redo()
        mesh = bpy.data.objects["Armadillo"]
        assert np.abs(evaluated_positions(mesh) - both).max() < 1e-5 * diag
    # Unbind the body while the head stays: the head's offsets alone, from slot 1.
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_unbind(cage="Body") == {"FINISHED"}
    assert [m["cage"] for m in storage.bindings(mesh)] == ["Head"] and "stokes_cage" not in mesh.keys()
    assert np.abs(evaluated_positions(mesh) - (mv + w_head @ (head_pose - bv))).max() < 1e-5 * diag
    # Rebinding the body (posed: its pose is the new rest) takes the free slot 0 again and leaves the
    # head's offsets; rebinding the head keeps its slot and replaces its binding: the mesh is at rest.
    select_for_bind(mesh, bpy.data.objects["Body"])
    assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    assert [(m["cage"], m["slot"]) for m in storage.bindings(mesh)] == [("Body", 0), ("Head", 1)]
    assert np.abs(evaluated_positions(mesh) - (mv + w_head @ (head_pose - bv))).max() < 1e-5 * diag
    select_for_bind(mesh, bpy.data.objects["Head"])
    assert bpy.ops.object.stokes_cage_bind(resolution=16, outside="FIXED") == {"FINISHED"}
    assert [(m["cage"], m["slot"]) for m in storage.bindings(mesh)] == [("Body", 0), ("Head", 1)]
    assert len(mesh.modifiers) == 2 and np.abs(evaluated_positions(mesh) - mv).max() < 1e-5 * diag
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"}
    assert storage.bindings(mesh) == [] and len(mesh.modifiers) == 0
    assert not any(a.name.startswith(".sc") for a in mesh.data.attributes)
    co = np.empty(len(mv) * 3, dtype=np.float32)
    mesh.data.vertices.foreach_get("co", co)
    assert np.array_equal(co, mv.astype(np.float32).ravel())


def test_a_green_cage_layers_over_the_default_and_unbinds_alone(extension, data):
    """A Green coordinates binding in slot 1 (its tree reads the ".sc1_" names) over the default in slot 0."""
    from bl_ext.user_default.stokes_cage import storage
    mesh, body, head, (mv, mf), (cv, cf), (bv, bf), diag = body_and_head(data)
    select_for_bind(mesh, body)
    assert bpy.ops.object.stokes_cage_bind(resolution=32) == {"FINISHED"}
    select_for_bind(mesh, head)
    # Through the grid (the field takes no face terms): its gather reads the ".sc1_" cells.
    assert bpy.ops.object.stokes_cage_bind(method="GREEN", outside="FIXED", resolution=32) == {"FINISHED"}
    metas = storage.bindings(mesh)
    assert [(m["cage"], m["prefix"], m["storage"], "cage_triangles" in m) for m in metas] == [
        ("Body", ".sc_", "FIELD", False), ("Head", ".sc1_", "GRID", True)]
    pose = sc.load_obj(data / "armadillo" / "cage_deformed_03.obj")[0]
    centre = bv.mean(0)
    head_pose = centre + (bv - centre) @ np.array([[1.1, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.95]]).T
    set_cage(body, pose)
    set_cage(head, head_pose)
    body_ref = sc.bind(cv, cf, mv, resolution=32)
    head_ref = sc.bind(bv, bf, mv, method="green", outside="fixed", form="grid", resolution=32)
    body_only = sc.deform(body_ref, pose, rest_points=mv, rest_cage=cv)
    both = body_only + sc.deform(head_ref, head_pose, rest_points=mv, rest_cage=bv) - mv
    assert np.abs(evaluated_positions(mesh) - both).max() < 1e-5 * diag
    assert np.abs(both - body_only).max() > 1e-3 * diag
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_unbind(cage="Head") == {"FINISHED"}
    assert not any(a.name.startswith(".sc1_") for a in mesh.data.attributes)
    assert not any(o.name.startswith("Armadillo Stokes Faces") for o in bpy.data.objects)
    assert np.abs(evaluated_positions(mesh) - body_only).max() < 1e-5 * diag


def test_two_rigs_on_one_mesh_chain_and_come_apart(extension):
    """Each binding bakes its own rig; the mesh hangs under the newest; removing either keeps the mesh put."""
    from bl_ext.user_default.stokes_cage import storage
    from helpers import box_cage, key_cage_poses
    mesh, outer = blob_scene()
    g = np.linspace(-1.0, 1.0, 3)
    inner_v = np.array([(x, y, z) for z in g for y in g for x in g]) * [1.15, 0.85, 1.45]
    inner_v = inner_v[np.abs(inner_v).max(1) > 0]
    inner = box_cage(inner_v, mesh, name="Inner")
    key_cage_poses(inner, [inner_v, inner_v * [1.0, 1.1, 1.0], inner_v, inner_v * [0.9, 1.0, 1.1]])
    for cage in (outer, inner):
        select_for_bind(mesh, cage)
        assert bpy.ops.object.stokes_cage_bind(resolution=16, method="MVC") == {"FINISHED"}
    frames = [1, 2, 3, 4]

    def play():
        out = []
        for f in frames:
            bpy.context.scene.frame_set(f)
            out.append(evaluated_positions(mesh))
        return np.array(out)

    live, world = play(), np.array(mesh.matrix_world)
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    for cage in ("Box", "Inner"):
        assert bpy.ops.object.stokes_cage_bake(target="ARMATURE", cage=cage, frame_start=1, frame_end=4,
                                               max_influences=8) == {"FINISHED"}
    assert mesh.parent.name == "Inner Rig" and mesh.parent.parent.name == "Box Rig"
    diag = np.linalg.norm(live[0].max(0) - live[0].min(0))
    fit = sum(m["rig"]["max"] for m in storage.bindings(mesh))
    assert np.abs(play() - live).max() <= 1.01 * fit * diag + 1e-6 * diag   # the errors of two fits at most add
    assert bpy.ops.object.stokes_cage_unbind(cage="Box") == {"FINISHED"}
    assert "Box Rig" not in bpy.data.objects and mesh.parent.name == "Inner Rig" and mesh.parent.parent is None
    np.testing.assert_allclose(np.array(mesh.matrix_world), world, atol=1e-6)
    assert bpy.ops.object.stokes_cage_unbind(cage="Inner") == {"FINISHED"}
    assert mesh.parent is None and not bpy.data.armatures and len(mesh.vertex_groups) == 0
    np.testing.assert_allclose(np.array(mesh.matrix_world), world, atol=1e-6)
