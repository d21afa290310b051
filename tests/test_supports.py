"""Window radii sized per node: a_min_I, the evaluation with it, and its effect on neighbours.

``support_sizing = "per-node"`` gives node I the window radius ``support * a_min_I``
(:func:`tensionfield.discretisation.kernels.support.minimum_support_per_node`); ``"uniform"`` gives
every node ``support * a_min``.  The tests state the bound (every moment matrix in the triangles
invertible, and not vacuous), polynomial reproduction with per-node radii for the three kernel
approximants, agreement of the backends, and that per-node windows hold fewer neighbours.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tensionfield.errors import ApproximationError, ConfigError
from tensionfield.problem.geometry import build_discretisation
from tensionfield.discretisation.kernels.monomials import monomial_exponents, monomials
from tensionfield.discretisation.kernels.support import (UNISOLVENCE_TOL, critical_sets,
                                                         minimum_support, minimum_support_per_node,
                                                         sample_cover)
from tensionfield.discretisation.meshfree import KernelApproximant
from tensionfield.plugin_framework.registry import get_registry

from meshfree_cases import needs_numba

GEOMETRIES = {
    "rectangle-grid": ({"kind": "rectangle", "size": [1.0, 0.8]}, {"spacing": 0.1}),
    "rectangle-scattered": ({"kind": "rectangle", "size": [1.0, 0.8]},
                            {"spacing": 0.1, "layout": "scattered"}),
    "polygon-scattered": ({"kind": "polygon", "vertices": [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2],
                                                            [0, 2]]},
                          {"spacing": 0.2, "layout": "scattered"}),
    "polygon-grid": ({"kind": "polygon", "vertices": [[0, 0], [1000, 0], [500, 1000]]},
                     {"spacing": 100.0}),
    "annulus-grid": ({"kind": "annulus", "inner_radius": 1.0, "outer_radius": 2.0},
                     {"spacing": 0.2}),
    "annulus-scattered": ({"kind": "annulus", "inner_radius": 1.0, "outer_radius": 2.0},
                          {"spacing": 0.2, "layout": "scattered"}),
}
SCATTERED = ("rectangle-scattered", "polygon-scattered", "annulus-scattered")


class Probe(KernelApproximant):
    """The core's kernel data without a formula."""

    name = "probe"


@lru_cache(maxsize=None)
def disc(name):
    geometry, nodes = GEOMETRIES[name]
    return build_discretisation(geometry, nodes)


def points_in_triangles(d, n, seed=0):
    """``n`` random points in the background triangles (where integration points lie)."""
    rng = np.random.default_rng(seed)
    cells = rng.integers(len(d.triangles), size=n)
    weights = rng.dirichlet([1.0, 1.0, 1.0], size=n)
    return np.einsum("nk,nkd->nd", weights, d.cell_vertices()[cells])


def build(name, d, **params):
    spec = get_registry().get("approximant", name)
    return spec.factory(d, **spec.schema.validate(params))


def covering_sets_unisolvent(approximant, points):
    """Per point: are the nodes whose window covers it unisolvent (exact, by singular values)?"""
    neighbours = approximant.neighbours(points)
    nodes = approximant.discretisation.nodes[neighbours.indices]
    distance = np.linalg.norm(points[:, None] - nodes, axis=2)
    covers = neighbours.mask & (distance < approximant.window_radii[neighbours.indices])
    z = (nodes - points[:, None]) / approximant.monomial_scale
    vander = monomials(z, approximant.reproduces_degree) * covers[..., None]
    sv = np.linalg.svd(vander, compute_uv=False)
    return sv[:, -1] > UNISOLVENCE_TOL * sv[:, 0]


# -- the bound ---------------------------------------------------------------------------------
@pytest.mark.parametrize("geometry", list(GEOMETRIES))
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_per_node_minimum_support_gives_invertible_moment_matrices(geometry, degree):
    """With each window exactly ``a_min_I`` (support = 1), every moment matrix at thousands of
    random points in the triangles, and at the sample points, is invertible."""
    d = disc(geometry)
    approximant = Probe(d, degree=degree, support=1.0, window="quartic", backend="numpy")
    points = np.concatenate([points_in_triangles(d, 4000, seed=degree), d.sample_points()])
    assert covering_sets_unisolvent(approximant, points).all()
    data = approximant.kernel_data(points)                  # raises where M is singular
    assert data.cholesky is not None


@pytest.mark.parametrize("geometry", SCATTERED)
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_per_node_bound_is_not_vacuous(geometry, degree):
    """Most nodes need less than the global a_min, and the bound is within a factor
    1 / 0.7 of necessary: shrinking every window by 0.7 leaves singular moment matrices."""
    d = disc(geometry)
    approximant = Probe(d, degree=degree, support=1.0, backend="numpy")
    a = approximant.a_min_per_node
    print(f"{geometry}, degree {degree}: a_min_I / a_min from {a.min() / approximant.a_min:.3f} "
          f"to {a.max() / approximant.a_min:.3f}, mean {a.mean() / approximant.a_min:.3f}")
    assert np.mean(a < approximant.a_min) > 0.6
    shrunk = Probe(d, degree=degree, support=1.0, backend="numpy")
    shrunk.window_radii = 0.7 * a
    assert not covering_sets_unisolvent(shrunk, d.sample_points()).all()


def test_a_single_node_can_be_necessary():
    """On scattered nodes some node's window, cut to a tenth of a_min_I, leaves a sample point
    with a singular moment matrix (the bound is per node, not only in aggregate)."""
    d = disc("rectangle-scattered")
    approximant = Probe(d, degree=3, support=1.0, backend="numpy")
    samples = d.sample_points()
    singular = 0
    for node in range(0, d.n_nodes, 3):
        cut = Probe(d, degree=3, support=1.0, backend="numpy")
        radii = approximant.a_min_per_node.copy()
        radii[node] *= 0.1
        cut.window_radii = radii
        near = np.linalg.norm(samples - d.nodes[node], axis=1) < approximant.a_min_per_node[node]
        singular += not covering_sets_unisolvent(cut, samples[near]).all()
    assert singular > 0


def test_critical_sets_are_the_nearest_unisolvent_nodes():
    d = disc("rectangle-scattered")
    tree = cKDTree(d.nodes)
    samples = d.sample_points()[::7]
    for degree in (1, 2, 3):
        sets = critical_sets(tree, samples, degree)
        for q in range(0, len(samples), 11):
            members = sets.of(q)
            distance = np.linalg.norm(d.nodes[members] - samples[q], axis=1)
            assert distance.max() == pytest.approx(sets.radii[q], rel=1e-14)
            assert len(members) >= len(monomial_exponents(degree))
            nearest = tree.query(samples[q], k=len(members))[0]
            np.testing.assert_allclose(np.sort(distance), nearest, rtol=1e-14)
            vander = monomials((d.nodes[members] - samples[q]) / sets.radii[q], degree)
            sv = np.linalg.svd(vander, compute_uv=False)
            assert sv[-1] > UNISOLVENCE_TOL * sv[0]
            vander = monomials((d.nodes[members[:-1]] - samples[q]) / sets.radii[q], degree)
            if len(members) > 1:                 # one fewer is not unisolvent: the smallest set
                sv = np.linalg.svd(vander, compute_uv=False)
                assert not (len(sv) == vander.shape[1] and sv[-1] > UNISOLVENCE_TOL * sv[0])


@pytest.mark.slow
@pytest.mark.parametrize("geometry", ["rectangle-scattered", "annulus-grid"])
def test_sample_cover_covers_the_triangles(geometry):
    """Every point of the triangles lies within the cover distance of some sample."""
    d = disc(geometry)
    cover = sample_cover(d.nodes, d.triangles)
    points = points_in_triangles(d, 3000, seed=1)
    distance = np.linalg.norm(points[:, None] - cover.points[None], axis=2)
    assert np.all((distance - cover.cover[None]).min(axis=1) <= 1e-12)
    np.testing.assert_allclose(np.unique(cover.points[cover.probes], axis=0),
                               np.unique(d.sample_points(), axis=0), rtol=0, atol=1e-12)


def test_uniform_sizing_is_the_global_a_min():
    """``"uniform"``: every window ``support * a_min``, a_min over the sample points as before,
    and the monomials scaled by it; the per-node values reach it where the worst samples are."""
    d = disc("rectangle-scattered")
    uniform = Probe(d, degree=2, support=1.5, support_sizing="uniform")
    assert uniform.a_min == minimum_support(cKDTree(d.nodes), d.sample_points(), 2)
    np.testing.assert_array_equal(uniform.window_radii, 1.5 * uniform.a_min)
    assert uniform.monomial_scale == uniform.window_radius == 1.5 * uniform.a_min
    per_node = Probe(d, degree=2, support=1.5)
    assert per_node.a_min == uniform.a_min == per_node.a_min_per_node.max()
    np.testing.assert_array_equal(per_node.window_radii, 1.5 * per_node.a_min_per_node)
    assert per_node.monomial_scale == pytest.approx(per_node.window_radii.mean())
    assert per_node.support_radius == per_node.window_radii.max()
    # without the cover distances, the per-node bound is at most the uniform one
    tree = cKDTree(d.nodes)
    assert minimum_support_per_node(tree, d.sample_points(), 2).max() <= uniform.a_min
    absolute = Probe(d, degree=2, support_radius=2.0 * uniform.a_min)
    assert absolute.support_sizing == "uniform"
    np.testing.assert_array_equal(absolute.window_radii, 2.0 * uniform.a_min)
    info = per_node.describe()
    assert info["support_sizing"] == "per-node" and info["support_factor"] == 1.5
    assert info["window_radius_max"] == per_node.window_radius
    assert info["window_radius_mean"] == pytest.approx(per_node.window_radii.mean())


# -- errors ------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["erkm", "mls", "rkpm"])
def test_supports_below_the_minimum_raise(name):
    d = disc("rectangle-scattered")
    factory = get_registry().get("approximant", name).factory
    for sizing in ("per-node", "uniform"):                 # the schema stops it, and so does
        with pytest.raises(ApproximationError, match="support >= 1"):   # the approximant
            factory(d, support=0.99, support_sizing=sizing)
        with pytest.raises(ConfigError, match="support"):
            build(name, d, support=0.99, support_sizing=sizing)
    probe = build(name, d)
    with pytest.raises(ApproximationError, match="a_min"):
        build(name, d, support_radius=0.9 * probe.a_min)
    with pytest.raises(ConfigError, match="support_sizing"):
        build(name, d, support_sizing="adaptive")
    with pytest.raises(ApproximationError, match="support_sizing"):
        Probe(d, support_sizing="adaptive")


def test_point_outside_every_support_names_the_radii():
    d = disc("rectangle-scattered")
    approximant = build("mls", d)
    with pytest.raises(ApproximationError, match="outside every support.*window radii"):
        approximant.evaluate(np.array([[5.0, 5.0]]))


# -- reproduction and backends -----------------------------------------------------------------
def reproduction_errors(approximant, points, degree):
    """Largest error of values and gradients in reproducing every monomial of ``degree``
    (coordinates scaled to the domain, gradients times its size)."""
    nodes = approximant.discretisation.nodes
    centre, size = nodes.mean(axis=0), np.ptp(nodes, axis=0).max()
    shapes = approximant.evaluate(points, derivatives=1)
    worst_value = worst_gradient = 0.0
    for exponent in monomial_exponents(degree):
        def q(x, e=exponent):
            z = (x - centre) / size
            return z[..., 0] ** e[0] * z[..., 1] ** e[1]

        def dq(x, e=exponent):
            z = (x - centre) / size
            gx = e[0] * z[..., 0] ** max(e[0] - 1, 0) * z[..., 1] ** e[1]
            gy = e[1] * z[..., 0] ** e[0] * z[..., 1] ** max(e[1] - 1, 0)
            return np.stack([gx, gy], axis=-1)

        at_nodes = q(nodes)[shapes.indices]
        values = np.sum(shapes.values * at_nodes, axis=1)
        gradients = np.sum(shapes.gradients * at_nodes[..., None], axis=1) * size
        worst_value = max(worst_value, np.abs(values - q(points)).max())
        worst_gradient = max(worst_gradient, np.abs(gradients - dq(points)).max())
    return worst_value, worst_gradient


REPRODUCTION_CASES = [("erkm", {}), ("erkm", {"gradients": "direct", "window": "quartic-spline"}),
                      ("mls", {}), ("rkpm", {}), ("rkpm", {"gradients": "implicit"})]


@pytest.mark.parametrize("geometry", ["rectangle-scattered", "annulus-scattered", "polygon-grid"])
@pytest.mark.parametrize("name, params", REPRODUCTION_CASES)
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_polynomial_reproduction_with_per_node_radii(geometry, name, params, degree):
    d = disc(geometry)
    approximant = build(name, d, degree=degree, backend="numpy", **params)
    assert np.ptp(approximant.window_radii) > 0.1 * approximant.window_radius   # truly per node
    points = points_in_triangles(d, 300, seed=degree)
    value, gradient = reproduction_errors(approximant, points, degree)
    assert value < 1e-10 and gradient < 1e-9


@needs_numba
@pytest.mark.parametrize("name, params", REPRODUCTION_CASES + [("erkm", {"degree": 2})])
@pytest.mark.parametrize("geometry", ["rectangle-scattered", "rectangle-grid"])
def test_backends_agree_with_per_node_radii(name, params, geometry):
    d = disc(geometry)
    points = points_in_triangles(d, 400, seed=3)
    shapes = {backend: build(name, d, backend=backend, **params).evaluate(points, derivatives=1)
              for backend in ("numpy", "numba")}
    ref, got = shapes["numpy"], shapes["numba"]
    np.testing.assert_array_equal(got.indices, ref.indices)
    for which in ("values", "gradients"):
        reference = getattr(ref, which)
        np.testing.assert_allclose(getattr(got, which), reference, rtol=0,
                                   atol=1e-10 * np.abs(reference).max())


# -- neighbours --------------------------------------------------------------------------------
@pytest.mark.parametrize("geometry", ["rectangle-scattered", "polygon-scattered", "annulus-grid",
                                      "annulus-scattered"])
@pytest.mark.parametrize("name, degree", [("erkm", 3), ("mls", 1), ("mls", 2)])
def test_per_node_windows_hold_fewer_neighbours(geometry, name, degree):
    """Fewer on scattered nodes; never more (a_min_I <= a_min), on a regular ring grid of
    degree 1 as many (every node there needs about a_min)."""
    d = disc(geometry)
    points = points_in_triangles(d, 2000, seed=4)
    mean = {}
    for sizing in ("per-node", "uniform"):
        approximant = build(name, d, degree=degree, support_sizing=sizing)
        mean[sizing] = approximant.neighbours(points).counts.mean()
    print(f"{geometry}, {name} degree {degree}: mean neighbours per point per-node "
          f"{mean['per-node']:.1f}, uniform {mean['uniform']:.1f}")
    assert mean["per-node"] <= mean["uniform"]
    if geometry != "annulus-grid" or degree > 1:
        assert mean["per-node"] < mean["uniform"]
