"""Lagrange shape functions on straight-sided triangles, in barycentric coordinates.

A point ``x`` of a triangle with vertices ``p0, p1, p2`` (counter-clockwise) and centroid ``c`` has
barycentric coordinates ``lambda_i(x) = 1/3 + grad(lambda_i) . (x - c)``; the gradients are
constant per cell, ``grad(lambda_i) = (y_j - y_k, x_k - x_j) / (2 A)`` for ``(i, j, k)`` cyclic.
Writing them about the centroid keeps them accurate far from the origin.

Local dof order: P1 — the three vertices; P2 — the vertices, then the midpoints of the local
edges ``(0, 1), (1, 2), (2, 0)`` (:data:`LOCAL_EDGES`).
"""

from __future__ import annotations

import numpy as np

from tensionfield.discretisation.nodes import signed_triangle_areas

#: local vertex pairs of the three edges of a triangle, in the order of the P2 edge dofs
LOCAL_EDGES = np.array([[0, 1], [1, 2], [2, 0]])

#: dofs per cell for each supported polynomial order
DOFS_PER_CELL = {1: 3, 2: 6}


def cell_geometry(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroids, signed areas and barycentric gradients of triangles.

    Parameters
    ----------
    vertices : (M, 3, 2) array
        Vertex coordinates, counter-clockwise.

    Returns
    -------
    centroids : (M, 2) array
    areas : (M,) array
        Signed areas (positive for counter-clockwise cells).
    barycentric_gradients : (M, 3, 2) array
        ``grad(lambda_i)`` of each cell (undefined where the area is zero).
    """
    centroids = vertices.mean(axis=1)
    local = vertices - centroids[:, None, :]
    after, before = np.roll(local, -1, axis=1), np.roll(local, -2, axis=1)  # p_j and p_k
    areas = signed_triangle_areas(local)
    with np.errstate(divide="ignore", invalid="ignore"):
        gradients = np.stack([after[..., 1] - before[..., 1], before[..., 0] - after[..., 0]],
                             axis=-1) / (2.0 * areas[:, None, None])
    return centroids, areas, gradients


def barycentric(points: np.ndarray, centroids: np.ndarray,
                gradients: np.ndarray) -> np.ndarray:
    """Barycentric coordinates ``(..., 3)`` of ``points (..., 2)`` in the cells whose centroids
    ``(..., 2)`` and barycentric gradients ``(..., 3, 2)`` are given (broadcast together)."""
    return 1.0 / 3.0 + np.einsum("...id,...d->...i", gradients, points - centroids)


def edges_of(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unique edges of a triangulation and each cell's edge numbers.

    Parameters
    ----------
    triangles : (M, 3) int

    Returns
    -------
    edges : (E, 2) int
        Vertex pairs, smaller index first, sorted lexicographically.
    cell_edges : (M, 3) int
        ``cell_edges[t, e]`` is the global number of local edge ``e`` (:data:`LOCAL_EDGES`).
    """
    pairs = np.sort(triangles[:, LOCAL_EDGES], axis=2).reshape(-1, 2)
    edges, inverse = np.unique(pairs, axis=0, return_inverse=True)
    return edges, inverse.reshape(len(triangles), 3)


def p1_shape(lam: np.ndarray, grad: np.ndarray, derivatives: int):
    """Linear Lagrange functions ``lambda_i``.

    Parameters
    ----------
    lam : (n, 3) array
        Barycentric coordinates of the points.
    grad : (n, 3, 2) array
        Barycentric gradients of the cell holding each point.
    derivatives : int
        0, 1 or 2.

    Returns
    -------
    values : (n, 3)
    gradients : (n, 3, 2) or None
    hessians : (n, 3, 3) or None
        Zero: second derivatives vanish inside a cell.
    """
    gradients = grad.copy() if derivatives >= 1 else None
    hessians = np.zeros(lam.shape + (3,)) if derivatives >= 2 else None
    return lam.copy(), gradients, hessians


def p2_shape(lam: np.ndarray, grad: np.ndarray, derivatives: int):
    """Quadratic Lagrange functions: ``lambda_i (2 lambda_i - 1)`` at the vertices and
    ``4 lambda_a lambda_b`` at the edge midpoints.

    Parameters and returns as :func:`p1_shape`, with 6 functions per point; the hessians
    (``xx, xy, yy``) are constant per cell.
    """
    a, b = LOCAL_EDGES[:, 0], LOCAL_EDGES[:, 1]
    values = np.concatenate([lam * (2.0 * lam - 1.0), 4.0 * lam[:, a] * lam[:, b]], axis=1)
    gradients = hessians = None
    if derivatives >= 1:
        vertex = (4.0 * lam - 1.0)[..., None] * grad
        edge = 4.0 * (lam[:, b, None] * grad[:, a] + lam[:, a, None] * grad[:, b])
        gradients = np.concatenate([vertex, edge], axis=1)
    if derivatives >= 2:
        gx, gy = grad[..., 0], grad[..., 1]
        vertex = 4.0 * np.stack([gx * gx, gx * gy, gy * gy], axis=-1)
        edge = 4.0 * np.stack([2.0 * gx[:, a] * gx[:, b],
                               gx[:, a] * gy[:, b] + gy[:, a] * gx[:, b],
                               2.0 * gy[:, a] * gy[:, b]], axis=-1)
        hessians = np.concatenate([vertex, edge], axis=1)
    return values, gradients, hessians


SHAPE_FUNCTIONS = {1: p1_shape, 2: p2_shape}
