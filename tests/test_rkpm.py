"""Tests of the RKPM approximant plugin (``tensionfield_rkpm``): direct and implicit gradients."""

from __future__ import annotations

import numpy as np
import pytest

from tensionfield.errors import ApproximationError, ConfigError
from tensionfield.discretisation.kernels.monomials import monomial_exponents
from tensionfield.plugin_framework.registry import Registry, make_plugin_manager
from tensionfield.testing.fixtures import rectangle_grid
from tensionfield_rkpm import SCHEMA, RkpmApproximant

from meshfree_cases import (CASES, TOL, dense_gradients, domain, fd_gradients, needs_numba,
                            scaled_monomial)

MODES = ("direct", "implicit")


# -- helpers ----------------------------------------------------------------------------------
def random_points(size: float, n: int = 300, seed: int = 7) -> np.ndarray:
    """Random points in the square plus its corners and edge midpoints."""
    rng = np.random.default_rng(seed)
    edges = size * np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0], [1, 0.5], [0, 0.37]])
    return np.concatenate([size * rng.random((n, 2)), edges])


# -- registration and configuration -----------------------------------------------------------
def test_registered_with_schema_and_factory():
    registry = Registry(make_plugin_manager(entry_points=False, extra=("tensionfield_rkpm",)))
    spec = registry.get("approximant", "rkpm")
    params = spec.schema.validate({"degree": 2, "gradients": "implicit", "window": "quartic"})
    approximant = spec.factory(domain("grid"), **params)
    assert isinstance(approximant, RkpmApproximant)
    assert approximant.describe()["gradients"] == "implicit"
    assert approximant.reproduces_degree == 2 and not approximant.interpolating
    assert SCHEMA.validate({})["gradients"] == "direct"
    with pytest.raises(ConfigError, match="gradients"):
        SCHEMA.validate({"gradients": "synchronised"})


def test_direct_gradients_reject_non_smooth_window():
    with pytest.raises(ConfigError, match="implicit"):
        RkpmApproximant(domain("grid"), window="quartic", gradients="direct")
    RkpmApproximant(domain("grid"), window="quartic", gradients="implicit")  # allowed


def test_implicit_gradients_need_degree_one():
    with pytest.raises(ConfigError, match="degree"):
        RkpmApproximant(domain("grid"), degree=0, gradients="implicit")


@pytest.mark.parametrize("key", ["support", "support_radius"])
def test_support_below_a_min_raises(key):
    probe = RkpmApproximant(domain("scattered"), degree=2)
    value = 0.5 if key == "support" else 0.9 * probe.a_min
    with pytest.raises(ApproximationError, match="a_min"):
        RkpmApproximant(domain("scattered"), degree=2, **{key: value})


# -- reproduction -----------------------------------------------------------------------------
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("kind,degree", CASES)
def test_reproduces_polynomials_and_their_gradients(kind, degree, mode):
    disc = domain(kind)
    window = "quartic" if mode == "implicit" else "quartic-spline"   # implicit: any window
    points = random_points(1.0)
    shapes = RkpmApproximant(disc, degree=degree, gradients=mode, window=window).evaluate(points)
    np.testing.assert_allclose(shapes.values.sum(axis=1), 1.0, rtol=0, atol=TOL)
    np.testing.assert_allclose(shapes.gradients.sum(axis=1), 0.0, rtol=0, atol=TOL)
    for alpha in monomial_exponents(degree):
        nodal, _ = scaled_monomial(disc.nodes, alpha, 1.0)
        value, grad = scaled_monomial(points, alpha, 1.0)
        np.testing.assert_allclose(shapes.interpolate(nodal), value, rtol=0, atol=TOL)
        np.testing.assert_allclose(shapes.gradient(nodal), grad, rtol=0, atol=TOL)


def test_degree_above_basis_is_not_reproduced():
    """The reproduction test can fail: x^3 is not reproduced by a quadratic basis."""
    disc = domain("scattered")
    points = random_points(1.0)
    for mode in MODES:
        shapes = RkpmApproximant(disc, degree=2, gradients=mode).evaluate(points)
        nodal, _ = scaled_monomial(disc.nodes, (3, 0), 1.0)
        value, grad = scaled_monomial(points, (3, 0), 1.0)
        assert np.abs(shapes.interpolate(nodal) - value).max() > 1e3 * TOL
        assert np.abs(shapes.gradient(nodal) - grad).max() > 1e3 * TOL


@pytest.mark.parametrize("mode", MODES)
def test_large_domain_reproduction(mode):
    """Size 500 (the paper's square): the scaled basis keeps relative accuracy."""
    size = 500.0
    disc = domain("scattered", size)
    points = random_points(size)
    shapes = RkpmApproximant(disc, degree=3, gradients=mode).evaluate(points)
    for alpha in monomial_exponents(3):
        nodal, _ = scaled_monomial(disc.nodes, alpha, size)
        value, grad = scaled_monomial(points, alpha, size)
        np.testing.assert_allclose(shapes.interpolate(nodal), value, rtol=0, atol=TOL)
        np.testing.assert_allclose(size * shapes.gradient(nodal), grad, rtol=0, atol=TOL)


# -- derivatives ------------------------------------------------------------------------------
@pytest.mark.parametrize("kind,degree", [("grid", 1), ("scattered", 2), ("scattered", 3)])
def test_direct_gradients_match_finite_differences(kind, degree):
    disc = domain(kind)
    approximant = RkpmApproximant(disc, degree=degree, gradients="direct")
    points = random_points(1.0, n=60)
    exact = dense_gradients(approximant.evaluate(points))
    fd = fd_gradients(approximant, points, h=1e-6)
    scale = np.abs(exact).max()
    assert np.abs(fd - exact).max() < 5e-8 * scale
    # the check is sharp: the implicit gradient (a different, consistent derivative) fails it
    implicit = RkpmApproximant(disc, degree=degree, gradients="implicit", window="quartic-spline")
    assert np.abs(fd - dense_gradients(implicit.evaluate(points))).max() > 1e-3 * scale


@pytest.mark.slow
def test_implicit_gradients_converge_to_direct_under_refinement():
    """Implicit and direct gradients of a smooth field differ by O(h^p): ~2^p less per halving."""
    points = random_points(1.0, n=200, seed=3)

    def field(x):
        return np.sin(2 * x[:, 0] + 1) * np.cos(3 * x[:, 1])

    for degree in (1, 2):
        gaps = []
        for n in (9, 17, 33):
            disc = rectangle_grid(nx=n, ny=n)
            nodal = field(disc.nodes)
            direct = RkpmApproximant(disc, degree=degree).evaluate(points).gradient(nodal)
            implicit = RkpmApproximant(disc, degree=degree, gradients="implicit").evaluate(
                points).gradient(nodal)
            gaps.append(np.abs(direct - implicit).max())
        ratios = np.array(gaps[:-1]) / np.array(gaps[1:])
        assert gaps[0] > 1e-4  # they really are different derivatives
        assert np.all(ratios > 0.75 * 2 ** degree), (degree, gaps)


def test_modes_share_values():
    disc = domain("scattered")
    points = random_points(1.0)
    direct = RkpmApproximant(disc, degree=2).evaluate(points)
    implicit = RkpmApproximant(disc, degree=2, gradients="implicit").evaluate(points)
    np.testing.assert_array_equal(direct.indices, implicit.indices)
    np.testing.assert_allclose(direct.values, implicit.values, rtol=0, atol=1e-13)


# -- support and layout -----------------------------------------------------------------------
@pytest.mark.parametrize("mode", MODES)
def test_compact_support_and_padding(mode):
    disc = domain("scattered")
    approximant = RkpmApproximant(disc, degree=2, gradients=mode)
    points = random_points(1.0)
    shapes = approximant.evaluate(points)
    distance = np.linalg.norm(points[:, None, :] - disc.nodes[None, :, :], axis=-1)
    outside = distance >= approximant.window_radii[None, :]     # each node's own radius
    assert approximant.support_radius == approximant.window_radii.max()
    values = shapes.matrix().toarray()
    grads = dense_gradients(shapes)
    assert outside.any() and (~outside).any()
    assert np.all(values[outside] == 0.0) and np.all(grads[outside] == 0.0)
    assert np.count_nonzero(values) == np.count_nonzero(~outside)   # every node inside counts
    # padded entries (and any entry whose node is outside the support) carry exact zeros
    entry_distance = np.linalg.norm(points[:, None, :] - disc.nodes[shapes.indices], axis=-1)
    padding = entry_distance >= approximant.window_radii[shapes.indices]
    assert padding.any()
    assert np.all(shapes.values[padding] == 0.0) and np.all(shapes.gradients[padding] == 0.0)


def test_chunking_and_derivative_orders():
    disc = domain("grid")
    points = random_points(1.0)
    whole = RkpmApproximant(disc, degree=2).evaluate(points)
    pieces = RkpmApproximant(disc, degree=2, chunk_size=37).evaluate(points)
    for which in ("values", "dx", "dy"):
        np.testing.assert_allclose(pieces.matrix(which).toarray(), whole.matrix(which).toarray(),
                                   rtol=0, atol=1e-14)
    for mode in MODES:
        approximant = RkpmApproximant(disc, degree=1, gradients=mode)
        assert approximant.evaluate(points, derivatives=0).gradients is None
        with pytest.raises(ApproximationError, match="derivatives"):
            approximant.evaluate(points, derivatives=2)


@needs_numba
@pytest.mark.parametrize("mode", ["direct", "implicit"])
@pytest.mark.parametrize("kind", ["grid", "scattered"])
@pytest.mark.parametrize("sizing", ["per-node", "uniform"])
def test_compiled_backend_matches_numpy(mode, kind, sizing):
    """The compiled kernel data against the numpy reference, through both gradient modes, with
    per-node and uniform radii."""
    disc = domain(kind)
    points = random_points(1.0)
    shapes = {backend: RkpmApproximant(disc, degree=2, gradients=mode, backend=backend,
                                       support_sizing=sizing)
              .evaluate(points) for backend in ("numpy", "numba")}
    np.testing.assert_array_equal(shapes["numba"].indices, shapes["numpy"].indices)
    for which in ("values", "gradients"):
        reference = getattr(shapes["numpy"], which)
        np.testing.assert_allclose(getattr(shapes["numba"], which), reference, rtol=0,
                                   atol=1e-11 * np.abs(reference).max())


def test_numba_backend_is_reported_and_numpy_can_be_forced():
    disc = domain("grid")
    assert RkpmApproximant(disc, backend="numpy").describe()["backend"] == "numpy"
    assert SCHEMA.validate({"backend": "numpy"})["backend"] == "numpy"
    with pytest.raises(ConfigError):
        SCHEMA.validate({"backend": "fortran"})
