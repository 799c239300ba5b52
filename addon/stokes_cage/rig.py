"""The armature bake's scene side: a rig of one translation-only bone per cage vertex, keyed per frame, or
(with a bone budget) a few rigid bones keyed with a rotation and a location per frame, and vertex groups
with fitted skin weights, read by an ordinary Armature modifier (glTF and FBX carry them).

Bones live in the mesh's local space: the rig takes the mesh's parent and world transform, and the mesh
becomes the rig's child (its own transform kept through the parent inverse), the hierarchy glTF, FBX and
engines expect of a skinned mesh. The Armature modifier then sees the space the bind used. Unbind puts the
mesh's parent back. Bone j
points along +Z from the rest cage vertex j; its pose location in frame f is the cage vertex's offset
t_fj = c'_fj − c_j, expressed in the bone's own axes. Bone C ("<cage>.root") never moves: it is the rig's
root (engines want a single root joint) and holds the weight the fit leaves at rest. A budget rig's bone j
has its head where its weight sits at rest and is named by where that is on the model (height band and
side, Blender's .L/.R for mirroring); its fitted motion x -> R x + T becomes the pose M⁻¹ X M in the bone's
own space (M its rest matrix, X the motion), keyed as a quaternion and a location.
"""
import bpy
import numpy as np
from mathutils import Matrix

from .names import RIG_MODIFIER, RIG_SUFFIX
from .scene_io import naming


def bone_names(cage_name: str, cage_vertices: int) -> list:
    """Names of the cage-vertex bones (and vertex groups), then the root's."""
    return [f"{cage_name}.{j:03d}" for j in range(cage_vertices)] + [f"{cage_name}.root"]


BANDS = ("foot", "low", "mid", "high", "top")


def budget_bone_names(cage_name: str, heads_world: np.ndarray) -> list:
    """Names an animator can read for budget bones, from their rest heads in world space (Z up): the
    height band, a number within it (bottom to top) and .L/.R for the side of X they are on, then the
    root's. E.g. "Cage.high.02.L"."""
    lo, hi = heads_world.min(0), heads_world.max(0)
    span = np.maximum(hi - lo, 1e-12)
    band = np.minimum((len(BANDS) * (heads_world[:, 2] - lo[2]) / span[2]).astype(int), len(BANDS) - 1)
    side_x = (heads_world[:, 0] - (lo[0] + hi[0]) / 2) / span[0]
    names, counts = [None] * len(heads_world), {}
    for j in np.lexsort((heads_world[:, 2], band)):
        suffix = ".L" if side_x[j] > 0.05 else ".R" if side_x[j] < -0.05 else ""
        key = (band[j], suffix)
        counts[key] = counts.get(key, 0) + 1
        names[j] = f"{cage_name}.{BANDS[band[j]]}.{counts[key]:02d}{suffix}"
    return names + [f"{cage_name}.root"]


def remove_rig(obj, bake: dict) -> None:
    """Removes what an armature bake added to obj and the scene (rig, its data and action, vertex groups,
    the Armature modifier) and gives obj its parent back. Missing pieces are skipped: the user may have
    deleted some."""
    mod = obj.modifiers.get(bake.get("modifier", ""))
    if mod is not None and mod.type == "ARMATURE":
        obj.modifiers.remove(mod)
    for name in bake.get("groups", []):
        vg = obj.vertex_groups.get(name)
        if vg is not None:
            obj.vertex_groups.remove(vg)
    rig = bpy.data.objects.get(bake.get("rig", ""))
    if obj.parent is not None and obj.parent == rig:
        # The parent first: removing the rig while it is still the parent would move the mesh.
        obj.parent = bpy.data.objects.get(bake.get("parent", "")) if bake.get("parent") else None
        obj.parent_type = bake.get("parent_type", "OBJECT")
        obj.parent_bone = bake.get("parent_bone", "")
        obj.matrix_parent_inverse = Matrix(np.array(list(bake["parent_inverse"])).reshape(4, 4).tolist())
    if rig is not None and rig.type == "ARMATURE":
        arm = rig.data
        action = rig.animation_data.action if rig.animation_data else None
        bpy.data.objects.remove(rig)
        if arm is not None and arm.users == 0:
            bpy.data.armatures.remove(arm)
        if action is not None and action.users == 0:
            bpy.data.actions.remove(action)


def build_rig(context, obj, cage_name: str, rest_cage: np.ndarray, cage_frames: np.ndarray, frame_start: int,
              indices: np.ndarray, weights: np.ndarray, transforms=None, heads=None):
    """Creates the rig, its animation, the vertex groups and the Armature modifier on obj; returns what
    :func:`remove_rig` needs to take it all away again (names, and obj's parent before). rest_cage (C, 3)
    and cage_frames (F, C, 3) are in obj's local space; indices and weights (N, k) come from
    stokes_cage.fit_skinning with static_bone=True, and with a bone budget so do transforms (F, B, 4, 3)
    and heads (B, 3), the root (static) bone last."""
    if transforms is None:
        c = len(rest_cage)
        names, bone_heads = bone_names(cage_name, c), rest_cage
    else:
        c = len(heads) - 1
        m = np.array(obj.matrix_world)
        names = budget_bone_names(cage_name, heads[:c] @ m[:3, :3].T + m[:3, 3])
        bone_heads = heads[:c]
    lo, hi = rest_cage.min(0), rest_cage.max(0)
    length = max(0.03 * float(np.linalg.norm(hi - lo)), 1e-6)

    arm = bpy.data.armatures.new(cage_name + RIG_SUFFIX)
    rig = bpy.data.objects.new(cage_name + RIG_SUFFIX, arm)
    for coll in obj.users_collection or [context.scene.collection]:
        coll.objects.link(rig)
    bake = dict(rig=rig.name, parent=obj.parent.name if obj.parent else "", parent_type=obj.parent_type,
                parent_bone=obj.parent_bone, parent_inverse=[x for row in obj.matrix_parent_inverse for x in row])
    rig.parent = obj.parent
    rig.parent_type, rig.parent_bone = obj.parent_type, obj.parent_bone
    rig.matrix_world = obj.matrix_world.copy()
    context.view_layer.update()
    obj.parent = rig
    obj.matrix_parent_inverse = rig.matrix_world.inverted()
    _add_bones(rig, names, bone_heads, length, centre=rest_cage.mean(0))
    if transforms is None:
        _animate(rig, names[:c], rest_cage, cage_frames, frame_start)
    else:
        _animate_rigid(rig, names[:c], transforms[:, :c], frame_start)
    groups = _vertex_groups(obj, names, indices, weights)
    mod = obj.modifiers.new(f"{RIG_MODIFIER} {cage_name}", "ARMATURE")
    mod.object = rig
    mod.use_vertex_groups = True
    mod.use_bone_envelopes = False
    bake.update(modifier=mod.name, groups=groups)
    return bake


def _add_bones(rig, names, heads, length, centre):
    """Edit bones need Edit Mode on the rig: entered and left through an override that names the rig, so a
    script's override (naming the mesh) or the selection cannot send it to another object, and neither the
    selection nor the active object changes."""
    with naming(rig):
        bpy.ops.object.mode_set(mode="EDIT")
        try:
            eb = rig.data.edit_bones
            root = eb.new(names[-1])
            root.head, root.tail = tuple(centre), tuple(centre + (0.0, 0.0, 2 * length))
            for name, head in zip(names[:-1], heads):
                b = eb.new(name)
                b.head, b.tail = tuple(head), tuple(head + (0.0, 0.0, length))
                b.parent = root
                b.use_connect = False
        finally:
            bpy.ops.object.mode_set(mode="OBJECT")


def _fcurve_collection(rig, action):
    """Where new F-curves go: the action itself before Blender 4.4, its slot's channel bag after."""
    if not hasattr(action, "layers"):
        return action.fcurves
    slot = action.slots.new(id_type="OBJECT", name=rig.name)
    rig.animation_data.action_slot = slot
    strip = action.layers.new("Layer").strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True).fcurves


def _new_action(rig, frames: int, frame_start: int):
    """A new action on the rig; returns where its F-curves go and the frame of each key."""
    rig.animation_data_create()
    action = bpy.data.actions.new(rig.name + " Action")
    rig.animation_data.action = action
    return _fcurve_collection(rig, action), np.arange(frame_start, frame_start + frames, dtype=np.float32)


def _key_linear(fcurves, path: str, times: np.ndarray, values: np.ndarray) -> None:
    """One F-curve per column of values (frames, channels) on the data path, a linear key per frame."""
    for axis in range(values.shape[1]):
        fc = fcurves.new(path, index=axis)
        kp = fc.keyframe_points
        kp.add(len(times))
        kp.foreach_set("co", np.column_stack([times, values[:, axis]]).astype(np.float32).ravel())
        for p in kp:
            p.interpolation = "LINEAR"
        fc.update()


def _animate(rig, names, rest_cage, cage_frames, frame_start):
    """One linear key per frame on each bone's location: the offset of its cage vertex in the bone's axes."""
    fcurves, times = _new_action(rig, len(cage_frames), frame_start)
    offsets = cage_frames - rest_cage[None]
    for j, name in enumerate(names):
        rot = np.array(rig.data.bones[name].matrix_local.to_3x3())
        _key_linear(fcurves, f'pose.bones["{name}"].location', times, offsets[:, j] @ rot)  # R^T t, every frame


def _animate_rigid(rig, names, transforms, frame_start):
    """Linear keys per frame on each bone's quaternion and location: its fitted motion X (x -> R x + T, the
    mesh's local space) as the pose L = M⁻¹ X M in the bone's rest space M; quaternions kept on one side,
    so the keys interpolate the short way."""
    f = len(transforms)
    fcurves, times = _new_action(rig, f, frame_start)
    for j, name in enumerate(names):
        m = np.array(rig.data.bones[name].matrix_local)
        m_inv = np.linalg.inv(m)
        locs, quats = np.empty((f, 3)), np.empty((f, 4))
        for k in range(f):
            x = np.eye(4)
            x[:3, :3], x[:3, 3] = transforms[k, j, :3], transforms[k, j, 3]
            pose = m_inv @ x @ m
            q = np.array(Matrix(pose[:3, :3].tolist()).to_quaternion())
            if k and q @ quats[k - 1] < 0:
                q = -q
            locs[k], quats[k] = pose[:3, 3], q
        rig.pose.bones[name].rotation_mode = "QUATERNION"
        _key_linear(fcurves, f'pose.bones["{name}"].location', times, locs)
        _key_linear(fcurves, f'pose.bones["{name}"].rotation_quaternion', times, quats)


def _vertex_groups(obj, names, indices, weights) -> list:
    """One vertex group per bone that carries weight; returns their names."""
    used = np.unique(indices[weights > 0])
    groups = {}
    for j in used:
        old = obj.vertex_groups.get(names[j])
        if old is not None:
            obj.vertex_groups.remove(old)
        groups[int(j)] = obj.vertex_groups.new(name=names[j])
    for i, (row, w) in enumerate(zip(indices.tolist(), weights.tolist())):
        for j, x in zip(row, w):
            if x > 0.0:
                groups[j].add([i], x, "REPLACE")
    return [names[j] for j in sorted(groups)]


def deformer_gain(obj, mod) -> np.ndarray:
    """Strength times Mask of the live deformer, per vertex (N,): what scales its offset."""
    from . import nodes
    tree = mod.node_group
    n = len(obj.data.vertices)
    strength = float(mod[nodes.input_identifier(tree, "Strength")])
    ident = nodes.input_identifier(tree, "Mask")
    if not mod.get(ident + "_use_attribute"):
        return np.full(n, strength * float(mod[ident]))
    name = mod.get(ident + "_attribute_name", "")
    mask = np.zeros(n)  # Named Attribute reads zeros for a name that is not there
    vg = obj.vertex_groups.get(name)
    if vg is not None:
        gi = vg.index
        for v in obj.data.vertices:
            for g in v.groups:
                if g.group == gi:
                    mask[v.index] = g.weight
    elif name in obj.data.attributes and obj.data.attributes[name].domain == "POINT":
        a = obj.data.attributes[name]
        if a.data_type in {"FLOAT", "INT", "BOOLEAN"}:
            buf = np.empty(n, dtype=np.float32 if a.data_type == "FLOAT" else np.int32 if a.data_type == "INT" else bool)
            a.data.foreach_get("value", buf)
            mask = buf.astype(np.float64)
    return strength * mask


def bind_rest_cage(obj, meta: dict, weights: np.ndarray) -> np.ndarray:
    """The cage at bind time in obj's local space: stored by the bind, or (bindings made before it was
    stored) recovered from the rest term Σ w c by least squares."""
    stored = meta.get("rest_cage")
    if stored is not None:
        return np.array(list(stored), dtype=np.float64).reshape(-1, 3)
    n = len(obj.data.vertices)
    rest = np.empty(n * 3, dtype=np.float32)
    obj.data.attributes[meta["prefix"] + "rest"].data.foreach_get("vector", rest)
    return np.linalg.lstsq(weights, rest.reshape(-1, 3).astype(np.float64), rcond=None)[0]
