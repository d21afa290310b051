"""The plugin contract, as reusable checks and pytest test classes.

Every registered component must pass these; a third-party plugin author runs the same suite::

    from tensionfield.testing.contract import ApproximantContract

    class TestMyBasis(ApproximantContract):
        name = "my-basis"                # the registered name
        params = [{"degree": 1}, {}]     # parameter sets to check (validated by its schema)

The project's own tests run the classes over every registered component
(``tests/test_contract.py``).  Each ``check_*`` function raises ``AssertionError`` with a message
naming the failing property.
"""

from __future__ import annotations

import numpy as np
import pytest

from ..errors import ApproximationError
from ..kernels.monomials import monomial_exponents, monomials
from ..registry import get_registry
from .fixtures import rectangle_grid, rectangle_scattered

VALUE_TOL = 1e-10


def build_approximant(name: str, discretisation, params: dict | None = None):
    spec = get_registry().get("approximant", name)
    return spec.factory(discretisation, **spec.schema.validate(dict(params or {}), "approximant"))


def interior_points(discretisation, n: int = 200, seed: int = 1) -> np.ndarray:
    """Random points inside the background cells (uniform barycentric sampling)."""
    rng = np.random.default_rng(seed)
    cells = rng.integers(0, len(discretisation.triangles), n)
    r = rng.random((n, 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    v = discretisation.cell_vertices()[cells]
    return v[:, 0] + r[:, :1] * (v[:, 1] - v[:, 0]) + r[:, 1:] * (v[:, 2] - v[:, 0])


def _scaled(discretisation, points):
    lo, hi = discretisation.bounds
    centre, size = 0.5 * (lo + hi), float(np.max(hi - lo))
    return (points - centre) / size, size


def check_partition_of_unity(approximant, points):
    shape = approximant.evaluate(points, derivatives=1)
    total = shape.values.sum(axis=1)
    err = np.abs(total - 1).max()
    assert err < VALUE_TOL, f"{approximant.name}: Σ Ψ_I - 1 reaches {err:.2e}"
    gsum = np.abs(shape.gradients.sum(axis=1)).max() * approximant.support_radius
    assert gsum < 1e2 * VALUE_TOL, f"{approximant.name}: Σ ∇Ψ_I (scaled) reaches {gsum:.2e}"


def check_reproduction(approximant, discretisation, points):
    """Σ Ψ_I q(x_I) = q(x) and Σ D^β Ψ_I q(x_I) = D^β q(x) for every monomial q up to the degree."""
    p = approximant.reproduces_degree
    order = min(approximant.max_derivative_order, 2)
    shape = approximant.evaluate(points, derivatives=order)
    zn, size = _scaled(discretisation, approximant.dof_positions)
    zx, _ = _scaled(discretisation, points)
    nodal = monomials(zn, p)                                  # (n_dofs, m)
    exact = monomials(zx, p)
    got = np.einsum("qa,qam->qm", shape.values, nodal[shape.indices])
    err = np.abs(got - exact).max()
    assert err < VALUE_TOL, f"{approximant.name}: degree-{p} reproduction error {err:.2e}"
    for d, beta in enumerate([(1, 0), (0, 1)]):
        exact_d = monomials(zx, p, beta) / size
        got_d = np.einsum("qa,qam->qm", shape.gradients[..., d], nodal[shape.indices])
        err = np.abs(got_d - exact_d).max() / max(1.0, np.abs(exact_d).max())
        tol = 1e3 * VALUE_TOL
        assert err < tol, f"{approximant.name}: d/d{'xy'[d]} reproduction error {err:.2e}"
    if order >= 2 and shape.hessians is not None:
        for c, beta in enumerate([(2, 0), (1, 1), (0, 2)]):
            exact_h = monomials(zx, p, beta) / size**2
            got_h = np.einsum("qa,qam->qm", shape.hessians[..., c], nodal[shape.indices])
            err = np.abs(got_h - exact_h).max() / max(1.0, np.abs(exact_h).max())
            assert err < 1e5 * VALUE_TOL, (f"{approximant.name}: second-derivative {beta} "
                                           f"reproduction error {err:.2e}")


def check_compact_support(approximant, points):
    shape = approximant.evaluate(points, derivatives=1)
    dist = np.linalg.norm(points[:, None, :] - approximant.dof_positions[shape.indices], axis=2)
    live = (np.abs(shape.values) > 0) | (np.abs(shape.gradients).sum(axis=2) > 0)
    worst = dist[live].max(initial=0.0)
    assert worst <= approximant.support_radius * (1 + 1e-9), (
        f"{approximant.name}: a shape function is non-zero at distance {worst:.6g} beyond its "
        f"support radius {approximant.support_radius:.6g}")
    dense = shape.matrix("values").toarray()
    far = np.linalg.norm(points[:, None, :] - approximant.dof_positions[None], axis=2)
    outside = far > approximant.support_radius * (1 + 1e-9)
    assert np.all(dense[outside] == 0), f"{approximant.name}: non-zero outside the support"


def check_interpolation(approximant):
    shape = approximant.evaluate(approximant.dof_positions, derivatives=0)
    dense = shape.matrix("values").toarray()
    err = np.abs(dense - np.eye(approximant.n_dofs)).max()
    if approximant.interpolating:
        assert err < VALUE_TOL, f"{approximant.name} declares interpolating but Ψ_I(x_J) ≠ δ_IJ"


def check_traits(approximant, name):
    assert approximant.name == name, f"registered as {name!r} but name is {approximant.name!r}"
    assert isinstance(approximant.reproduces_degree, int) and approximant.reproduces_degree >= 0
    assert approximant.support_radius > 0
    assert approximant.dof_positions.shape == (approximant.n_dofs, 2)
    info = approximant.describe()
    assert info["name"] == name


def check_a_min_error(name, discretisation, params):
    spec = get_registry().get("approximant", name)
    resolved = spec.schema.validate(dict(params or {}), "approximant")
    approximant = spec.factory(discretisation, **resolved)
    if approximant.a_min is None:
        return
    assert approximant.support_radius >= approximant.a_min * (1 - 1e-12)
    if "support_radius" in resolved:
        too_small = dict(resolved, support_radius=0.5 * approximant.a_min)
        with pytest.raises(ApproximationError, match="a_min"):
            spec.factory(discretisation, **too_small)
    if "support" in resolved:
        with pytest.raises(ApproximationError, match="a_min"):
            spec.factory(discretisation, **dict(resolved, support=0.5, support_radius=None))


def check_outside_point(approximant, discretisation):
    lo, hi = discretisation.bounds
    far = np.array([hi + 10 * (hi - lo) + approximant.support_radius])
    with pytest.raises(ApproximationError):
        approximant.evaluate(far)


DISCRETISATIONS = {
    "grid": lambda: rectangle_grid(2.0, 1.0, 13, 7, origin=(-1.0, 0.5)),
    "scattered": lambda: rectangle_scattered(2.0, 1.0, n=90, seed=3, boundary_per_side=10),
}


class ApproximantContract:
    """Parametrised contract tests for one approximant; subclass and set ``name``, ``params``."""

    name: str = ""
    params: list[dict] = [{}]

    @pytest.fixture(params=list(DISCRETISATIONS))
    def discretisation(self, request):
        return DISCRETISATIONS[request.param]()

    def pytest_generate_tests(self, metafunc):
        if "parameters" in metafunc.fixturenames:
            metafunc.parametrize("parameters", self.params,
                                 ids=[",".join(f"{k}={v}" for k, v in p.items()) or "defaults"
                                      for p in self.params])

    @pytest.fixture
    def approximant(self, discretisation, parameters):
        return build_approximant(self.name, discretisation, parameters)

    def test_traits(self, approximant):
        check_traits(approximant, self.name)

    def test_partition_of_unity(self, approximant, discretisation):
        check_partition_of_unity(approximant, interior_points(discretisation))

    def test_reproduction(self, approximant, discretisation):
        check_reproduction(approximant, discretisation, interior_points(discretisation))

    def test_compact_support(self, approximant, discretisation):
        check_compact_support(approximant, interior_points(discretisation, 60))

    def test_interpolation_flag(self, approximant):
        check_interpolation(approximant)

    def test_a_min_error(self, discretisation, parameters):
        check_a_min_error(self.name, discretisation, parameters)

    def test_outside_point(self, approximant, discretisation):
        check_outside_point(approximant, discretisation)
