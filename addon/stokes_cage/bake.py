"""What a bake writes: per-frame shape keys, a PC2 cache with its Mesh Cache modifier, or (rig.py) an
armature with fitted skin weights. Each bake holds what the mesh shows, every binding's offsets; the
bindings stay and are switched off. The operator is operators/bake.py."""
import bpy
import numpy as np

from . import names, rig, scene_io, shapekeys
from .binding import remove_rig
from .utils.pc2 import write_pc2


def switch_off_deformers(obj) -> None:
    for m in scene_io.our_modifiers(obj):
        m.show_viewport = m.show_render = False


def bake_cache(obj, filepath: str, frames: np.ndarray, start: int):
    """Writes frames (F, N, 3) to the PC2 file and plays it with a Mesh Cache modifier."""
    write_pc2(bpy.path.abspath(filepath), frames, start)
    cache = obj.modifiers.new(names.CACHE_MODIFIER, "MESH_CACHE")
    cache.cache_format = "PC2"
    cache.filepath = filepath
    cache.frame_start = start
    return cache


def bake_shape_keys(obj, frames: np.ndarray, start: int) -> list:
    return shapekeys.write_frame_keys(obj, names.BAKE_KEYS, frames, start)


def install_rig(context, obj, meta, mod, cage_name, rest, cages, start, end, fit, influences) -> dict:
    """Builds the rig for a binding from a stokes_cage.fit_skinning result (replacing an earlier rig), puts
    its Armature modifier right after the live deformer and switches that off; records the bake in the
    metadata."""
    if meta.get("rig") is not None:
        remove_rig(obj, meta)
    idx, skin, report = fit
    baked = rig.build_rig(context, obj, cage_name, rest, cages, start, idx, skin, fit.transforms, fit.heads)
    # Right after the live deformer, where its offsets were added: later modifiers still apply on top.
    scene_io.move_modifier(obj, obj.modifiers[baked["modifier"]], list(obj.modifiers).index(mod) + 1)
    mod.show_viewport = mod.show_render = False  # the binding stays; the rig plays instead
    baked.update(frame_start=start, frame_end=end, influences=influences, rms=report["rms_all"],
                 max=report["max_all"], bones=report["bones"])
    obj[meta["key"]]["rig"] = baked
    return baked
