"""Curved references: a 3-D triangle mesh, its plane chart and the tangent frames on it.

A membrane whose reference is a curved surface (a cylinder roof, a dome, a hypar) is read from a
3-D triangle mesh.  Its finite elements are isoparametric: each triangle is the image
``X(r) = Σ_a X_a Ψ_a(r)`` of a plane triangle, and what the framework computes in the plane (point
location, barycentric coordinates, the parametric gradients ``∂Ψ/∂r``) is done on a **chart**: one
plane triangulation with the mesh's connectivity.  Any chart gives the same element maps up to
an affine change of each element's parameters, so the answers do not depend on it; here it is
Tutte's barycentric embedding (W. T. Tutte 1963, *Proc. London Math. Soc.* 13:743): the boundary
loop laid on a circle by arc length, every interior node the mean of its neighbours.  For a
triangulated disk with its boundary on a strictly convex curve the embedding is one-to-one
(M. S. Floater 2003, *Math. Comp.* 72:685), so the chart's triangles never overlap or turn over.
The circle's area is the surface's, so lengths in the chart are of the mesh's size.

The mesh must therefore be one piece with one boundary loop (a topological disk), its triangles
consistently oriented (each interior edge run in opposite directions by its two triangles); its
reference normal is the right-hand normal of the triangles' node order, ``T₁ × T₂``.

Tangent frame (:func:`tangent_frames`): at a point with the element Jacobian ``J = ∂X/∂r (3×2)``
and unit normal ``n = J₁ × J₂ / |J₁ × J₂|``, ``T₁`` is the projection of a global axis ``a``
(``[geometry] frame_axis``, default x) on the tangent plane, normalised, ``T₂ = n × T₁``;
where ``a`` lies within :data:`AXIS_TOLERANCE_DEG` of the normal, the projection of z (of x if
``a`` is z) is taken instead (the convention of shell elements' local directions, e.g. the
Abaqus Analysis User's Guide, "Conventions", local directions on surfaces).  On a plane
reference in the x-y plane this is ``T = I₃₂``.  Stresses, strains and tension-ray angles of a
curved reference are components in ``(T₁, T₂)``: ray angles are measured from the projected
axis, so that an axis that is nowhere near normal to the surface (the generators of a
cylinder, ``frame_axis = [0, 0, 1]`` for one along z) makes them comparable across the mesh.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from ..errors import ConfigError

#: an axis closer than this to the normal is replaced by the fallback axis (degrees)
AXIS_TOLERANCE_DEG = 0.1


def check_orientation(triangles: np.ndarray, name: str) -> None:
    """Refuse a mesh whose triangles are not consistently oriented or not a manifold: every
    edge must belong to one or two triangles, run in opposite directions by two."""
    t = np.asarray(triangles, dtype=np.int64)
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    n = int(t.max()) + 1
    key = directed[:, 0] * n + directed[:, 1]
    unique, counts = np.unique(key, return_counts=True)
    if (counts > 1).any():
        k = int(unique[counts > 1][0])
        cells = np.flatnonzero((key == k)) % len(t)
        raise ConfigError(
            f"geometry.file: mesh {name!r} is not consistently oriented: triangles "
            f"{cells[:2].tolist()} both run the edge from point {k // n} to {k % n} in the same "
            f"direction (their normals point to opposite sides); reorient the mesh (gmsh: "
            f"Mesh.ReverseAllNormals or a consistently oriented surface) so that every "
            f"triangle's node order gives the normal on one side")
    undirected = np.minimum(directed[:, 0], directed[:, 1]) * n + np.maximum(directed[:, 0],
                                                                             directed[:, 1])
    shared = np.unique(undirected, return_counts=True)[1]
    if (shared > 2).any():
        raise ConfigError(f"geometry.file: mesh {name!r} has {int((shared > 2).sum())} edge(s) "
                          f"shared by more than two triangles (not one surface); repair the mesh")


def boundary_loop(boundary_edges: np.ndarray, name: str) -> np.ndarray:
    """The boundary nodes in the order of the (triangle-oriented) boundary edges; refuses a
    boundary that is not one loop."""
    edges = np.asarray(boundary_edges, dtype=np.int64)
    if not len(edges):
        raise ConfigError(f"geometry.file: mesh {name!r} is a closed surface (no boundary); a "
                          f"curved reference must be a topological disk: model a symmetric "
                          f"part, or cut the surface open, and hold the cut edges")
    following = dict(zip(edges[:, 0].tolist(), edges[:, 1].tolist()))
    if len(following) != len(edges):
        raise ConfigError(f"geometry.file: mesh {name!r}: its boundary touches itself at a "
                          f"node (two triangles meet at one corner only); repair the mesh")
    loop = [int(edges[0, 0])]
    for _ in range(len(edges) - 1):                 # set-up, once per mesh: O(boundary nodes)
        loop.append(following[loop[-1]])
        if loop[-1] == loop[0]:
            break
    if len(loop) != len(edges) or following[loop[-1]] != loop[0]:
        raise ConfigError(
            f"geometry.file: mesh {name!r} has more than one boundary loop (a ring, a cylinder "
            f"open at both ends, a surface with holes); a curved reference must be a "
            f"topological disk: cut it along a line (e.g. a cylinder along a generator, or "
            f"model a symmetric part with symmetry conditions)")
    return np.array(loop, dtype=np.int64)


def surface_chart(surface: np.ndarray, triangles: np.ndarray, boundary_edges: np.ndarray,
                  name: str) -> np.ndarray:
    """Tutte's embedding ``(N, 2)`` of a triangulated disk (see the module note): the boundary
    loop on a circle of the surface's area by arc length, counter-clockwise in the order of the
    boundary edges (so that the chart's triangles keep their node order counter-clockwise),
    each interior node the mean of its neighbours (one sparse solve)."""
    X = np.asarray(surface, dtype=float)
    t = np.asarray(triangles, dtype=np.int64)
    loop = boundary_loop(boundary_edges, name)
    area = 0.5 * np.linalg.norm(np.cross(X[t[:, 1]] - X[t[:, 0]], X[t[:, 2]] - X[t[:, 0]]),
                                axis=1).sum()
    radius = np.sqrt(area / np.pi)
    steps = np.linalg.norm(X[np.roll(loop, -1)] - X[loop], axis=1)
    angle = 2.0 * np.pi * np.concatenate([[0.0], np.cumsum(steps)[:-1]]) / steps.sum()
    chart = np.zeros((len(X), 2))
    chart[loop] = radius * np.column_stack([np.cos(angle), np.sin(angle)])
    rows = np.concatenate([t[:, 0], t[:, 1], t[:, 2], t[:, 1], t[:, 2], t[:, 0]])
    cols = np.concatenate([t[:, 1], t[:, 2], t[:, 0], t[:, 0], t[:, 1], t[:, 2]])
    adjacency = sp.coo_array((np.ones(len(rows)), (rows, cols)), shape=(len(X),) * 2).tocsr()
    adjacency.data[:] = 1.0                                  # each neighbour once
    laplacian = (sp.diags_array(np.asarray(adjacency.sum(axis=1)).ravel()) - adjacency).tocsr()
    interior = np.setdiff1d(np.arange(len(X)), loop)
    if len(interior):
        A = laplacian[interior][:, interior].tocsc()
        b = -(laplacian[interior][:, loop] @ chart[loop])
        chart[interior] = np.column_stack([spsolve(A, b[:, 0]), spsolve(A, b[:, 1])])
    return chart


def tangent_frames(jacobian: np.ndarray, axis=(1.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """``(B, area)``: the local bases ``B = [T₁, T₂, n]`` ``(n, 3, 3)`` (columns) of the
    reference surface at points with element Jacobians ``J = ∂X/∂r`` ``(n, 3, 2)``, and the
    area ratios ``|J₁ × J₂| = det(TᵀJ)``.  ``T₁`` from ``axis`` (see the module note).

    >>> J = np.array([[[2.0, 0.0], [0.0, 1.0], [0.0, 0.0]]])   # a plane chart stretched in x
    >>> B, area = tangent_frames(J)
    >>> B[0].tolist(), area.tolist()
    ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [2.0])
    """
    J = np.asarray(jacobian, dtype=float)
    normal = np.cross(J[:, :, 0], J[:, :, 1])
    area = np.linalg.norm(normal, axis=1)
    normal = normal / np.maximum(area, np.finfo(float).tiny)[:, None]
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    fallback = np.array([1.0, 0.0, 0.0]) if abs(a[2]) > 0.9 else np.array([0.0, 0.0, 1.0])
    near = np.abs(normal @ a) > np.cos(np.radians(AXIS_TOLERANCE_DEG))
    chosen = np.where(near[:, None], fallback[None, :], a[None, :])
    t1 = chosen - np.einsum("ni,ni->n", chosen, normal)[:, None] * normal
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(normal, t1)
    return np.stack([t1, t2, normal], axis=-1), area


#: a position farther than this fraction of its nearest triangle's longest edge from the mesh
#: lies off the membrane (a point of the surface lies within a facet's chord height of it,
#: a small fraction of its edge on any mesh that resolves the curvature)
OFF_SURFACE = 0.25
#: triangles tried per position, nearest centroids first
_CANDIDATES = 16


def chart_positions(surface: np.ndarray, triangles: np.ndarray, chart: np.ndarray,
                    points, where: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """``(chart points (n, 2), feet (n, 3))`` of positions ``points (n, 3)`` on a curved
    reference: the foot of each on its nearest flat triangle, and the chart point of the same
    barycentric coordinates.  The foot on a triangle is the projection on its plane with its
    barycentric coordinates clamped to the triangle and renormalised: the closest point of the
    triangle for a position over it, a point of the triangle (so a distance no shorter than the
    closest) elsewhere; the triangle of the shortest of these among the nearest centroids
    (``scipy.spatial.cKDTree``) is taken.  A position farther than :data:`OFF_SURFACE` of its triangle's longest edge
    from the mesh is refused, naming its key (``where``).
    """
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=float).reshape(-1, 3)
    corners = surface[triangles]                                   # (M, 3, 3)
    k = min(_CANDIDATES, len(triangles))
    _, near = cKDTree(corners.mean(axis=1)).query(points, k=k)
    near = np.asarray(near).reshape(len(points), k)
    c = corners[near]                                              # (n, k, 3, 3)
    e1, e2 = c[:, :, 1] - c[:, :, 0], c[:, :, 2] - c[:, :, 0]
    r = points[:, None, :] - c[:, :, 0]
    g11, g12, g22 = (np.einsum("nki,nki->nk", a, b) for a, b in ((e1, e1), (e1, e2), (e2, e2)))
    b1, b2 = np.einsum("nki,nki->nk", r, e1), np.einsum("nki,nki->nk", r, e2)
    det = g11 * g22 - g12**2
    s, t = (g22 * b1 - g12 * b2) / det, (g11 * b2 - g12 * b1) / det
    lam = np.clip(np.stack([1.0 - s - t, s, t], axis=-1), 0.0, None)
    lam /= lam.sum(axis=-1, keepdims=True)
    foot = np.einsum("nka,nkai->nki", lam, c)
    distance = np.linalg.norm(foot - points[:, None, :], axis=-1)
    best = np.argmin(distance, axis=1)
    rows = np.arange(len(points))
    edge = np.linalg.norm(c - np.roll(c, 1, axis=2), axis=-1).max(axis=-1)[rows, best]
    off = np.flatnonzero(distance[rows, best] > OFF_SURFACE * edge)
    if off.size:
        j = int(off[0])
        raise ConfigError(f"{where[j]} = {points[j].tolist()} lies {distance[j, best[j]]:.4g} "
                          f"off the membrane's reference surface; give a point on the surface "
                          f"(the nearest is {foot[j, best[j]].round(12).tolist()})")
    chosen = triangles[near[rows, best]]
    weights = lam[rows, best]
    return np.einsum("na,nai->ni", weights, chart[chosen]), foot[rows, best]
