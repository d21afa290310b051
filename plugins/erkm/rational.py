"""The B-spline part ``R_i`` of ERKM (paper Eqs. 26–33) on the padded neighbour layout.

Both variants return a *derivative stack* ``(n, c, k)``: ``stack[q, 0, j]`` is ``R_i(x_q)`` for
the j-th neighbour ``i`` of point ``q``, components ``1, 2`` the x and y derivatives and, for
second derivatives, ``3, 4, 5`` the ``xx``, ``xy``, ``yy`` ones (:data:`DERIVATIVE_ORDERS`).  The
neighbour axis is last and contiguous, ready for ``stack @ basis`` (sums over neighbours).
Padding entries are zero in every component.
"""

from __future__ import annotations

import attrs
import numpy as np

from tensionfield.errors import ApproximationError

from tensionfield.discretisation.nodes import Discretisation

from .bsplines import cardinal_bspline, greville_abscissae, open_basis, open_uniform_knots

#: the default knot spacing makes the kernel half-width at least this multiple of the largest gap
COVERAGE_MARGIN = 2.0

#: relative widening of the B-spline supports as neighbour boxes, so that rounding in the
#: evaluation never meets a node the box test left out (extra nodes only carry zeros)
BOX_MARGIN = 1e-9

#: multi-indices ``(beta_x, beta_y)`` of the stack components, in order
DERIVATIVE_ORDERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))


def n_components(derivatives: int) -> int:
    """Stack components for derivatives up to ``derivatives``: 1, 3 or 6."""
    return (1, 3, 6)[derivatives]


def _tensor_stack(along_x: np.ndarray, along_y: np.ndarray, derivatives: int) -> np.ndarray:
    """``D^beta (N(x) N(y)) = N^(bx)(x) N^(by)(y)`` ``(n, c, k)`` from per-axis ``(o+1, n, k)``."""
    orders = DERIVATIVE_ORDERS[:n_components(derivatives)]
    n, k = along_x.shape[1:]
    out = np.empty((n, len(orders), k))
    for c, (bx, by) in enumerate(orders):
        np.multiply(along_x[bx], along_y[by], out=out[:, c])
    return out


def rational_normalise(stack: np.ndarray, derivatives: int) -> tuple[np.ndarray, np.ndarray]:
    """``R_i = N_i / S``, ``S = sum_j N_j`` (Eq. 26, unit weights), and quotient-rule derivatives.

    ``stack`` is the ``(n, c, k)`` stack of the kernels ``N``; returns ``(R stack, S)`` with
    ``S`` ``(n,)``.  Where ``S = 0`` (no kernel covers the point) ``R`` is zero.
    """
    total = stack.sum(axis=2, keepdims=True)             # (n, c, 1): S and its derivatives
    covered = total[:, 0] > 0.0
    inverse = np.where(covered, 1.0 / np.where(covered, total[:, 0], 1.0), 0.0)   # (n, 1)
    out = np.empty_like(stack)
    r = np.multiply(stack[:, 0], inverse, out=out[:, 0])
    if derivatives >= 1:
        for c in (1, 2):                                 # R_x = (N_x - R S_x) / S
            out[:, c] = (stack[:, c] - r * total[:, c]) * inverse
    if derivatives >= 2:
        rx, ry = out[:, 1], out[:, 2]
        sx, sy = total[:, 1], total[:, 2]
        out[:, 3] = (stack[:, 3] - 2.0 * rx * sx - r * total[:, 3]) * inverse
        out[:, 4] = (stack[:, 4] - rx * sy - ry * sx - r * total[:, 4]) * inverse
        out[:, 5] = (stack[:, 5] - 2.0 * ry * sy - r * total[:, 5]) * inverse
    return out, total[:, 0, 0]


@attrs.frozen
class ClosedKnotKernels:
    """Uniform (closed-knot) tensor B-spline kernels ``N_i = B((x - x_i)/h) B((y - y_i)/h)``.

    The kernel of node ``i`` is supported on the square of half-width ``(p + 1) h / 2`` about
    ``x_i`` (§4.1.1: the locally rectangular patch moving with ``x``).  On scattered nodes the
    kernels do not sum to one, so they are rationally normalised (:func:`rational_normalise`).
    """

    degree: int
    knot_spacing: float

    @property
    def half_width(self) -> float:
        """Half the side of the square support of one kernel."""
        return 0.5 * (self.degree + 1) * self.knot_spacing

    @property
    def reach(self) -> float:
        """Largest distance from a node at which its kernel is non-zero (the square's corner)."""
        return float(np.sqrt(2.0) * self.half_width)

    def boxes(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The open squares ``(lower, upper)`` ``(N, 2)`` outside which node kernels vanish."""
        half = self.half_width * (1.0 + BOX_MARGIN)
        return nodes - half, nodes + half

    def evaluate(self, offsets: np.ndarray, mask: np.ndarray, derivatives: int
                 ) -> tuple[np.ndarray, np.ndarray]:
        """``(R stack, S)`` at offsets ``x - x_i`` ``(n, k, 2)``; ``mask`` marks real neighbours."""
        h = self.knot_spacing
        along = cardinal_bspline(offsets * (1.0 / h), self.degree, derivatives)  # (o+1, n, k, 2)
        along[..., 0] *= mask                                          # padding: no kernel
        for order in range(1, derivatives + 1):
            along[order] *= h ** -order                                # d/dx = (1/h) d/dt
        stack = _tensor_stack(along[..., 0], along[..., 1], derivatives)
        return rational_normalise(stack, derivatives)


@attrs.frozen(eq=False)
class OpenKnotAxis:
    """The open uniform B-spline basis along one grid axis: one function per grid line.

    ``knots`` is the open uniform knot vector on ``[coordinates[0], coordinates[-1]]`` with exactly
    ``len(coordinates)`` functions of ``degree``.
    """

    coordinates: np.ndarray
    degree: int
    knots: np.ndarray

    @classmethod
    def on(cls, coordinates: np.ndarray, degree: int) -> "OpenKnotAxis":
        coordinates = np.asarray(coordinates, dtype=float)
        knots = open_uniform_knots(coordinates[0], coordinates[-1], len(coordinates), degree)
        return cls(coordinates, degree, knots)

    @property
    def greville(self) -> np.ndarray:
        """The Greville abscissae ``xi_j``: control points of the identity map ``x -> x``."""
        return greville_abscissae(self.knots, self.degree)

    @property
    def reach(self) -> float:
        """Largest distance between a grid line and an end of its function's support."""
        n = len(self.coordinates)
        lower = self.coordinates - self.knots[:n]
        upper = self.knots[self.degree + 1:self.degree + 1 + n] - self.coordinates
        return float(max(lower.max(), upper.max()))

    def collocation_matrix(self) -> np.ndarray:
        """``A_ij = N_j(x_i)`` at the grid coordinates (the paper's matrix N, Eqs. 28–30)."""
        first, values = open_basis(self.knots, self.degree, self.coordinates)
        n = len(self.coordinates)
        matrix = np.zeros((n, n))
        np.put_along_axis(matrix, first[:, None] + np.arange(self.degree + 1), values[0], axis=1)
        return matrix

    def at_neighbours(self, x: np.ndarray, line: np.ndarray, derivatives: int) -> np.ndarray:
        """``D^k N_line(x)`` ``(derivatives + 1, n, k)`` for grid-line indices ``line`` (n, k)."""
        first, values = open_basis(self.knots, self.degree, x, derivatives)
        local = line - first[:, None]
        inside = (local >= 0) & (local <= self.degree)
        local = np.clip(local, 0, self.degree)
        local = np.broadcast_to(local, (derivatives + 1,) + local.shape)
        picked = np.take_along_axis(values, local, axis=2)
        return picked * inside


@attrs.frozen(eq=False)
class OpenKnotBasis:
    """Tensor-product open-knot B-splines ``R_(i,j)(x, y) = N_i(x) N_j(y)`` on a grid (Eq. 31).

    The paper re-parametrises with ``X_bar = A^-1 X`` (``A_ij = N_j(x_i)``, Eq. 30) so that the
    geometric map ``xi -> sum_j N_j(xi) x_bar_j`` reproduces the grid.  B-splines of degree >= 1
    reproduce linear functions, ``sum_j N_j(x) xi_j = x`` with the Greville abscissae ``xi_j``,
    and spline interpolation at the grid is unique, so ``X_bar`` *is* the Greville abscissae and
    the geometric map is the identity: the parameter of a point equals its coordinate, and ``R`` is
    evaluated at ``x`` directly.  The basis sums to one, so no rational normalisation is needed.
    """

    x_axis: OpenKnotAxis
    y_axis: OpenKnotAxis
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def on_grid(cls, nodes: np.ndarray, grid_shape: tuple[int, int], degree: int
                ) -> "OpenKnotBasis":
        nx, ny = grid_shape
        if min(nx, ny) < degree + 1:
            raise ApproximationError(
                f"erkm: open knots of bspline_degree {degree} need at least {degree + 1} grid "
                f"lines per axis, the grid is {nx} x {ny}; use a lower bspline_degree or "
                f"knots = 'closed'")
        grid = np.asarray(nodes, dtype=float).reshape(ny, nx, 2)
        xs, ys = grid[0, :, 0], grid[:, 0, 1]
        if not (np.allclose(grid[..., 0], xs[None, :]) and np.allclose(grid[..., 1], ys[:, None])
                and np.all(np.diff(xs) > 0) and np.all(np.diff(ys) > 0)):
            raise ApproximationError(
                "erkm: knots = 'open' needs grid nodes ordered x fastest with increasing "
                "coordinates (grid_shape is set but the nodes are not such a grid); use "
                "knots = 'closed'")
        return cls(OpenKnotAxis.on(xs, degree), OpenKnotAxis.on(ys, degree),
                   np.array([xs[0], ys[0]]), np.array([xs[-1], ys[-1]]))

    @property
    def reach(self) -> float:
        """Largest distance from a node at which its tensor B-spline is non-zero."""
        return float(np.hypot(self.x_axis.reach, self.y_axis.reach))

    def boxes(self, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
        """The supports ``(lower, upper)`` ``(N, 2)`` of the tensor B-splines of the grid nodes,
        ``[t_i, t_(i+p+1)]`` per axis (slightly widened: the last function is 1 at the end)."""
        nx = len(self.x_axis.coordinates)
        lines = np.arange(n_nodes)
        bounds = []
        for axis, line in ((self.x_axis, lines % nx), (self.y_axis, lines // nx)):
            lo, hi = axis.knots[line], axis.knots[line + axis.degree + 1]
            pad = BOX_MARGIN * (axis.knots[-1] - axis.knots[0])
            bounds.append((lo - pad, hi + pad))
        lower = np.column_stack([bounds[0][0], bounds[1][0]])
        upper = np.column_stack([bounds[0][1], bounds[1][1]])
        return lower, upper

    def evaluate(self, points: np.ndarray, indices: np.ndarray, mask: np.ndarray,
                 derivatives: int) -> np.ndarray:
        """R stack ``(n, c, k)`` at ``points`` for neighbour node ``indices`` ``(n, k)``."""
        size = self.upper - self.lower
        outside = np.any((points < self.lower - 1e-10 * size)
                         | (points > self.upper + 1e-10 * size), axis=1)
        if np.any(outside):
            bad = points[np.flatnonzero(outside)[0]]
            raise ApproximationError(
                f"erkm: point {bad.tolist()} is outside the grid rectangle "
                f"{self.lower.tolist()}-{self.upper.tolist()} on which open-knot B-splines are "
                f"defined; evaluate inside the domain or use knots = 'closed'")
        points = np.clip(points, self.lower, self.upper)
        nx = len(self.x_axis.coordinates)
        along_x = self.x_axis.at_neighbours(points[:, 0], indices % nx, derivatives) * mask
        along_y = self.y_axis.at_neighbours(points[:, 1], indices // nx, derivatives)
        return _tensor_stack(along_x, along_y, derivatives)


def default_knot_spacing(discretisation: Discretisation, bspline_degree: int) -> float:
    """The default closed-knot spacing ``h``.

    The mean node spacing, raised where needed so that the kernel half-width ``(p + 1) h / 2`` is
    at least :data:`COVERAGE_MARGIN` times the largest distance from a point of the domain to its
    nearest node.  That distance is bounded by ``longest edge / sqrt(3)`` of the background
    triangle containing the point.
    """
    vertices = discretisation.cell_vertices()
    edges = vertices - np.roll(vertices, -1, axis=1)
    longest = float(np.sqrt(np.einsum("tei,tei->te", edges, edges)).max())
    gap = longest / np.sqrt(3.0)
    return max(discretisation.mean_spacing(), 2.0 * COVERAGE_MARGIN * gap / (bspline_degree + 1))
