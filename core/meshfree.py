"""Shared machinery of the kernel (moving-least-squares family) approximants: ERKM, MLS, RKPM.

One place resolves the support (a multiple of ``a_min`` or an absolute radius), finds neighbours
with the k-d tree, forms scaled monomials ``H((x - x_i)/a)``, windows ``phi((x - x_i)/a)`` and the
moment matrix ``M(x) = sum_i H H^T phi`` (Eq. 45), Cholesky-factors it, and evaluates in chunks of
points.  Plugins implement :meth:`KernelApproximant._shape_chunk` with their own formula.
"""

from __future__ import annotations

from typing import ClassVar

import attrs
import numpy as np
from scipy.spatial import cKDTree

from .approximant import Approximant, ShapeFunctions
from .discretisation import Discretisation
from .errors import ApproximationError
from .kernels.monomials import basis_size, monomials
from .kernels.support import minimum_support
from .kernels.windows import SMOOTH_WINDOWS, WINDOWS, radial_window
from .schema import Param

#: reciprocal condition estimate below which a moment matrix counts as singular
SINGULAR_RCOND = 1e-13


def kernel_params(default_window: str, smooth_window_required: bool = False,
                  default_degree: int = 1) -> tuple[Param, ...]:
    """The config keys every kernel approximant shares."""
    windows = SMOOTH_WINDOWS if smooth_window_required else tuple(WINDOWS)
    return (
        Param("degree", int, default_degree, "complete polynomial degree reproduced", minimum=0,
              maximum=6),
        Param("support", float, 2.0, "window radius as a multiple of a_min (>= 1)", minimum=1.0),
        Param("support_radius", (float, type(None)), None,
              "absolute window radius; overrides support", minimum=0.0, exclusive_minimum=True),
        Param("window", str, default_window, "window function", choices=windows),
        Param("chunk_size", int, 8192, "points evaluated per vectorised batch", minimum=1),
    )


@attrs.frozen(eq=False)
class KernelData:
    """Per-chunk local data: neighbours, scaled offsets, monomials, window, moment factor.

    ``offsets = x - x_i`` and ``z = offsets / a`` (``a`` the window radius); ``basis[q, j] = H(z_qj)``;
    ``window[q, j] = phi(|z_qj|)`` (zero on padding); ``window_gradient`` is ``grad_x phi`` when
    requested; ``cholesky`` is the lower factor of ``M(x_q)``.
    """

    points: np.ndarray
    indices: np.ndarray
    mask: np.ndarray
    offsets: np.ndarray
    z: np.ndarray
    basis: np.ndarray
    window: np.ndarray
    window_gradient: np.ndarray | None
    moment: np.ndarray
    cholesky: np.ndarray

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``M^{-1} rhs`` for ``rhs`` of shape ``(n, m)`` or ``(n, m, r)`` (batched LAPACK)."""
        if rhs.ndim == 2:
            return np.linalg.solve(self.moment, rhs[..., None])[..., 0]
        return np.linalg.solve(self.moment, rhs)


class KernelApproximant(Approximant):
    """Base of the kernel approximants; subclasses set ``name`` and implement ``_shape_chunk``."""

    needs_window_gradient: ClassVar[bool] = False

    def __init__(self, discretisation: Discretisation, degree: int = 1, support: float = 2.0,
                 support_radius: float | None = None, window: str = "quartic",
                 chunk_size: int = 8192):
        self.discretisation = discretisation
        self.reproduces_degree = int(degree)
        self.n_basis = basis_size(degree)
        self.window_name = window
        self.chunk_size = int(chunk_size)
        self.dof_positions = discretisation.nodes
        self.tree = cKDTree(discretisation.nodes)
        self.a_min = minimum_support(self.tree, discretisation.sample_points(), degree)
        if support_radius is not None:
            if support_radius < self.a_min:
                raise ApproximationError(
                    f"{self.name}: support_radius = {support_radius:g} is below a_min = "
                    f"{self.a_min:.6g} (the smallest radius with invertible moment matrices for "
                    f"degree {degree}); use support_radius >= {self.a_min:.6g}, or give support as "
                    f"a multiple of a_min (support >= 1)")
            self.window_radius = float(support_radius)
            self.support_factor = self.window_radius / self.a_min
        else:
            if support < 1.0:
                raise ApproximationError(
                    f"{self.name}: support = {support:g} x a_min is below 1; use support >= 1 "
                    f"(a_min = {self.a_min:.6g})")
            self.support_factor = float(support)
            self.window_radius = self.support_factor * self.a_min
        #: radius of the support of every shape function; the window's unless a subclass adds
        #: a part of wider support (ERKM's B-splines)
        self.support_radius = self.window_radius

    # -- hooks for subclasses -------------------------------------------------------------
    def neighbour_radius(self) -> float:
        """Radius of the neighbour search (ERKM widens it to cover its B-spline part)."""
        return self.support_radius

    def _shape_chunk(self, data: KernelData, derivatives: int) -> tuple:
        """Return ``(values, gradients or None, hessians or None)`` each ``(n, k[, c])``."""
        raise NotImplementedError

    # -- evaluation -----------------------------------------------------------------------
    def kernel_data(self, points: np.ndarray, window_gradient: bool = False,
                    neighbours: tuple[np.ndarray, np.ndarray] | None = None) -> KernelData:
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        nodes = self.discretisation.nodes
        if neighbours is None:
            neighbours = _neighbours(self.tree, points, self.neighbour_radius())
        idx, mask = neighbours
        offsets = points[:, None, :] - nodes[idx]
        z = offsets / self.window_radius
        basis = monomials(z, self.reproduces_degree)
        if window_gradient:
            w, dw = radial_window(self.window_name, offsets, self.window_radius, gradient=True)
            dw = dw * mask[..., None]
        else:
            w, dw = radial_window(self.window_name, offsets, self.window_radius), None
        w = w * mask
        weighted = basis * w[..., None]
        moment = np.matmul(weighted.transpose(0, 2, 1), basis)
        covered = (w > 0).sum(axis=1)
        if np.any(covered == 0):
            bad = points[np.flatnonzero(covered == 0)[0]]
            raise ApproximationError(
                f"{self.name}: point {bad.tolist()} lies outside every support (radius "
                f"{self.window_radius:.6g}); it is outside the domain, or the support is too "
                f"small: use support_radius > {self._distance_to_nearest(bad):.6g}")
        cholesky = self._factor(moment, points)
        return KernelData(points, idx, mask, offsets, z, basis, w, dw, moment, cholesky)

    def _distance_to_nearest(self, point: np.ndarray) -> float:
        return float(self.tree.query(point)[0])

    def _factor(self, moment: np.ndarray, points: np.ndarray) -> np.ndarray:
        try:
            lower = np.linalg.cholesky(moment)
            diag = np.diagonal(lower, axis1=1, axis2=2)
            rcond = (diag.min(axis=1) / diag.max(axis=1)) ** 2
            bad = np.flatnonzero(~(rcond > SINGULAR_RCOND))
        except np.linalg.LinAlgError:
            eig = np.linalg.eigvalsh(moment)
            bad = np.flatnonzero(~(eig[:, 0] > SINGULAR_RCOND * eig[:, -1]))
            lower = None
        if bad.size:
            p = points[bad[0]]
            need = float(np.sort(self.tree.query(p, k=min(4 * self.n_basis, self.tree.n))[0])[-1])
            raise ApproximationError(
                f"{self.name}: the moment matrix is singular at {p.tolist()} ({bad.size} point(s)) "
                f"with window radius {self.window_radius:.6g}; the point is outside the domain "
                f"or the support is too small: use a larger support (a_min = {self.a_min:.6g}; "
                f"about {need:.6g} covers this point)")
        return lower

    def evaluate(self, points: np.ndarray, derivatives: int = 1,
                 cells: np.ndarray | None = None) -> ShapeFunctions:
        if derivatives > self.max_derivative_order:
            raise ApproximationError(f"{self.name} offers derivatives up to order "
                                     f"{self.max_derivative_order}, {derivatives} requested")
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        # neighbours of all points in one search, then chunks of points write into
        # preallocated arrays (no per-chunk search, no padding and concatenation)
        idx, mask = _neighbours(self.tree, points, self.neighbour_radius())
        n, k = idx.shape
        values = np.zeros((n, k))
        grads = np.zeros((n, k, 2)) if derivatives >= 1 else None
        hess = np.zeros((n, k, 3)) if derivatives >= 2 else None
        for start in range(0, n, self.chunk_size):
            sl = slice(start, min(n, start + self.chunk_size))
            width = max(int(mask[sl].sum(axis=1).max(initial=0)), 1)
            data = self.kernel_data(points[sl], window_gradient=self.needs_window_gradient
                                    and derivatives >= 1,
                                    neighbours=(idx[sl, :width], mask[sl, :width]))
            v, g, h = self._shape_chunk(data, derivatives)
            values[sl, :width] = v
            if grads is not None:
                grads[sl, :width] = g
            if hess is not None:
                hess[sl, :width] = h
        return ShapeFunctions(idx, values, grads, hess, self.n_dofs)


def _neighbours(tree, points, radius):
    from .kernels.neighbours import neighbours_within

    return neighbours_within(tree, points, radius)
