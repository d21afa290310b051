"""The error-reproducing kernel approximant (ERKM, Shaw & Roy 2007, §4).

The shape functions are a B-spline part ``R_i`` plus a correction that reproduces its error as a
projection onto the complete polynomials of degree ``p`` (Eq. 46)::

    Psi_i(x) = R_i(x) + [H(0) - sum_j R_j(x) H_j]^T M^-1(x) H_i phi_i,

with the scaled monomials ``H_j = H((x - x_j)/a)``, the window ``phi_i = phi(|x - x_i|/a_i)`` and the
moment matrix ``M = sum_j H_j H_j^T phi_j`` (Eq. 45).  Derivatives follow Eq. 49 (the printed
Eq. 61 drops its leading ``R_i^(beta)``), without any derivative of ``M`` or ``phi``::

    Psi_i^(beta)(x) = R_i^(beta)(x) + [c_beta - sum_j R_j^(beta)(x) H_j]^T M^-1(x) H_i phi_i,
    c_beta = (-1)^|beta| a^-|beta| H^(beta)(0).

Why ``c_beta``: for fixed ``x0`` the polynomial ``q(y) = H((x0 - y)/a)`` is reproduced,
``sum_i Psi_i(x) q(x_i) = q(x)``; differentiating in ``x`` gives ``(-1/a)^|beta| H^(beta)((x0 -
x)/a)``, which at ``x = x0`` is ``c_beta``.  So ``sum_i Psi_i^(beta) H_i = c_beta`` are exactly the
derivative-reproduction conditions (Eq. 48) in scaled monomials, and ``Psi^(beta)`` reproduces
``D^beta q`` for every ``q`` of degree ``<= p``.

``Psi^(beta)`` is *not* ``D^beta Psi``: both reproduce polynomial derivatives, and they differ by a
family orthogonal to the polynomials.  For first derivatives, with ``b = M^-1 [H(0) - sum_j R_j
H_j]`` and ``e_i = b^T D(H_i phi_i)``, the identity
``D Psi_i = Psi_i^(beta) + e_i - (sum_j e_j H_j)^T M^-1 H_i phi_i`` holds (tested); the two agree
exactly where ``b = 0`` (degree 0, or where the B-splines already reproduce the polynomials).

Lengths: the *window radius* ``a_i`` of node ``i`` (``support`` x ``a_min_i`` per node by
default, ``support`` x ``a_min`` with ``support_sizing = "uniform"``, or ``support_radius``)
scales its window; the monomials are scaled by one length ``a`` for all nodes, the core's
``monomial_scale`` (the mean window radius), which the derivation of ``c_beta`` above needs
constant.  The shape function ``Psi_i`` is non-zero on the union of the window disc and the
B-spline support of node ``i``, so the approximant's ``support_radius`` (the radius of the
support of every shape function, the :class:`~tensionfield.discretisation.approximant.Approximant`
contract) is ``max(max_i a_i, B-spline reach)``, and the neighbour search uses it.  The neighbours
of a point are the nodes whose window disc or B-spline box contains it
(:meth:`ErkmApproximant.neighbour_boxes`), box members first: the B-spline part is evaluated on
those leading columns only, and the nodes of the search disc outside both supports (exact zeros) are
not stored.

With the numba backend, closed knots and derivatives up to the first, the B-spline part and the
combination run as compiled loops (:mod:`.compiled`); the numpy code here is their reference.
"""

from __future__ import annotations

import numpy as np

from tensionfield.discretisation.kernels.monomials import monomials
from tensionfield.discretisation.kernels.windows import SMOOTH_WINDOWS
from tensionfield.discretisation.meshfree import KernelApproximant, KernelData
from tensionfield.discretisation.nodes import Discretisation
from tensionfield.errors import ApproximationError

from .bsplines import cardinal_weights
from .companions import erkm_companions
from .correction import origin_terms
from .rational import COVERAGE_MARGIN, ClosedKnotKernels, OpenKnotBasis, default_knot_spacing


class ErkmApproximant(KernelApproximant):
    """ERKM shape functions: B-splines corrected to reproduce polynomials of ``degree``.

    Parameters
    ----------
    discretisation : Discretisation
    degree, support, support_radius, support_sizing, window, chunk_size, backend
        as for every kernel approximant (:func:`tensionfield.discretisation.meshfree.kernel_params`)
    knots : {"auto", "closed", "open"}
        ``"open"``: tensor open-knot B-splines on a rectangle grid (needs ``grid_shape``);
        ``"closed"``: a uniform B-spline kernel about every node (any domain); ``"auto"``: open
        on rectangle grids, closed otherwise
    bspline_degree : int
        degree of the B-spline part
    knot_spacing : float or None
        closed knots only: the knot spacing ``h`` of the kernels (half-width ``(p+1) h / 2``);
        default: the mean node spacing, widened where needed so that every point of the domain
        lies within half a kernel half-width of a node
    """

    name = "erkm"
    interpolating = False
    max_derivative_order = 2

    def __init__(self, discretisation: Discretisation, degree: int = 3, support: float = 2.0,
                 support_radius: float | None = None, window: str | None = None,
                 chunk_size: int = 512, knots: str = "auto", bspline_degree: int = 3,
                 knot_spacing: float | None = None, gradients: str | None = None,
                 backend: str = "auto", support_sizing: str | None = None,
                 recipe: str = "consistent"):
        # unset keys follow the recipe (.companions): the exact derivative
        # with the smooth quartic spline window, or the paper's Eq. 49 with its quartic window
        defaults = erkm_companions({"recipe": recipe, "window": window})["approximant"]
        window = defaults["window"] if window is None else window
        gradients = defaults["gradients"] if gradients is None else gradients
        if gradients not in ("eq49", "direct"):
            raise ApproximationError(f"erkm: gradients must be 'eq49' or 'direct', got "
                                     f"{gradients!r}")
        if gradients == "direct" and window not in SMOOTH_WINDOWS:
            raise ApproximationError(
                f"erkm: gradients = 'direct' differentiates the window, which {window!r} does "
                f"not allow; use window = one of {', '.join(SMOOTH_WINDOWS)}, or gradients = "
                f"'eq49'")
        self.gradients = gradients
        # the exact derivative needs the window's gradient (per instance: eq49 does not)
        self.needs_window_gradient = gradients == "direct"
        if gradients == "direct":
            self.max_derivative_order = 1
        if knots not in ("auto", "closed", "open"):
            raise ApproximationError(f"erkm: knots must be 'auto', 'closed' or 'open', got "
                                     f"{knots!r}")
        if bspline_degree < 1:
            raise ApproximationError(f"erkm: bspline_degree must be >= 1, got {bspline_degree}")
        grid = discretisation.grid_shape is not None
        if knots == "auto":
            knots = "open" if grid and discretisation.kind == "rectangle" else "closed"
        if knots == "open" and not grid:
            raise ApproximationError("erkm: knots = 'open' needs grid nodes (a discretisation "
                                     "with grid_shape); use knots = 'closed' or 'auto'")
        if knots == "open" and knot_spacing is not None:
            raise ApproximationError("erkm: knot_spacing applies to knots = 'closed' only; "
                                     "open knots follow the grid")
        super().__init__(discretisation, degree, support, support_radius, window, chunk_size,
                         backend, support_sizing, recipe)
        self.knots = knots
        self.bspline_degree = int(bspline_degree)
        if knots == "open":
            self.bsplines = OpenKnotBasis.on_grid(discretisation.nodes,
                                                  discretisation.grid_shape, self.bspline_degree)
        else:
            spacing = float(default_knot_spacing(discretisation, self.bspline_degree)
                            if knot_spacing is None else knot_spacing)
            if not spacing > 0.0:
                raise ApproximationError(f"erkm: knot_spacing must be > 0, got {spacing}")
            self.bsplines = ClosedKnotKernels(self.bspline_degree, spacing)
            self._check_coverage(discretisation.sample_points())
        #: radius of the support of every shape function: window discs and B-spline support
        self.support_radius = max(self.window_radius, self.bsplines.reach * (1.0 + 1e-12))
        self._origin_terms = origin_terms(self.reproduces_degree, self.monomial_scale)
        self._cardinal_weights = cardinal_weights(self.bspline_degree)

    @property
    def knot_spacing(self) -> float | None:
        """The closed-knot kernel spacing ``h`` (None for open knots)."""
        return getattr(self.bsplines, "knot_spacing", None)

    def neighbour_radius(self) -> float:
        """Covers the window (radius ``a_i``) and the B-spline support of every node."""
        return self.support_radius

    def neighbour_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """The B-spline supports: squares about the nodes (closed knots) or the tensor knot
        spans (open knots)."""
        if isinstance(self.bsplines, OpenKnotBasis):
            return self.bsplines.boxes(self.discretisation.n_nodes)
        return self.bsplines.boxes(self.discretisation.nodes)

    def describe(self) -> dict:
        out = super().describe()
        out.update(window=self.window_name, window_radius=float(self.window_radius),
                   gradients=self.gradients,
                   knots=self.knots, bspline_degree=self.bspline_degree,
                   knot_spacing=self.knot_spacing)
        return out

    # -- the two parts ----------------------------------------------------------------------
    def rational_part(self, data: KernelData, derivatives: int) -> np.ndarray:
        """The B-spline part ``R`` and its derivatives on the leading columns of ``data``'s layout.

        Returns a stack ``(n, c, kb)``, ``c`` = 1, 3 or 6 (values; x, y; xx, xy, yy), for the first
        ``kb`` neighbour columns: the neighbours whose B-spline box contains a point come first in
        its row (``data.neighbours.leading``), so ``kb``, the most of them in the chunk, covers
        every non-zero ``R``; ``R`` is zero in the other columns.  Raises where no closed-knot
        kernel covers a point, naming the ``knot_spacing`` to use.
        """
        kb = self._bspline_columns(data)
        if isinstance(self.bsplines, OpenKnotBasis):
            return self.bsplines.evaluate(data.points, data.indices[:, :kb], data.mask[:, :kb],
                                          derivatives)
        offsets = data.points[:, None, :] - data.nodes[data.indices[:, :kb]]
        stack, total = self.bsplines.evaluate(offsets, data.mask[:, :kb], derivatives)
        if np.any(total <= 0.0):
            self._raise_uncovered(data.points[np.flatnonzero(total <= 0.0)[0]])
        return stack

    @staticmethod
    def _bspline_columns(data: KernelData) -> int:
        """The most box members of a point of the chunk (at least one column)."""
        return max(int(data.neighbours.leading.max(initial=0)), 1)

    def _check_coverage(self, points: np.ndarray) -> None:
        """Raise before any work if a closed-knot kernel leaves one of ``points`` uncovered."""
        gaps = self.tree.query(points, p=np.inf)[0]
        uncovered = np.flatnonzero(~(gaps < self.bsplines.half_width))
        if uncovered.size:
            self._raise_uncovered(points[uncovered[0]])

    def _raise_uncovered(self, point: np.ndarray):
        gap = float(self.tree.query(point, p=np.inf)[0])
        need = 2.0 * gap / (self.bspline_degree + 1)
        raise ApproximationError(
            f"erkm: point {point.tolist()} is covered by no B-spline kernel (knot_spacing = "
            f"{self.knot_spacing:.6g}, kernel half-width {self.bsplines.half_width:.6g}, nearest "
            f"node {gap:.6g} away in the max-norm); use knot_spacing >= "
            f"{COVERAGE_MARGIN * need:.6g} (anything above {need:.6g} covers this point), or "
            f"leave knot_spacing unset for the default")

    def shape_chunk(self, data: KernelData, derivatives: int) -> tuple:
        """Eq. 46 for the values and Eq. 49 for the derivatives, with one batched solve."""
        rational = self.rational_part(data, derivatives)                     # (n, c, kb)
        c, kb = rational.shape[1:]
        # right-hand sides c_beta - sum_j R_j^(beta) H_j, one per derivative: (n, c, m)
        rhs = self._origin_terms[:c] - np.matmul(rational, data.basis[:, :kb])
        coefficients = data.solve(rhs.transpose(0, 2, 1))                     # (n, m, c)
        shape = np.matmul(coefficients.transpose(0, 2, 1), data.monomial_table)  # (n, c, k)
        shape *= data.window[:, None, :]
        shape[..., :kb] += rational
        values = shape[:, 0]
        gradients = shape[:, 1:3].transpose(0, 2, 1) if derivatives >= 1 else None
        hessians = shape[:, 3:6].transpose(0, 2, 1) if derivatives >= 2 else None
        if self.gradients == "direct" and derivatives >= 1:
            gradients = gradients + self._direct_correction(data, coefficients[:, :, 0])
        return values, gradients, hessians

    def _compiled_formula(self, derivatives: int) -> bool:
        """The compiled loops apply: numba backend, values, or Eq. 49 derivatives up to the
        first."""
        return self.compiled and (derivatives == 0
                                  or (derivatives == 1 and self.gradients == "eq49"))

    def needs_monomial_table(self, derivatives: int) -> bool:
        """The closed-knot compiled loops form the monomials themselves."""
        return not (self._compiled_formula(derivatives)
                    and isinstance(self.bsplines, ClosedKnotKernels))

    def shape_chunk_into(self, data: KernelData, derivatives: int, values: np.ndarray,
                         gradients: np.ndarray | None, hessians: np.ndarray | None) -> None:
        """The compiled loops where they apply, written straight into the output; else the
        numpy formula."""
        if not self._compiled_formula(derivatives):
            return super().shape_chunk_into(data, derivatives, values, gradients, hessians)
        from . import compiled as jit

        c = 1 + 2 * derivatives
        gradients = gradients if gradients is not None else np.zeros((1, 1, 2))
        if isinstance(self.bsplines, OpenKnotBasis):
            stack = np.ascontiguousarray(self.rational_part(data, derivatives))
            jit.combine(stack, data.monomial_table, data.window, data.cholesky,
                        self._origin_terms[:c], values, gradients)
            return
        total = np.empty(len(data.points))
        jit.closed_knot_shape(np.ascontiguousarray(data.points[:, 0]),
                              np.ascontiguousarray(data.points[:, 1]), *self.node_coordinates(),
                              data.indices, data.neighbours.counts, data.neighbours.leading,
                              1.0 / self.monomial_scale, self.reproduces_degree,
                              1.0 / self.bsplines.knot_spacing, self.bspline_degree,
                              self._cardinal_weights, data.window, data.cholesky,
                              self._origin_terms[:c], values, gradients, total)
        if np.any(total <= 0.0):
            self._raise_uncovered(data.points[np.flatnonzero(total <= 0.0)[0]])

    def _direct_correction(self, data: KernelData, b: np.ndarray) -> np.ndarray:
        """``∂Ψ_i - Ψ_i^(β)`` for first derivatives: ``e_i - (Σ_j e_j H_j)ᵀ M⁻¹ H_i φ_i`` with
        ``e_i = bᵀ ∂(H_i φ_i)`` and ``b`` the value-correction coefficients (Eq. 44); ``∂H_i``
        with the monomial scale, ``∂φ_i`` (from the kernel data) with each node's radius."""
        a = data.monomial_scale
        out = np.empty(data.window.shape + (2,))
        for d, beta in enumerate([(1, 0), (0, 1)]):
            dbasis = monomials(data.z, self.reproduces_degree, beta) / a       # ∂H_i
            e = (np.einsum("nm,nkm->nk", b, dbasis) * data.window
                 + np.einsum("nm,nkm->nk", b, data.basis) * data.window_gradient[..., d])
            s = data.solve(np.einsum("nk,nkm->nm", e, data.basis))
            out[..., d] = e - np.einsum("nm,nkm->nk", s, data.basis) * data.window
        return out
