"""Green coordinates in Blender (Bind's Coordinates: Green): the vertex and face coordinates on the mesh, the
cage's triangles on a hidden mesh, and a tree that computes each triangle's stretched normal from the
evaluated cage; through the grid (Storage: Grid, the default) the coordinates at the grid nodes instead, loose
points of that hidden mesh, and the grid deformer's gather. Either must move the mesh as the core's Green
deformation of the same form (rest + Phi (C' - C) + Psi (F(C') - F(C))), survive saving, reopening without the
add-on and appending, bake, show the vertex terms' influence, and unbind to the mesh as it was."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import stokes_cage as sc  # noqa: E402

from helpers import (assert_bake_plays_back_live, assert_follows_every_pose, assert_reopens_and_appends_as_here,  # noqa: E402
                     assert_unbinds_to, bind_recording, draw_panel, evaluated_positions, key_cage_scale, set_cage)


RESOLUTION = 40


@pytest.fixture(params=["DENSE", "GRID"])
def bound(armadillo, request):
    return bind_recording(armadillo, method="GREEN", outside="FIXED", storage=request.param, resolution=RESOLUTION)


def test_green_deforms_as_the_core_does_on_every_pose(bound, data):
    mesh, cage, mv, cv, cf, _ = bound
    from bl_ext.user_default.stokes_cage import storage
    meta = storage.metadata(mesh)
    # Face terms are a property of the binding (its cage_triangles), held by the grid or the dense storage.
    gridded = meta["grid_nodes"] if "grid_nodes" in meta else 0
    assert meta["storage"] == ("GRID" if gridded else "DENSE") and meta["method"] == "GREEN"
    faces = bpy.data.objects[meta["nodes_object"]]
    if gridded:
        # The grid is laid around the cage as the bind saw it (in the mesh's space, through float32): a
        # borderline extent there may place the grid half a cell apart from one around the OBJ's cage.
        seen = np.array(list(meta["rest_cage"])).reshape(-1, 3)
        co = np.empty(len(mv) * 3, dtype=np.float32)
        mesh.data.vertices.foreach_get("co", co)
        reference = sc.bind(seen, cf, co.reshape(-1, 3), method="green", outside="fixed", form="grid",
                            resolution=RESOLUTION)
    else:
        reference = sc.bind(cv, cf, mv, method="green", outside="fixed")
    assert len(faces.data.polygons) == meta["cage_triangles"] == len(reference.faces.triangles)
    assert faces.hide_render and faces.hide_viewport
    names = {a.name for a in mesh.data.attributes}
    groups = (len(cv) + 2) // 3, (len(reference.faces.triangles) + 2) // 3
    coordinates = {f".sc_x_{m}" for m in range(groups[0])} | {f".sc_y_{m}" for m in range(groups[1])} | {".sc_rest"}
    shown = [str(t) for t in draw_panel(mesh)]
    expected = f"Green, grid {RESOLUTION} ({gridded:,} nodes)" if gridded else "Green, dense"
    assert any(t.startswith(expected) for t in shown), shown
    if gridded:   # the mesh holds its cells, the hidden mesh the nodes' coordinates after the cage's points
        assert gridded == len(reference.grid.node_weights) and len(faces.data.vertices) == len(cv) + gridded
        assert {f".sc_g_{k}" for k in range(8)} | {f".sc_s_{k}" for k in range(8)} <= names
        assert coordinates <= {a.name for a in faces.data.attributes} and not coordinates & names
    else:
        assert coordinates <= names
    # The stored vertex terms are the core's, and Show Influence reads them. Blender holds the mesh and the
    # weights in float32: relative to the largest weight, 1e-5 is about a hundred float32 roundings.
    stored = storage.read_dense_weights(mesh.data, meta)
    assert np.abs(stored - reference.weights).max() < 1e-5 * np.abs(reference.weights).max()
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    for _, pose, expected in assert_follows_every_pose(mesh, cage, reference, mv, cv, data / "armadillo", "Green deformer"):
        # ... and not the vertex terms alone: the face terms move the mesh too.
        assert np.abs(mv + reference.weights @ (pose - cv) - expected).max() > 1e-3 * diag


def test_green_saves_reopens_without_the_add_on_and_appends(bound, data, tmp_path):
    mesh, cage, *_ = bound
    set_cage(cage, sc.load_obj(data / "armadillo" / "cage_deformed_04.obj")[0])
    assert_reopens_and_appends_as_here(mesh, "Armadillo Stokes Faces", tmp_path)


def test_green_bakes_to_shape_keys_and_unbinds_to_the_mesh_as_it_was(bound):
    mesh, cage, mv, cv, cf, before = bound
    key_cage_scale(cage, {1: (0.01, 0.01, 0.01), 3: (0.013, 0.01, 0.013)})
    assert_bake_plays_back_live(mesh, 1, 3)
    # Unbind (the shape keys are the user's now): the binding's attributes and triangles mesh go.
    if mesh.data.shape_keys is not None:
        mesh.shape_key_clear()
    cage.animation_data_clear()
    assert_unbinds_to(mesh, before)


def test_layered_green_dense_bindings_share_one_tree_each_in_its_namespace(extension):
    """Two Green coordinates bindings in dense storage on one mesh, to cages of one size: one tree serves
    both, each modifier reading its binding's attributes through its Namespace input (".sc_", ".sc1_"),
    and their offsets add as the core's two deformations do."""
    from bl_ext.user_default.stokes_cage import nodes, storage
    from helpers import blob_scene, box_cage, key_cage_poses, procedural_poses, select_for_bind
    mesh, outer = blob_scene()
    g = np.linspace(-1.0, 1.0, 3)
    inner_rest = np.array([(x, y, z) for z in g for y in g for x in g]) * [1.15, 0.85, 1.45]
    inner_rest = inner_rest[np.abs(inner_rest).max(1) > 0]
    inner = box_cage(inner_rest, mesh, name="Inner")
    inner_poses = [inner_rest, inner_rest * [1.0, 1.1, 1.0], inner_rest, inner_rest * [0.9, 1.0, 1.1]]
    key_cage_poses(inner, inner_poses)
    for cage in (outer, inner):
        select_for_bind(mesh, cage)
        assert bpy.ops.object.stokes_cage_bind(method="GREEN", outside="FIXED", storage="DENSE") == {"FINISHED"}
    metas = storage.bindings(mesh)
    assert [(m["cage"], m["prefix"], m["storage"], m["cage_triangles"]) for m in metas] == [
        ("Box", ".sc_", "DENSE", 48), ("Inner", ".sc1_", "DENSE", 48)]
    assert {m.node_group.name for m in mesh.modifiers} == {"Stokes Cage Deformer (Green) 26x48"}
    assert [m[nodes.input_identifier(m.node_group, "Namespace")] for m in mesh.modifiers] == [".sc_", ".sc1_"]

    def rest_of(ob):
        co = np.empty(len(ob.data.vertices) * 3, dtype=np.float32)
        ob.data.vertices.foreach_get("co", co)
        return co.reshape(-1, 3).astype(np.float64)
    rest, outer_rest = rest_of(mesh), rest_of(outer)
    diag = np.linalg.norm(rest.max(0) - rest.min(0))
    layers = [(outer_rest, outer, procedural_poses(outer_rest)), (inner_rest, inner, inner_poses)]
    references = [sc.bind(c, [list(p.vertices) for p in ob.data.polygons], rest, method="green", outside="fixed")
                  for c, ob, _ in layers]
    for f in range(1, 5):
        bpy.context.scene.frame_set(f)
        offsets = [sc.deform(ref, poses[f - 1], rest_points=rest, rest_cage=c) - rest
                   for ref, (c, _, poses) in zip(references, layers)]
        err = np.abs(evaluated_positions(mesh) - (rest + sum(offsets))).max() / diag
        assert err < 1e-5, f"frame {f}: layered Green deformers off the core's by {err:.2e} of the diagonal"
    assert np.abs(offsets[1]).max() > 1e-2 * diag   # the second binding (".sc1_") does move the mesh
