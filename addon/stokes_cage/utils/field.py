"""A cage's deformation field as arrays (no bpy): which grid cells some points need, the field's box of
nodes with its cell -> node lookup, and the trilinear lookup of points in it.

The grid is the one every grid method binds the cage on (``stokes_cage.grid_frame``): node (i, j, k) at
origin + h (i, j, k). A field holds the node rows U (M, C) of a set of cells; in the live tree each point
finds its cell from its position alone, so nothing is stored per point and edits of the geometry (more
vertices, other objects) keep working wherever they stay inside the field's cells.

Layout, in grid coordinates (cells of size 1): the field's box of nodes starts at node ``lo`` and has
``dims`` (nx, ny, nz) nodes; box node b = i + nx (j + ny k) (relative to ``lo``) holds ``table[b]``, the
row of U at that node or -1, and ``covered[b]``, whether the cell whose first corner is b has all 8 of its
corners in the field. A point x (grid coordinates relative to ``lo``) lies in cell floor(x) with
coefficients from x - floor(x); corner c is offset by (c & 1, c >> 1 & 1, c >> 2 & 1).
"""
import numpy as np

# Each point's cell plus this many cells all round: vertices a subdivision, a loop cut or a modifier adds
# lie on the edges and faces between the bound ones, which may cross a cell no bound vertex is in.
DILATION = 1
CORNERS = np.array([[c & 1, (c >> 1) & 1, (c >> 2) & 1] for c in range(8)], dtype=np.int64)


def to_grid(points: np.ndarray, frame: dict) -> np.ndarray:
    """Points (N, 3) in the cage's space -> grid coordinates (the node lattice is the integers)."""
    return (np.asarray(points, dtype=np.float64) - np.asarray(frame["origin"])) / frame["h"]


def cells_of(grid_points: np.ndarray, dilation: int = DILATION) -> np.ndarray:
    """The distinct cells (K, 3) int64 (each by its first corner) the points (grid coordinates) lie in,
    with ``dilation`` cells all round."""
    base = unique_cells(np.floor(grid_points).astype(np.int64))
    if dilation <= 0 or not len(base):
        return base
    r = np.arange(-dilation, dilation + 1)
    offsets = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    return unique_cells((base[:, None, :] + offsets[None]).reshape(-1, 3))


def unique_cells(cells: np.ndarray) -> np.ndarray:
    """The distinct rows of ``cells`` (K, 3) int64, sorted as ``np.unique(cells, axis=0)`` sorts them: by one
    int64 key per row (``axis=0`` sorts rows as records, some 20x slower: 0.2 s of Edit Rest Cage's every
    re-solve on the armadillo at 64)."""
    if not len(cells):
        return cells.reshape(0, 3).astype(np.int64)
    lo = cells.min(0)
    span = cells.max(0) - lo + 1
    keys = np.unique(flat((cells - lo)[:, ::-1], span[::-1]))   # x slowest: the rows' lexicographic order
    return np.stack([keys // (span[1] * span[2]), (keys // span[2]) % span[1], keys % span[2]], 1) + lo


def centers(cells: np.ndarray, frame: dict) -> np.ndarray:
    """The cells' centres in the cage's space: binding them yields the rows of every corner of each."""
    return np.asarray(frame["origin"]) + frame["h"] * (cells + 0.5)


def node_coords(node_positions: np.ndarray, frame: dict) -> np.ndarray:
    """The grid nodes (M, 3) int64 at these positions (a grid-form bind's ``node_positions``)."""
    return np.rint(to_grid(node_positions, frame)).astype(np.int64)


class Layout:
    """The field's box of nodes: ``lo`` (3,) int64, ``dims`` (3,), ``table`` (B,) int32 (row of U or -1)
    and ``covered`` (B,) bool (the cell starting at each box node has its 8 corners in the field)."""

    def __init__(self, lo, dims, table, covered=None):
        self.lo = np.asarray(lo, dtype=np.int64)
        self.dims = np.asarray(dims, dtype=np.int64)
        self.table = np.asarray(table, dtype=np.int32)
        self.covered = _covered(self.table, self.dims) if covered is None else np.asarray(covered, dtype=bool)

    @classmethod
    def of_nodes(cls, nodes: np.ndarray) -> "Layout":
        """The box around these nodes (M, 3 grid coordinates; row m of U at nodes[m])."""
        lo, hi = nodes.min(0), nodes.max(0)
        dims = hi - lo + 1
        table = np.full(int(np.prod(dims)), -1, dtype=np.int32)
        table[flat(nodes - lo, dims)] = np.arange(len(nodes), dtype=np.int32)
        return cls(lo, dims, table)

    def box_positions(self) -> np.ndarray:
        """Every box node's grid coordinates relative to ``lo`` (B, 3), in box order."""
        nx, ny, nz = (int(d) for d in self.dims)
        k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
        return np.stack([i.ravel(), j.ravel(), k.ravel()], 1).astype(np.float64)

    def covered_cells(self) -> np.ndarray:
        """The cells (K, 3, absolute grid coordinates) whose 8 corners are all in the field."""
        nx, ny = int(self.dims[0]), int(self.dims[1])
        b = np.flatnonzero(self.covered)
        return np.stack([b % nx, (b // nx) % ny, b // (nx * ny)], 1) + self.lo

    def lookup(self, grid_points: np.ndarray):
        """Each point's 8 rows of U (N, 8) int64 (0 where not covered), coefficients (N, 8) float64 (all
        0 where not covered) and whether its cell is covered (N,) bool: as the live tree computes them."""
        x = grid_points - self.lo
        cell = np.floor(x).astype(np.int64)
        frac = x - cell
        inside = np.all((cell >= 0) & (cell < self.dims - 1), axis=1)
        first = np.where(inside, flat(np.clip(cell, 0, self.dims - 2), self.dims), 0)
        ok = inside & self.covered[first]
        keys = flat(np.clip(cell, 0, self.dims - 2)[:, None, :] + CORNERS[None], self.dims)
        rows = np.where(ok[:, None], self.table[keys], 0).astype(np.int64)
        t = np.where(CORNERS[None] == 1, frac[:, None, :], 1.0 - frac[:, None, :]).prod(2)
        return rows, np.where(ok[:, None], t, 0.0), ok


def among(cells: np.ndarray, of: np.ndarray) -> np.ndarray:
    """Per row of ``cells`` (N, 3) int: whether it is a row of ``of`` (K, 3) int."""
    if not len(of) or not len(cells):
        return np.zeros(len(cells), dtype=bool)
    lo = np.minimum(cells.min(0), of.min(0))
    dims = np.maximum(cells.max(0), of.max(0)) - lo + 1
    return np.isin(flat(cells - lo, dims), flat(of - lo, dims))


def flat(coords: np.ndarray, dims: np.ndarray) -> np.ndarray:
    """Box index i + nx (j + ny k) of box-relative coordinates (..., 3)."""
    return coords[..., 0] + dims[0] * (coords[..., 1] + dims[1] * coords[..., 2])


def _covered(table: np.ndarray, dims: np.ndarray) -> np.ndarray:
    """Per box node: the cell starting there has all 8 corners in the field (False on the last layer)."""
    nx, ny, nz = (int(d) for d in dims)
    present = (table >= 0).reshape(nz, ny, nx)
    out = np.zeros_like(present)
    if min(nx, ny, nz) < 2:
        return out.ravel()
    cell = np.ones((nz - 1, ny - 1, nx - 1), dtype=bool)
    for dx, dy, dz in CORNERS:
        cell &= present[dz:nz - 1 + dz, dy:ny - 1 + dy, dx:nx - 1 + dx]
    out[:nz - 1, :ny - 1, :nx - 1] = cell
    return out.ravel()


def interpolate(rows: np.ndarray, coefficients: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Σ_k t_k values[rows_k] per point: (N, 8), (N, 8), (M, K) -> (N, K)."""
    out = np.zeros((len(rows), values.shape[1]))
    for k in range(8):
        out += coefficients[:, k, None] * values[rows[:, k]]
    return out
