"""External loads: point forces, edge tractions and body forces, as consistent nodal vectors."""

from __future__ import annotations

import numpy as np

from .approximant import Approximant
from .assembly import load_vector
from .discretisation import Discretisation
from .integration import QuadratureRule, segment_points


def _as_field(value, points: np.ndarray) -> np.ndarray:
    out = value(points) if callable(value) else value
    return np.broadcast_to(np.asarray(out, dtype=float), points.shape)


def point_load_vector(approximant: Approximant, positions: np.ndarray, forces: np.ndarray
                      ) -> np.ndarray:
    """``f = Σ_p Ψ(x_p)ᵀ F_p`` (a point force needs no node at its position)."""
    if len(positions) == 0:
        return np.zeros(2 * approximant.n_dofs)
    shape = approximant.evaluate(np.asarray(positions, float), derivatives=0)
    return load_vector(shape, np.asarray(forces, float))


def traction_vector(discretisation: Discretisation, approximant: Approximant,
                    edges: np.ndarray, vector=None, normal=None, order: int = 4) -> np.ndarray:
    """``∫ t · η ds`` over boundary edges (force per unit length, reference configuration).

    ``vector`` is ``[tx, ty]`` or a callable of positions; ``normal`` is ``p`` (or a callable),
    applied along the outward normal of each edge.
    """
    e = discretisation.boundary_edges[edges]
    start, end = discretisation.nodes[e[:, 0]], discretisation.nodes[e[:, 1]]
    points, weights, segment = segment_points(start, end, order)
    if vector is not None:
        t = _as_field(vector, points)
    else:
        tangent = end - start
        # domain on the left of each oriented boundary edge: outward normal = (t_y, -t_x)
        outward = np.column_stack([tangent[:, 1], -tangent[:, 0]])
        outward /= np.linalg.norm(outward, axis=1)[:, None]
        p = normal(points) if callable(normal) else np.full(len(points), float(normal))
        t = np.asarray(p, float)[:, None] * outward[segment]
    shape = approximant.evaluate(points, derivatives=0)
    return load_vector(shape, t * weights[:, None])


def body_force_vector(rule: QuadratureRule, body) -> np.ndarray:
    """``∫ b · η dA`` with ``b`` per unit reference area at the quadrature points."""
    b = _as_field(body, rule.points)
    return load_vector(rule.shape, b * rule.weights[:, None])
