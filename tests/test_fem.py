"""The finite-element approximant (P1 and P2 Lagrange triangles)."""

from __future__ import annotations

import numpy as np
import pytest

from tensionfield.errors import ApproximationError, ConfigError
from tensionfield.plugin_framework.registry import Registry, make_plugin_manager
from tensionfield.testing.fixtures import rectangle_grid, rectangle_scattered
from tensionfield_fem import FemApproximant
from tensionfield_fem import location as fem_location

MESHES = {
    "grid": lambda: rectangle_grid(width=2.0, height=1.0, nx=7, ny=5, origin=(10.0, -5.0)),
    "scattered": lambda: rectangle_scattered(n=60, seed=3, boundary_per_side=6),
}


@pytest.fixture(params=[(mesh, order) for mesh in MESHES for order in (1, 2)],
                ids=lambda p: f"{p[0]}-P{p[1]}")
def fem(request):
    mesh, order = request.param
    return FemApproximant(MESHES[mesh](), order=order)


def points_in_cells(disc, per_cell: int, seed: int = 0, margin: float = 0.0):
    """Random points in every cell (barycentric coordinates >= margin) and their cells."""
    rng = np.random.default_rng(seed)
    lam = rng.dirichlet(np.ones(3), size=(len(disc.triangles), per_cell))
    lam = margin + (1.0 - 3.0 * margin) * lam
    cells = np.repeat(np.arange(len(disc.triangles)), per_cell)
    points = np.einsum("tpi,tid->tpd", lam, disc.cell_vertices()).reshape(-1, 2)
    return points, cells


def probe_points(fem):
    """Interior random points plus every vertex, centroid and edge midpoint."""
    points, _ = points_in_cells(fem.discretisation, 3)
    return np.concatenate([points, fem.discretisation.sample_points()])


def monomials(points, degree):
    """``x^a y^b`` (a + b <= degree) with their gradients and hessians (xx, xy, yy)."""
    x, y = points[:, 0], points[:, 1]
    out = []
    for total in range(degree + 1):
        for a in range(total, -1, -1):
            b = total - a

            def p(i, j):
                return x ** i * y ** j if i >= 0 and j >= 0 else 0 * x

            out.append((p(a, b), np.stack([a * p(a - 1, b), b * p(a, b - 1)], -1),
                        np.stack([a * (a - 1) * p(a - 2, b), a * b * p(a - 1, b - 1),
                                  b * (b - 1) * p(a, b - 2)], -1)))
    return out


def contains(disc, points, tolerance=1e-9):
    """Brute-force (n, M) containment, independent of the approximant's locator."""
    v = disc.cell_vertices()
    a, b, c = v[:, 0], v[:, 1], v[:, 2]

    def cross(p, q, r):  # (q - p) x (r - p), broadcast points against cells
        return ((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    x = points[:, None, :]
    area = cross(a, b, c)[None]
    lam = np.stack([cross(x, b, c), cross(a, x, c), cross(a, b, x)], -1) / area[..., None]
    return lam.min(axis=-1) >= -tolerance


def test_partition_of_unity(fem):
    sf = fem.evaluate(probe_points(fem), derivatives=2)
    assert sf.values.shape[1] == (3 if fem.order == 1 else 6)
    np.testing.assert_allclose(sf.values.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(sf.gradients.sum(axis=1), 0.0, atol=1e-9)
    np.testing.assert_allclose(sf.hessians.sum(axis=1), 0.0, atol=1e-7)


def test_reproduces_monomials_up_to_order(fem):
    points = probe_points(fem)
    sf = fem.evaluate(points, derivatives=2)
    centre = fem.discretisation.nodes.mean(axis=0)  # keep the offset grid well scaled
    dofs, local = fem.dof_positions - centre, points - centre
    for (coef, _, _), (value, grad, hess) in zip(monomials(dofs, fem.order),
                                                monomials(local, fem.order)):
        np.testing.assert_allclose(sf.interpolate(coef), value, atol=1e-11)
        np.testing.assert_allclose(sf.gradient(coef), grad, atol=1e-9)
        np.testing.assert_allclose(np.einsum("qjc,qj->qc", sf.hessians, coef[sf.indices]),
                                   hess, atol=1e-7)
    # one degree more is not reproduced
    (coef, _, _), (value, _, _) = (monomials(dofs, fem.order + 1)[-1],
                                   monomials(local, fem.order + 1)[-1])
    assert np.abs(sf.interpolate(coef) - value).max() > 1e-4


def test_kronecker_delta_at_dofs(fem):
    matrix = fem.evaluate(fem.dof_positions, derivatives=0).matrix().toarray()
    np.testing.assert_allclose(matrix, np.eye(fem.n_dofs), atol=1e-12)
    assert fem.interpolating


def test_compact_support(fem):
    disc = fem.discretisation
    points = probe_points(fem)
    sf = fem.evaluate(points, derivatives=1)
    dense = np.abs(sf.matrix().toarray()) + np.abs(sf.matrix("dx").toarray()) \
        + np.abs(sf.matrix("dy").toarray())
    allowed = np.zeros_like(dense, dtype=bool)
    inside = contains(disc, points)
    q, t = np.nonzero(inside)
    allowed[q[:, None], fem.cell_dofs[t]] = True  # dofs of every cell holding the point
    assert np.all(dense[~allowed] == 0.0)
    q, dof = np.nonzero(dense > 1e-14)
    reach = np.linalg.norm(points[q] - fem.dof_positions[dof], axis=1)
    assert reach.max() <= fem.support_radius * (1 + 1e-12)
    assert reach.max() > 0.5 * fem.support_radius


def test_support_radius_and_traits(fem):
    v = fem.discretisation.cell_vertices()
    longest_edge = np.linalg.norm(v - np.roll(v, 1, axis=1), axis=2).max()
    assert fem.support_radius == pytest.approx(longest_edge)
    assert fem.a_min is None and fem.reproduces_degree == fem.order
    assert fem.describe()["order"] == fem.order


def test_cells_hint_matches_location(fem):
    points, cells = points_in_cells(fem.discretisation, 4, seed=5)
    located, lam = fem.locate(points)
    np.testing.assert_array_equal(located, cells)
    assert np.all(lam >= -1e-10)
    np.testing.assert_allclose(np.einsum("qi,qid->qd", lam,
                                         fem.discretisation.cell_vertices()[located]), points)
    a, b = fem.evaluate(points, 2), fem.evaluate(points, 2, cells=cells)
    partial = cells.copy()
    partial[::3] = -1  # QuadratureRule's "no known cell": these are located
    c = fem.evaluate(points, 2, cells=partial)
    for name in ("indices", "values", "gradients", "hessians"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(getattr(c, name), getattr(b, name), rtol=1e-12, atol=1e-12)
    assert partial[0] == -1  # the caller's array is left alone


def test_conforming_across_edges(fem):
    """On a point of an interior edge both neighbouring cells give the same global functions."""
    disc = fem.discretisation
    points = disc.sample_points()
    inside = contains(disc, points)
    shared = np.flatnonzero(inside.sum(axis=1) >= 2)
    first = inside[shared].argmax(axis=1)
    last = inside.shape[1] - 1 - inside[shared][:, ::-1].argmax(axis=1)
    assert np.all(first != last)
    a = fem.evaluate(points[shared], 0, cells=first).matrix().toarray()
    b = fem.evaluate(points[shared], 0, cells=last).matrix().toarray()
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_gradients_and_hessians_match_finite_differences(fem):
    """P1 and P2 are polynomials of degree <= 2 in each cell, so central differences of the
    values and of the gradients have no truncation error, only round-off ~ eps |N| / h: at
    h = 1e-3 of the spacing (the points stay inside their cells, margin 0.1) at most 4e-12 of
    the largest derivative measured over both meshes and orders (1.6e-10 at h = 1e-6)."""
    points, cells = points_in_cells(fem.discretisation, 2, seed=7, margin=0.1)
    h = 1e-3 * fem.discretisation.mean_spacing()
    sf = fem.evaluate(points, 2, cells=cells)
    for d in range(2):
        step = np.zeros(2)
        step[d] = h
        up, down = (fem.evaluate(points + s * step, 1, cells=cells) for s in (1, -1))
        np.testing.assert_array_equal(up.indices, sf.indices)
        fd = (up.values - down.values) / (2 * h)
        np.testing.assert_allclose(sf.gradients[..., d], fd, rtol=0,
                                   atol=2e-11 * np.abs(fd).max())
        fd2 = (up.gradients - down.gradients) / (2 * h)  # d/dx_d of (d/dx, d/dy)
        scale = max(np.abs(fd2).max(), 1.0)
        which = [0, 1] if d == 0 else [1, 2]
        np.testing.assert_allclose(sf.hessians[..., which], fd2, rtol=0, atol=2e-11 * scale)


def test_point_outside_mesh_raises(fem):
    disc = fem.discretisation
    (x0, y0), (x1, y1) = disc.bounds
    inside = probe_points(fem)[:5]
    bad = np.array([[x1 + 0.25, 0.5 * (y0 + y1)]])
    with pytest.raises(ApproximationError, match=r"outside the mesh.*distance 0\.25"):
        fem.evaluate(np.concatenate([inside, bad]))
    with pytest.raises(ApproximationError, match=str(bad[0, 0])):
        fem.locate(bad)
    far = np.array([[x0 - 1e3, y0 - 1e3], [x1 + 1e-3, y1]])
    with pytest.raises(ApproximationError, match="2 point"):
        fem.evaluate(far)
    # a round-off outside the boundary still belongs to the boundary cell
    fem.evaluate(np.array([[x1 * (1 + 1e-15) + 1e-15, 0.5 * (y0 + y1)]]))


def test_bad_cells_hint_and_derivative_order_raise(fem):
    points, cells = points_in_cells(fem.discretisation, 1, seed=2, margin=0.2)
    with pytest.raises(ApproximationError, match="not in its given cell"):
        fem.evaluate(points, cells=(cells + 1) % fem.n_cells)
    with pytest.raises(ApproximationError, match="not a background triangle"):
        fem.evaluate(points[:1], cells=np.array([fem.n_cells]))
    with pytest.raises(ApproximationError, match="not a background triangle"):
        fem.evaluate(points[:1], cells=np.array([-2]))
    with pytest.raises(ApproximationError, match="outside the mesh"):
        fem.evaluate(points[:1] + 1e3, cells=np.array([-1]))
    with pytest.raises(ApproximationError, match="one integer cell index per point"):
        fem.evaluate(points, cells=cells[:-1])
    with pytest.raises(ApproximationError, match="derivatives"):
        fem.evaluate(points, derivatives=3)
    sf = fem.evaluate(points, derivatives=0)
    assert sf.gradients is None and sf.hessians is None
    assert fem.evaluate(points, derivatives=1).hessians is None
    empty = fem.evaluate(np.zeros((0, 2)), derivatives=2)
    assert empty.values.shape == (0, fem.dofs_per_cell)


@pytest.mark.parametrize("mesh", list(MESHES))
def test_p2_dofs_are_vertices_then_edge_midpoints(mesh):
    disc = MESHES[mesh]()
    p1, p2 = FemApproximant(disc, order=1), FemApproximant(disc, order=2)
    n_vertices, n_cells = disc.n_nodes, len(disc.triangles)
    n_edges = n_vertices + n_cells - 1  # Euler, simply connected: V - E + F = 1
    assert p1.n_dofs == n_vertices and p1.cell_dofs.shape == (n_cells, 3)
    assert p2.n_dofs == n_vertices + n_edges and p2.cell_dofs.shape == (n_cells, 6)
    assert len(np.unique(p2.dof_positions, axis=0)) == p2.n_dofs
    np.testing.assert_array_equal(p2.dof_positions[:n_vertices], disc.nodes)
    v = disc.nodes[disc.triangles]
    mids = 0.5 * (v + np.roll(v, -1, axis=1))
    np.testing.assert_allclose(p2.dof_positions[p2.cell_dofs[:, 3:]], mids)
    assert len(np.unique(p2.cell_dofs)) == p2.n_dofs  # every dof is used


def test_location_widens_on_anisotropic_cells(monkeypatch):
    """Thin cells whose nearest centroids are in other rows; check against brute force."""
    disc = rectangle_grid(width=1.0, height=1.0, nx=3, ny=120)
    monkeypatch.setattr(fem_location, "FIRST_CANDIDATES", 1)
    fem = FemApproximant(disc, order=1)
    points = np.random.default_rng(1).random((400, 2))
    cells, lam = fem.locate(points)
    assert np.all(contains(disc, points)[np.arange(len(points)), cells])
    assert np.all(lam.min(axis=1) >= -1e-10)


def l2_interpolation_error(n: int, order: int) -> tuple[float, float]:
    """Mesh size and L2 error of the interpolant of sin(x) cos(y) on an n x n grid of [0, 2]^2."""
    disc = rectangle_grid(width=2.0, height=2.0, nx=n + 1, ny=n + 1)
    fem = FemApproximant(disc, order=order)
    g, w = np.polynomial.legendre.leggauss(5)
    g, w = 0.5 * (g + 1), 0.5 * w  # Gauss on [0, 1]; collapsed to the triangle (Duffy)
    u, v = np.meshgrid(g, g, indexing="ij")
    lam = np.column_stack([1 - u.ravel(), u.ravel() * (1 - v.ravel()), u.ravel() * v.ravel()])
    weight = (w[:, None] * w[None, :] * g[:, None]).ravel() * 2.0  # reference area 1/2
    points = np.einsum("pi,tid->tpd", lam, disc.cell_vertices()).reshape(-1, 2)
    cells = np.repeat(np.arange(len(disc.triangles)), len(weight))
    weights = (weight[None, :] * disc.cell_areas()[:, None]).ravel()

    def exact(x):
        return np.sin(x[:, 0]) * np.cos(x[:, 1])

    error = fem.evaluate(points, 0, cells=cells).interpolate(exact(fem.dof_positions)) \
        - exact(points)
    return 2.0 / n, float(np.sqrt(np.sum(weights * error ** 2)))


@pytest.mark.parametrize("order", [1, 2])
def test_interpolation_error_converges_at_order_plus_one(order):
    """The fitted slope is 1.993 (P1) and 2.993 (P2) measured: the coarsest grid's local rate
    (1.98, 2.98) is the only pre-asymptotic one, and the rest are within 0.005 of theory; 0.03
    allows for that and no more, while a lost order is off by 1."""
    h, err = np.array([l2_interpolation_error(n, order) for n in (4, 8, 16, 32)]).T
    rate = np.polyfit(np.log(h), np.log(err), 1)[0]
    assert rate == pytest.approx(order + 1, abs=0.03)


def test_registered_with_order_schema():
    registry = Registry(make_plugin_manager(entry_points=False, extra=("tensionfield_fem",)))
    spec = registry.get("approximant", "fem")
    assert spec.schema.validate({}) == {"order": None, "degree": None}
    with pytest.raises(ConfigError, match="order"):
        spec.schema.validate({"order": 3})
    with pytest.raises(ConfigError, match="unknown key 'support'"):
        spec.schema.validate({"support": 2.0})
    fem = spec.factory(rectangle_grid(nx=3, ny=3), **spec.schema.validate({"order": 2}))
    assert isinstance(fem, FemApproximant)
    assert fem.name == "fem" and fem.order == 2 and fem.n_dofs == 9 + 16
    # degree is a synonym of order, so configs can swap approximant types
    assert spec.factory(rectangle_grid(nx=3, ny=3), **spec.schema.validate({"degree": 2})).order == 2
    assert spec.factory(rectangle_grid(nx=3, ny=3), **spec.schema.validate({})).order == 1
    with pytest.raises(ConfigError, match="disagree"):
        spec.factory(rectangle_grid(nx=3, ny=3), **spec.schema.validate({"order": 1, "degree": 2}))
    with pytest.raises(ApproximationError, match="order"):
        FemApproximant(rectangle_grid(nx=3, ny=3), order=3)
