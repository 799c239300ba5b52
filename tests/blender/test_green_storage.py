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

from helpers import (assert_bake_plays_back_live, assert_reopens_and_appends_as_here, assert_unbinds_to,  # noqa: E402
                     bind_recording, draw_panel, evaluated_positions, key_cage_scale, set_cage)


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
    assert np.abs(evaluated_positions(mesh) - mv).max() < 1e-5 * diag     # rest pose: in place
    for p in sorted((data / "armadillo").glob("cage_deformed_*.obj")):
        pose = sc.load_obj(p)[0]
        set_cage(cage, pose)
        expected = sc.deform(reference, pose, rest_points=mv, rest_cage=cv)
        err = np.abs(evaluated_positions(mesh) - expected).max() / diag
        assert err < 1e-5, f"{p.name}: Green deformer off the core's by {err:.2e} of the diagonal"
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

