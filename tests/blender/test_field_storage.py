"""Field storage (the default): a cage's deformation field on one helper per cage, looked up at every
point as it arrives. Each check compares the live result against the core's own bind of the points the
modifier receives (the same cage, resolution and options): p' = p + W (c' - c), to 1e-5 of the diagonal
(the tree works in float32; the interpolation of the node rows is exact, test_grid_form.py)."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import bmesh  # noqa: E402  (after bpy: a Python without Blender skips this file, it must not fail to import)

import stokes_cage as sc  # noqa: E402
from helpers import assert_reopens_and_appends_as_here, blob_scene, draw_panel, evaluated_positions  # noqa: E402

RES = 20
TOL = 1e-5


def bind(*objects, cage, **options):
    bpy.ops.object.select_all(action="DESELECT")
    for o in list(objects) + [cage]:
        o.select_set(True)
    bpy.context.view_layer.objects.active = cage
    assert bpy.ops.object.stokes_cage_bind("EXEC_DEFAULT", resolution=RES, **options) == {"FINISHED"}


def cage_state(cage, rest=None):
    """The cage's rest (its mesh, or ``rest``) and evaluated (posed) vertices in its own space, and its faces."""
    rest = np.array([v.co for v in cage.data.vertices]) if rest is None else rest
    ev = cage.evaluated_get(bpy.context.evaluated_depsgraph_get())
    posed = np.array([v.co for v in ev.data.vertices])
    return rest, posed, [list(p.vertices) for p in cage.data.polygons]


def points_of(obj):
    co = np.empty(3 * len(obj.data.attributes["position"].data), dtype=np.float32)
    obj.data.attributes["position"].data.foreach_get("vector", co)
    return co.reshape(-1, 3).astype(np.float64)


def expected(obj, cage, rest_points, rest_cage=None):
    """rest + W (c' - c) with W from the core's bind of these points in the cage's space (a field binds
    there, shared by all its objects; the default method), back in obj's space; and the diagonal there."""
    rest, posed, faces = cage_state(cage, rest_cage)
    to_cage = np.array(cage.matrix_world.inverted() @ obj.matrix_world)
    seen = rest_points @ to_cage[:3, :3].T + to_cage[:3, 3]
    b = sc.bind(rest, faces, seen, resolution=RES)
    moved = b.weights @ (posed - rest)
    back = np.linalg.inv(to_cage)[:3, :3]
    return rest_points + moved @ back.T, np.linalg.norm(np.ptp(rest_points, 0))


def assert_follows(obj, cage, rest_points, frame=2, rest_cage=None):
    """Frame 2 is the bend (frame 3's squash is affine: any exact coordinates reproduce it)."""
    bpy.context.scene.frame_set(frame)
    want, diagonal = expected(obj, cage, rest_points, rest_cage)
    got = evaluated_positions(obj) if obj.type == "MESH" else points_of(obj.evaluated_get(bpy.context.evaluated_depsgraph_get()))
    err = np.abs(got - want).max() / diagonal
    assert np.abs(want - rest_points).max() / diagonal > 1e-2, "the pose must move the points"
    assert err < TOL, f"{obj.name}: off by {err:.2e} of the diagonal"
    print(f"{obj.name}: {len(got)} points off by {err:.1e} of the diagonal")
    bpy.context.scene.frame_set(1)
    return err


def field_helpers():
    return [o for o in bpy.data.objects if "stokes_cage_field" in o]


def test_field_binds_without_per_vertex_attributes_and_follows_exactly(extension):
    mesh, cage = blob_scene()
    before = {a.name for a in mesh.data.attributes}
    bind(mesh, cage=cage)
    assert mesh["stokes_cage"]["storage"] == "FIELD"
    assert {a.name for a in mesh.data.attributes} == before, "a field binding stores nothing per vertex"
    assert len(field_helpers()) == 1
    assert_follows(mesh, cage, points_of(mesh))
    bpy.context.scene.frame_set(1)
    assert np.abs(evaluated_positions(mesh) - points_of(mesh)).max() < 1e-6, "exact at rest"


def _edit(mesh, op):
    bm = bmesh.new()
    bm.from_mesh(mesh.data)
    op(bm)
    bm.to_mesh(mesh.data)
    bm.free()
    mesh.data.update()


def addon():
    from bl_ext.user_default.stokes_cage import storage, storages
    return storage, storages


@pytest.mark.parametrize("edit", ["subdivide", "loop_cut"])
def test_an_edited_mesh_follows_with_no_rebind(extension, edit):
    storage, _ = addon()
    mesh, cage = blob_scene()
    bind(mesh, cage=cage)
    n = len(mesh.data.vertices)
    if edit == "subdivide":   # every edge split, as Edit Mode's Subdivide
        _edit(mesh, lambda bm: bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=1, use_grid_fill=True))
    else:   # a loop cut: a ring of edges between two latitudes, each split (bmesh's subdivide_edgering)
        def cut(bm):
            levels = np.unique(np.round([v.co.z for v in bm.verts], 5))
            low, high = levels[len(levels) // 2], levels[len(levels) // 2 + 1]
            ring = [e for e in bm.edges if sorted(round(v.co.z, 5) for v in e.verts) == [low, high]]
            assert len(ring) == 24
            bmesh.ops.subdivide_edgering(bm, edges=ring, cuts=1)
        _edit(mesh, cut)
    assert len(mesh.data.vertices) > n
    assert storage.binding_problem(mesh) is None, "an edited mesh keeps its field binding"
    assert_follows(mesh, cage, points_of(mesh))


def test_a_modifier_before_the_deformer_is_followed(extension):
    mesh, cage = blob_scene()
    bind(mesh, cage=cage)
    sub = mesh.modifiers.new("Subdivision", "SUBSURF")
    sub.levels = 1
    _move_first(mesh, sub)
    # What the deformer receives: the subdivided rest surface (the deformer switched off).
    deformer = mesh.modifiers[1]
    deformer.show_viewport = False
    arriving = evaluated_positions(mesh)
    deformer.show_viewport = True
    assert len(arriving) > len(mesh.data.vertices)
    assert_follows(mesh, cage, arriving)


def _move_first(obj, mod):
    with bpy.context.temp_override(object=obj):
        bpy.ops.object.modifier_move_to_index(modifier=mod.name, index=0)


def hair(name, n_strands=200, points=6, seed=1):
    """A Curves object of n_strands strands inside the blob's cage, in the blob's local frame."""
    rng = np.random.default_rng(seed)
    curves = bpy.data.hair_curves.new(name)
    curves.add_curves([points] * n_strands)
    roots = rng.uniform(-0.7, 0.7, (n_strands, 3)) * [1.0, 0.6, 1.2]
    t = np.linspace(0.0, 1.0, points)
    co = roots[:, None, :] + t[None, :, None] * np.array([0.2, 0.1, 0.3])
    curves.attributes["position"].data.foreach_set("vector", co.astype(np.float32).ravel())
    obj = bpy.data.objects.new(name, curves)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def test_curves_bind_to_the_same_field_and_follow_exactly(extension):
    storage, _ = addon()
    mesh, cage = blob_scene()
    bind(mesh, cage=cage)
    strands = hair("Hair")
    strands.matrix_world = mesh.matrix_world.copy()
    bpy.context.view_layer.update()
    bind(strands, cage=cage)
    assert len(field_helpers()) == 1, "one helper per cage for all its objects"
    assert strands["stokes_cage"]["field"] == mesh["stokes_cage"]["field"]
    assert len(points_of(strands)) == 1200
    assert_follows(strands, cage, points_of(strands))
    assert_follows(mesh, cage, points_of(mesh))
    # Unbinding one leaves the other, and the field with it; the last one takes the field away.
    bpy.ops.object.select_all(action="DESELECT")
    strands.select_set(True)
    bpy.context.view_layer.objects.active = strands
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"}
    assert not storage.is_bound(strands) and len(field_helpers()) == 1
    assert_follows(mesh, cage, points_of(mesh))
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"}
    assert field_helpers() == []


def plain_scene(transform=None):
    """A squashed sphere in a box cage of 26 vertices, no animation; the cage with its own object
    ``transform`` (a Matrix) on top of the sphere's, its data pre-multiplied by the inverse."""
    mesh, cage = blob_scene()
    cage.shape_key_clear()
    cage.animation_data_clear()
    if transform is not None:
        inv = np.array(transform.inverted())
        co = np.array([v.co for v in cage.data.vertices])
        cage.data.vertices.foreach_set("co", (co @ inv[:3, :3].T + inv[:3, 3]).astype(np.float32).ravel())
        cage.matrix_world = cage.matrix_world @ transform
    bpy.context.view_layer.update()
    return mesh, cage


def pose(cage, amount=0.3):
    """A bend and a stretch of the cage's data (its own space); returns the rest."""
    rest = np.array([v.co for v in cage.data.vertices])
    z = rest[:, 2] / np.abs(rest[:, 2]).max()
    posed = rest * [1.0, 1.0 + amount, 1.0] + np.outer(amount * z ** 2, [1.0, 0.0, 0.0])
    cage.data.vertices.foreach_set("co", posed.astype(np.float32).ravel())
    cage.data.update()
    return rest


def test_the_field_lives_in_the_cage_space_whatever_the_objects_transforms(extension):
    from mathutils import Matrix
    mesh, cage = plain_scene(Matrix.Translation((0.3, -0.2, 0.1)) @ Matrix.Rotation(0.7, 4, "Z") @ Matrix.Scale(1.4, 4))
    bind(mesh, cage=cage)
    rest = pose(cage)
    assert_follows(mesh, cage, points_of(mesh), frame=1, rest_cage=rest)


def test_saved_files_evaluate_without_the_add_on_and_appending_brings_the_field(extension, tmp_path):
    from bl_ext.user_default.stokes_cage import names
    mesh, cage = blob_scene()
    bind(mesh, cage=cage)
    bpy.context.scene.frame_set(3)
    assert_reopens_and_appends_as_here(mesh, names.field_name(cage.name), tmp_path)


def test_points_outside_the_field_stay_put_and_are_counted(extension):
    from bl_ext.user_default.stokes_cage.storages import field
    storage, _ = addon()
    mesh, cage = plain_scene()
    bind(mesh, cage=cage)
    co = points_of(mesh)
    far = co.copy()
    far[:5] += [0.0, 0.0, 40.0]   # five vertices pulled far out of every cell of the field
    mesh.data.vertices.foreach_set("co", far.astype(np.float32).ravel())
    mesh.data.update()
    assert field.uncovered(mesh, storage.metadata(mesh)) == 5
    pose(cage)
    got = evaluated_positions(mesh)
    np.testing.assert_allclose(got[:5], far[:5], atol=1e-6)   # left where they are
    assert np.abs(got[5:] - far[5:]).max() > 1e-2             # the rest follow
    assert "5 points outside the field stay put" in " ".join(map(str, draw_panel(mesh)))
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_extend_field() == {"FINISHED"}
    assert field.uncovered(mesh, storage.metadata(mesh)) == 0


def test_a_per_vertex_binding_edited_is_left_undeformed_and_says_rebind(extension):
    storage, _ = addon()
    mesh, cage = blob_scene()
    bind(mesh, cage=cage, storage="GRID")
    _edit(mesh, lambda bm: bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=1, use_grid_fill=True))
    bpy.context.scene.frame_set(3)
    np.testing.assert_allclose(evaluated_positions(mesh), points_of(mesh), atol=1e-6)
    assert "rebind" in storage.binding_problem(mesh)
    assert "Rebind" in " ".join(map(str, draw_panel(mesh)))
    bpy.context.scene.frame_set(1)


def test_edit_rest_cage_keeps_the_objects_at_rest_then_deforms_from_the_new_rest(extension):
    from bl_ext.user_default.stokes_cage import rest_edit
    mesh, cage = plain_scene()
    strands = hair("Hair")
    strands.matrix_world = mesh.matrix_world.copy()
    bind(mesh, strands, cage=cage)
    before = {o.name: evaluated_positions(o) if o.type == "MESH" else points_of(o) for o in (mesh, strands)}
    bpy.ops.object.select_all(action="DESELECT")
    cage.select_set(True)
    bpy.context.view_layer.objects.active = cage
    assert bpy.ops.object.stokes_cage_edit_rest() == {"FINISHED"} and rest_edit.is_editing(cage)
    # Edit the cage's own mesh: shrink it towards the mesh, the top row pulled in below the sphere's top.
    co = np.array([v.co for v in cage.data.vertices])
    edited = co * [0.9, 0.95, 0.75]   # the top at 1.2: below the sphere's top (1.3)
    cage.data.vertices.foreach_set("co", edited.astype(np.float32).ravel())
    cage.data.update()
    got = rest_edit.update(bpy.context, cage)    # what the timer calls after the last edit
    assert got["outside"][mesh.name] > 0          # the squashed top leaves some of the sphere outside
    for o in (mesh, strands):
        now = evaluated_positions(o) if o.type == "MESH" else points_of(o.evaluated_get(bpy.context.evaluated_depsgraph_get()))
        assert np.abs(now - before[o.name]).max() < 1e-6, f"{o.name} moved while the rest cage was edited"
    assert "Stokes Outside" in mesh.data.attributes
    assert bpy.ops.object.stokes_cage_edit_rest() == {"FINISHED"} and not rest_edit.is_editing(cage)
    assert "Stokes Outside" not in mesh.data.attributes
    new_rest = pose(cage)
    np.testing.assert_allclose(new_rest, edited, atol=1e-6)
    assert_follows(mesh, cage, points_of(mesh), frame=1, rest_cage=new_rest)
    assert_follows(strands, cage, points_of(strands), frame=1, rest_cage=new_rest)
    # Undo of the toggle exists as a step (REGISTER, UNDO); the op's bl_options say so.
    assert {"REGISTER", "UNDO"} <= set(bpy.types.OBJECT_OT_stokes_cage_edit_rest.bl_options)


def pencil(name, like, seed=2):
    """A Grease Pencil object (Blender 4.3+) in ``like``'s frame inside the blob's cage: layer "Ink" keyed
    at frames 1 and 3 with different strokes, layer "Wash" at frame 1; its drawings, in the order the
    bind reads them."""
    rng = np.random.default_rng(seed)
    gp = bpy.data.grease_pencils.new(name)
    obj = bpy.data.objects.new(name, gp)
    bpy.context.scene.collection.objects.link(obj)
    obj.matrix_world = like.matrix_world.copy()
    drawings = []
    for layer_name, frames in (("Ink", (1, 3)), ("Wash", (1,))):
        layer = gp.layers.new(layer_name)
        for f in frames:
            drawing = layer.frames.new(f).drawing
            sizes = [int(k) for k in rng.integers(3, 9, 12)]
            drawing.add_strokes(sizes)
            co = rng.uniform(-0.7, 0.7, (sum(sizes), 3)) * [1.0, 0.6, 1.2]
            drawing.attributes["position"].data.foreach_set("vector", co.astype(np.float32).ravel())
            drawings.append(drawing)
    bpy.context.view_layer.update()
    return obj, drawings


def drawing_points(drawing):
    co = np.empty(3 * len(drawing.attributes["position"].data), dtype=np.float32)
    drawing.attributes["position"].data.foreach_get("vector", co)
    return co.reshape(-1, 3).astype(np.float64)


def shown_points(obj):
    """The points of the drawings obj's layers show now, evaluated, layer by layer."""
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    return np.vstack([drawing_points(layer.current_frame().drawing) for layer in ev.data.layers])


@pytest.mark.skipif(bpy.app.version < (4, 3, 0), reason="Grease Pencil takes Geometry Nodes from Blender 4.3")
def test_grease_pencil_binds_with_a_mesh_and_every_drawing_follows_exactly(extension):
    from bl_ext.user_default.stokes_cage import scene_io
    from bl_ext.user_default.stokes_cage.storages import field
    storage, _ = addon()
    mesh, cage = blob_scene()
    drawing, drawings = pencil("Sketch", mesh)
    ink_1, ink_3, wash_1 = (drawing_points(d) for d in drawings)
    bind(mesh, drawing, cage=cage)   # mixed kinds in one bind
    assert len(field_helpers()) == 1 and drawing["stokes_cage"]["field"] == mesh["stokes_cage"]["field"]
    # Every keyframe's drawing is covered, the ones not shown now too.
    assert scene_io.point_count(drawing) == len(ink_1) + len(ink_3) + len(wash_1)
    assert field.uncovered(drawing, storage.metadata(drawing)) == 0
    for frame, ink in ((2, ink_1), (3, ink_3)):   # frame 2 shows Ink's frame-1 drawing
        bpy.context.scene.frame_set(frame)
        rest = np.vstack([ink, wash_1])
        want, diagonal = expected(drawing, cage, rest)
        assert np.abs(want - rest).max() / diagonal > 1e-2, "the pose must move the points"
        err = np.abs(shown_points(drawing) - want).max() / diagonal
        assert err < TOL, f"frame {frame}: off by {err:.2e} of the diagonal"
    assert_follows(mesh, cage, points_of(mesh))
    bpy.context.scene.frame_set(1)
    # Edit Rest Cage paints every drawing's points (the color attribute lives per drawing), then cleans up.
    from bl_ext.user_default.stokes_cage import names, rest_edit
    cage.shape_key_clear()   # the keyed poses done with: the cage's mesh is its rest
    cage.animation_data_clear()
    rest_edit.start(cage)
    co = np.array([v.co for v in cage.data.vertices])
    cage.data.vertices.foreach_set("co", (co * 1.05).astype(np.float32).ravel())
    cage.data.update()
    assert rest_edit.update(bpy.context, cage)["outside"][drawing.name] == 0
    assert all(names.OUTSIDE_ATTRIBUTE in d.attributes for d in scene_io.point_owners(drawing))
    rest_edit.stop(bpy.context, cage)
    assert not any(names.OUTSIDE_ATTRIBUTE in d.attributes for d in scene_io.point_owners(drawing))
    # A bake writes mesh data: it says so instead of failing inside.
    bpy.ops.object.select_all(action="DESELECT")
    drawing.select_set(True)
    bpy.context.view_layer.objects.active = drawing
    with pytest.raises(RuntimeError, match="only meshes hold"):
        bpy.ops.object.stokes_cage_bake("EXEC_DEFAULT", target="SHAPE_KEYS", frame_start=1, frame_end=2)
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"} and not storage.is_bound(drawing)
    assert storage.is_bound(mesh) and len(field_helpers()) == 1


@pytest.mark.skipif(bpy.app.version < (4, 3, 0), reason="Grease Pencil takes Geometry Nodes from Blender 4.3")
def test_a_grease_pencil_layer_with_its_own_transform_is_refused_by_name(extension):
    mesh, cage = blob_scene()
    drawing, _ = pencil("Sketch", mesh)
    drawing.data.layers["Wash"].translation = (0.1, 0.0, 0.0)
    with pytest.raises(RuntimeError, match="Wash of 'Sketch' have a transform"):
        bind(drawing, cage=cage)
    assert "stokes_cage" not in drawing and field_helpers() == []


@pytest.mark.skipif(bpy.app.version >= (4, 3, 0), reason="Blender 4.3 and later bind Grease Pencil (test above)")
def test_blender_4_2_grease_pencil_is_not_offered_to_bind(extension):
    mesh, cage = blob_scene()
    gp = bpy.data.objects.new("Sketch", bpy.data.grease_pencils.new("Sketch"))   # 4.2: GPENCIL, no Geometry Nodes
    bpy.context.scene.collection.objects.link(gp)
    bpy.ops.object.select_all(action="DESELECT")
    gp.select_set(True)
    cage.select_set(True)
    bpy.context.view_layer.objects.active = cage
    assert gp.type == "GPENCIL" and not bpy.ops.object.stokes_cage_bind.poll()


def test_green_coordinates_live_on_the_field_with_their_face_terms(extension, tmp_path):
    """Green coordinates through the field: the vertex and face coordinates at the field's nodes, the
    cage's triangles on one hidden mesh per field, each triangle's stretched normal computed once per cage.
    Against the core's Green deformation through the grid (rest + Phi (C' - C) + Psi (F(C') - F(C)))."""
    from bl_ext.user_default.stokes_cage import names
    from bl_ext.user_default.stokes_cage.storages import field
    storage, _ = addon()
    mesh, cage = blob_scene()
    strands = hair("Hair")
    strands.matrix_world = mesh.matrix_world.copy()
    bpy.context.view_layer.update()
    bind(mesh, strands, cage=cage, method="GREEN")
    meta = storage.metadata(mesh)
    holder = field.field_of(cage)
    assert meta["storage"] == "FIELD" and meta["method"] == "GREEN" and len(field_helpers()) == 1
    faces_obj = bpy.data.objects[names.field_faces_name(cage.name)]
    assert faces_obj.hide_render and storage.metadata(strands)["cage_triangles"] == len(faces_obj.data.polygons)
    assert "Green, field" in " ".join(map(str, draw_panel(mesh)))
    rest, _, faces = cage_state(cage)
    for obj in (mesh, strands):
        seen = points_of(obj)   # the blob's frame is the cage's
        reference = sc.bind(rest, faces, seen, resolution=RES, method="green", form="grid")
        # The stored face coordinates are the core's (read back from the field, in the object's units).
        terms = storage.read_face_terms(obj, storage.metadata(obj))
        assert np.abs(terms.weights - reference.faces.weights).max() < 1e-5 * np.abs(reference.faces.weights).max()
        diagonal = np.linalg.norm(np.ptp(seen, 0))
        for frame in (2, 4):   # the bend and the twist
            bpy.context.scene.frame_set(frame)
            posed = cage_state(cage)[1]
            want = sc.deform(reference, posed, rest_points=seen, rest_cage=rest)
            got = evaluated_positions(obj) if obj.type == "MESH" else points_of(obj.evaluated_get(bpy.context.evaluated_depsgraph_get()))
            err = np.abs(got - want).max() / diagonal
            assert err < TOL, f"{obj.name} at frame {frame}: off by {err:.2e} of the diagonal"
            vertex_terms_only = seen + reference.grid.dense() @ (posed - rest)
            assert np.abs(vertex_terms_only - want).max() > 1e-3 * diagonal, "the face terms must move it too"
        bpy.context.scene.frame_set(1)
    assert holder.name == meta["field"]
    bpy.context.scene.frame_set(4)
    assert_reopens_and_appends_as_here(mesh, names.field_faces_name(cage.name), tmp_path)
    bpy.context.scene.frame_set(1)
    # A rebind with the default method re-solves the field without face terms, for both objects.
    bind(mesh, cage=cage)
    assert names.field_faces_name(cage.name) not in bpy.data.objects
    assert "cage_triangles" not in storage.metadata(strands) and storage.metadata(strands)["method"] == "PROJECTED_HARMONIC"
    assert_follows(strands, cage, points_of(strands))
    bpy.ops.object.select_all(action="DESELECT")
    for o in (mesh, strands):
        o.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"} and field_helpers() == []


def test_edit_rest_cage_re_solves_green_coordinates_face_terms(extension):
    from bl_ext.user_default.stokes_cage import rest_edit
    mesh, cage = plain_scene()
    bind(mesh, cage=cage, method="GREEN")
    rest_edit.start(cage)
    co = np.array([v.co for v in cage.data.vertices])
    edited = co * [1.05, 1.1, 0.95]
    cage.data.vertices.foreach_set("co", edited.astype(np.float32).ravel())
    cage.data.update()
    rest_edit.update(bpy.context, cage)
    np.testing.assert_allclose(evaluated_positions(mesh), points_of(mesh), atol=1e-6)
    rest_edit.stop(bpy.context, cage)
    new_rest = pose(cage)
    rest, posed, faces = cage_state(cage, new_rest)
    seen = points_of(mesh)   # the blob's frame is the cage's
    reference = sc.bind(rest, faces, seen, resolution=RES, method="green", form="grid")
    want = sc.deform(reference, posed, rest_points=seen, rest_cage=rest)
    diagonal = np.linalg.norm(np.ptp(seen, 0))
    assert np.abs(want - seen).max() / diagonal > 1e-2
    err = np.abs(evaluated_positions(mesh) - want).max() / diagonal
    assert err < TOL, f"off by {err:.2e} of the diagonal"
    # The last object unbound takes the field and its triangles away, meshes included.
    from bl_ext.user_default.stokes_cage import names
    faces_mesh = bpy.data.objects[names.field_faces_name(cage.name)].data.name
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"} and field_helpers() == []
    assert names.field_faces_name(cage.name) not in bpy.data.objects and faces_mesh not in bpy.data.meshes


def test_green_face_terms_read_back_in_a_mirrored_objects_space(extension):
    """The readers (bake, scripts) give the face terms in the object's own space, where a mirror flips the
    triangles' normals: the rest they rebuild is the object's points (Green coordinates reproduce the rest)."""
    from mathutils import Matrix
    storage, _ = addon()
    mesh, cage = plain_scene()
    mesh.matrix_world = mesh.matrix_world @ Matrix.Scale(-1.0, 4, (1.0, 0.0, 0.0)) @ Matrix.Scale(1.2, 4)
    bpy.context.view_layer.update()
    bind(mesh, cage=cage, method="GREEN")
    meta = storage.metadata(mesh)
    terms = storage.read_face_terms(mesh, meta)
    assert np.abs(terms.weights).max() > 1e-2, "the face terms must matter"
    diagonal = np.linalg.norm(np.ptp(points_of(mesh), 0))
    err = np.abs(storage.read_rest(mesh, meta) - points_of(mesh)).max() / diagonal
    assert err < TOL, f"the rest rebuilt from the stored coordinates is off by {err:.2e} of the diagonal"


def test_instances_arriving_at_the_deformer_move_with_the_field(extension):
    """Instances (here a scatter before the deformer: a small cube on every vertex) are points of the
    geometry the modifier receives: each one's origin is looked up and moved, its own shape kept."""
    mesh, cage = blob_scene()
    bind(mesh, cage=cage)
    scatter = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    scatter.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    scatter.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi, go = scatter.nodes.new("NodeGroupInput"), scatter.nodes.new("NodeGroupOutput")
    on_points, cube = scatter.nodes.new("GeometryNodeInstanceOnPoints"), scatter.nodes.new("GeometryNodeMeshCube")
    cube.inputs["Size"].default_value = (0.05, 0.05, 0.05)
    scatter.links.new(gi.outputs[0], on_points.inputs["Points"])
    scatter.links.new(cube.outputs[0], on_points.inputs["Instance"])
    scatter.links.new(on_points.outputs[0], go.inputs[0])
    mod = mesh.modifiers.new("Scatter", "NODES")
    mod.node_group = scatter
    _move_first(mesh, mod)
    bpy.context.scene.frame_set(2)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    inverse = np.array(mesh.matrix_world.inverted())
    origins = np.array([inverse[:3, :3] @ np.array(i.matrix_world.translation) + inverse[:3, 3]
                        for i in depsgraph.object_instances if i.is_instance and i.parent.original == mesh])
    want, diagonal = expected(mesh, cage, points_of(mesh))   # instance k sits on vertex k
    assert len(origins) == len(want) and np.abs(want - points_of(mesh)).max() / diagonal > 1e-2
    err = np.abs(origins - want).max() / diagonal
    assert err < TOL, f"instances off by {err:.2e} of the diagonal"
    bpy.context.scene.frame_set(1)


def test_the_armadillo_subdivided_in_place_follows_a_shipped_pose_with_no_rebind(armadillo, data):
    """The issue's case: the armadillo bound with the field (no per-vertex attribute of the binding),
    every edge split in place (15,002 -> 60,002 vertices on the shipped model), then a shipped cage pose:
    every vertex where a fresh bind of the new vertices puts it, to 1e-5 of the diagonal."""
    from helpers import set_cage
    storage, _ = addon()
    mesh, cage, mv, cv, cf = armadillo
    before = {a.name for a in mesh.data.attributes}
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    cage.select_set(True)
    bpy.context.view_layer.objects.active = cage
    assert bpy.ops.object.stokes_cage_bind("EXEC_DEFAULT", resolution=32) == {"FINISHED"}
    assert {a.name for a in mesh.data.attributes} == before, "the field stores nothing per vertex"
    edges, quads = len(mesh.data.edges), sum(len(p.vertices) == 4 for p in mesh.data.polygons)
    _edit(mesh, lambda bm: bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=1, use_grid_fill=True))
    assert len(mesh.data.vertices) == len(mv) + edges + quads   # a vertex on every edge (and quad centre)
    rest = np.array([v.co for v in cage.data.vertices])   # the float32 cage the bind read (the grid's frame)
    pose = sc.load_obj(data / "armadillo" / "cage_deformed_03.obj")[0]
    set_cage(cage, pose)
    posed = np.array([v.co for v in cage.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.vertices])
    points = points_of(mesh)   # the cage and the mesh share their object transform
    fresh = sc.bind(rest, cf, points, resolution=32)
    want = points + fresh.weights @ (posed - rest)
    diagonal = np.linalg.norm(np.ptp(points, 0))
    assert np.abs(want - points).max() / diagonal > 1e-2
    err = np.abs(evaluated_positions(mesh) - want).max() / diagonal
    assert err < TOL, f"{len(points)} vertices off by {err:.2e} of the diagonal"
    print(f"armadillo subdivided to {len(points)} vertices: off by {err:.1e} of the diagonal")


def test_green_on_the_field_binds_the_armadillo_in_its_tight_cage(armadillo, data):
    """Green coordinates on the field where the cage hugs the mesh: the field's dilated cells reach past the
    cage, where the nodes carry Green's extension (the core's grid form under outside Deform); every vertex
    follows a shipped pose as the core's Green grid form of its own points does."""
    from helpers import set_cage
    storage, _ = addon()
    mesh, cage, mv, cv, cf = armadillo
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    cage.select_set(True)
    bpy.context.view_layer.objects.active = cage
    assert bpy.ops.object.stokes_cage_bind("EXEC_DEFAULT", resolution=32, method="GREEN") == {"FINISHED"}
    assert storage.metadata(mesh)["storage"] == "FIELD"
    rest = np.array([v.co for v in cage.data.vertices])
    points = points_of(mesh)
    reference = sc.bind(rest, cf, points, resolution=32, method="green", form="grid")
    set_cage(cage, sc.load_obj(data / "armadillo" / "cage_deformed_03.obj")[0])
    posed = np.array([v.co for v in cage.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.vertices])
    want = sc.deform(reference, posed, rest_points=points, rest_cage=rest)
    diagonal = np.linalg.norm(np.ptp(points, 0))
    err = np.abs(evaluated_positions(mesh) - want).max() / diagonal
    assert err < TOL, f"off by {err:.2e} of the diagonal"
