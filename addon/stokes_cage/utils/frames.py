"""Frame ranges and sizes: the checks the bake, the fit and the capture reading share."""
import numpy as np


def frame_range(start: int, end: int) -> range:
    """The frames start..end inclusive; ValueError when end is before start."""
    if end < start:
        raise ValueError(f"End frame {end} is before start frame {start}")
    return range(start, end + 1)


def check_vertex_count(label, got: int, expected: int) -> None:
    """ValueError naming the frame (or file) whose vertex count is not the template's."""
    if got != expected:
        raise ValueError(f"{label} has {got} vertices, the template {expected}: the sequence must keep the "
                         "template's topology (same vertex count and order)")


def diagonal(points: np.ndarray) -> float:
    """Length of the bounding-box diagonal of (N, 3) points (0 for none)."""
    return float(np.linalg.norm(points.max(0) - points.min(0))) if len(points) else 0.0
