"""The Integrator interface and background-cell Gauss quadrature (paper §5.3).

An integrator turns a discretisation and an approximant into a :class:`QuadratureRule`: points,
weights, the cell each point belongs to, and the shape functions the weak form uses there.  The
solver only ever reads the rule, so a nodal integrator (stabilised conforming nodal integration,
whose "shape function gradients" are smoothed over nodal cells) fits behind the same interface.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import attrs
import numpy as np

from ..plugin_framework.registry import IntegratorSpec
from ..problem.regions import outward_normals
from ..problem.schema import Param, Schema
from .approximant import Approximant, ShapeFunctions
from .nodes import Discretisation, signed_triangle_areas

# Symmetric triangle rules in barycentric coordinates, weights summing to 1 (Strang & Fix,
# Dunavant 1985).  Written out because no kept library in the card's list ships them.
_A6, _B6 = 0.445948490915965, 0.091576213509771
_W6A, _W6B = 0.223381589678011, 0.109951743655322
_A7, _B7 = 0.470142064105115, 0.101286507323456
_W7A, _W7B = 0.132394152788506, 0.125939180544827

TRIANGLE_RULES: dict[int, tuple[np.ndarray, np.ndarray, int]] = {
    # points: (barycentric (q, 3), weights (q,), polynomial degree integrated exactly)
    1: (np.array([[1 / 3, 1 / 3, 1 / 3]]), np.array([1.0]), 1),
    3: (np.array([[2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]]),
        np.full(3, 1 / 3), 2),
    6: (np.array([[1 - 2 * _A6, _A6, _A6], [_A6, 1 - 2 * _A6, _A6], [_A6, _A6, 1 - 2 * _A6],
                  [1 - 2 * _B6, _B6, _B6], [_B6, 1 - 2 * _B6, _B6], [_B6, _B6, 1 - 2 * _B6]]),
        np.array([_W6A] * 3 + [_W6B] * 3), 4),
    7: (np.array([[1 / 3, 1 / 3, 1 / 3],
                  [1 - 2 * _A7, _A7, _A7], [_A7, 1 - 2 * _A7, _A7], [_A7, _A7, 1 - 2 * _A7],
                  [1 - 2 * _B7, _B7, _B7], [_B7, 1 - 2 * _B7, _B7], [_B7, _B7, 1 - 2 * _B7]]),
        np.array([0.225] + [_W7A] * 3 + [_W7B] * 3), 5),
}


@attrs.frozen(eq=False)
class QuadratureRule:
    """Integration points of a discretisation with the shape functions used there.

    Attributes
    ----------
    points : (n, 2) positions in the reference configuration (on a curved reference: in its
        plane chart; ``shape.frames`` holds the tangent frames there)
    weights : (n,) area weights (sum = domain area; the surface's on a curved reference)
    cells : (n,) background cell of each point (-1 where a point belongs to no cell)
    shape : shape functions (values and first derivatives) at the points; for a nodal rule the
        "derivatives" are the smoothed gradients of the nodal cells
    nodal : True for nodal integration: the first points are the nodes (weighted by their nodal
        cells), any further ones smoothing sub-cells
    background_cells : (n,) or None; the background triangle of each point where ``cells``
        means something else (nodal integration: each point is its own cell)
    """

    points: np.ndarray
    weights: np.ndarray
    cells: np.ndarray
    shape: ShapeFunctions
    nodal: bool = False
    background_cells: np.ndarray | None = None

    @property
    def point_cells(self) -> np.ndarray:
        """The background triangle of each point, -1 for a point in none (a nodal cell spans
        several): what outputs average over."""
        return self.cells if self.background_cells is None else self.background_cells

    @property
    def n_points(self) -> int:
        return len(self.weights)


class Integrator(abc.ABC):
    """Builds the quadrature rule once per discretisation and approximant."""

    name: ClassVar[str] = ""
    #: polynomial degree integrated exactly on each background cell
    exact_degree: int = 0
    #: the rule serves a curved reference (its weights are the chart's times the area ratios
    #: the basis returns: :meth:`prepare`)
    curved_reference: ClassVar[bool] = False

    def check_approximant(self, approximant: Approximant) -> None:
        """Raise :class:`~tensionfield.errors.ConfigError` for a basis this rule cannot serve,
        before any shape function is evaluated (default: every basis)."""

    @abc.abstractmethod
    def points(self, discretisation: Discretisation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(points, weights, cells)`` of the rule (no shape functions)."""

    def prepare(self, discretisation: Discretisation, approximant: Approximant) -> QuadratureRule:
        """The rule's points with their shape functions, followed by the Gauss points of every
        boundary edge (:data:`BOUNDARY_ORDER` each) with weight zero: they add nothing to the
        domain integrals, and give weakly imposed conditions the stress and gradient at the
        boundary itself (:meth:`boundary_rule`)."""
        points, weights, cells = self.points(discretisation)
        edges = discretisation.boundary_edges
        bpoints, _, edge_of = segment_points(discretisation.nodes[edges[:, 0]],
                                             discretisation.nodes[edges[:, 1]], BOUNDARY_ORDER)
        bcells = boundary_edge_cells(discretisation)[edge_of]
        points = np.concatenate([points, bpoints])
        cells = np.concatenate([cells, bcells])
        self._boundary_offset = len(weights)
        weights = np.concatenate([weights, np.zeros(len(bpoints))])
        shape = approximant.evaluate(points, derivatives=1, cells=cells)
        if shape.area_ratios is not None:       # a curved reference: chart area -> surface area
            weights = weights * shape.area_ratios
        return QuadratureRule(points, weights, cells, shape)

    def boundary_rule(self, discretisation: Discretisation, approximant: Approximant,
                      rule: QuadratureRule, edges: np.ndarray, order: int | None = None
                      ) -> "BoundaryRule":
        """Quadrature on boundary edges (indices into ``discretisation.boundary_edges``) for
        tractions and weakly imposed conditions: ``order`` Gauss points per edge (default
        :data:`BOUNDARY_ORDER`).  Each point is hosted by the rule point whose stress and
        gradient operator stand for the boundary's: with the default order the zero-weight
        point at the same position (:meth:`prepare`), else the nearest point of the edge's cell.
        """
        edges = np.asarray(edges, dtype=np.int64)
        pairs = discretisation.boundary_edges[edges]
        start, end = discretisation.nodes[pairs[:, 0]], discretisation.nodes[pairs[:, 1]]
        q = order or BOUNDARY_ORDER
        points, weights, edge_of = segment_points(start, end, q)
        normal = outward_normals(discretisation, edges)
        offset = getattr(self, "_boundary_offset", None)
        if q == BOUNDARY_ORDER and offset is not None:
            host = offset + (edges[:, None] * q + np.arange(q)).ravel()
        else:
            cell = boundary_edge_cells(discretisation)[edges][edge_of]
            host = nearest_point_of_cell(rule, points, cell)
        return BoundaryRule(points, weights, normal[edge_of], host, edge_of)


#: Gauss points per boundary edge of the default boundary rule
BOUNDARY_ORDER = 4


@attrs.frozen(eq=False)
class BoundaryRule:
    """Quadrature points on boundary edges.

    Attributes
    ----------
    points : (n, 2) reference positions
    weights : (n,) length weights
    normals : (n, 2) outward unit normals
    host : (n,) the rule point whose stress and gradient operator the boundary point uses
    edge : (n,) index of the point's edge in the edge list the rule was built for
    """

    points: np.ndarray
    weights: np.ndarray
    normals: np.ndarray
    host: np.ndarray
    edge: np.ndarray


def boundary_edge_cells(discretisation: Discretisation) -> np.ndarray:
    """The triangle of each boundary edge ``(B,)``."""
    tri = discretisation.triangles
    n = discretisation.n_nodes
    a = tri.reshape(-1)
    b = tri[:, [1, 2, 0]].reshape(-1)
    keys = np.minimum(a, b) * n + np.maximum(a, b)
    owner = np.repeat(np.arange(len(tri)), 3)
    order = np.argsort(keys, kind="stable")
    e = discretisation.boundary_edges
    wanted = np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1])
    pos = np.searchsorted(keys[order], wanted)
    return owner[order][pos]


def nearest_point_of_cell(rule: QuadratureRule, points: np.ndarray, cell: np.ndarray
                          ) -> np.ndarray:
    """For each point, the nearest rule point whose cell is ``cell`` (the rule's points of a
    cell are found by sorting, no loop over points)."""
    order = np.argsort(rule.cells, kind="stable")
    sorted_cells = rule.cells[order]
    first = np.searchsorted(sorted_cells, cell, side="left")
    count = np.searchsorted(sorted_cells, cell, side="right") - first
    width = max(int(count.max(initial=1)), 1)
    slots = first[:, None] + np.arange(width)
    valid = np.arange(width) < count[:, None]
    candidates = order[np.minimum(slots, len(order) - 1)]
    dist = np.linalg.norm(rule.points[candidates] - points[:, None, :], axis=-1)
    dist = np.where(valid, dist, np.inf)
    return candidates[np.arange(len(points)), np.argmin(dist, axis=1)]


def triangle_points(vertices: np.ndarray, order: int):
    """Gauss points and weights on triangles ``(M, 3, 2)``: ``(M*q, 2)``, ``(M*q,)``, cells."""
    bary, w, _ = TRIANGLE_RULES[order]
    points = np.einsum("qa,mad->mqd", bary, vertices).reshape(-1, 2)
    area = np.abs(signed_triangle_areas(vertices))
    weights = (area[:, None] * w[None, :]).ravel()
    cells = np.repeat(np.arange(len(vertices)), len(w))
    return points, weights, cells


def subdivide_triangles(vertices: np.ndarray, levels: int) -> tuple[np.ndarray, np.ndarray]:
    """Split triangles ``(M, 3, 2)`` ``levels`` times into 4 by their edge midpoints.

    Returns the sub-triangles ``(M * 4**levels, 3, 2)`` and the parent cell of each.
    """
    parent = np.arange(len(vertices))
    for _ in range(levels):
        a, b, c = vertices[:, 0], vertices[:, 1], vertices[:, 2]
        ab, bc, ca = 0.5 * (a + b), 0.5 * (b + c), 0.5 * (c + a)
        vertices = np.stack([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1),
                             np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)], 1)
        vertices = vertices.reshape(-1, 3, 2)
        parent = np.repeat(parent, 4)
    return vertices, parent


class GaussIntegrator(Integrator):
    """Gauss quadrature on the background triangles: 1, 3, 6 or 7 points per cell, optionally
    on each cell's ``4**subdivisions`` midpoint sub-triangles.

    Mesh-free shape functions are rational and their supports do not align with the cells, so
    Gauss quadrature leaves an integration error that does not shrink when cells and supports are
    refined together; subdividing the cells lowers it (the paper's "cells much smaller than the
    support", §5.3).  With mesh-free bases this is the paper's recipe and fails the linear
    patch test (README, "Defaults"); the consistent choice is ``nodal``.
    """

    name = "gauss"
    curved_reference = True

    def __init__(self, points: int = 3, subdivisions: int = 0):
        self.order = int(points)
        self.subdivisions = int(subdivisions)
        self.exact_degree = TRIANGLE_RULES[self.order][2]

    def points(self, discretisation):
        cells, parent = subdivide_triangles(discretisation.cell_vertices(), self.subdivisions)
        points, weights, sub = triangle_points(cells, self.order)
        return points, weights, parent[sub]


def segment_points(start: np.ndarray, end: np.ndarray, order: int):
    """Gauss–Legendre points on segments: ``(S*q, 2)`` points, ``(S*q,)`` length weights, and
    the segment of each point."""
    xi, w = np.polynomial.legendre.leggauss(order)
    t = 0.5 * (xi + 1.0)
    points = start[:, None, :] + t[None, :, None] * (end - start)[:, None, :]
    length = np.linalg.norm(end - start, axis=1)
    weights = 0.5 * length[:, None] * w[None, :]
    return points.reshape(-1, 2), weights.ravel(), np.repeat(np.arange(len(start)), order)


GAUSS_SPEC = IntegratorSpec(
    name="gauss", factory=GaussIntegrator,
    schema=Schema((Param("points", int, 3, "Gauss points per background triangle",
                         choices=tuple(TRIANGLE_RULES)),
                   Param("subdivisions", int, 0, "split each cell into 4**subdivisions "
                         "sub-triangles for the quadrature", minimum=0, maximum=5))),
    description="Gauss quadrature on the background Delaunay triangles (1/3/6/7 points)")
