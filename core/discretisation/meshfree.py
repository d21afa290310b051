"""Shared machinery of the kernel approximants (the moving-least-squares family).

One place resolves the supports, finds neighbours
(:class:`~tensionfield.discretisation.kernels.neighbours.NodeGrid`), forms scaled monomials
``H((x - x_i)/s)``, windows ``phi(|x - x_i| / a_i)`` and the moment matrix
``M(x) = sum_i H H^T phi`` (Eq. 45), Cholesky-factors it, and evaluates in chunks of points
written into preallocated arrays.
Plugins implement :meth:`KernelApproximant.shape_chunk` with their own formula; the public
hooks of :class:`KernelApproximant` and the fields of :class:`KernelData` are the extension
points (``docs/plugins.md``, "Writing an approximant").

Supports.  With ``support_sizing = "per-node"`` (the default) node ``I`` has its own window radius
``a_I = support * a_min_I``, ``a_min_I`` the smallest radius of its window that keeps every moment
matrix in the triangles invertible
(:func:`~tensionfield.discretisation.kernels.support.minimum_supports`): small where the nodes are
dense or regular, large only near the corners and gaps that need it. With ``"uniform"`` every node
has ``support * a_min``, ``a_min = max_I a_min_I`` (fixed by the worst sample point, as it always
was); an absolute ``support_radius`` is uniform too.

Two lengths.  The window of node ``i`` is scaled by its radius ``a_i``; the monomials by ONE
length ``s`` for all nodes and points, the :attr:`~KernelApproximant.monomial_scale` (the mean
window radius; in uniform sizing the window radius, as before).  ``s`` only conditions the moment
matrix, and the formulas assume it constant: ``d/dx H((x - x_i)/s) = H' / s`` (direct
gradients), the paper's origin terms ``c_beta = (-1/s)^|beta| H^(beta)(0)`` (Eq. 49) and
synchronised gradients all come from differentiating ``H((x0 - y)/s)`` with ``s`` fixed; a scale
moving with ``x`` (say ``a_i`` of the nearest node) would add terms ``ds/dx`` to each of them.

Two backends compute the same things: ``"numpy"`` (whole-array operations, the reference) and
``"numba"`` (compiled loops of :mod:`tensionfield.discretisation.kernels.compiled`, several times
faster: no temporaries the size of a chunk, moments from power sums).  ``"auto"`` takes numba when
it is installed.  Results agree to rounding; the tests compare them.
"""

from __future__ import annotations

import functools
import importlib.util
from concurrent.futures import ThreadPoolExecutor
from typing import ClassVar

import attrs
import numpy as np
from scipy.spatial import cKDTree

from ..errors import ApproximationError
from ..problem.schema import Param
from .approximant import Approximant, ShapeFunctions
from .kernels.monomials import basis_size, moment_index, monomial_table
from .kernels.neighbours import Neighbours, NodeGrid
from .kernels.support import minimum_supports
from .kernels.threads import chunk_threads, set_compiled_threads
from .kernels.windows import SMOOTH_WINDOWS, WINDOW_CODES, WINDOWS, radial_window
from .nodes import Discretisation
from .recipes import RECIPES, meshfree_companions

#: reciprocal condition estimate below which a moment matrix counts as singular
SINGULAR_RCOND = 1e-13
#: ways of computing the kernel data (see the module docstring)
BACKENDS = ("auto", "numba", "numpy")
#: ways of sizing the window radii (see the module docstring)
SUPPORT_SIZINGS = ("per-node", "uniform")


def kernel_params(default_window: str, smooth_window_required: bool = False,
                  default_degree: int = 1) -> tuple[Param, ...]:
    """The config keys every kernel approximant shares."""
    windows = SMOOTH_WINDOWS if smooth_window_required else tuple(WINDOWS)
    return (
        Param("degree", int, default_degree, "complete polynomial degree reproduced", minimum=0,
              maximum=6),
        Param("support", float, 2.0, "window radius as a multiple of the minimum support (>= 1): "
              "of each node's a_min_I (support_sizing = 'per-node') or of the global a_min "
              "('uniform')", minimum=1.0),
        Param("support_radius", (float, type(None)), None,
              "absolute window radius, the same for every node; overrides support and "
              "support_sizing", minimum=0.0, exclusive_minimum=True),
        Param("support_sizing", (str, type(None)), None, "per-node: each node's window radius "
              "is support x its own minimum support a_min_I; uniform: support x a_min for every "
              "node (a_min fixed by the worst sample point); default: per-node (the paper's "
              "recipe: uniform)", choices=SUPPORT_SIZINGS + (None,)),
        Param("recipe", str, "consistent", "consistent: nodal integration (SCNI) and Nitsche "
              "conditions, exact linear patch test; shaw-roy-2007: the paper's Gauss cells, "
              "collocated multipliers and one support for all nodes (fails the patch test; "
              "README, Defaults)", choices=RECIPES),
        Param("window", (str, type(None)) if default_window is None else str, default_window,
              "window function" + (" (default from the recipe: quartic-spline; the paper's: "
                                   "quartic)" if default_window is None else ""),
              choices=windows + ((None,) if default_window is None else ())),
        Param("chunk_size", int, 512, "points evaluated per batch", minimum=1),
        Param("backend", str, "auto", "numba: compiled loops; numpy: array operations (the "
              "reference); auto: numba if installed", choices=BACKENDS),
    )


def resolve_backend(name: str, owner: str) -> str:
    """``"numba"`` or ``"numpy"`` for a requested backend; raises if numba is asked but absent."""
    if name not in BACKENDS:
        raise ApproximationError(f"{owner}: backend must be one of {', '.join(BACKENDS)}, got "
                                 f"{name!r}")
    if name == "numpy":
        return name
    installed = importlib.util.find_spec("numba") is not None
    if name == "numba" and not installed:
        raise ApproximationError(f"{owner}: backend = 'numba' needs the numba package; install "
                                 f"it (pip install numba) or use backend = 'numpy'")
    return "numba" if installed else "numpy"


@attrs.frozen(eq=False)
class KernelData:
    """Per-chunk local data: neighbours, monomials, window, moment matrix and its factor.

    What :meth:`KernelApproximant.shape_chunk` receives for a chunk of ``n`` points with ``k``
    neighbour columns (``k`` the widest row of the chunk) and ``m = (p + 1)(p + 2) / 2``
    monomials of the degree ``p``.  Node ``i = indices[q, j]`` is the ``j``-th neighbour of
    point ``q``; columns past a point's count are padding (``mask`` False, index 0, window 0),
    so sums over ``j`` need no mask.  The framework guarantees, for every point of the chunk:

    * the window covers it (``window[q].any()``) and its moment matrix is invertible, with a
      reciprocal condition estimate above ``SINGULAR_RCOND``; otherwise
      :meth:`KernelApproximant.kernel_data` has raised :class:`ApproximationError` first;
    * ``cholesky`` holds the factors (None only where numpy's Cholesky failed on matrices
      the eigenvalues show invertible; :meth:`solve` then uses LU, so a numpy formula calls
      :meth:`solve` rather than reading the factor);
    * ``window_gradient`` is set when the approximant declares ``needs_window_gradient`` and
      derivatives are asked for, else None;
    * the arrays are valid for this chunk only (the compiled backend reuses its buffers): copy
      what must outlive the call.

    Attributes
    ----------
    points : (n, 2) array
        the chunk's points ``x_q``
    neighbours : Neighbours
        ``indices (n, k)``, ``mask (n, k)``, ``counts (n,)`` and ``leading (n,)``: the first
        ``leading[q]`` columns are the nodes whose :meth:`~KernelApproximant.neighbour_boxes`
        box contains the point (a B-spline part, say), the rest are window neighbours
    nodes : (N, 2) array
        all node coordinates
    monomial_scale : float
        ``s``, the one length of the monomials for all nodes and points
    degree : int
        the complete degree ``p`` of the monomials
    table : (n, m, k) array or None
        as computed; None when the chunk skipped the monomials
        (:meth:`~KernelApproximant.needs_monomial_table` said no); read
        :attr:`monomial_table`, which forms them on access
    window : (n, k) array
        ``phi(|x_q - x_i| / a_i)``, ``a_i`` node ``i``'s window radius; zero on padding (the
        monomials there are finite but meaningless)
    window_gradient : (n, k, 2) array or None
        ``grad_x phi`` of the same (zero on padding)
    moment : (n, m, m) array
        ``M(x_q) = sum_j H(z_qj) H(z_qj)^T window[q, j]`` (Eq. 45)
    cholesky : (n, m, m) array or None
        the lower Cholesky factor of ``moment`` (see above for None)

    ``monomial_table[q, a, j] = H_a(z_qj)`` with ``z = (x - x_i) / s``, one contiguous
    ``(m, k)`` block per point (monomials in the order of
    :func:`~tensionfield.discretisation.kernels.monomials.monomial_exponents`: ``1, x, y, x^2,
    xy, y^2, ...``); :attr:`basis` is the same as ``(n, k, m)``; :attr:`offsets` and :attr:`z`
    are ``x_q - x_i`` and ``(x_q - x_i) / s``, ``(n, k, 2)``; :meth:`solve` applies
    ``M^{-1}`` with the Cholesky factor.
    """

    points: np.ndarray
    neighbours: Neighbours
    nodes: np.ndarray
    monomial_scale: float
    degree: int
    table: np.ndarray | None
    window: np.ndarray
    window_gradient: np.ndarray | None
    moment: np.ndarray
    cholesky: np.ndarray | None

    @property
    def indices(self) -> np.ndarray:
        """``(n, k)`` node of each neighbour column (0 on padding)."""
        return self.neighbours.indices

    @property
    def mask(self) -> np.ndarray:
        """``(n, k)`` True on the real neighbours, False on padding."""
        return self.neighbours.mask

    @functools.cached_property
    def monomial_table(self) -> np.ndarray:
        """``(n, m, k)`` monomials: as computed, or formed now if the chunk skipped them."""
        return self.table if self.table is not None else monomial_table(self.z, self.degree)

    @property
    def basis(self) -> np.ndarray:
        """``H(z_qj)`` as ``(n, k, m)`` (a view of :attr:`monomial_table`)."""
        return self.monomial_table.transpose(0, 2, 1)

    @functools.cached_property
    def offsets(self) -> np.ndarray:
        """``x_q - x_i`` ``(n, k, 2)`` (on padding: the offset to node 0)."""
        return self.points[:, None, :] - self.nodes[self.indices]

    @functools.cached_property
    def z(self) -> np.ndarray:
        """The scaled offsets ``(x_q - x_i) / s`` (``s`` the monomial scale)."""
        return self.offsets / self.monomial_scale

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """``M^{-1} rhs`` for ``rhs`` ``(n, m)`` or ``(n, m, r)``: substitution with the Cholesky
        factor, vectorised over points (loops over the ``m`` monomials); batched LU without one."""
        if self.cholesky is None:
            if rhs.ndim == 2:
                return np.linalg.solve(self.moment, rhs[..., None])[..., 0]
            return np.linalg.solve(self.moment, rhs)
        if rhs.ndim == 2:
            return self.solve(rhs[..., None])[..., 0]
        lower = self.cholesky
        m = lower.shape[1]
        forward = np.empty(np.broadcast_shapes(rhs.shape, lower.shape[:2] + rhs.shape[2:]))
        for i in range(m):
            partial = np.einsum("nj,njr->nr", lower[:, i, :i], forward[:, :i])
            forward[:, i] = (rhs[:, i] - partial) / lower[:, i, i, None]
        out = np.empty_like(forward)
        for i in range(m - 1, -1, -1):
            partial = np.einsum("nj,njr->nr", lower[:, i + 1:, i], out[:, i + 1:])
            out[:, i] = (forward[:, i] - partial) / lower[:, i, i, None]
        return out


class KernelApproximant(Approximant):
    """Base of the kernel approximants; subclasses set ``name`` and implement ``shape_chunk``.

    The framework resolves the window radii (``support``, ``support_radius``,
    ``support_sizing``), finds the neighbours, forms the kernel data of each chunk of points and
    writes the shape functions of every chunk into the arrays of one :class:`ShapeFunctions`; a
    subclass supplies the formula, through these hooks (public, and kept stable for plugins):

    * :meth:`shape_chunk` (required): the shape functions of one chunk from its
      :class:`KernelData`;
    * :meth:`shape_chunk_into`: the same written into the output directly (a compiled formula);
    * :meth:`needs_monomial_table`: whether the formula reads the monomials;
    * :meth:`neighbour_radius`, :meth:`neighbour_boxes`: a part of the shape functions wider
      than the window (a B-spline part, say);
    * the class attributes ``needs_window_gradient`` (``KernelData.window_gradient`` is wanted
      for derivatives), ``max_derivative_order`` and ``interpolating``;
    * helpers a formula may call: :meth:`kernel_data`, :meth:`node_coordinates`, the
      attributes below, ``reproduces_degree`` (the degree), ``n_basis`` (``m``) and
      ``compiled`` (the numba backend is in use).

    Attributes
    ----------
    a_min_per_node : (N,) array
        ``a_min_I``, a window radius of each node keeping every moment matrix in the triangles
        invertible (:func:`~tensionfield.discretisation.kernels.support.minimum_supports`)
    a_min : float
        the global minimum support ``max_I a_min_I`` (the uniform sizing's unit, as it always
        was: invertible moment matrices at the sample points)
    support_sizing : {"per-node", "uniform"}
        as configured; ``"uniform"`` whenever an absolute ``support_radius`` is given
    support_factor : float
        ``support``, or ``support_radius / a_min``
    window_radii : (N,) array
        the window radius ``a_I`` of each node
    window_radius : float
        the largest window radius (the radius of every window in uniform sizing)
    monomial_scale : float
        the one length ``s`` of the monomials ``H((x - x_i)/s)``: the mean window radius (the
        window radius in uniform sizing)
    support_radius : float
        the radius of the support of every shape function (here the largest window radius)
    """

    needs_window_gradient: ClassVar[bool] = False

    def __init__(self, discretisation: Discretisation, degree: int = 1, support: float = 2.0,
                 support_radius: float | None = None, window: str = "quartic",
                 chunk_size: int = 512, backend: str = "auto",
                 support_sizing: str | None = None, recipe: str = "consistent"):
        if recipe not in RECIPES:
            raise ApproximationError(f"{self.name}: recipe must be one of "
                                     f"{', '.join(map(repr, RECIPES))}, got {recipe!r}")
        self.recipe = recipe
        if support_sizing is None:
            support_sizing = meshfree_companions({"recipe": recipe})["approximant"][
                "support_sizing"]
        if support_sizing not in SUPPORT_SIZINGS:
            raise ApproximationError(
                f"{self.name}: support_sizing must be one of "
                f"{', '.join(map(repr, SUPPORT_SIZINGS))}, got {support_sizing!r}")
        self.discretisation = discretisation
        self.reproduces_degree = int(degree)
        self.n_basis = basis_size(degree)
        self.window_name = window
        self.chunk_size = int(chunk_size)
        self.backend = resolve_backend(backend, self.name)
        self.dof_positions = discretisation.nodes
        self.tree = cKDTree(discretisation.nodes)
        self.a_min, self.a_min_per_node = minimum_supports(
            self.tree, discretisation.nodes, discretisation.triangles, degree)
        self.a_min_per_node.setflags(write=False)
        n_nodes = len(self.a_min_per_node)
        if support_radius is not None:
            if support_radius < self.a_min:
                raise ApproximationError(
                    f"{self.name}: support_radius = {support_radius:g} is below a_min = "
                    f"{self.a_min:.6g} (the smallest radius with invertible moment matrices for "
                    f"degree {degree}); use support_radius >= {self.a_min:.6g}, or give support as "
                    f"a multiple of a_min (support >= 1)")
            self.support_sizing = "uniform"
            self.support_factor = float(support_radius) / self.a_min
            self.window_radii = np.full(n_nodes, float(support_radius))
        else:
            if support < 1.0:
                unit = "a_min_I (each node's minimum support)" if support_sizing == "per-node" \
                    else "a_min"
                raise ApproximationError(
                    f"{self.name}: support = {support:g} x {unit} is below 1; use support >= 1 "
                    f"(a_min = {self.a_min:.6g}; a_min_I from "
                    f"{self.a_min_per_node.min():.6g} to {self.a_min:.6g})")
            self.support_sizing = support_sizing
            self.support_factor = float(support)
            unit = self.a_min_per_node if support_sizing == "per-node" \
                else np.full(n_nodes, self.a_min)
            self.window_radii = self.support_factor * unit
        self.window_radii.setflags(write=False)
        self.window_radius = float(self.window_radii.max())
        # one length for the monomials (module docstring); uniform: the window radius itself
        self.monomial_scale = (self.window_radius if self.support_sizing == "uniform"
                               else float(self.window_radii.mean()))
        #: radius of the support of every shape function; the largest window's unless a
        #: subclass adds a part of wider support (a B-spline part, say)
        self.support_radius = self.window_radius
        self._inverse_window_radii = np.ascontiguousarray(1.0 / self.window_radii)
        self._node_grid: NodeGrid | None = None
        self._node_xy: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def compiled(self) -> bool:
        """True when the kernel data come from the compiled (numba) loops."""
        return self.backend == "numba"

    def describe(self) -> dict:
        """Traits as plain data, with the backend and the sizing of the window radii."""
        return {**super().describe(), "backend": self.backend,
                "support_sizing": self.support_sizing,
                "support_factor": float(self.support_factor),
                "window_radius_mean": float(self.window_radii.mean()),
                "window_radius_max": float(self.window_radius),
                "monomial_scale": float(self.monomial_scale)}

    # -- hooks for subclasses -------------------------------------------------------------
    def neighbour_radius(self) -> float:
        """Radius of the neighbour search: every node farther than this from a point is no
        neighbour of it.

        Default: ``support_radius`` (the largest window radius).  Override with
        :meth:`neighbour_boxes` when the shape functions have a part wider than the window
        (a basis with a B-spline part widens it to cover that part); a node inside the radius but outside its
        own window and box is dropped, so the rows hold only nodes that may be non-zero.
        """
        return self.support_radius

    def neighbour_boxes(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Per-node boxes ``(lower, upper)`` ``(N, 2)`` of a second part of the shape functions.

        A node is a neighbour of the points in its window disc and in its box (which must lie
        within :meth:`neighbour_radius` of the node); box members come first in each row, and
        ``KernelData.neighbours.leading[q]`` counts them.  None (the default): the window
        alone.  Called once, when the cell list of the nodes is built.
        """
        return None

    def shape_chunk(self, data: KernelData, derivatives: int) -> tuple:
        """The shape functions of one chunk of points: the formula of the basis.

        Parameters
        ----------
        data : KernelData
            the chunk's neighbours, monomials, window (and its gradient if
            ``needs_window_gradient``), moment matrix and its Cholesky factor; every point is
            covered and every moment matrix factorised (see :class:`KernelData`)
        derivatives : int
            0 (values), 1 (and gradients) or 2 (and second derivatives); never more than
            ``max_derivative_order``

        Returns
        -------
        values : (n, k) array
            ``Psi_i(x_q)`` for node ``i = data.indices[q, j]``
        gradients : (n, k, 2) array or None
            ``d/dx``, ``d/dy`` of the same; None when ``derivatives == 0``
        hessians : (n, k, 3) array or None
            ``xx``, ``xy``, ``yy`` second derivatives; None when ``derivatives < 2``

        Values and derivatives must be zero on padding columns (a zero window there gives that
        for any formula that multiplies by it, or by its gradient).  The arrays may be new or
        views of ``data`` (they are copied out before the next chunk).  Raise
        :class:`~tensionfield.errors.ApproximationError`, naming the value to change, where the
        formula cannot be evaluated.
        """
        raise NotImplementedError(f"{type(self).__name__} implements no shape_chunk")

    def needs_monomial_table(self, derivatives: int) -> bool:
        """Whether the formula reads ``data.monomial_table`` (or ``data.basis``) for this
        derivative order.

        Default True.  A compiled formula that forms the monomials itself says False, and the
        compiled kernel data then skip them (``KernelData.table`` is None; reading
        ``monomial_table`` still works, forming them on access).
        """
        return True

    def shape_chunk_into(self, data: KernelData, derivatives: int, values: np.ndarray,
                         gradients: np.ndarray | None, hessians: np.ndarray | None) -> None:
        """Write one chunk's shape functions into views of the output.

        ``values`` ``(n, w)``, ``gradients`` ``(n, w, 2)`` and ``hessians`` ``(n, w, 3)`` are
        views of the zeroed output arrays for the chunk's rows and its ``w`` neighbour columns
        (``w`` the width of ``data.indices``); ``gradients`` is None when ``derivatives == 0``,
        ``hessians`` when ``derivatives < 2``.  The override writes every entry of the arrays it
        is given and returns nothing.  Default: copies what :meth:`shape_chunk` returns; a
        subclass with a compiled formula writes straight into the views instead.
        """
        v, g, h = self.shape_chunk(data, derivatives)
        values[...] = v
        if gradients is not None:
            gradients[...] = g
        if hessians is not None:
            hessians[...] = h

    # -- neighbours -----------------------------------------------------------------------
    @property
    def node_grid(self) -> NodeGrid:
        """The cell list of the nodes (with :meth:`neighbour_boxes`), built on first use."""
        if self._node_grid is None:
            self._node_grid = NodeGrid.build(self.discretisation.nodes, self.neighbour_radius(),
                                             self.neighbour_boxes())
        return self._node_grid

    def neighbours(self, points: np.ndarray) -> Neighbours:
        """Every node whose shape function may be non-zero at each point (see NodeGrid)."""
        points = self._checked(points)
        return self.node_grid.neighbours(points, self.window_radii, self.neighbour_radius(),
                                         compiled=self.compiled)

    def _checked(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if not np.all(np.isfinite(points)):
            bad = points[np.flatnonzero(~np.isfinite(points).all(axis=1))[0]]
            raise ApproximationError(f"{self.name}: point {bad.tolist()} is not finite; "
                                     f"evaluate at finite coordinates")
        return points

    # -- evaluation -----------------------------------------------------------------------
    def kernel_data(self, points: np.ndarray, window_gradient: bool = False,
                    neighbours: Neighbours | None = None, workspace: dict | None = None,
                    with_monomials: bool = True) -> KernelData:
        """The kernel data at ``points`` ``(n, 2)`` (one chunk), as :meth:`evaluate` hands them
        to :meth:`shape_chunk`; public so that a formula or a test can form them itself.

        ``window_gradient`` asks for ``KernelData.window_gradient``; ``neighbours`` defaults to
        a search (:meth:`neighbours`); ``workspace`` (compiled backend) holds buffers reused
        from chunk to chunk, so the arrays of the result are only valid until the next call
        with the same workspace; ``with_monomials = False`` lets the compiled backend skip the
        monomials (formed on access if needed after all).  Raises
        :class:`~tensionfield.errors.ApproximationError` for a non-finite point, a point outside
        every window or a singular moment matrix, naming the support that would do.
        """
        points = self._checked(points)
        if neighbours is None:
            neighbours = self.neighbours(points)
        if self.compiled:
            data = self._compiled_kernel_data(points, neighbours, window_gradient, workspace,
                                              with_monomials)
        else:
            data = self._numpy_kernel_data(points, neighbours, window_gradient)
        covered = data.window.any(axis=1)
        if not covered.all():
            bad = points[np.flatnonzero(~covered)[0]]
            raise ApproximationError(
                f"{self.name}: point {bad.tolist()} lies outside every support ({self._radii()}"
                f"); it is outside the domain, or the support is too small: use "
                f"support_radius > {self._distance_to_nearest(bad):.6g}")
        return data

    def _numpy_kernel_data(self, points, neighbours, window_gradient) -> KernelData:
        nodes, mask = self.discretisation.nodes, neighbours.mask
        offsets = points[:, None, :] - nodes[neighbours.indices]
        z = offsets / self.monomial_scale
        table = monomial_table(z, self.reproduces_degree)
        radii = self.window_radii[neighbours.indices]                       # a_i: (n, k)
        if window_gradient:
            w, dw = radial_window(self.window_name, offsets, radii, gradient=True)
            dw = dw * mask[..., None]
        else:
            w, dw = radial_window(self.window_name, offsets, radii), None
        w = w * mask
        moment = np.matmul(table * w[:, None, :], table.transpose(0, 2, 1))
        cholesky = self._factor(moment, points) if w.any(axis=1).all() else None
        return KernelData(points, neighbours, nodes, self.monomial_scale, self.reproduces_degree,
                          table, w, dw, moment, cholesky)

    def _compiled_kernel_data(self, points, neighbours, window_gradient, workspace,
                              with_monomials=True) -> KernelData:
        from .kernels import compiled as jit

        n, width = neighbours.indices.shape
        m = self.n_basis
        work = (self._workspace(n, width, window_gradient, with_monomials) if workspace is None
                else workspace)

        def view(name, *shape):
            return work[name][:int(np.prod(shape))].reshape(shape)

        table = view("table", n, m, width) if with_monomials else np.empty((1, m, 1))
        window = view("window", n, width)
        gradient = view("window_gradient", n, width, 2) if window_gradient else None
        moment, lower = view("moment", n, m, m), view("cholesky", n, m, m)
        factored = view("factored", n)
        nodes = self.discretisation.nodes
        jit.kernel_data(np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1]),
                        *self.node_coordinates(), neighbours.indices, neighbours.counts,
                        self._inverse_window_radii, 1.0 / self.monomial_scale,
                        self.reproduces_degree,
                        WINDOW_CODES[self.window_name], window_gradient, with_monomials,
                        moment_index(self.reproduces_degree), table, window,
                        gradient if gradient is not None else np.zeros((1, 1, 2)),
                        moment, lower, factored)
        covered = window.any(axis=1)
        cholesky = None
        if covered.all():
            cholesky = self._factor(moment, points, lower, factored)
        return KernelData(points, neighbours, nodes, self.monomial_scale, self.reproduces_degree,
                          table if with_monomials else None, window, gradient, moment, cholesky)

    def node_coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """The node coordinates as two contiguous ``(N,)`` arrays ``(x, y)``, the layout of the
        compiled loops, formed once and cached (read-only by convention: do not write)."""
        if self._node_xy is None:
            nodes = self.discretisation.nodes
            self._node_xy = (np.ascontiguousarray(nodes[:, 0]), np.ascontiguousarray(nodes[:, 1]))
        return self._node_xy

    def _workspace(self, n: int, width: int, window_gradient: bool,
                   monomials: bool = True) -> dict:
        """Flat buffers for the compiled kernel data of chunks of up to ``n`` points and
        ``width`` neighbours (views of them are reshaped per chunk, contiguous)."""
        m = self.n_basis
        return {"table": np.empty(n * m * width if monomials else 0),
                "window": np.empty(n * width),
                "window_gradient": np.empty(n * width * 2 if window_gradient else 0),
                "moment": np.empty(n * m * m), "cholesky": np.empty(n * m * m),
                "factored": np.empty(n, dtype=bool)}

    def _radii(self) -> str:
        """The window radii in words, for messages."""
        if self.support_sizing == "uniform":
            return f"window radius {self.window_radius:.6g}"
        return (f"window radii {self.window_radii.min():.6g} to {self.window_radius:.6g}, "
                f"{self.support_factor:g} x a_min_I per node")

    def _distance_to_nearest(self, point: np.ndarray) -> float:
        return float(self.tree.query(point)[0])

    def _factor(self, moment: np.ndarray, points: np.ndarray, lower: np.ndarray | None = None,
                factored: np.ndarray | None = None) -> np.ndarray:
        """Lower Cholesky factors of the moment matrices (or check those of the compiled
        backend); raise where one is singular, naming the support that would do."""
        try:
            if lower is None:
                lower = np.linalg.cholesky(moment)
                factored = np.ones(len(moment), dtype=bool)
            diag = np.diagonal(lower, axis1=1, axis2=2)
            with np.errstate(invalid="ignore", divide="ignore"):
                rcond = (diag.min(axis=1) / diag.max(axis=1)) ** 2
            bad = np.flatnonzero(~(factored & (rcond > SINGULAR_RCOND)))
        except np.linalg.LinAlgError:
            eig = np.linalg.eigvalsh(moment)
            bad = np.flatnonzero(~(eig[:, 0] > SINGULAR_RCOND * eig[:, -1]))
            lower = None
        if bad.size:
            p = points[bad[0]]
            need = float(np.sort(self.tree.query(p, k=min(4 * self.n_basis, self.tree.n))[0])[-1])
            smallest = (self.window_radius if self.support_sizing == "uniform"
                        else float(self.window_radii.min()))
            extent = float(np.ptp(self.tree.data, axis=0).max())
            if smallest > max(need, extent):
                # the windows already hold every node: a larger support cannot help; a window
                # far wider than the node set is flat over it, and its moment matrix, a sum of
                # monomials of offsets tiny against the radius, is singular to round-off
                raise ApproximationError(
                    f"{self.name}: the moment matrix is singular at {p.tolist()} ({bad.size} "
                    f"point(s)) with {self._radii()}, wider than the whole node set (extent "
                    f"{extent:.6g}), so the support is not too small but far too large: use a "
                    f"support of a few a_min (a_min = {self.a_min:.6g}; about {need:.6g} "
                    f"covers this point)")
            raise ApproximationError(
                f"{self.name}: the moment matrix is singular at {p.tolist()} ({bad.size} point(s)) "
                f"with {self._radii()}; the point is outside the domain "
                f"or the support is too small: use a larger support (a_min = {self.a_min:.6g}; "
                f"about {need:.6g} covers this point)")
        return lower

    def evaluate(self, points: np.ndarray, derivatives: int = 1,
                 cells: np.ndarray | None = None) -> ShapeFunctions:
        if derivatives > self.max_derivative_order:
            raise ApproximationError(f"{self.name} offers derivatives up to order "
                                     f"{self.max_derivative_order}, {derivatives} requested")
        points = self._checked(points)
        # neighbours of all points in one search, then chunks of points write into
        # preallocated arrays (no per-chunk search, no padding and concatenation)
        neighbours = self.neighbours(points)
        n, k = neighbours.indices.shape
        values = np.zeros((n, k))
        grads = np.zeros((n, k, 2)) if derivatives >= 1 else None
        hess = np.zeros((n, k, 3)) if derivatives >= 2 else None
        self._evaluate_into(points, neighbours, derivatives, values, grads, hess)
        return ShapeFunctions(neighbours.indices, values, grads, hess, self.n_dofs)

    def _evaluate_into(self, points: np.ndarray, neighbours: Neighbours, derivatives: int,
                       values: np.ndarray, gradients: np.ndarray | None,
                       hessians: np.ndarray | None) -> None:
        """The chunk loop of :meth:`evaluate`, writing into zeroed ``(n, k[, c])`` arrays."""
        n, k = neighbours.indices.shape
        gradient = self.needs_window_gradient and derivatives >= 1
        monomials = self.needs_monomial_table(derivatives)
        chunk = max(min(self.chunk_size, n), 1)
        starts = list(range(0, n, chunk))
        threads = max(1, min(chunk_threads(self.compiled), len(starts)))

        def run(first: int) -> None:
            """Every ``threads``-th chunk from ``first`` on, with a workspace of its own."""
            if threads > 1:
                set_compiled_threads(1)         # the pool is the parallelism: no nesting
            workspace = self._workspace(chunk, k, gradient, monomials) if self.compiled else None
            for start in starts[first::threads]:
                sl = slice(start, min(n, start + chunk))
                rows = neighbours.rows(sl)
                width = rows.indices.shape[1]
                data = self.kernel_data(points[sl], window_gradient=gradient, neighbours=rows,
                                        workspace=workspace, with_monomials=monomials)
                self.shape_chunk_into(data, derivatives, values[sl, :width],
                                      None if gradients is None else gradients[sl, :width],
                                      None if hessians is None else hessians[sl, :width])

        if threads <= 1:
            run(0)
            return
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, range(threads)))
