"""Top K storage: the K largest weights of each row, renormalised to sum to 1."""
import numpy as np


def top_k(weights: np.ndarray, k: int):
    """The k largest weights per row (N, C), renormalised to sum to 1: (indices (N, k) int32, weights (N, k))."""
    k = min(k, weights.shape[1])
    idx = np.argpartition(-weights, k - 1, axis=1)[:, :k]
    w = np.take_along_axis(weights, idx, axis=1)
    w = w / w.sum(axis=1, keepdims=True)
    return idx.astype(np.int32), w


def densify(indices: np.ndarray, weights: np.ndarray, columns: int) -> np.ndarray:
    """The dense (N, columns) matrix of sparse rows: indices and weights (N, k); repeated indices add."""
    n = indices.shape[0]
    out = np.zeros((n, columns))
    rows = np.repeat(np.arange(n), indices.shape[1])
    np.add.at(out, (rows, indices.ravel()), weights.ravel())
    return out
