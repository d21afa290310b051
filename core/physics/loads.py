"""External loads: point forces, edge tractions and body forces, as consistent nodal vectors."""

from __future__ import annotations

import numpy as np

from ..discretisation.approximant import Approximant
from ..discretisation.integration import BoundaryRule, QuadratureRule
from .assembly import load_vector


def _as_field(value, points: np.ndarray, components: int = 2) -> np.ndarray:
    out = value(points) if callable(value) else value
    return np.broadcast_to(np.asarray(out, dtype=float), (len(points), components))


def point_load_vector(approximant: Approximant, positions: np.ndarray, forces: np.ndarray
                      ) -> np.ndarray:
    """``f = Σ_p Ψ(x_p)ᵀ F_p`` (a point force needs no node at its position)."""
    if len(positions) == 0:
        return np.zeros(2 * approximant.n_dofs)   # (the caller adds none)
    shape = approximant.evaluate(np.asarray(positions, float), derivatives=0)
    return load_vector(shape, np.asarray(forces, float))


def traction_vector(approximant: Approximant, rule: BoundaryRule, vector=None,
                    normal=None, components: int = 2) -> np.ndarray:
    """``∫ t · η ds`` over boundary edges (force per unit length, reference configuration),
    with the integrator's boundary rule (for nodal integration, the points that close the nodal
    cells: the linear patch test needs the two to agree).

    ``vector`` is ``[tx, ty]`` or a callable of positions; ``normal`` is ``p`` (or a callable),
    applied along the outward normal of each edge (in the reference plane); ``components``:
    of the displacement (3 for a spatial membrane: ``[tx, ty, tz]``).
    """
    points = rule.points
    if vector is not None:
        t = _as_field(vector, points, components)
    else:
        p = normal(points) if callable(normal) else np.full(len(points), float(normal))
        t = np.zeros((len(points), components))
        t[:, :2] = np.asarray(p, float)[:, None] * rule.normals
    shape = approximant.evaluate(points, derivatives=0)
    return load_vector(shape, t * rule.weights[:, None])


def body_force_vector(rule: QuadratureRule, body, components: int = 2) -> np.ndarray:
    """``∫ b · η dA`` with ``b`` per unit reference area at the quadrature points (a dead load:
    self-weight ``[0, 0, -ρ g t]`` of a spatial membrane)."""
    b = _as_field(body, rule.points, components)
    return load_vector(rule.shape, b * rule.weights[:, None])
