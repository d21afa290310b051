"""Small discretisations for tests (grid and seeded scattered nodes on a rectangle)."""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc

from ..discretisation.nodes import Discretisation
from ..problem.geometry import grid_triangles


def rectangle_grid(width: float = 1.0, height: float = 1.0, nx: int = 9, ny: int = 9,
                   origin=(0.0, 0.0)) -> Discretisation:
    """Grid nodes on ``[x0, x0 + width] x [y0, y0 + height]``, ordered x fastest."""
    x = origin[0] + np.linspace(0.0, width, nx)
    y = origin[1] + np.linspace(0.0, height, ny)
    xx, yy = np.meshgrid(x, y)
    nodes = np.column_stack([xx.ravel(), yy.ravel()])
    return Discretisation.from_nodes(nodes, kind="rectangle", grid_shape=(nx, ny),
                                     triangles=grid_triangles(nx, ny),
                                     description={"size": [width, height],
                                                  "origin": list(origin)})


def rectangle_scattered(width: float = 1.0, height: float = 1.0, n: int = 120, seed: int = 0,
                        boundary_per_side: int = 8) -> Discretisation:
    """Boundary nodes at even spacing plus scrambled-Halton interior nodes (seeded)."""
    t = np.linspace(0.0, 1.0, boundary_per_side + 1)[:-1]
    sides = [np.column_stack([t * width, 0 * t]), np.column_stack([width + 0 * t, t * height]),
             np.column_stack([(1 - t) * width, height + 0 * t]),
             np.column_stack([0 * t, (1 - t) * height])]
    boundary = np.concatenate(sides)
    margin = 0.5 / boundary_per_side
    interior = qmc.Halton(d=2, seed=seed).random(n)
    interior = margin + (1 - 2 * margin) * interior
    interior *= [width, height]
    nodes = np.concatenate([boundary, interior])
    return Discretisation.from_nodes(nodes, kind="rectangle",
                                     description={"size": [width, height], "origin": [0.0, 0.0]})
