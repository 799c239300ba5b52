"""Every operator called the way pipeline scripts call them: 'EXEC_DEFAULT' with the objects selected
(plain), and with the objects named in ``context.temp_override(...)`` while nothing is selected in the
scene (override), in background mode with no window. Each call must finish and leave the selection, the
active object and every object's mode as it found them (Generate Cage excepted: like Blender's own Add
operators it leaves its new cage selected and active, ready for Bind)."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from helpers import blob_scene, evaluated_positions  # noqa: E402

HOW = ("plain", "override")


def scene_state():
    vl = bpy.context.view_layer
    active = vl.objects.active
    return (sorted(o.name for o in vl.objects if o.select_get()), active.name if active else None,
            {o.name: o.mode for o in vl.objects})


def call(how, op, active, selected, **props):
    """Runs bpy.ops.object.<op> one way; returns its result after checking the scene state it left."""
    vl = bpy.context.view_layer
    for o in vl.objects:
        o.select_set(False)
    if how == "plain":
        for o in selected:
            o.select_set(True)
        vl.objects.active = active
    else:
        vl.objects.active = None  # the script names everything; nothing in the scene is selected or active
    before = scene_state()
    operator = getattr(bpy.ops.object, op)
    if how == "plain":
        result = operator("EXEC_DEFAULT", **props)
    else:
        with bpy.context.temp_override(active_object=active, object=active, selected_objects=list(selected),
                                       selected_editable_objects=list(selected)):
            result = operator("EXEC_DEFAULT", **props)
    assert result == {"FINISHED"}, f"{op} ({how}): {result}"
    if op != "stokes_cage_generate":
        selected, active, modes = scene_state()
        # Objects the call made (a rig) or removed (Unbind's rig) are not "changed".
        kept = modes.keys() & before[2].keys()
        assert (selected, active, {n: modes[n] for n in kept}) == (before[0], before[1], {n: before[2][n] for n in kept}), f"{op} ({how}) changed the selection, the active object or a mode"
    return result


@pytest.mark.parametrize("how", HOW)
def test_bind_influence_bakes_and_unbind(extension, how, tmp_path):
    mesh, cage = blob_scene()
    rest = evaluated_positions(mesh)
    call(how, "stokes_cage_bind", cage, [mesh, cage], resolution=20)
    assert "stokes_cage" in mesh
    bpy.context.scene.frame_set(3)
    assert np.abs(evaluated_positions(mesh) - rest).max() > 1e-2   # it follows the cage
    call(how, "stokes_cage_show_influence", mesh, [mesh], cage_vertex=0)
    call(how, "stokes_cage_hide_influence", mesh, [mesh])
    # The armature bake entered Edit Mode on whatever the context named (the mesh) and made no bone.
    call(how, "stokes_cage_bake", mesh, [mesh], target="ARMATURE", frame_start=1, frame_end=4, max_influences=4)
    rig = bpy.data.objects[mesh["stokes_cage"]["rig"]["rig"]]
    assert len(rig.data.bones) == len(cage.data.vertices) + 1 and rig.mode == "OBJECT"
    rig_name = rig.name
    call(how, "stokes_cage_bake", mesh, [mesh], target="SHAPE_KEYS", frame_start=1, frame_end=4)
    assert len(mesh.data.shape_keys.key_blocks) == 5
    call(how, "stokes_cage_bake", mesh, [mesh], target="CACHE", frame_start=1, frame_end=4,
         filepath=str(tmp_path / "blob.pc2"))
    assert (tmp_path / "blob.pc2").stat().st_size > 0
    call(how, "stokes_cage_cancel", mesh, [mesh])
    call(how, "stokes_cage_unbind", mesh, [mesh])
    assert "stokes_cage" not in mesh and rig_name not in bpy.data.objects


@pytest.mark.parametrize("how", HOW)
def test_capture_operators(extension, how, tmp_path):
    mesh, cage = blob_scene()
    call(how, "stokes_cage_generate", mesh, [mesh])
    generated = bpy.data.objects[f"{mesh.name} Cage"]
    assert len(generated.data.polygons) > 0 and bpy.context.view_layer.objects.active == generated
    # A capture to fit: the blob's deformation over frames 1-4, baked to a PC2 played by Mesh Cache.
    call(how, "stokes_cage_bind", cage, [mesh, cage], resolution=20)
    call(how, "stokes_cage_bake", mesh, [mesh], target="CACHE", frame_start=1, frame_end=4,
         filepath=str(tmp_path / "capture.pc2"))
    call(how, "stokes_cage_fit_sequence", mesh, [mesh], source="MODIFIERS", frame_start=1, frame_end=4)
    assert len(cage.data.shape_keys.key_blocks) >= 5
    call(how, "stokes_cage_squash_stretch", cage, [cage], stretch=1.2, axis="Z")
    call(how, "stokes_cage_exaggerate", cage, [cage], factor=1.3)
    call(how, "stokes_cage_smooth_motion", cage, [cage], sigma=1.0)


def edit_mode(obj):
    """Edit Mode on obj alone, as a user enters it (Edit Mode's entry reads the view layer's active object)."""
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.object.mode_set(mode="EDIT") == {"FINISHED"}
    assert obj.mode == "EDIT"


def test_operators_run_from_edit_mode_and_leave_it_as_it_was(extension):
    mesh, cage = blob_scene()
    edit_mode(cage)          # a script that was editing the cage binds to it
    call("override", "stokes_cage_bind", cage, [mesh, cage], resolution=20)
    assert "stokes_cage" in mesh and cage.mode == "EDIT"
    bpy.context.view_layer.objects.active = cage
    bpy.ops.object.mode_set(mode="OBJECT")
    edit_mode(mesh)          # and bakes the rig while in Edit Mode on the mesh
    call("override", "stokes_cage_bake", mesh, [mesh], target="ARMATURE", frame_start=1, frame_end=4)
    assert mesh.mode == "EDIT" and len(bpy.data.objects[mesh["stokes_cage"]["rig"]["rig"]].data.bones) == 27
    call("override", "stokes_cage_unbind", mesh, [mesh])
    assert "stokes_cage" not in mesh and mesh.mode == "EDIT"
