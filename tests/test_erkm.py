"""The ERKM approximant (Shaw & Roy 2007, §4): B-spline part, error-reproducing correction, Eq. 49.

Polynomials are tested in scaled form ``((x - c)/L)^a ((y - d)/L)^b`` so that tolerances are
relative; derivatives are compared after multiplying by ``L^|beta|``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from scipy.interpolate import BSpline

from tensionfield.errors import ApproximationError, ConfigError
from tensionfield.discretisation.kernels.monomials import monomials, monomials_at_origin
from tensionfield.discretisation.kernels.windows import radial_window
from tensionfield.plugin_framework.registry import get_registry
from tensionfield.testing.fixtures import rectangle_grid, rectangle_scattered
from tensionfield_erkm import ErkmApproximant
from tensionfield_erkm.bsplines import open_basis
from tensionfield_erkm.rational import OpenKnotBasis

from meshfree_cases import needs_numba

DOMAINS = {
    "grid": lambda: rectangle_grid(width=1.2, height=1.0, nx=10, ny=9, origin=(0.5, -0.25)),
    "scattered": lambda: rectangle_scattered(width=1.0, height=0.9, n=110, seed=1),
    "square500-grid": lambda: rectangle_grid(width=500.0, height=500.0, nx=11, ny=11),
    "square500-scattered": lambda: rectangle_scattered(width=500.0, height=500.0, n=110, seed=2),
}
#: (domain, knots) pairs; "grid" runs with both knot types
LAYOUTS = [("grid", "open"), ("grid", "closed"), ("scattered", "closed"),
           ("square500-grid", "open"), ("square500-scattered", "closed")]
DEGREES = (1, 2, 3)
CASES = [(domain, knots, degree) for domain, knots in LAYOUTS for degree in DEGREES]
SECOND = ((2, 0), (1, 1), (0, 2))


@lru_cache(maxsize=None)
def domain(name):
    return DOMAINS[name]()


@lru_cache(maxsize=None)
def erkm(name, knots, degree, **params):
    """ERKM as the paper defines it (Eq. 49 derivatives, quartic window) unless ``params`` say
    otherwise: these tests are about its formulas."""
    params = {"gradients": "eq49", "window": "quartic", **params}
    return ErkmApproximant(domain(name), degree=degree, knots=knots, **params)


def box(disc):
    origin = np.asarray(disc.description["origin"], float)
    return origin, np.asarray(disc.description["size"], float)


def random_points(disc, n=150, seed=0):
    origin, size = box(disc)
    return origin + size * np.random.default_rng(seed).uniform(size=(n, 2))


def scaled_monomials(points, disc, degree):
    """Every ``((x - c)/L)^a ((y - d)/L)^b``, ``a + b <= degree``, with L-scaled derivatives.

    Returns ``{(a, b): (value, grad * L, [xx, xy, yy] * L^2)}`` at ``points``.
    """
    origin, size = box(disc)
    length = size.max()
    z = (points - origin - 0.5 * size) / length
    out = {}
    for total in range(degree + 1):
        for a in range(total, -1, -1):
            b = total - a
            derivative = {(bx, by): monomials(z, degree, (bx, by))[:, _position(degree, a, b)]
                          for bx, by in ((0, 0), (1, 0), (0, 1)) + SECOND}
            out[(a, b)] = (derivative[(0, 0)],
                           np.stack([derivative[(1, 0)], derivative[(0, 1)]], axis=1),
                           np.stack([derivative[d] for d in SECOND], axis=1))
    return out, length


def _position(degree, a, b):
    total = a + b
    return total * (total + 1) // 2 + b


def dense(shape, which="values"):
    """Dense ``(n, N, c)`` array of a ShapeFunctions component."""
    data = {"values": shape.values[..., None], "gradients": shape.gradients,
            "hessians": shape.hessians}[which]
    out = np.zeros((shape.n_points, shape.n_dofs, data.shape[-1]))
    rows = np.arange(shape.n_points)[:, None]
    np.add.at(out, (rows, shape.indices), data)
    return out


def dense_rational(approximant, points, derivatives):
    """The B-spline part ``R`` and its derivatives as a dense ``(n, N, c)`` array."""
    data = approximant.kernel_data(points)
    stack = approximant.rational_part(data, derivatives).transpose(0, 2, 1)
    out = np.zeros((len(points), approximant.n_dofs, stack.shape[-1]))
    np.add.at(out, (np.arange(len(points))[:, None], data.indices[:, :stack.shape[1]]), stack)
    return out


# -- registration and parameters ------------------------------------------------------------
def test_registered_with_schema_and_auto_knots():
    spec = get_registry().get("approximant", "erkm")
    params = spec.schema.validate({"degree": 2})
    # window and derivative formula follow the recipe where unset
    assert params["window"] is None and params["gradients"] is None
    assert params["recipe"] == "consistent" and params["bspline_degree"] == 3
    on_grid = spec.factory(domain("grid"), **params)
    on_scattered = spec.factory(domain("scattered"), **params)
    assert isinstance(on_grid, ErkmApproximant)
    assert (on_grid.knots, on_scattered.knots) == ("open", "closed")
    assert on_grid.describe()["knots"] == "open" and not on_grid.interpolating
    with pytest.raises(ConfigError, match="knots"):
        spec.schema.validate({"knots": "opne"})


@pytest.mark.parametrize("params, match", [
    ({"support": 0.9}, "a_min"), ({"support_radius": 1e-3}, "a_min"),
    ({"knots": "open", "knot_spacing": 0.1}, "closed.*only")])
def test_bad_parameters_raise(params, match):
    with pytest.raises(ApproximationError, match=match):
        ErkmApproximant(domain("grid"), degree=2, **params)


def test_open_knots_need_a_grid():
    with pytest.raises(ApproximationError, match="grid"):
        ErkmApproximant(domain("scattered"), knots="open")


def test_uncovered_point_names_the_knot_spacing():
    with pytest.raises(ApproximationError, match=r"knot_spacing >= [0-9.]+"):
        ErkmApproximant(domain("scattered"), degree=1, knots="closed", knot_spacing=0.01)
    # a point outside the domain that the (wide) window reaches but no B-spline kernel does
    approximant = erkm("scattered", "closed", 1, support=3.0)
    beyond = np.array([[-1.5 * approximant.bsplines.half_width, 0.45]])
    assert np.any(np.hypot(*(approximant.discretisation.nodes - beyond).T)
                  < approximant.window_radii)
    with pytest.raises(ApproximationError, match=r"covered by no B-spline.*knot_spacing >= "):
        approximant.evaluate(beyond)


# -- the B-spline part ----------------------------------------------------------------------
def test_open_knot_reparametrisation_is_the_identity():
    """``X_bar = A^-1 X`` are the Greville abscissae; ``xi -> sum N_j(xi) x_bar_j`` is identity."""
    basis = erkm("grid", "open", 2).bsplines
    rng = np.random.default_rng(3)
    for axis in (basis.x_axis, basis.y_axis):
        x_bar = np.linalg.solve(axis.collocation_matrix(), axis.coordinates)
        np.testing.assert_allclose(x_bar, axis.greville, rtol=0, atol=1e-13)
        assert not np.allclose(axis.greville, axis.coordinates)     # the re-parametrisation matters
        xi = rng.uniform(axis.coordinates[0], axis.coordinates[-1], 200)
        first, values = open_basis(axis.knots, axis.degree, xi)
        local = first[:, None] + np.arange(axis.degree + 1)
        mapped = np.einsum("ql,ql->q", values[0], x_bar[local])
        np.testing.assert_allclose(mapped, xi, rtol=0, atol=1e-13)


@pytest.mark.parametrize("degree", [1, 3])   # at degree 3 the window is wider than the B-splines
def test_open_rational_part_is_the_tensor_bspline(degree):
    approximant = erkm("grid", "open", degree)
    basis: OpenKnotBasis = approximant.bsplines
    points = random_points(domain("grid"))
    values = dense_rational(approximant, points, 0)[..., 0]
    nx, ny = domain("grid").grid_shape
    along = [np.stack([BSpline(axis.knots, np.eye(n)[j], axis.degree)(points[:, d])
                       for j in range(n)], axis=1)
             for d, (axis, n) in enumerate(((basis.x_axis, nx), (basis.y_axis, ny)))]
    expected = np.einsum("qi,qj->qji", *along).reshape(len(points), -1)
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-14)


@pytest.mark.parametrize("degree", [1, 3])
def test_closed_rational_part_is_the_normalised_kernel(degree):
    approximant = erkm("scattered", "closed", degree)
    h, p = approximant.knot_spacing, approximant.bspline_degree
    cardinal = BSpline.basis_element(np.arange(p + 2) - (p + 1) / 2, extrapolate=False)
    points = random_points(domain("scattered"))
    t = (points[:, None, :] - domain("scattered").nodes[None]) / h
    kernels = np.nan_to_num(cardinal(t[..., 0])) * np.nan_to_num(cardinal(t[..., 1]))
    expected = kernels / kernels.sum(axis=1, keepdims=True)
    values = dense_rational(approximant, points, 0)[..., 0]
    np.testing.assert_allclose(values, expected, rtol=0, atol=1e-14)
    assert np.abs(kernels.sum(axis=1) - kernels.sum(axis=1).mean()).max() > 1e-2  # not already 1


@pytest.mark.parametrize("name, knots", [("grid", "open"), ("scattered", "closed")])
def test_rational_part_derivatives_by_finite_differences(name, knots):
    approximant = erkm(name, knots, 1)
    points = random_points(domain(name), 60, seed=4)
    length = box(domain(name))[1].max()
    exact = dense_rational(approximant, points, 2)
    for axis in (0, 1):
        step = np.zeros(2)
        step[axis] = 1e-6 * length
        plus = dense_rational(approximant, points + step, 1)
        minus = dense_rational(approximant, points - step, 1)
        centred = (plus - minus) / (2 * step[axis])
        np.testing.assert_allclose(centred[..., 0], exact[..., 1 + axis],
                                   atol=1e-7 * np.abs(exact[..., 1:3]).max())
        # second derivatives: d/dx of (Rx, Ry) gives (xx, xy); d/dy gives (xy, yy)
        second = exact[..., [3, 4]] if axis == 0 else exact[..., [4, 5]]
        np.testing.assert_allclose(centred[..., 1:3], second,
                                   atol=1e-6 * np.abs(exact[..., 3:]).max())


# -- ERKM shape functions -------------------------------------------------------------------
def check_reproduction(approximant, disc, degree, tolerance=1e-10):
    """Partition of unity and reproduction of every scaled monomial, with first and second
    derivatives, at random points; returns the largest relative error."""
    points = random_points(disc)
    shape = approximant.evaluate(points, derivatives=2)
    np.testing.assert_allclose(shape.values.sum(axis=1), 1.0, rtol=0, atol=tolerance)
    polynomials, length = scaled_monomials(points, disc, degree)
    nodal, _ = scaled_monomials(disc.nodes, disc, degree)
    worst = 0.0
    for exponent, (value, gradient, hessian) in polynomials.items():
        q = nodal[exponent][0]
        second = np.einsum("qjc,qj->qc", shape.hessians, q[shape.indices]) * length**2
        for got, expected in ((shape.interpolate(q), value),
                              (shape.gradient(q) * length, gradient), (second, hessian)):
            np.testing.assert_allclose(got, expected, rtol=0, atol=tolerance,
                                       err_msg=f"monomial {exponent}")
            worst = max(worst, float(np.abs(got - expected).max()))
    return worst


@pytest.mark.parametrize("name, knots, degree", CASES)
def test_partition_of_unity_and_polynomial_reproduction(name, knots, degree):
    check_reproduction(erkm(name, knots, degree), domain(name), degree)


@pytest.mark.parametrize("name, knots, bspline_degree", [("grid", "open", 2), ("grid", "open", 4),
                                                         ("scattered", "closed", 1),
                                                         ("scattered", "closed", 2)])
def test_reproduction_with_other_bspline_degrees(name, knots, bspline_degree):
    approximant = erkm(name, knots, 2, bspline_degree=bspline_degree)
    check_reproduction(approximant, domain(name), 2)


@pytest.mark.parametrize("name, knots", [("grid", "open"), ("scattered", "closed")])
def test_reproduction_fails_without_the_correction(name, knots):
    """The B-spline part alone does not reproduce quadratics: the correction does the work."""
    disc = domain(name)
    approximant = erkm(name, knots, 2)
    points = random_points(disc)
    rational = dense_rational(approximant, points, 0)[..., 0]
    polynomials, _ = scaled_monomials(points, disc, 2)
    nodal, _ = scaled_monomials(disc.nodes, disc, 2)
    assert np.abs(rational @ nodal[(2, 0)][0] - polynomials[(2, 0)][0]).max() > 1e-4


@pytest.mark.parametrize("name, knots, degree, support", [
    ("grid", "open", 1, 1.0), ("grid", "closed", 1, 1.0), ("scattered", "closed", 1, 1.0),
    ("grid", "open", 3, 2.0), ("scattered", "closed", 3, 2.0)])
def test_compact_support_and_complete_neighbourhoods(name, knots, degree, support, monkeypatch):
    """``Psi_i`` vanishes outside the union of window disc and B-spline support of node i, the
    neighbour lists hold exactly that union (B-spline members first, so the B-spline part is
    evaluated on the leading columns only), and a wider neighbour search changes nothing.

    With ``support = 1`` the B-splines reach beyond the window; at degree 3 with ``support = 2``
    the window is wider.
    """
    disc = domain(name)
    approximant = erkm(name, knots, degree, support=support)
    points = random_points(disc, 200, seed=5)
    data = approximant.kernel_data(points)
    columns = approximant.rational_part(data, 0).shape[-1]
    shape = approximant.evaluate(points, derivatives=2)
    offsets = points[:, None, :] - disc.nodes[None]
    in_window = np.hypot(offsets[..., 0], offsets[..., 1]) < approximant.window_radii
    if knots == "closed":
        in_bspline = np.abs(offsets).max(axis=2) < approximant.bsplines.half_width
    else:
        nx = disc.grid_shape[0]
        lines = np.arange(disc.n_nodes)
        in_bspline = np.ones(in_window.shape, bool)
        for d, (axis, line) in enumerate(((approximant.bsplines.x_axis, lines % nx),
                                          (approximant.bsplines.y_axis, lines // nx))):
            lo, hi = axis.knots[line], axis.knots[line + axis.degree + 1]
            in_bspline &= (points[:, None, d] > lo) & (points[:, None, d] < hi)
    outside = ~(in_window | in_bspline)
    for which in ("values", "gradients", "hessians"):
        assert np.all(dense(shape, which)[outside] == 0.0)
    # the lists: the union, box members (exactly) in the leading columns
    rows = np.arange(len(points))[:, None]
    listed = np.zeros(in_window.shape, bool)
    listed[np.nonzero(data.mask)[0], data.indices[data.mask]] = True
    assert np.array_equal(listed, in_window | in_bspline)
    leading = np.arange(data.indices.shape[1]) < data.neighbours.leading[:, None]
    assert np.array_equal(in_bspline[rows, data.indices] & data.mask, leading)
    assert columns == data.neighbours.leading.max() <= data.indices.shape[1]
    assert approximant.support_radius == max(approximant.window_radius,
                                             approximant.bsplines.reach * (1 + 1e-12))
    assert approximant.neighbour_radius() == approximant.support_radius
    wide = approximant.neighbour_radius() * 1.5
    monkeypatch.setattr(approximant, "neighbour_radius", lambda: wide)
    widened = approximant.evaluate(points, derivatives=2)
    for which in ("values", "gradients", "hessians"):
        reference = dense(shape, which)
        np.testing.assert_allclose(dense(widened, which), reference, rtol=0,
                                   atol=1e-12 * np.abs(reference).max())


def test_moment_solve_matches_lapack():
    approximant = erkm("scattered", "closed", 3)
    data = approximant.kernel_data(random_points(domain("scattered"), 40, seed=9))
    rhs = np.random.default_rng(9).normal(size=(40, data.basis.shape[-1], 3))
    expected = np.linalg.solve(data.moment, rhs)
    np.testing.assert_allclose(data.solve(rhs), expected, rtol=0,
                               atol=1e-9 * np.abs(expected).max())


def test_padding_entries_are_zero():
    approximant = erkm("scattered", "closed", 2)
    data = approximant.kernel_data(random_points(domain("scattered"), 50, seed=6))
    assert not data.mask.all()
    values, gradients, hessians = approximant.shape_chunk(data, 2)
    pad = ~data.mask
    assert np.all(values[pad] == 0) and np.all(gradients[pad] == 0) and np.all(hessians[pad] == 0)


@pytest.mark.parametrize("name, knots", [("grid", "open"), ("scattered", "closed")])
def test_degree_zero_derivatives_are_exact_derivatives(name, knots):
    """With degree 0 the correction vanishes (R sums to one): Eq. 49 is the true derivative."""
    disc = domain(name)
    approximant = erkm(name, knots, 0)
    points = random_points(disc, 60, seed=7)
    length = box(disc)[1].max()
    shape = approximant.evaluate(points, derivatives=2)
    gradients, hessians = dense(shape, "gradients"), dense(shape, "hessians")
    for axis in (0, 1):
        step = np.zeros(2)
        step[axis] = 1e-6 * length
        plus = approximant.evaluate(points + step, derivatives=1)
        minus = approximant.evaluate(points - step, derivatives=1)
        centred = (dense(plus) - dense(minus))[..., 0] / (2 * step[axis])
        np.testing.assert_allclose(centred, gradients[..., axis],
                                   atol=1e-7 * np.abs(gradients).max())
        second = (dense(plus, "gradients") - dense(minus, "gradients")) / (2 * step[axis])
        expected = hessians[..., [0, 1]] if axis == 0 else hessians[..., [1, 2]]
        np.testing.assert_allclose(second, expected, atol=1e-6 * np.abs(hessians).max())


@pytest.mark.parametrize("name, knots, degree", [c for c in CASES if "500" not in c[0]])
def test_first_derivatives_against_finite_differences(name, knots, degree):
    """Eq. 49 is not the derivative of Eq. 46; check the exact relation between them.

    With ``b = M^-1 [H(0) - sum_j R_j H_j]`` (the correction coefficients of Eq. 46),
    ``g_i = H_i phi_i`` and ``e_i = b^T D g_i``:
    ``D Psi_i = Psi_i^(beta) + e_i - (sum_j e_j H_j)^T M^-1 g_i``.
    """
    disc = domain(name)
    approximant = erkm(name, knots, degree)
    points = random_points(disc, 60, seed=8)
    # windows with each node's radius, monomials with the one monomial scale
    a, length = approximant.monomial_scale, box(disc)[1].max()
    data = approximant.kernel_data(points)
    rational = approximant.rational_part(data, 0)[:, 0]
    rational = np.pad(rational, [(0, 0), (0, data.indices.shape[1] - rational.shape[1])])
    origin = monomials_at_origin(degree)
    b = np.linalg.solve(data.moment, (origin - np.einsum("qj,qjm->qm", rational,
                                                         data.basis))[..., None])[..., 0]
    window, window_gradient = radial_window(approximant.window_name, data.offsets,
                                            approximant.window_radii[data.indices],
                                            gradient=True)
    window, window_gradient = window * data.mask, window_gradient * data.mask[..., None]
    correction = []
    for axis, derivative in enumerate(((1, 0), (0, 1))):
        dg = (monomials(data.z, degree, derivative) / a * window[..., None]
              + data.basis * window_gradient[..., axis, None])
        e = np.einsum("qm,qjm->qj", b, dg)
        projected = np.linalg.solve(data.moment,
                                    np.einsum("qj,qjm->qm", e, data.basis)[..., None])[..., 0]
        correction.append(e - np.einsum("qm,qjm->qj", projected, data.basis * window[..., None]))
    shape = approximant.evaluate(points, derivatives=1)
    expected = np.zeros((len(points), disc.n_nodes, 2))
    np.add.at(expected, (np.arange(len(points))[:, None], data.indices),
              np.stack(correction, axis=-1))
    expected += dense(shape, "gradients")
    for axis in (0, 1):
        step = np.zeros(2)
        step[axis] = 1e-6 * length
        centred = (dense(approximant.evaluate(points + step, 0))
                   - dense(approximant.evaluate(points - step, 0)))[..., 0] / (2 * step[axis])
        scale = np.abs(expected[..., axis]).max()
        np.testing.assert_allclose(centred, expected[..., axis], atol=1e-6 * scale)
        # and the relation is not trivial: Eq. 49 differs from the true derivative
        assert np.abs(centred - dense(shape, "gradients")[..., axis]).max() > 1e-4 * scale


@pytest.mark.parametrize("layout", ["grid", "scattered"])
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_direct_gradients_are_the_derivatives_of_the_shape_functions(layout, degree):
    """gradients = "direct": ∂Ψ_i by the identity ∂Ψ_i = Ψ_i^(β) + e_i - (Σ_j e_j H_j)ᵀ M⁻¹ H_i φ_i,
    checked against central differences of Ψ_i itself."""
    from tensionfield.testing.contract import build_approximant, interior_points
    from tensionfield.testing.fixtures import rectangle_grid, rectangle_scattered

    disc = rectangle_grid(1.0, 1.0, 9, 9) if layout == "grid" else rectangle_scattered(
        n=80, seed=2)
    approx = build_approximant("erkm", disc, {"degree": degree, "gradients": "direct",
                                              "window": "quartic-spline"})
    points = interior_points(disc, 30)
    shape = approx.evaluate(points)
    h = 1e-6

    def dense(q):
        return approx.evaluate(q, derivatives=0).matrix().toarray()

    fd = np.stack([(dense(points + [h, 0]) - dense(points - [h, 0])) / (2 * h),
                   (dense(points + [0, h]) - dense(points - [0, h])) / (2 * h)], -1)
    got = np.stack([shape.matrix("dx").toarray(), shape.matrix("dy").toarray()], -1)
    assert np.abs(fd - got).max() < 1e-7 * np.abs(got).max()


def test_direct_gradients_need_a_smooth_window():
    from tensionfield.errors import ApproximationError
    from tensionfield.testing.fixtures import rectangle_grid

    with pytest.raises(ApproximationError, match="smooth|window"):
        ErkmApproximant(rectangle_grid(), degree=1, gradients="direct", window="quartic")


@needs_numba
@pytest.mark.parametrize("name, knots, degree, params", [
    (name, knots, degree, {}) for name, knots, degree in CASES if "500" not in name] + [
    ("scattered", "closed", 2, {"gradients": "direct", "window": "quartic-spline"})])
@pytest.mark.parametrize("support, sizing", [(1.0, "per-node"), (2.0, "per-node"),
                                            (2.0, "uniform")])
def test_compiled_backend_matches_numpy(name, knots, degree, params, support, sizing):
    """The compiled loops (kernel data; closed-knot B-splines and Eqs. 46/49) against the numpy
    reference, for values, first and second derivatives (the last by the numpy formula), with
    window radii per node (the default) and uniform."""
    disc = domain(name)
    points = random_points(disc, 80, seed=11)
    for derivatives in (1, 2) if not params else (1,):
        shapes = {backend: erkm(name, knots, degree, support=support, backend=backend,
                                support_sizing=sizing, **params)
                  .evaluate(points, derivatives=derivatives) for backend in ("numpy", "numba")}
        ref, got = shapes["numpy"], shapes["numba"]
        np.testing.assert_array_equal(got.indices, ref.indices)
        for which in ("values", "gradients", "hessians")[:derivatives + 1]:
            reference = getattr(ref, which)
            np.testing.assert_allclose(getattr(got, which), reference, rtol=0,
                                       atol=1e-10 * np.abs(reference).max())


@pytest.mark.parametrize("backend", ["numpy", pytest.param("numba", marks=needs_numba)])
def test_point_in_a_window_but_no_bspline_box_names_the_knot_spacing(backend):
    """Just outside a corner, within a window but in no kernel's square: both backends raise."""
    approximant = erkm("scattered", "closed", 3, backend=backend)
    nodes = domain("scattered").nodes
    corner = nodes.min(axis=0)
    point = corner - 1.01 * approximant.bsplines.half_width
    assert np.abs(nodes - point).max(axis=1).min() > approximant.bsplines.half_width
    assert np.any(np.hypot(*(nodes - point).T) < approximant.window_radii)
    with pytest.raises(ApproximationError, match="knot_spacing"):
        approximant.evaluate(point[None], derivatives=1)
    assert approximant.describe()["backend"] == backend
