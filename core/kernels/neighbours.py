"""Fixed-radius neighbour search with scipy's k-d tree, returned as padded arrays.

``cKDTree.query`` with ``distance_upper_bound`` gives the k nearest within a radius as dense
``(n, k)`` arrays computed in C, nearest first; ``query_ball_point(..., return_length=True)``
sizes ``k``.  No Python lists of lists and no ``N x N`` arrays.  (A dual-tree
``sparse_distance_matrix`` grouped through a COO-to-CSR conversion was 3x faster but loses the
nearest-first order that ERKM uses to restrict its B-spline part to the leading columns.)
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def neighbours_within(tree: cKDTree, points: np.ndarray, radius: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(n, k)`` and a validity mask of the tree's points strictly within ``radius``.

    Each row lists its neighbours nearest first; padding entries have index 0 and ``mask``
    False; ``k`` is the largest neighbour count.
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
