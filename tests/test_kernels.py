"""Core kernels: monomials, windows, neighbour search, a_min."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tensionfield.kernels.monomials import monomial_exponents, monomials, monomials_at_origin
from tensionfield.kernels.neighbours import neighbours_within
from tensionfield.kernels.support import critical_radii
from tensionfield.kernels.windows import WINDOWS, radial_window


@pytest.mark.parametrize("degree", range(7))
@pytest.mark.parametrize("derivative", [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1)])
def test_monomials_against_direct_powers(degree, derivative):
    z = np.random.default_rng(degree).uniform(-1, 1, (7, 5, 2))
    got = monomials(z, degree, derivative)
    bx, by = derivative
    for j, (a, b) in enumerate(monomial_exponents(degree)):
        if a < bx or b < by:
            expected = np.zeros(z.shape[:-1])
        else:
            c = np.prod(np.arange(a - bx + 1, a + 1)) * np.prod(np.arange(b - by + 1, b + 1))
            expected = c * z[..., 0] ** (a - bx) * z[..., 1] ** (b - by)
        np.testing.assert_allclose(got[..., j], expected, rtol=1e-14, atol=1e-14)


def test_monomials_at_origin_is_the_derivative_at_zero():
    for beta in [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]:
        np.testing.assert_allclose(monomials_at_origin(3, beta),
                                   monomials(np.zeros(2), 3, beta), atol=0)


@pytest.mark.parametrize("name", list(WINDOWS))
def test_window_gradient_by_finite_differences(name):
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.7, 0.7, (50, 2))
    _, grad = radial_window(name, x, 1.0, gradient=True)
    h = 1e-6
    fd = np.stack([(radial_window(name, x + [h, 0], 1.0) - radial_window(name, x - [h, 0], 1.0)),
                   (radial_window(name, x + [0, h], 1.0) - radial_window(name, x - [0, h], 1.0))],
                  axis=-1) / (2 * h)
    np.testing.assert_allclose(grad, fd, atol=1e-6)
    assert np.all(radial_window(name, np.array([[1.0, 0.0], [0.8, 0.8]]), 1.0) == 0)


def test_neighbours_match_brute_force():
    rng = np.random.default_rng(1)
    nodes, points = rng.random((300, 2)), rng.random((40, 2))
    idx, mask = neighbours_within(cKDTree(nodes), points, 0.15)
    dist = np.linalg.norm(points[:, None] - nodes[None], axis=2)
    for q in range(len(points)):
        assert set(idx[q][mask[q]]) == set(np.flatnonzero(dist[q] < 0.15))


def test_critical_radius_on_a_grid():
    """On a unit grid, degree 1 needs three non-collinear nodes: at a node, the node and two
    orthogonal neighbours at distance 1; degree 2 needs the 3x3 block minus corners plus ... the
    radius of the smallest unisolvent disc."""
    x, y = np.meshgrid(np.arange(7.0), np.arange(7.0))
    nodes = np.column_stack([x.ravel(), y.ravel()])
    tree = cKDTree(nodes)
    r1 = critical_radii(tree, np.array([[3.0, 3.0]]), 1)
    assert r1[0] == pytest.approx(1.0)
    r2 = critical_radii(tree, np.array([[3.0, 3.0]]), 2)
    # the 5 nodes within radius 1 lie on two lines (a conic): degree 2 needs the diagonals
    assert r2[0] == pytest.approx(np.sqrt(2.0))
