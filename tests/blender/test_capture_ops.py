"""Performance capture end to end in headless Blender, on a synthetic capture with a known answer: the
armadillo deformed through its shipped cage poses, with noise, played by a Mesh Cache modifier (PC2) or
read from a folder of OBJ files; Generate Cage, Bind, Fit Cage to Sequence, then the edits."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")
import stokes_cage as sc  # noqa: E402

from helpers import clean_scene, draw_panel, evaluated_positions, mesh_object, select_for_bind  # noqa: E402

FRAMES = 24


@pytest.fixture()
def capture(extension, data, tmp_path):
    from bl_ext.user_default.stokes_cage.utils.pc2 import write_pc2
    clean_scene()
    mv, mf = sc.load_obj(data / "armadillo" / "mesh.obj")
    cv, cf = sc.load_obj(data / "armadillo" / "cage.obj")
    poses = [sc.load_obj(p)[0] for p in sorted((data / "armadillo").glob("cage_deformed_*.obj"))[:3]]
    w = sc.bind(cv, cf, mv, method="mvc").weights
    keys = np.array([cv] + poses)
    t = np.linspace(0, len(keys) - 1, FRAMES)
    i = np.minimum(t.astype(int), len(keys) - 2)
    a = (t - i)[:, None, None]
    truth = (1 - a) * keys[i] + a * keys[i + 1]
    diag = np.linalg.norm(mv.max(0) - mv.min(0))
    frames = np.einsum("nc,fcd->fnd", w, truth) + 1e-3 * diag * np.random.default_rng(0).standard_normal((FRAMES, len(mv), 3))
    frames[0] = mv   # the capture starts in the template pose
    pc2 = tmp_path / "capture.pc2"
    write_pc2(str(pc2), frames.astype(np.float32), 1)
    mesh = mesh_object("Capture", mv, mf)
    cache = mesh.modifiers.new("Cache", "MESH_CACHE")
    cache.cache_format = "PC2"
    cache.filepath = str(pc2)
    cache.frame_start = 1          # PC2 frame 0 plays at scene frame 1
    cage = mesh_object("Cage", cv, cf)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, FRAMES
    return mesh, cage, mv, mf, cv, cf, frames, truth, diag


def bind_and_fit(mesh, cage):
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(method="MVC") == {"FINISHED"}
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_fit_sequence(source="MODIFIERS", frame_start=1, frame_end=FRAMES) == {"FINISHED"}


def cage_positions(cage):
    return evaluated_positions(cage)


def test_fit_from_mesh_cache_plays_the_capture_back_through_the_cage(capture):
    mesh, cage, mv, mf, cv, cf, frames, truth, diag = capture
    bind_and_fit(mesh, cage)
    assert not mesh.modifiers["Cache"].show_viewport       # the cage animation plays the capture now
    keys = [k.name for k in cage.data.shape_keys.key_blocks]
    assert keys[0] == "Basis" and len(keys) == FRAMES + 1 and keys[1] == "Fit 1"
    scene = bpy.context.scene
    for f in (1, 9, FRAMES):
        scene.frame_set(f)
        # The live result is the captured frame: W C_f + R_f (float32 storage: 1e-5 of the diagonal).
        assert np.abs(evaluated_positions(mesh) - frames[f - 1]).max() < 1e-5 * diag
        # And the fitted cage is the true one, to well within the noise (1e-3 of the diagonal per axis).
        err = np.linalg.norm(cage_positions(cage) - truth[f - 1], axis=1)
        assert np.sqrt((err ** 2).mean()) < 1e-3 * diag
    meta = dict(mesh["stokes_cage_capture"])
    assert meta["frames"] == FRAMES and meta["rms_max"] < 2e-3


def test_squash_stretch_exaggerate_and_smooth_edit_the_capture(capture):
    mesh, cage, mv, mf, cv, cf, frames, truth, diag = capture
    bind_and_fit(mesh, cage)
    scene = bpy.context.scene
    bpy.context.view_layer.objects.active = cage
    scene.frame_set(1)
    assert bpy.ops.object.stokes_cage_squash_stretch(stretch=1.0, axis="Z", keyframe=True) == {"FINISHED"}
    scene.frame_set(FRAMES)
    assert bpy.ops.object.stokes_cage_squash_stretch(stretch=1.5, axis="Z", keyframe=True) == {"FINISHED"}
    mid = FRAMES // 2
    scene.frame_set(mid)
    mod = cage.modifiers["StokesCage Edit"]
    from bl_ext.user_default.stokes_cage import nodes
    tree = mod.node_group
    s = mod[nodes.input_identifier(tree, "Stretch")]
    assert 1.0 < s < 1.5                                    # keyed: interpolated between the two keys
    # The edited cage is exactly the Python edit of the fitted pose ...
    fitted = np.array([kb.data[i].co[:] for kb in [cage.data.shape_keys.key_blocks[f"Fit {mid}"]]
                       for i in range(len(cv))])
    pivot = np.array(mod[nodes.input_identifier(tree, "Pivot")][:])
    expected_cage = sc.squash_stretch(fitted[None], s, axis=2, pivot=pivot)[0]
    assert np.abs(cage_positions(cage) - expected_cage).max() < 1e-5 * diag
    # ... and the mesh follows as P'_f = W C'_f + R_f, keeping its volume (it is closed).
    scene.frame_set(FRAMES)
    v = sc.mesh_volume(evaluated_positions(mesh), mf)
    v0 = sc.mesh_volume(frames[-1], mf)
    assert abs(v / v0 - 1) < 5e-3
    z = evaluated_positions(mesh)[:, 2]
    assert z.max() - z.min() > 1.3 * (frames[-1][:, 2].max() - frames[-1][:, 2].min())
    # Exaggeration about the temporal mean.
    assert bpy.ops.object.stokes_cage_exaggerate(factor=2.0) == {"FINISHED"}
    mod[nodes.input_identifier(tree, "Stretch")] = 1.0
    if mod.id_data.animation_data:
        mod.id_data.animation_data_clear()
    scene.frame_set(mid)
    keys = np.array([[kb.data[i].co[:] for i in range(len(cv))] for kb in cage.data.shape_keys.key_blocks[1:]])
    expected = sc.exaggerate(keys, 2.0)[mid - 1]
    assert np.abs(cage_positions(cage) - expected).max() < 1e-4 * diag
    # Smoothing rewrites the keys with the Gaussian-smoothed trajectory.
    assert bpy.ops.object.stokes_cage_smooth_motion(sigma=2.0) == {"FINISHED"}
    after = np.array([[kb.data[i].co[:] for i in range(len(cv))] for kb in cage.data.shape_keys.key_blocks[1:]])
    np.testing.assert_allclose(after, sc.smooth_trajectory(keys, 2.0), atol=1e-5 * diag)


def test_undo_restores_the_scene_before_the_fit(capture):
    mesh, cage, *_ = capture
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(method="MVC") == {"FINISHED"}
    bpy.context.view_layer.objects.active = mesh
    assert "UNDO" in bpy.types.OBJECT_OT_stokes_cage_fit_sequence.bl_options
    with bpy.context.temp_override(window=bpy.context.window_manager.windows[0]):
        bpy.ops.ed.undo_push(message="before fit")
        assert bpy.ops.object.stokes_cage_fit_sequence(source="MODIFIERS", frame_start=1, frame_end=FRAMES) == {"FINISHED"}
        bpy.ops.ed.undo_push(message="fit")
        bpy.ops.ed.undo()
    cage = bpy.data.objects["Cage"]
    mesh = bpy.data.objects["Capture"]
    assert cage.data.shape_keys is None and mesh.data.shape_keys is None
    assert mesh.modifiers["Cache"].show_viewport


def test_fit_from_an_obj_folder(capture, tmp_path):
    mesh, cage, mv, mf, cv, cf, frames, truth, diag = capture
    folder = tmp_path / "objs"
    folder.mkdir()
    for k in range(5):
        with open(folder / f"frame_{k:04d}.obj", "w") as fh:
            fh.writelines(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in frames[k])
            fh.writelines("f " + " ".join(str(i + 1) for i in f) + "\n" for f in mf)
    mesh.modifiers.remove(mesh.modifiers["Cache"])
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(method="MVC") == {"FINISHED"}
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_fit_sequence(source="OBJ_FOLDER", directory=str(folder), frame_start=10) == {"FINISHED"}
    bpy.context.scene.frame_set(13)
    assert np.abs(evaluated_positions(mesh) - frames[3]).max() < 1e-5 * diag
    # A folder whose files do not match the template is refused, naming the file.
    with open(folder / "frame_9999.obj", "w") as fh:
        fh.write("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(RuntimeError, match="frame_9999.obj has 3 vertices"):
        bpy.ops.object.stokes_cage_fit_sequence(source="OBJ_FOLDER", directory=str(folder))


def test_generate_cage_operator_makes_a_bindable_cage(capture):
    mesh, cage, mv, *_ = capture
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.object.stokes_cage_generate(target_vertices=60) == {"FINISHED"}
    made = bpy.context.active_object
    assert made.name == "Capture Cage" and made.display_type == "WIRE" and mesh.select_get()
    assert len(made.data.vertices) <= 60 and all(len(p.vertices) == 3 for p in made.data.polygons)
    assert bpy.ops.object.stokes_cage_bind(method="MVC", outside="REFUSE") == {"FINISHED"}


def write_mdd(path, frames):
    """MDD (big-endian): frame count, point count, one time per frame, then the positions."""
    f, n, _ = frames.shape
    with open(path, "wb") as fh:
        fh.write(np.array([f, n], dtype=">i4").tobytes())
        fh.write((np.arange(f, dtype=">f4") / 24.0).tobytes())
        fh.write(np.ascontiguousarray(frames, dtype=">f4").tobytes())


def test_fit_from_mdd_and_from_alembic(capture, tmp_path):
    mesh, cage, mv, mf, cv, cf, frames, truth, diag = capture
    scene = bpy.context.scene
    # MDD through Mesh Cache.
    mdd = tmp_path / "capture.mdd"
    write_mdd(mdd, frames.astype(np.float32))
    cache = mesh.modifiers["Cache"]
    cache.cache_format = "MDD"
    cache.filepath = str(mdd)
    played = []
    for f in (1, 7, FRAMES):
        scene.frame_set(f)
        played.append(evaluated_positions(mesh))
    assert np.abs(played[1] - frames[6]).max() < 1e-4 * diag     # Mesh Cache plays the MDD frames as written
    bind_and_fit(mesh, cage)
    for f, p in zip((1, 7, FRAMES), played):
        scene.frame_set(f)
        assert np.abs(evaluated_positions(mesh) - p).max() < 1e-5 * diag
    # Alembic through Mesh Sequence Cache: export the fitted playback, import it as a new template.
    abc = tmp_path / "capture.abc"
    bpy.ops.object.select_all(action="DESELECT")
    mesh.select_set(True)
    bpy.context.view_layer.objects.active = mesh
    assert bpy.ops.wm.alembic_export(filepath=str(abc), start=1, end=FRAMES, selected=True) == {"FINISHED"}
    before = set(bpy.data.objects)
    assert bpy.ops.wm.alembic_import(filepath=str(abc)) == {"FINISHED"}
    imported = next(o for o in bpy.data.objects if o not in before and o.type == "MESH")
    assert any(m.type == "MESH_SEQUENCE_CACHE" for m in imported.modifiers)
    seq = []
    for f in (1, 7, FRAMES):
        scene.frame_set(f)
        seq.append(evaluated_positions(imported))
    assert np.abs(seq[1] - seq[0]).max() > 1e-2 * diag            # it moves
    cage2 = mesh_object("Cage 2", cv, cf)
    cage2.matrix_world = imported.matrix_world
    select_for_bind(imported, cage2)
    assert bpy.ops.object.stokes_cage_bind(method="MVC") == {"FINISHED"}
    bpy.context.view_layer.objects.active = imported
    assert bpy.ops.object.stokes_cage_fit_sequence(source="MODIFIERS", frame_start=1, frame_end=FRAMES) == {"FINISHED"}
    assert not next(m for m in imported.modifiers if m.type == "MESH_SEQUENCE_CACHE").show_viewport
    for f, p in zip((1, 7, FRAMES), seq):
        scene.frame_set(f)
        assert np.abs(evaluated_positions(imported) - p).max() < 1e-5 * diag


def test_a_cage_modifier_that_changes_the_vertex_count_is_reported(capture):
    mesh, cage, *_ = capture
    select_for_bind(mesh, cage)
    assert bpy.ops.object.stokes_cage_bind(method="MVC") == {"FINISHED"}
    from bl_ext.user_default.stokes_cage import storage
    assert storage.binding_problem(mesh) is None
    cage.modifiers.new("Smooth it", "SUBSURF")
    problem = storage.binding_problem(mesh)
    assert problem is not None and "Smooth it" in problem and "changes its vertex count" in problem
    cage.modifiers.new("Bend", "SIMPLE_DEFORM")
    cage.modifiers.remove(cage.modifiers["Smooth it"])
    assert storage.binding_problem(mesh) is None          # deforming modifiers are fine


def test_the_panel_draws_in_every_state(capture):
    """The sidebar panel's draw code, with a stand-in layout (headless Blender has no UI to draw into):
    no object, an unbound mesh, a bound mesh and cage, a cage with a fitted capture, a stale binding."""
    mesh, cage, *_ = capture
    draw = draw_panel
    assert "object.stokes_cage_generate" in draw(mesh)
    draw(None)
    bind_and_fit(mesh, cage)
    assert "object.stokes_cage_fit_sequence" in draw(mesh)
    assert "object.stokes_cage_squash_stretch" in draw(cage)
    cage.modifiers.new("Smooth it", "SUBSURF")
    assert any("changes its vertex count" in str(t) for t in draw(mesh))
