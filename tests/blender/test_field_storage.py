"""Field storage (the default): a cage's deformation field on one helper per cage, looked up at every
point as it arrives. Each check compares the live result against the core's own bind of the points the
modifier receives (the same cage, resolution and options): p' = p + W (c' - c), to 1e-5 of the diagonal
(the tree works in float32; the interpolation of the node rows is exact, test_grid_form.py)."""
import bmesh
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import stokes_cage as sc  # noqa: E402
from helpers import blob_scene, evaluated_positions  # noqa: E402

RES = 20
TOL = 1e-5


def bind(*objects, cage, **options):
    for o in bpy.context.view_layer.objects:
        o.select_set(o in objects or o is cage)
    bpy.context.view_layer.objects.active = cage
    assert bpy.ops.object.stokes_cage_bind("EXEC_DEFAULT", resolution=RES, **options) == {"FINISHED"}


def cage_state(cage, obj):
    """The cage's rest (its mesh) and evaluated (posed) vertices in obj's local space, and its faces."""
    m = np.array(obj.matrix_world.inverted() @ cage.matrix_world)
    rest = np.array([v.co for v in cage.data.vertices]) @ m[:3, :3].T + m[:3, 3]
    ev = cage.evaluated_get(bpy.context.evaluated_depsgraph_get())
    posed = np.array([v.co for v in ev.data.vertices]) @ m[:3, :3].T + m[:3, 3]
    return rest, posed, [list(p.vertices) for p in cage.data.polygons]


def points_of(obj):
    co = np.empty(3 * len(obj.data.attributes["position"].data), dtype=np.float32)
    obj.data.attributes["position"].data.foreach_get("vector", co)
    return co.reshape(-1, 3).astype(np.float64)


def expected(obj, cage, rest_points):
    """rest + W (c' - c) with W from the core's bind of these points in obj's space (the default method)."""
    rest, posed, faces = cage_state(cage, obj)
    b = sc.bind(rest, faces, rest_points, resolution=RES)
    return rest_points + b.weights @ (posed - rest), np.linalg.norm(np.ptp(rest, 0))


def assert_follows(obj, cage, rest_points, frame=3):
    bpy.context.scene.frame_set(frame)
    want, diagonal = expected(obj, cage, rest_points)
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
    for o in bpy.context.view_layer.objects:
        o.select_set(o is strands)
    bpy.context.view_layer.objects.active = strands
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"}
    assert not storage.is_bound(strands) and len(field_helpers()) == 1
    assert_follows(mesh, cage, points_of(mesh))
    for o in bpy.context.view_layer.objects:
        o.select_set(o is mesh)
    assert bpy.ops.object.stokes_cage_unbind() == {"FINISHED"}
    assert field_helpers() == []
