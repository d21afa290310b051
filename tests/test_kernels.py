"""Core kernels: monomials, windows, neighbour search, a_min."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tensionfield.discretisation.kernels.monomials import (monomial_exponents, monomials,
                                                           monomials_at_origin)
from tensionfield.discretisation.kernels.neighbours import neighbours_within
from tensionfield.discretisation.kernels.support import critical_radii
from tensionfield.discretisation.kernels.windows import WINDOWS, radial_window

from meshfree_cases import needs_numba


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


# Central differences of a window (values O(1), radius ~ 1): the truncation, h²/6 times the
# third derivative, and the round-off, ~ eps |φ| / h, balance near h = 3e-6, both ~1e-10 there;
# measured at most 3e-10 over the three windows and both tests (up to 7e-10 at h = 1e-5 or
# 1e-6).  A wrong gradient errs by O(1).
FD_STEP = 3e-6
FD_TOLERANCE = 2e-9


@pytest.mark.parametrize("name", list(WINDOWS))
def test_window_gradient_by_finite_differences(name):
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.7, 0.7, (50, 2))
    _, grad = radial_window(name, x, 1.0, gradient=True)
    h = FD_STEP
    fd = np.stack([(radial_window(name, x + [h, 0], 1.0) - radial_window(name, x - [h, 0], 1.0)),
                   (radial_window(name, x + [0, h], 1.0) - radial_window(name, x - [0, h], 1.0))],
                  axis=-1) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=0, atol=FD_TOLERANCE)
    assert np.all(radial_window(name, np.array([[1.0, 0.0], [0.8, 0.8]]), 1.0) == 0)


@pytest.mark.parametrize("name", list(WINDOWS))
def test_window_gradient_with_a_radius_per_node(name):
    """``phi(|x - x_i| / a_i)`` with an array of radii, and its gradient by finite differences."""
    rng = np.random.default_rng(1)
    x = rng.uniform(-1.0, 1.0, (60, 2))
    radius = rng.uniform(0.8, 1.6, 60)
    w, grad = radial_window(name, x, radius, gradient=True)
    np.testing.assert_allclose(w, WINDOWS[name](np.linalg.norm(x, axis=1) / radius)[0])
    h = FD_STEP
    fd = np.stack([radial_window(name, x + step, radius) - radial_window(name, x - step, radius)
                   for step in ([h, 0.0], [0.0, h])], axis=-1) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=0, atol=FD_TOLERANCE)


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


# -- the cell-list search and the compiled kernel data ------------------------------------------
BACKENDS = ("numpy", "numba")


def _search_case(with_boxes: bool):
    from tensionfield.discretisation.kernels.neighbours import NodeGrid

    rng = np.random.default_rng(4)
    nodes = rng.random((400, 2)) * [2.0, 1.0]
    # points inside, on nodes, on the boundary and outside the nodes' bounding box
    points = np.concatenate([rng.random((150, 2)) * [2.4, 1.4] - 0.2, nodes[:20],
                             [[0.0, 0.0], [2.0, 1.0], [5.0, 5.0]]])
    boxes = None
    if with_boxes:
        half = rng.uniform(0.05, 0.2, (len(nodes), 2))
        boxes = (nodes - half, nodes + 0.5 * half)          # off-centre, as open knots are
    return NodeGrid.build(nodes, 0.15, boxes), nodes, points, boxes


@needs_numba
@pytest.mark.parametrize("per_node", [False, True])
@pytest.mark.parametrize("with_boxes", [False, True])
@pytest.mark.parametrize("compiled", [False, True])
def test_grid_neighbours_are_the_supports_box_members_first(with_boxes, compiled, per_node):
    """Each row holds exactly the nodes within their radius (one for all, or one per node) or
    whose box contains the point, the box members (``leading``) first; both implementations
    give the same rows."""
    grid, nodes, points, boxes = _search_case(with_boxes)
    radius = (np.random.default_rng(5).uniform(0.03, 0.18, len(nodes)) if per_node
              else np.full(len(nodes), 0.12))
    search = 0.2 if with_boxes or not per_node else None        # default: the largest radius
    found = grid.neighbours(points, radius if per_node else 0.12, search_radius=search,
                            compiled=compiled)
    reference = grid.neighbours(points, radius, search_radius=search, compiled=not compiled)
    np.testing.assert_array_equal(found.indices, reference.indices)
    np.testing.assert_array_equal(found.leading, reference.leading)
    dist = np.linalg.norm(points[:, None] - nodes[None], axis=2)
    in_box = np.zeros(dist.shape, bool)
    if boxes is not None:
        in_box = np.all((boxes[0][None] < points[:, None]) & (points[:, None] < boxes[1][None]),
                        axis=2)
    for q in range(len(points)):
        row = found.indices[q, :found.counts[q]]
        assert len(set(row)) == len(row)
        assert set(row) == set(np.flatnonzero((dist[q] < radius) | in_box[q]))
        assert set(row[:found.leading[q]]) == set(np.flatnonzero(in_box[q]))
        assert np.all(found.indices[q, found.counts[q]:] == 0)
    assert found.mask.sum() == found.counts.sum()
    assert found.counts[-1] == 0                              # far outside


@needs_numba
def test_grid_with_clustered_nodes_bounds_its_cells():
    from tensionfield.discretisation.kernels.neighbours import NodeGrid

    nodes = np.array([[0.0, 0.0], [1e-3, 0.0], [0.0, 1e-3], [1e6, 1e6]])
    grid = NodeGrid.build(nodes, 1e-3)
    assert grid.nx * grid.ny <= 4 * len(nodes) + 1
    for compiled in (False, True):
        found = grid.neighbours(nodes[:1], 2e-3, compiled=compiled)
        assert set(found.indices[0, :found.counts[0]]) == {0, 1, 2}


@needs_numba
@pytest.mark.parametrize("sizing", ["per-node", "uniform"])
@pytest.mark.parametrize("window", list(WINDOWS))
@pytest.mark.parametrize("degree", [0, 1, 3])
def test_compiled_kernel_data_matches_numpy(window, degree, sizing):
    """Monomials, window and its gradient, moment matrix (from power sums) and its Cholesky
    factor: the compiled loops against the numpy reference, to rounding, with window radii per
    node or uniform; and the window against its definition with each node's radius."""
    from tensionfield.discretisation.meshfree import KernelApproximant
    from tensionfield.testing.fixtures import rectangle_scattered

    class Probe(KernelApproximant):
        name = "probe"

    disc = rectangle_scattered(n=150, seed=2)
    points = np.random.default_rng(3).random((40, 2))
    data = {}
    for backend in BACKENDS:
        probe = Probe(disc, degree=degree, support=2.0, window=window, backend=backend,
                      support_sizing=sizing)
        data[backend] = probe.kernel_data(points, window_gradient=True)
    ref, got = data["numpy"], data["numba"]
    assert (np.ptp(probe.window_radii) > 0) == (sizing == "per-node")
    radii = probe.window_radii[ref.indices]
    distance = np.linalg.norm(ref.offsets, axis=2)
    expected = WINDOWS[window](distance / radii)[0] * ref.mask
    np.testing.assert_allclose(ref.window, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ref.z, ref.offsets / probe.monomial_scale, rtol=1e-15)
    np.testing.assert_array_equal(got.indices, ref.indices)
    mask = ref.mask
    np.testing.assert_allclose(got.basis[mask], ref.basis[mask], rtol=0, atol=1e-14)
    np.testing.assert_allclose(got.window, ref.window, rtol=0, atol=1e-14)
    scale = np.abs(ref.window_gradient).max()
    np.testing.assert_allclose(got.window_gradient, ref.window_gradient, rtol=0,
                               atol=1e-13 * scale)
    np.testing.assert_allclose(got.moment, ref.moment, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(got.cholesky, ref.cholesky, rtol=1e-10, atol=1e-12)
    assert np.all(np.triu(got.cholesky, 1) == 0)


def test_moment_index_reads_the_products_of_monomials():
    from tensionfield.discretisation.kernels.monomials import moment_index, monomial_table

    z = np.random.default_rng(0).uniform(-1, 1, (3, 7, 2))
    table = monomial_table(z, 3)                                  # (n, m, k)
    np.testing.assert_allclose(table.transpose(0, 2, 1), monomials(z, 3), rtol=0, atol=0)
    powers = monomials(z, 6)                                      # (n, k, 28)
    direct = np.einsum("nak,nbk->nab", table, table)
    np.testing.assert_allclose(powers.sum(axis=1)[:, moment_index(3)], direct, rtol=1e-13)
