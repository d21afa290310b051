"""An integrator of the example plugin: the edge-midpoint rule on the background triangles.

Three points per triangle, at the midpoints of its edges, each weighted by a third of its area:
exact for polynomials of degree 2 (Strang & Fix).  Only :meth:`points` is written; the core's
:class:`~tensionfield.plugin.Integrator` adds the shape functions and the boundary rule.
"""

from __future__ import annotations

import numpy as np

from tensionfield.plugin import Integrator


class EdgeMidpoint(Integrator):
    """The edge-midpoint rule, 3 points per background triangle (no ``[integration]`` keys)."""

    name = "edge-midpoint"
    exact_degree = 2

    def points(self, discretisation):
        vertices = discretisation.cell_vertices()                         # (m, 3, 2)
        midpoints = 0.5 * (vertices + np.roll(vertices, -1, axis=1))      # (m, 3, 2)
        area = np.abs(discretisation.cell_areas())                        # (m,)
        cells = np.repeat(np.arange(len(vertices)), 3)
        return midpoints.reshape(-1, 2), np.repeat(area / 3.0, 3), cells
