"""Per-frame shape keys: one key per frame, keyed 0 / 1 / 0 around its frame, so frame f shows key f.

Used by the bake (the deformed mesh), the sequence fit (the fitted cage poses and the capture's residual
detail on the mesh) and the trajectory smoothing (which rewrites the cage poses in place)."""
import numpy as np


def write_frame_keys(obj, prefix: str, frames: np.ndarray, start: int) -> list:
    """Adds keys ``f"{prefix} {frame}"`` with absolute positions frames[k] (F, N, 3) for frame start + k,
    replacing keys of that prefix left by an earlier run. Returns the key names."""
    remove_frame_keys(obj, prefix)
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    names, keys = [], []
    # Create every key first, then fill and key them: adding keys after keyframes slows every frame_set.
    for k in range(len(frames)):
        kb = obj.shape_key_add(name=f"{prefix} {start + k}", from_mix=False)
        keys.append(kb)
        names.append(kb.name)
    for k, (kb, co) in enumerate(zip(keys, frames)):
        kb.data.foreach_set("co", np.ascontiguousarray(co, dtype=np.float32).reshape(-1))
        f = start + k
        for t, v in ((f - 1, 0.0), (f, 1.0), (f + 1, 0.0)):
            kb.value = v
            kb.keyframe_insert("value", frame=t)
    return names


def frame_keys(obj, prefix: str) -> list:
    """The keys ``f"{prefix} {frame}"``, sorted by frame: [(frame, key block)]."""
    sk = obj.data.shape_keys
    if sk is None:
        return []
    out = []
    for kb in sk.key_blocks:
        head, _, tail = kb.name.rpartition(" ")
        if head == prefix and tail.lstrip("-").isdigit():
            out.append((int(tail), kb))
    return sorted(out, key=lambda x: x[0])


def read_frame_keys(obj, prefix: str):
    """(frames (list of int), positions (F, N, 3) float64) of the keys of this prefix."""
    keys = frame_keys(obj, prefix)
    n = len(obj.data.vertices)
    co = np.empty((len(keys), n * 3), dtype=np.float32)
    for k, (_, kb) in enumerate(keys):
        kb.data.foreach_get("co", co[k])
    return [f for f, _ in keys], co.reshape(len(keys), n, 3).astype(np.float64)


def set_frame_keys(obj, prefix: str, positions: np.ndarray) -> None:
    for (_, kb), co in zip(frame_keys(obj, prefix), positions):
        kb.data.foreach_set("co", np.ascontiguousarray(co, dtype=np.float32).reshape(-1))
    obj.data.update()


def remove_frame_keys(obj, prefix: str) -> int:
    # Their F-curves stay: a key made again under the same name is keyed afresh over them.
    keys = frame_keys(obj, prefix)
    for _, kb in keys:
        obj.shape_key_remove(kb)
    return len(keys)
