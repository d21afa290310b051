"""Tests of the MLS approximant plugin (``tensionfield_mls``)."""

from __future__ import annotations

import numpy as np
import pytest

from tensionfield.errors import ApproximationError, ConfigError
from tensionfield.discretisation.kernels.monomials import monomial_exponents
from tensionfield.plugin_framework.registry import Registry, make_plugin_manager
from tensionfield_mls import SCHEMA, MlsApproximant
from tensionfield_rkpm import RkpmApproximant

from meshfree_cases import (CASES, TOL, dense_gradients, domain, fd_gradients, needs_numba,
                            scaled_monomial)


# -- helpers ----------------------------------------------------------------------------------
def random_points(size: float, n: int = 300, seed: int = 11) -> np.ndarray:
    """Random points in the square plus its corners and two edge points."""
    rng = np.random.default_rng(seed)
    edges = size * np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0], [1, 0.61]])
    return np.concatenate([size * rng.random((n, 2)), edges])


def assert_reproduces(shapes, nodes, points, degree, size):
    np.testing.assert_allclose(shapes.values.sum(axis=1), 1.0, rtol=0, atol=TOL)
    np.testing.assert_allclose(size * shapes.gradients.sum(axis=1), 0.0, rtol=0, atol=TOL)
    for alpha in monomial_exponents(degree):
        nodal, _ = scaled_monomial(nodes, alpha, size)
        value, grad = scaled_monomial(points, alpha, size)
        np.testing.assert_allclose(shapes.interpolate(nodal), value, rtol=0, atol=TOL)
        np.testing.assert_allclose(size * shapes.gradient(nodal), grad, rtol=0, atol=TOL)


class DiffuseMls(MlsApproximant):
    """The diffuse derivative (``d A^{-1}`` dropped): what the FD check must reject."""

    def shape_chunk(self, data, derivatives):
        values, _, _ = super().shape_chunk(data, 0)
        inverse = np.linalg.inv(data.moment)
        slope = -inverse[:, :, 1:3] / self.support_radius                  # A^{-1} dp
        fitted = values / np.where(data.window > 0, data.window, 1.0)
        grads = (np.matmul(data.basis, slope) * data.window[..., None]
                 + fitted[..., None] * data.window_gradient)
        return values, grads, None


# -- registration and configuration -----------------------------------------------------------
def test_registered_with_schema_and_factory():
    registry = Registry(make_plugin_manager(entry_points=False, extra=("tensionfield_mls",)))
    spec = registry.get("approximant", "mls")
    approximant = spec.factory(domain("grid"), **spec.schema.validate({"degree": 2}))
    assert isinstance(approximant, MlsApproximant)
    assert approximant.reproduces_degree == 2 and not approximant.interpolating
    assert approximant.max_derivative_order == 1
    assert approximant.describe()["window"] == "quartic-spline"


def test_non_smooth_window_is_rejected():
    with pytest.raises(ConfigError, match="window"):
        SCHEMA.validate({"window": "quartic"})
    with pytest.raises(ConfigError, match="quartic-spline"):
        MlsApproximant(domain("grid"), window="quartic")
    MlsApproximant(domain("grid"), window="cubic-spline")


@pytest.mark.parametrize("key", ["support", "support_radius"])
def test_support_below_a_min_raises(key):
    probe = MlsApproximant(domain("scattered"), degree=2)
    value = 0.5 if key == "support" else 0.9 * probe.a_min
    with pytest.raises(ApproximationError, match="a_min"):
        MlsApproximant(domain("scattered"), degree=2, **{key: value})


# -- reproduction -----------------------------------------------------------------------------
@pytest.mark.parametrize("kind,degree", CASES)
def test_reproduces_polynomials_and_their_gradients(kind, degree):
    disc = domain(kind)
    points = random_points(1.0)
    shapes = MlsApproximant(disc, degree=degree).evaluate(points)
    assert_reproduces(shapes, disc.nodes, points, degree, 1.0)


def test_reproduces_at_the_minimum_support():
    disc = domain("scattered")
    points = random_points(1.0)
    shapes = MlsApproximant(disc, degree=2, support=1.0, window="cubic-spline").evaluate(points)
    assert_reproduces(shapes, disc.nodes, points, 2, 1.0)


def test_large_domain():
    """Size 500 (the paper's square): reproduction and FD agreement stay relative."""
    size = 500.0
    disc = domain("scattered", size)
    points = random_points(size)
    approximant = MlsApproximant(disc, degree=3)
    shapes = approximant.evaluate(points)
    assert_reproduces(shapes, disc.nodes, points, 3, size)
    exact = dense_gradients(approximant.evaluate(points[:40]))
    fd = fd_gradients(approximant, points[:40], h=1e-6 * size)
    assert np.abs(fd - exact).max() < 5e-8 * np.abs(exact).max()


def test_quartic_basis_fails_cubic_reproduction():
    """The reproduction check can fail: x^2 y^2 is beyond a cubic basis."""
    disc = domain("scattered")
    points = random_points(1.0)
    shapes = MlsApproximant(disc, degree=3).evaluate(points)
    nodal, _ = scaled_monomial(disc.nodes, (2, 2), 1.0)
    value, _ = scaled_monomial(points, (2, 2), 1.0)
    assert np.abs(shapes.interpolate(nodal) - value).max() > 1e3 * TOL


# -- derivatives ------------------------------------------------------------------------------
@pytest.mark.parametrize("kind,degree", [("grid", 1), ("grid", 2), ("scattered", 2),
                                         ("scattered", 3)])
def test_gradients_match_finite_differences(kind, degree):
    disc = domain(kind)
    points = random_points(1.0, n=60)
    approximant = MlsApproximant(disc, degree=degree)
    exact = dense_gradients(approximant.evaluate(points))
    fd = fd_gradients(approximant, points, h=1e-6)
    scale = np.abs(exact).max()
    assert np.abs(fd - exact).max() < 5e-8 * scale
    diffuse = dense_gradients(DiffuseMls(disc, degree=degree).evaluate(points))
    assert np.abs(fd - diffuse).max() > 1e-3 * scale    # the check tells full from diffuse


@pytest.mark.parametrize("kind,degree", [("grid", 2), ("scattered", 1), ("scattered", 3)])
@pytest.mark.parametrize("window", ["quartic-spline", "cubic-spline"])
def test_equals_rkpm_with_direct_gradients(kind, degree, window):
    """Same basis, window and support: MLS and the corrected kernel are one function."""
    disc = domain(kind)
    points = random_points(1.0)
    mls = MlsApproximant(disc, degree=degree, window=window, support=1.7).evaluate(points)
    rkpm = RkpmApproximant(disc, degree=degree, window=window, support=1.7,
                           gradients="direct").evaluate(points)
    np.testing.assert_array_equal(mls.indices, rkpm.indices)
    np.testing.assert_allclose(mls.values, rkpm.values, rtol=0, atol=1e-12)
    scale = np.abs(mls.gradients).max()
    np.testing.assert_allclose(mls.gradients, rkpm.gradients, rtol=0, atol=1e-12 * scale)


# -- support and layout -----------------------------------------------------------------------
def test_compact_support_and_padding():
    disc = domain("scattered")
    approximant = MlsApproximant(disc, degree=2)
    points = random_points(1.0)
    shapes = approximant.evaluate(points)
    distance = np.linalg.norm(points[:, None, :] - disc.nodes[None, :, :], axis=-1)
    outside = distance >= approximant.window_radii[None, :]     # each node's own radius
    assert approximant.support_radius == approximant.window_radii.max()
    values = shapes.matrix().toarray()
    grads = dense_gradients(shapes)
    assert outside.any() and (~outside).any()
    assert np.all(values[outside] == 0.0) and np.all(grads[outside] == 0.0)
    assert np.count_nonzero(values) == np.count_nonzero(~outside)
    entry_distance = np.linalg.norm(points[:, None, :] - disc.nodes[shapes.indices], axis=-1)
    padding = entry_distance >= approximant.window_radii[shapes.indices]
    assert padding.any()
    assert np.all(shapes.values[padding] == 0.0) and np.all(shapes.gradients[padding] == 0.0)


def test_chunking_and_derivative_orders():
    disc = domain("grid")
    points = random_points(1.0)
    whole = MlsApproximant(disc, degree=2).evaluate(points)
    pieces = MlsApproximant(disc, degree=2, chunk_size=29).evaluate(points)
    for which in ("values", "dx", "dy"):
        np.testing.assert_allclose(pieces.matrix(which).toarray(), whole.matrix(which).toarray(),
                                   rtol=0, atol=1e-14)
    approximant = MlsApproximant(disc, degree=1)
    assert approximant.evaluate(points, derivatives=0).gradients is None
    with pytest.raises(ApproximationError, match="derivatives"):
        approximant.evaluate(points, derivatives=2)


@needs_numba
@pytest.mark.parametrize("kind", ["grid", "scattered"])
@pytest.mark.parametrize("degree, window", [(1, "quartic-spline"), (2, "cubic-spline"),
                                            (3, "quartic-spline")])
@pytest.mark.parametrize("sizing", ["per-node", "uniform"])
def test_compiled_backend_matches_numpy(kind, degree, window, sizing):
    """The compiled kernel data (neighbours, monomials, window and its gradient, moments)
    against the numpy reference, through the MLS formula, with per-node and uniform radii."""
    disc = domain(kind)
    points = random_points(1.0)
    shapes = {backend: MlsApproximant(disc, degree=degree, window=window, support=2.5,
                                      backend=backend, support_sizing=sizing).evaluate(points)
              for backend in ("numpy", "numba")}
    np.testing.assert_array_equal(shapes["numba"].indices, shapes["numpy"].indices)
    for which in ("values", "gradients"):
        reference = getattr(shapes["numpy"], which)
        np.testing.assert_allclose(getattr(shapes["numba"], which), reference, rtol=0,
                                   atol=1e-11 * np.abs(reference).max())
