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

from .approximant import Approximant, ShapeFunctions
from .discretisation import Discretisation
from .registry import IntegratorSpec
from .schema import Param, Schema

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
    points : (n, 2) positions in the reference configuration
    weights : (n,) area weights (sum = domain area)
    cells : (n,) background cell of each point (-1 where a point belongs to no cell)
    shape : shape functions (values and first derivatives) at the points
    test_gradients : (n, k, 2) or None; gradients of the *test* functions when they differ from
        ``shape.gradients`` (variationally consistent integration: a Petrov–Galerkin form)
    """

    points: np.ndarray
    weights: np.ndarray
    cells: np.ndarray
    shape: ShapeFunctions
    test_gradients: np.ndarray | None = None

    @property
    def n_points(self) -> int:
        return len(self.weights)


class Integrator(abc.ABC):
    """Builds the quadrature rule once per discretisation and approximant."""

    name: ClassVar[str] = ""
    #: polynomial degree integrated exactly on each background cell
    exact_degree: int = 0

    @abc.abstractmethod
    def points(self, discretisation: Discretisation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(points, weights, cells)`` of the rule (no shape functions)."""

    def prepare(self, discretisation: Discretisation, approximant: Approximant) -> QuadratureRule:
        points, weights, cells = self.points(discretisation)
        shape = approximant.evaluate(points, derivatives=1, cells=cells)
        return QuadratureRule(points, weights, cells, shape)


def triangle_points(vertices: np.ndarray, order: int):
    """Gauss points and weights on triangles ``(M, 3, 2)``: ``(M*q, 2)``, ``(M*q,)``, cells."""
    bary, w, _ = TRIANGLE_RULES[order]
    points = np.einsum("qa,mad->mqd", bary, vertices).reshape(-1, 2)
    e1, e2 = vertices[:, 1] - vertices[:, 0], vertices[:, 2] - vertices[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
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


def consistent_test_gradients(discretisation: Discretisation, approximant: Approximant,
                              weights: np.ndarray, shape: ShapeFunctions,
                              boundary_points: int = 5) -> np.ndarray:
    """Test-function gradients satisfying the integration constraint exactly (linear VCI).

    Galerkin exactness for linear fields needs ``∫ ∇Ψ_I dA = ∮ Ψ_I n ds`` for every dof, which
    Gauss quadrature of mesh-free shape functions breaks.  Following Chen, Hillman & Rüter (2013,
    *IJNME* 95:387) the test gradients become ``∇Ψ_I + ξ_I Ψ_I`` with the constant
    ``ξ_I = (∮ Ψ_I n ds - Σ_q w_q ∇Ψ_I) / Σ_q w_q Ψ_I`` per dof, which restores the constraint
    under the same quadrature; the trial gradients are unchanged, so gradients of linear fields
    stay exact and the linear patch test passes to round-off (with a consistent boundary
    treatment).
    """
    n_dofs = shape.n_dofs
    idx = shape.indices.ravel()
    volume_gradient = np.stack([np.bincount(idx, weights=(shape.gradients[..., d]
                                                          * weights[:, None]).ravel(),
                                            minlength=n_dofs) for d in range(2)], axis=1)
    mass = np.bincount(idx, weights=(shape.values * weights[:, None]).ravel(), minlength=n_dofs)
    edges = discretisation.boundary_edges
    start, end = discretisation.nodes[edges[:, 0]], discretisation.nodes[edges[:, 1]]
    bpoints, bweights, segment = segment_points(start, end, boundary_points)
    tangent = end - start
    outward = np.column_stack([tangent[:, 1], -tangent[:, 0]])
    outward /= np.linalg.norm(outward, axis=1)[:, None]
    bshape = approximant.evaluate(bpoints, derivatives=0)
    bidx = bshape.indices.ravel()
    flux = np.stack([np.bincount(bidx, weights=(bshape.values * (bweights * outward[segment, d])
                                                [:, None]).ravel(), minlength=n_dofs)
                     for d in range(2)], axis=1)
    scale = np.abs(mass).max()
    tiny = np.abs(mass) < 1e-12 * scale
    correction = np.where(tiny[:, None], 0.0,
                          (flux - volume_gradient) / np.where(tiny, 1.0, mass)[:, None])
    return shape.gradients + correction[shape.indices] * shape.values[..., None]


class GaussIntegrator(Integrator):
    """Gauss quadrature on the background triangles: 1, 3, 6 or 7 points per cell, optionally
    on each cell's ``4**subdivisions`` midpoint sub-triangles.

    Mesh-free shape functions are rational and their supports do not align with the cells, so
    Gauss quadrature leaves an integration error that does not shrink when cells and supports are
    refined together; subdividing the cells lowers it (the paper's "cells much smaller than the
    support", §5.3).
    """

    name = "gauss"

    def __init__(self, points: int = 3, subdivisions: int = 0, correction: str = "none",
                 boundary_points: int = 5):
        self.order = int(points)
        self.subdivisions = int(subdivisions)
        self.correction = correction
        self.boundary_points = int(boundary_points)
        self.exact_degree = TRIANGLE_RULES[self.order][2]

    def points(self, discretisation):
        cells, parent = subdivide_triangles(discretisation.cell_vertices(), self.subdivisions)
        points, weights, sub = triangle_points(cells, self.order)
        return points, weights, parent[sub]

    def prepare(self, discretisation, approximant):
        rule = super().prepare(discretisation, approximant)
        if self.correction == "none":
            return rule
        test = consistent_test_gradients(discretisation, approximant, rule.weights, rule.shape,
                                         self.boundary_points)
        return QuadratureRule(rule.points, rule.weights, rule.cells, rule.shape, test)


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
                         "sub-triangles for the quadrature", minimum=0, maximum=5),
                   Param("correction", str, "none", "none, or vci: variationally consistent "
                         "test gradients (exact linear patch test for mesh-free bases)",
                         choices=("none", "vci")),
                   Param("boundary_points", int, 5, "Gauss points per boundary edge for the "
                         "vci boundary integral", minimum=1, maximum=10))),
    description="Gauss quadrature on the background Delaunay triangles (1/3/6/7 points)")
