"""Input normalisation shared by the public functions: NumPy arrays in the shapes the core takes."""
import numpy as np

from ._native import StokesCageError


def points3(a, what: str, allow_empty: bool = False) -> np.ndarray:
    """An (N, 3) C-contiguous float64 array, or a StokesCageError naming ``what``."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise StokesCageError(f"{what} must be an array of shape (N, 3); got shape {arr.shape}")
    if arr.shape[0] == 0 and not allow_empty:
        raise StokesCageError(f"{what} is empty; nothing to bind")
    return np.ascontiguousarray(arr)  # copies only when the input is not already C-contiguous float64


def faces(f, what: str = "cage_faces") -> list:
    """Faces as lists of ints, from index lists or an (F, k) integer array."""
    if isinstance(f, np.ndarray):
        if f.ndim != 2:
            raise StokesCageError(f"{what} as an array must have shape (F, k); got {f.shape}")
        return f.astype(np.int64).tolist()
    try:
        return [[int(i) for i in face] for face in f]
    except TypeError as e:
        raise StokesCageError(f"{what} must be a list of index lists or an (F, 3) integer array") from e
