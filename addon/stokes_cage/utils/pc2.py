"""The PC2 point cache (Blender's Mesh Cache modifier reads it): a 32-byte header ("POINTCACHE2\\0",
version 1, points, start frame, sample rate, samples) and then float32 x, y, z per point per sample,
little-endian."""
import struct

import numpy as np

_HEADER = "<12siiffi"


def write_pc2(path, frames: np.ndarray, start: float) -> None:
    """Writes frames (F, N, 3) as samples of one frame each, the first at frame ``start``."""
    f, n, _ = frames.shape
    with open(path, "wb") as fh:
        fh.write(struct.pack(_HEADER, b"POINTCACHE2\0", 1, n, float(start), 1.0, f))
        fh.write(np.ascontiguousarray(frames, dtype="<f4").tobytes())


def read_pc2(path):
    """(frames (F, N, 3) float32, start frame) of a PC2 file; ValueError if it is not one."""
    with open(path, "rb") as fh:
        data = fh.read()
    size = struct.calcsize(_HEADER)
    if len(data) < size:
        raise ValueError(f"{path} is too short for a PC2 header")
    magic, version, n, start, _rate, f = struct.unpack(_HEADER, data[:size])
    if magic != b"POINTCACHE2\0" or version != 1:
        raise ValueError(f"{path} is not a PC2 point cache (version 1)")
    body = np.frombuffer(data[size:], dtype="<f4")
    if body.size != f * n * 3:
        raise ValueError(f"{path} holds {body.size} floats, its header promises {f} x {n} x 3")
    return body.reshape(f, n, 3), start
