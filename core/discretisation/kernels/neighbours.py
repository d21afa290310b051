"""Neighbour search for the kernel approximants, returned as padded arrays.

A node is a *neighbour* of a point ``x`` when its shape function may be non-zero there: ``x``
lies in the node's window disc ``|x - x_i| < a_i`` (a radius per node, or one for all), or, when the approximant has a second
part of other support (B-splines, say), in the node's open *box* ``lower_i < x < upper_i``.
Every row lists the box members first, then the nodes in the disc only; ``leading[q]`` counts the
box members, so a part supported on the boxes is evaluated on the leading columns alone.

:class:`NodeGrid` is a uniform cell list (bucket grid) over the nodes, sorted cell by cell so that
the cells of one grid row are contiguous: the candidates of a point are ``2w + 1`` contiguous runs
of the sorted nodes.  Two interchangeable implementations walk them: a compiled one
(:mod:`tensionfield.discretisation.kernels.compiled`, numba) and a vectorised numpy one, which is
the reference.  (``cKDTree.query`` with a large ``k`` cost some 50 µs a point, a dual-tree
``sparse_distance_matrix`` loses the per-row grouping, and ``query_ball_point`` spends most of its
time building Python lists.)
"""

from __future__ import annotations

import functools

import attrs
import numpy as np
from scipy.spatial import cKDTree

#: cell side as a fraction of the search radius (2w + 1 = 5 runs of 5 cells: few candidates)
CELL_FRACTION = 0.5
#: the grid holds at most this many cells per node (a bound for clustered nodes)
CELLS_PER_NODE = 4
#: points per block of the vectorised search (bounds its temporaries)
SEARCH_BLOCK = 512
#: dtype of neighbour indices (half the memory of int64; node counts stay far below 2**31)
INDEX_DTYPE = np.int32


@attrs.frozen(eq=False)
class Neighbours:
    """Padded neighbour lists of ``n`` points.

    ``indices[q, j]`` is the j-th neighbour of point ``q`` for ``j < counts[q]`` (``mask``), the
    first ``leading[q]`` of them box members; padding entries hold index 0.
    """

    indices: np.ndarray
    counts: np.ndarray
    leading: np.ndarray

    @functools.cached_property
    def mask(self) -> np.ndarray:
        """``(n, k)`` True on the real entries."""
        return np.arange(self.indices.shape[1]) < self.counts[:, None]

    def rows(self, rows: slice) -> Neighbours:
        """The lists of a slice of points, cut to the widest of them (at least one column),
        as a contiguous copy."""
        counts = self.counts[rows]
        width = max(int(counts.max(initial=0)), 1)
        return Neighbours(np.ascontiguousarray(self.indices[rows, :width]), counts,
                          self.leading[rows])


@attrs.frozen(eq=False)
class NodeGrid:
    """A cell list over ``nodes`` with optional per-node boxes ``(lower, upper)``, each ``(N, 2)``.

    ``order`` sorts the nodes cell by cell (cells row-major); ``start[c]`` is the first sorted
    node of cell ``c``.  Node coordinates and boxes are stored in sorted order, one contiguous
    array per coordinate.
    """

    origin: np.ndarray
    cell: float
    nx: int
    ny: int
    order: np.ndarray
    start: np.ndarray
    x: np.ndarray
    y: np.ndarray
    boxes: np.ndarray | None          # (4, N) sorted: lower x, upper x, lower y, upper y

    @classmethod
    def build(cls, nodes: np.ndarray, radius: float,
              boxes: tuple[np.ndarray, np.ndarray] | None = None) -> NodeGrid:
        """Grid for searches of about ``radius`` (any radius works, this one is fastest)."""
        nodes = np.asarray(nodes, dtype=float)
        origin = nodes.min(axis=0)
        extent = np.maximum(nodes.max(axis=0) - origin, 0.0)
        cell = CELL_FRACTION * float(radius)
        # clustered nodes in a large bounding box: widen the cells to bound their number
        cell = max(cell, float(np.sqrt(np.prod(extent + cell) / (CELLS_PER_NODE * len(nodes)))))
        counts = np.floor(extent / cell).astype(np.int64) + 1
        ix = np.minimum(((nodes - origin) / cell).astype(np.int64), counts - 1)
        cell_id = ix[:, 1] * counts[0] + ix[:, 0]
        order = np.argsort(cell_id, kind="stable").astype(INDEX_DTYPE)
        start = np.searchsorted(cell_id[order], np.arange(counts[0] * counts[1] + 1))
        sorted_boxes = None
        if boxes is not None:
            lower, upper = (np.asarray(b, dtype=float)[order] for b in boxes)
            sorted_boxes = np.ascontiguousarray(np.stack([lower[:, 0], upper[:, 0],
                                                          lower[:, 1], upper[:, 1]]))
        return cls(origin, cell, int(counts[0]), int(counts[1]), order, start,
                   np.ascontiguousarray(nodes[order, 0]), np.ascontiguousarray(nodes[order, 1]),
                   sorted_boxes)

    def reach(self, search_radius: float) -> int:
        """Cells to walk on each side of a point's cell: ``ceil(search_radius / cell)``."""
        return max(int(np.ceil(search_radius / self.cell)), 1)

    def neighbours(self, points: np.ndarray, radius: float | np.ndarray,
                   search_radius: float | None = None, compiled: bool = False) -> Neighbours:
        """Neighbours of ``points`` ``(n, 2)``: nodes within their radius, or inside their box.

        ``radius`` is one window radius for all nodes or an ``(N,)`` array of radii ``a_i``
        (in the order of the nodes given to :meth:`build`); node ``i`` is kept where
        ``|x - x_i| < a_i``.  ``search_radius`` (default the largest radius) must cover every
        disc and box: nodes farther than it in either coordinate are never examined.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        radii = np.broadcast_to(np.asarray(radius, dtype=float), self.x.shape)
        walk = self.reach(float(radii.max(initial=0.0)) if search_radius is None
                          else search_radius)
        r2 = np.ascontiguousarray(radii[self.order] ** 2)   # squared radii in sorted order
        if compiled:
            from . import compiled as jit

            px, py = np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])
            counts = np.empty(len(points), dtype=np.int64)
            leading = np.empty(len(points), dtype=np.int64)
            args = (px, py, self.x, self.y, self._boxes_or_empty(), self.boxes is not None,
                    self.start, self.nx, self.ny, self.origin[0], self.origin[1], self.cell,
                    walk, r2)
            jit.count_neighbours(*args, counts, leading)
            width = max(int(counts.max(initial=0)), 1)
            indices = np.zeros((len(points), width), dtype=INDEX_DTYPE)
            jit.fill_neighbours(*args, self.order, leading, indices)
        else:
            blocks = [self._block(points[s:s + SEARCH_BLOCK], r2, walk)
                      for s in range(0, len(points), SEARCH_BLOCK)]
            counts = np.concatenate([b[1] for b in blocks] or [np.zeros(0, np.int64)])
            leading = np.concatenate([b[2] for b in blocks] or [np.zeros(0, np.int64)])
            width = max(int(counts.max(initial=0)), 1)
            indices = np.zeros((len(points), width), dtype=INDEX_DTYPE)
            row = 0
            for block, _, _ in blocks:
                indices[row:row + len(block), :block.shape[1]] = block
                row += len(block)
        return Neighbours(indices, counts, leading)

    def _boxes_or_empty(self) -> np.ndarray:
        return self.boxes if self.boxes is not None else np.zeros((4, 1))

    def _block(self, points: np.ndarray, r2: np.ndarray, walk: int):
        """The vectorised search on one block: candidates of the ``2 walk + 1`` cell-row runs,
        classified (0 box, 1 disc only, 2 neither) and compacted by a stable argsort of the
        one-byte class (a radix sort)."""
        n = len(points)
        cells = np.clip((points - self.origin) / self.cell, 0, [self.nx - 1, self.ny - 1])
        cx, cy = cells.astype(np.int64).T
        first = np.maximum(cx - walk, 0)
        last = np.minimum(cx + walk, self.nx - 1) + 1
        rows = cy[:, None] + np.arange(-walk, walk + 1)
        inside = (rows >= 0) & (rows < self.ny)
        rows = np.clip(rows, 0, self.ny - 1) * self.nx
        begin = self.start[rows + first[:, None]]
        length = np.where(inside, self.start[rows + last[:, None]] - begin, 0)
        run = np.arange(max(int(length.max(initial=0)), 1))
        candidates = np.minimum(begin[..., None] + run, len(self.x) - 1).reshape(n, -1)
        valid = (run < length[..., None]).reshape(n, -1)
        dx = points[:, :1] - self.x[candidates]
        dy = points[:, 1:] - self.y[candidates]
        in_disc = valid & (dx * dx + dy * dy < r2[candidates])
        key = np.where(in_disc, np.uint8(1), np.uint8(2))
        if self.boxes is not None:
            px, py = points[:, :1], points[:, 1:]
            box = self.boxes[:, candidates]
            in_box = (valid & (box[0] < px) & (px < box[1]) & (box[2] < py) & (py < box[3]))
            key[in_box] = 0
        counts = (key < 2).sum(axis=1)
        leading = (key == 0).sum(axis=1)
        width = max(int(counts.max(initial=0)), 1)
        picked = np.argsort(key, axis=1, kind="stable")[:, :width]
        indices = self.order[np.take_along_axis(candidates, picked, axis=1)]
        indices[np.arange(width) >= counts[:, None]] = 0
        return indices, counts, leading


def neighbours_within(tree: cKDTree, points: np.ndarray, radius: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(n, k)`` and a validity mask of the tree's points strictly within ``radius``.

    The k-d tree form of :meth:`NodeGrid.neighbours` without boxes (nearest first; used where a
    tree exists anyway and by the tests as a reference).
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(points) == 0:
        return np.zeros((0, 1), dtype=np.int64), np.zeros((0, 1), dtype=bool)
    counts = tree.query_ball_point(points, radius, return_length=True)
    k = max(int(np.max(counts)), 1)
    dist, idx = tree.query(points, k=k, distance_upper_bound=radius)
    dist = dist.reshape(len(points), k)
    idx = idx.reshape(len(points), k)
    mask = np.isfinite(dist) & (dist < radius)
    idx = np.where(mask, idx, 0).astype(np.int64)
    return idx, mask
