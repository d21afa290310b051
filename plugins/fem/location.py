"""Vectorised point location in a triangulation.

Candidate cells come from a k-d tree over the cell centroids (the ``k`` nearest); a point belongs
to the candidate whose smallest barycentric coordinate is largest, if that is ``>= -tolerance``
(points on edges and vertices belong to any adjacent cell).  Points not yet found are retried
with ``k`` widened.  The search is exact: a point ``x`` in cell ``T`` satisfies
``|x - c_T| <= R_T``, the largest centroid-to-vertex distance of ``T``, so once the ``k``-th nearest
centroid is farther than ``max R_T`` no further cell can hold the point and it lies outside.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from tensionfield.errors import ApproximationError

from .lagrange import barycentric

#: barycentric tolerance: a point with every coordinate >= -BARYCENTRIC_TOLERANCE is in the cell
BARYCENTRIC_TOLERANCE = 1e-10

#: candidates examined in the first pass, and the widening factor of later passes
FIRST_CANDIDATES, WIDENING = 6, 4

#: bound on (points x candidates) handled at once, limiting the memory of a pass
CANDIDATE_BUDGET = 1 << 21


class CellLocator:
    """Finds the triangle holding each of an array of points.

    Parameters
    ----------
    vertices : (M, 3, 2) array
        Cell vertex coordinates.
    centroids : (M, 2) array
    barycentric_gradients : (M, 3, 2) array
    boundary_segments : (B, 2, 2) array
        End points of the boundary edges (for the distance quoted when a point is outside).
    tolerance : float
        Barycentric tolerance.
    """

    def __init__(self, vertices: np.ndarray, centroids: np.ndarray,
                 barycentric_gradients: np.ndarray, boundary_segments: np.ndarray,
                 tolerance: float = BARYCENTRIC_TOLERANCE):
        self.centroids = centroids
        self.barycentric_gradients = barycentric_gradients
        self.boundary_segments = boundary_segments
        self.tolerance = float(tolerance)
        self.tree = cKDTree(centroids)
        reach = np.linalg.norm(vertices - centroids[:, None, :], axis=2).max()
        #: no point farther than this from every centroid can lie in a cell (with tolerance)
        self.reach = float(reach) * (1.0 + 1e-6) + 1e-300

    @property
    def n_cells(self) -> int:
        return len(self.centroids)

    def barycentric(self, points: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Barycentric coordinates ``(n, 3)`` of ``points (n, 2)`` in the given ``cells (n,)``."""
        return barycentric(points, self.centroids[cells], self.barycentric_gradients[cells])

    def locate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The cell holding each point and the point's barycentric coordinates there.

        Parameters
        ----------
        points : (n, 2) array

        Returns
        -------
        cells : (n,) int
        barycentric : (n, 3) array

        Raises
        ------
        ApproximationError
            If a point lies outside the mesh; the message names the point and its distance.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        n = len(points)
        cells = np.full(n, -1, dtype=np.int64)
        lam = np.zeros((n, 3))
        outside = np.zeros(n, dtype=bool)
        remaining = np.arange(n)
        k = min(FIRST_CANDIDATES, self.n_cells)
        while remaining.size:
            step = max(1, CANDIDATE_BUDGET // k)
            unresolved = []
            for start in range(0, remaining.size, step):
                chunk = remaining[start:start + step]
                found, far = self._search(points, chunk, k, cells, lam)
                outside[chunk[far]] = True
                unresolved.append(chunk[~found & ~far])
            remaining = np.concatenate(unresolved)
            if k == self.n_cells:
                outside[remaining] = True
                break
            k = min(k * WIDENING, self.n_cells)
        if outside.any():
            self._raise_outside(points, np.flatnonzero(outside))
        return cells, lam

    def _search(self, points, chunk, k, cells, lam):
        """One pass over ``chunk`` with ``k`` candidates; fills ``cells`` and ``lam`` in place.

        Returns the mask of points found and the mask of points proven outside.
        """
        x = points[chunk]
        distance, candidates = self.tree.query(x, k=k)
        distance, candidates = distance.reshape(len(x), k), candidates.reshape(len(x), k)
        coords = barycentric(x[:, None, :], self.centroids[candidates],
                             self.barycentric_gradients[candidates])
        score = coords.min(axis=2)
        best = score.argmax(axis=1)
        rows = np.arange(len(x))
        found = score[rows, best] >= -self.tolerance
        cells[chunk[found]] = candidates[rows, best][found]
        lam[chunk[found]] = coords[rows, best][found]
        far = ~found & (distance[:, -1] > self.reach)
        return found, far

    def distance_to_mesh(self, points: np.ndarray) -> np.ndarray:
        """Distance ``(n,)`` from points outside the mesh to its boundary edges."""
        a, b = self.boundary_segments[:, 0], self.boundary_segments[:, 1]
        edge = b - a
        rel = points[:, None, :] - a[None]
        t = np.clip(np.einsum("qbd,bd->qb", rel, edge) / np.einsum("bd,bd->b", edge, edge), 0, 1)
        gap = rel - t[..., None] * edge[None]
        return np.sqrt(np.einsum("qbd,qbd->qb", gap, gap).min(axis=1))

    def _raise_outside(self, points: np.ndarray, outside: np.ndarray) -> None:
        first = points[outside[0]]
        distance = float(self.distance_to_mesh(first[None])[0])
        more = f" ({outside.size} point(s) outside in all)" if outside.size > 1 else ""
        raise ApproximationError(
            f"fem: point {first.tolist()} (index {int(outside[0])}) lies outside the mesh, at "
            f"distance {distance:.6g} from it{more}; finite-element shape functions are defined "
            f"only on the background triangles: evaluate inside the domain")
