"""Grid storage (Bind's Storage: Grid): each vertex keeps its cell's 8 nodes and coefficients, a hidden
vertices-only object the nodes' weights, and the grid deformer gathers through the nodes. It must move the
mesh as rest + W (C' - C) with the weights the core returns, survive saving, reopening without the add-on and
appending into another file, and unbind to the mesh as it was."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import stokes_cage as sc  # noqa: E402

from helpers import (assert_bake_plays_back_live, assert_follows_every_pose, assert_reopens_and_appends_as_here,  # noqa: E402
                     assert_unbinds_to, bind_recording, key_cage_scale, select_for_bind, set_cage)


@pytest.fixture()
def bound(armadillo):
    return bind_recording(armadillo, resolution=32, storage="GRID")


def test_grid_storage_deforms_as_the_core_grid_binding_does(bound, data):
    mesh, cage, mv, cv, cf, _ = bound
    from bl_ext.user_default.stokes_cage import storage
    meta = storage.metadata(mesh)
    assert meta["storage"] == "GRID" and mesh.modifiers[0].node_group.name == f"Stokes Cage Deformer (Grid) {len(cv)}"
    holder = bpy.data.objects[meta["nodes_object"]]
    assert len(holder.data.vertices) == meta["grid_nodes"] > 0 and holder.hide_render and holder.hide_viewport
    # What is stored: 16 numbers per vertex (no dense weight on the mesh), C + 3 per node (the weights packed
    # three cage vertices to a vector, the last padded with zeros). That is fewer than
    # the dense N x C wherever nodes are fewer than vertices: 0.42 of them on the armadillo at resolution 32
    # (4,028 nodes for 15,002 vertices), 0.67 on the stand-in (2,295 for 5,902 at 60 handles).
    names = {a.name for a in mesh.data.attributes}
    assert {f".sc_g_{k}" for k in range(8)} | {f".sc_s_{k}" for k in range(8)} <= names
    assert not any(n.startswith(".sc_w_") for n in names) and ".sc_rest" not in names
    held = {a.name for a in holder.data.attributes}
    groups = (len(cv) + 2) // 3
    assert {f".sc_x_{m}" for m in range(groups)} | {".sc_rest"} <= held and f".sc_x_{groups}" not in held
    assert 16 * len(mv) + (3 * groups + 3) * meta["grid_nodes"] < len(mv) * len(cv)
    reference = sc.bind(cv, cf, mv, resolution=32, form="grid")   # the float64 data, in the mesh's space
    w = storage.read_dense_weights(mesh.data, meta)
    assert np.abs(w - reference.weights).max() < 1e-5, "the stored grid form is not the core's (float32 aside)"
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    for p, _, expected in assert_follows_every_pose(mesh, cage, reference, mv, cv, data / "armadillo", "grid deformer"):
        assert np.abs(expected - mv).max() > 1e-3 * diag, f"{p.name} hardly moves the mesh"


def test_grid_deformer_is_rest_plus_w_on_every_model_and_pose(extension, data):
    """Every model's every pose (the armadillo's above, with the modifier under an object transform): the
    grid deformer's result is rest + W (C' - C) with the weights sc.bind returns for the same options, to
    1e-5 of the diagonal (float32 in Blender's sums; the float64 reference has no such error)."""
    from helpers import clean_scene, mesh_object
    models = sorted(p.name for p in data.iterdir() if (p / "cage.obj").exists() and p.name != "armadillo")
    assert len(models) >= 4, models
    for model in models:
        clean_scene()
        mv, mf = sc.load_obj(data / model / "mesh.obj")
        cv, cf = sc.load_obj(data / model / "cage.obj")
        mesh, cage = mesh_object(model, mv, mf), mesh_object("Cage", cv, cf)
        select_for_bind(mesh, cage)
        assert bpy.ops.object.stokes_cage_bind(resolution=32, storage="GRID") == {"FINISHED"}, model
        reference = sc.bind(cv, cf, mv, resolution=32, form="grid")
        diag = np.linalg.norm(mv.max(0) - mv.min(0))
        for p, _, expected in assert_follows_every_pose(mesh, cage, reference, mv, cv, data / model, f"{model}: grid deformer"):
            assert np.abs(expected - mv).max() > 1e-3 * diag, f"{model}/{p.name} hardly moves the mesh"


def test_grid_storage_saves_reopens_without_the_add_on_and_appends(bound, data, tmp_path):
    mesh, cage, *_ = bound
    set_cage(cage, sc.load_obj(data / "armadillo" / "cage_deformed_03.obj")[0])
    assert_reopens_and_appends_as_here(mesh, "Armadillo Stokes Nodes", tmp_path)


def test_grid_unbind_restores_the_mesh_and_removes_the_nodes_object(bound):
    mesh, cage, *_, before = bound
    assert_unbinds_to(mesh, before)


def test_grid_rebind_replaces_its_nodes_object(bound):
    mesh, cage, *_ = bound
    from bl_ext.user_default.stokes_cage import storage
    first = storage.metadata(mesh)["nodes_object"]
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=24, storage="GRID") == {"FINISHED"}
    meta = storage.metadata(mesh)
    assert meta["nodes_object"] == first and len(bpy.data.objects[first].data.vertices) == meta["grid_nodes"]
    assert sum(o.name.startswith("Armadillo Stokes Nodes") for o in bpy.data.objects) == 1
    # Back to dense storage: the nodes object goes.
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(resolution=24, storage="DENSE") == {"FINISHED"}
    assert first not in bpy.data.objects


def test_grid_bake_to_shape_keys_equals_the_live_result(bound):
    mesh, cage, *_ = bound
    key_cage_scale(cage, {1: (0.01, 0.01, 0.01), 3: (0.013, 0.013, 0.01)})
    assert_bake_plays_back_live(mesh, 1, 3)
