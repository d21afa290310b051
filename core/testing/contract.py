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

from functools import lru_cache

import numpy as np

from ..discretisation.kernels.monomials import monomials
from ..errors import ApproximationError
from ..physics.constitutive import FOLD_RULES, gradient_of
from ..plugin_framework.registry import get_registry
from . import import_pytest
from .fixtures import rectangle_grid, rectangle_scattered

pytest = import_pytest(__name__)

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
    """The ``interpolating`` trait is what the basis does at its dof positions.

    An interpolating basis (finite elements, P2 midpoints included) has ``Ψ_I(x_J) = δ_IJ``;
    a non-interpolating one must not (the trait selects the boundary method and how nodal
    values are read, so a basis that interpolates must say so), and its nodal values
    ``Σ_I Ψ_I(x_J) d_I`` are still a partition of unity at the dofs.
    """
    shape = approximant.evaluate(approximant.dof_positions, derivatives=0)
    dense = shape.matrix("values").toarray()
    assert dense.shape == (approximant.n_dofs, approximant.n_dofs)
    err = np.abs(dense - np.eye(approximant.n_dofs)).max()
    if approximant.interpolating:
        assert err < VALUE_TOL, (f"{approximant.name} declares interpolating but Ψ_I(x_J) "
                                 f"differs from δ_IJ by {err:.2e}")
    else:
        assert err > 1e3 * VALUE_TOL, (f"{approximant.name} declares interpolating = False but "
                                       f"Ψ_I(x_J) = δ_IJ to {err:.2e}: declare it interpolating")
        unity = np.abs(dense.sum(axis=1) - 1).max()
        assert unity < VALUE_TOL, (f"{approximant.name}: Σ_I Ψ_I(x_J) - 1 reaches {unity:.2e} "
                                   f"at the dofs")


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
        # no minimum support (a finite-element basis: its support is the mesh's): then no
        # support key may be taken either, since nothing could check it
        taken = {"support", "support_radius"} & set(spec.schema.names())
        assert not taken, (f"{name} has no a_min but takes {', '.join(sorted(taken))}: a "
                           f"support below the minimum would go unchecked")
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


# -- constitutive models ----------------------------------------------------------------------

def random_deformation_gradients(n: int = 20, scale: float = 0.05, seed: int = 0):
    rng = np.random.default_rng(seed)
    return np.eye(2) + scale * rng.standard_normal((n, 2, 2))


def check_tangent_by_finite_differences(model, F, step: float = 1e-6, rtol: float = 1e-5):
    """``A = dP/dF`` against central differences of ``P`` in every component."""
    response = model.evaluate(gradient_of(F))
    fd = np.empty_like(response.tangent)
    for k in range(2):
        for L in range(2):
            dF = np.zeros((2, 2))
            dF[k, L] = step
            plus = model.evaluate(gradient_of(F + dF)).membrane_force
            minus = model.evaluate(gradient_of(F - dF)).membrane_force
            fd[:, :, :, k, L] = (plus - minus) / (2 * step)
    err = np.abs(fd - response.tangent).max() / max(np.abs(response.tangent).max(), 1e-300)
    assert err < rtol, f"{model.name}: tangent differs from finite differences by {err:.2e}"


def coupled_tangent(response, weights) -> np.ndarray:
    """The full ``dP_q/dF_r`` ``(n, 2, 2, n, 2, 2)`` of a response: its pointwise tangent plus,
    if it has one, the cell coupling ``F_q·(w_r/W_c) ΔC_c : sym(F_rᵀ ·)`` (finite kinematics;
    the identity for ``F`` under small)."""
    n = len(response.tangent)
    full = np.zeros((n, 2, 2, n, 2, 2))
    full[np.arange(n), :, :, np.arange(n)] = response.tangent
    cell = response.cell_tangent
    if cell is None:
        return full
    F, local = cell.deformation_gradient, cell.cells
    area = np.bincount(local, weights=weights)
    same = local[:, None] == local[None, :]
    share = np.where(same, weights[None, :] / area[local][:, None], 0.0)       # (q, r)
    strain_map = 0.5 * (np.einsum("rkI,JL->rIJkL", F, np.eye(2))
                        + np.einsum("rkJ,IL->rIJkL", F, np.eye(2)))
    dS = np.einsum("qr,qIJMN,rMNkL->qIJrkL", share, cell.moduli[local], strain_map)
    return full + np.einsum("qiI,qIJrkL->qiJrkL", F, dS)


def check_cell_tangent_by_finite_differences(model, F, cells, weights, step: float = 1e-6,
                                             rtol: float = 1e-5):
    """For a model whose points couple within cells: the full tangent against central
    differences of ``P`` at every point for a perturbation of each point in turn."""
    response = model.evaluate(gradient_of(F), cells=cells, weights=weights)
    full = coupled_tangent(response, weights)
    fd = np.empty_like(full)
    for r in range(len(F)):
        for k in range(2):
            for L in range(2):
                dF = np.zeros_like(F)
                dF[r, k, L] = step
                plus = model.evaluate(gradient_of(F + dF), cells=cells,
                                      weights=weights).membrane_force
                minus = model.evaluate(gradient_of(F - dF), cells=cells,
                                       weights=weights).membrane_force
                fd[:, :, :, r, k, L] = (plus - minus) / (2 * step)
    err = np.abs(fd - full).max() / max(np.abs(full).max(), 1e-300)
    assert err < rtol, f"{model.name}: coupled tangent differs from finite differences by " \
                       f"{err:.2e}"


def check_response_shapes(model, F):
    response = model.evaluate(gradient_of(F))
    n = len(F)
    assert response.membrane_force.shape == (n, 2, 2)
    assert response.tangent.shape == (n, 2, 2, 2, 2)
    for name, field in response.fields.items():
        assert field.values.shape[0] == n, f"{model.name}: field {name} is not per point"
        assert field.quantity in ("stress", "membrane_force", "strain", "length", "angle",
                                  "dimensionless", "flag"), name
    # the solver reads which points may fold over (ConstitutiveModel.fold_rule)
    assert getattr(model, "fold_rule", "relaxed") in FOLD_RULES, \
        f"{model.name}: fold_rule {model.fold_rule!r} is not one of {', '.join(FOLD_RULES)}"


def check_undeformed_state_is_stress_free(model):
    response = model.evaluate(gradient_of(np.eye(2)[None].repeat(3, axis=0)))
    assert np.abs(response.membrane_force).max() < 1e-12, f"{model.name}: stress at F = I"
    assert np.abs(response.tangent).max() > 0, f"{model.name}: zero tangent at F = I"


def random_rotations(n: int, seed: int = 0) -> np.ndarray:
    """Random 3-D rotations ``(n, 3, 3)`` (QR of Gaussian matrices, the sign fixed so that
    the diagonal of R is positive and det = +1)."""
    rng = np.random.default_rng(seed)
    Q, R = np.linalg.qr(rng.standard_normal((n, 3, 3)))
    Q = Q * np.sign(np.diagonal(R, axis1=1, axis2=2))[:, None, :]
    Q[np.linalg.det(Q) < 0, :, 2] *= -1.0
    return Q


def check_spatial_frame_indifference(model, F: np.ndarray, cells=None, weights=None) -> None:
    """The spatial model of a plane one (:class:`~tensionfield.physics.spatial.SpatialModel`):
    an in-plane state ``F (n, 2, 2)`` turned by a random 3-D rotation ``Q`` (``Q [F; 0]``)
    gives the turned response ``Q [P; 0]``, the same energy and the same output fields."""
    from ..physics.spatial import PLANE, SpatialModel

    spatial = SpatialModel(model)
    Q = random_rotations(len(F), seed=3)
    here = model.evaluate(gradient_of(F), cells=cells, weights=weights)
    turned = spatial.evaluate(Q @ (PLANE @ F) - PLANE, cells=cells, weights=weights)
    P = here.membrane_force
    gap = np.abs(Q @ (PLANE @ P) - turned.membrane_force).max()
    assert gap <= 1e-10 * np.abs(P).max(), (
        f"{model.name}: P does not turn with a membrane turned in space (off by {gap:.2e})")
    if here.energy is not None:
        assert np.abs(here.energy - turned.energy).max() <= 1e-10 * np.abs(here.energy).max(), (
            f"{model.name}: the energy changes when the membrane is turned in space")
    for name, field in here.fields.items():
        values, other = np.asarray(field.values), np.asarray(turned.fields[name].values)
        scale = max(float(np.abs(values).max(initial=0.0)), 1e-300)
        if name == "tension_ray_angle":      # a direction: defined up to a half turn
            values, other = np.cos(2 * values), np.cos(2 * other)
        assert np.abs(values - other).max() <= 1e-8 * scale, (
            f"{model.name}: the field {name} changes when the membrane is turned in space")


def spatial_sample(F: np.ndarray, seed: int = 0, out_of_plane: float = 0.3) -> np.ndarray:
    """Spatial gradients ``(n, 3, 2)`` from plane ones: turned by random rotations, then given
    an out-of-plane shear of size ``out_of_plane`` (not a rotation of a plane state)."""
    from ..physics.spatial import PLANE

    rng = np.random.default_rng(seed)
    spatial = random_rotations(len(F), seed) @ (PLANE @ F)
    spatial[:, 2, :] += out_of_plane * rng.uniform(-1.0, 1.0, (len(F), 2))
    return spatial


def check_spatial_tangent_by_finite_differences(model, F3: np.ndarray, cells=None,
                                                weights=None, step: float = 1e-6,
                                                rtol: float = 1e-5) -> None:
    """The spatial tangent ``A (n, 3, 2, 3, 2)`` (with the cell coupling, where the model has
    one, for ``cells`` and ``weights``) against central differences of ``P (n, 3, 2)``."""
    from ..physics.spatial import PLANE, SpatialModel

    spatial = SpatialModel(model)
    response = spatial.evaluate(F3 - PLANE, cells=cells, weights=weights)
    n = len(F3)
    full = np.zeros((n, 3, 2, n, 3, 2))
    full[np.arange(n), :, :, np.arange(n)] = response.tangent
    cell = response.cell_tangent
    if cell is not None:
        F, local = cell.deformation_gradient, cell.cells
        area = np.bincount(local, weights=weights)
        share = np.where(local[:, None] == local[None, :], weights[None, :]
                         / area[local][:, None], 0.0)
        strain_map = 0.5 * (np.einsum("rkI,JL->rIJkL", F, np.eye(2))
                            + np.einsum("rkJ,IL->rIJkL", F, np.eye(2)))
        dS = np.einsum("qr,qIJMN,rMNkL->qIJrkL", share, cell.moduli[local], strain_map)
        full += np.einsum("qiI,qIJrkL->qiJrkL", F, dS)
    fd = np.empty_like(full)
    points = range(n) if cell is not None else [None]
    for r in points:
        for k in range(3):
            for L in range(2):
                dF = np.zeros_like(F3)
                if r is None:
                    dF[:, k, L] = step
                else:
                    dF[r, k, L] = step
                plus = spatial.evaluate(F3 + dF - PLANE, cells=cells,
                                        weights=weights).membrane_force
                minus = spatial.evaluate(F3 - dF - PLANE, cells=cells,
                                         weights=weights).membrane_force
                diff = (plus - minus) / (2 * step)
                if r is None:
                    fd[np.arange(n), :, :, np.arange(n), k, L] = diff
                else:
                    fd[:, :, :, r, k, L] = diff
    if cell is None:
        diagonal = np.arange(n)
        full, fd = full[diagonal, :, :, diagonal], fd[diagonal, :, :, diagonal]
    err = np.abs(fd - full).max() / max(np.abs(full).max(), 1e-300)
    assert err < rtol, (f"{model.name}: the spatial tangent differs from finite differences "
                        f"by {err:.2e}")


class ConstitutiveContract:
    """Contract tests for the ConstitutiveModel the solver builds for ``[material] type = name``
    (each of ``params`` holds the material keys) and, when ``wrinkling`` names a wrinkle model,
    ``[wrinkling] type = wrinkling``; optionally ``kinematics``."""

    name: str = ""
    wrinkling: str | None = None
    params: list[dict] = [{}]
    kinematics: tuple[str, ...] = ("small", "finite")

    def pytest_generate_tests(self, metafunc):
        if "material" in metafunc.fixturenames:
            metafunc.parametrize("material", self.params, ids=[str(i) for i in
                                                              range(len(self.params))])
        if "kinematics_name" in metafunc.fixturenames:
            metafunc.parametrize("kinematics_name", self.kinematics)

    @pytest.fixture
    def model(self, material, kinematics_name):
        from ..physics.constitutive import build_constitutive_model

        registry = get_registry()
        table = {"type": self.name,
                 **registry.get("material", self.name).schema.validate(dict(material),
                                                                        "material")}
        wrinkling = None
        if self.wrinkling is not None:
            spec = registry.get("wrinkle_model", self.wrinkling)
            wrinkling = {"type": self.wrinkling, "residual_stiffness": 0.0, "smoothing": 0.0,
                         **spec.schema.validate({}, "wrinkling")}
        return build_constitutive_model(table, wrinkling, kinematics_name)

    def test_tangent_matches_finite_differences(self, model):
        check_tangent_by_finite_differences(model, random_deformation_gradients())

    def test_response_shapes(self, model):
        check_response_shapes(model, random_deformation_gradients(7))

    def test_undeformed_state(self, model):
        check_undeformed_state_is_stress_free(model)

    def test_tangent_with_cells_matches_finite_differences(self, model):
        """Points grouped in cells (as the solver passes them): the tangent, with any coupling
        between the points of a cell, is the derivative of the membrane forces."""
        F = random_deformation_gradients(9)
        cells = np.array([4, 4, 4, 1, 1, 1, 7, 7, 9])
        weights = np.linspace(0.5, 1.3, 9)
        check_cell_tangent_by_finite_differences(model, F, cells, weights)

    def test_spatial_membrane(self, model, kinematics_name):
        """Turned in space, a plane state gives the turned response; the spatial tangent is
        the derivative of the spatial membrane force (with a cell coupling, where one)."""
        if kinematics_name != "finite":
            return
        F = random_deformation_gradients(9)
        cells, weights = np.array([4, 4, 4, 1, 1, 1, 7, 7, 9]), np.linspace(0.5, 1.3, 9)
        check_spatial_frame_indifference(model, F)
        check_spatial_frame_indifference(model, F, cells, weights)
        check_spatial_tangent_by_finite_differences(model, spatial_sample(F))
        check_spatial_tangent_by_finite_differences(model, spatial_sample(F), cells, weights)


# -- integrators ------------------------------------------------------------------------------

def check_integrator_exactness(integrator, discretisation):
    """The rule integrates monomials of its declared degree exactly over the cells."""
    points, weights, cells = integrator.points(discretisation)
    if getattr(integrator, "nodal", False):
        assert len(points) <= discretisation.n_nodes and np.all(weights > 0)
    else:
        assert np.all((cells >= 0) & (cells < len(discretisation.triangles)))
    area = discretisation.cell_areas().sum()
    assert abs(weights.sum() - area) < 1e-12 * area
    # reference: the degree-5 rule on each cell's 16 sub-triangles (exact up to degree 5)
    from ..discretisation.integration import subdivide_triangles, triangle_points

    fine, _ = subdivide_triangles(discretisation.cell_vertices(), 2)
    ref_points, ref_weights, _ = triangle_points(fine, 7)
    degree = integrator.exact_degree
    z_ref, _ = _scaled(discretisation, ref_points)
    z, _ = _scaled(discretisation, points)
    exact = ref_weights @ monomials(z_ref, degree)
    got = weights @ monomials(z, degree)
    err = np.abs(got - exact).max() / area
    assert err < 1e-12, f"{integrator.name}: degree-{degree} monomials integrated with {err:.2e}"


def check_integration_constraint(integrator, discretisation, approximant, tolerance=1e-12):
    """Assert ``Σ_q w_q ∇Ψ_I(x_q) = ∮ Ψ_I n ds`` (the integrator's boundary rule on every
    boundary edge) for every dof, relative to ``max_I ∮ |Ψ_I| ds``."""
    rule = integrator.prepare(discretisation, approximant)
    n = approximant.n_dofs
    idx = rule.shape.indices.ravel()
    volume = np.stack([np.bincount(idx, weights=(rule.shape.gradients[..., d]
                                                 * rule.weights[:, None]).ravel(), minlength=n)
                       for d in range(2)], axis=1)
    edges = np.arange(len(discretisation.boundary_edges))
    boundary = integrator.boundary_rule(discretisation, approximant, rule, edges)
    shape = approximant.evaluate(boundary.points, derivatives=0)
    bidx = shape.indices.ravel()
    flux = np.stack([np.bincount(bidx, weights=(shape.values * (boundary.weights
                                                                * boundary.normals[:, d])[:, None]
                                                 ).ravel(), minlength=n) for d in range(2)],
                    axis=1)
    scale = np.bincount(bidx, weights=np.abs(shape.values * boundary.weights[:, None]).ravel(),
                        minlength=n).max()
    err = np.abs(volume - flux).max() / scale
    assert err < tolerance, f"{integrator.name}: integration constraint violated by {err:.2e}"


@lru_cache(maxsize=1)
def interpolating_approximant() -> str:
    """The first registered approximant (by name) that is interpolating and reproduces linear
    fields at its default parameters: the basis the integrator contract checks rules with
    (with Gauss cells its gradients integrate exactly).  Chosen by its traits, not by name."""
    registry = get_registry()
    probe = rectangle_grid(1.0, 1.0, 5, 5)
    for name in registry.names("approximant"):
        try:
            approximant = build_approximant(name, probe)
        except Exception:  # a basis that needs parameters to be built is not a candidate
            continue
        if approximant.interpolating and approximant.reproduces_degree >= 1:
            return name
    raise LookupError("no registered approximant is interpolating and reproduces linear fields "
                      "at its defaults: set IntegratorContract.approximant")


class IntegratorContract:
    """Contract tests for one registered integrator; set ``name`` and ``params``, optionally
    ``approximant`` (a registered name and ``approximant_params``: the basis the rules are
    checked with; default :func:`interpolating_approximant`)."""

    name: str = ""
    params: list[dict] = [{}]
    approximant: str | None = None
    approximant_params: dict = {}

    def pytest_generate_tests(self, metafunc):
        if "integrator_params" in metafunc.fixturenames:
            metafunc.parametrize("integrator_params", self.params,
                                 ids=[str(p) for p in self.params])

    @pytest.fixture
    def integrator(self, integrator_params):
        spec = get_registry().get("integrator", self.name)
        return spec.factory(**spec.schema.validate(dict(integrator_params), "integration"))

    @pytest.fixture(params=list(DISCRETISATIONS))
    def discretisation(self, request):
        return DISCRETISATIONS[request.param]()

    @pytest.fixture
    def basis(self, discretisation):
        name = self.approximant or interpolating_approximant()
        return build_approximant(name, discretisation, self.approximant_params)

    def test_exactness(self, integrator, discretisation):
        check_integrator_exactness(integrator, discretisation)

    def test_integration_constraint(self, integrator, discretisation, basis):
        """``Σ_q w_q ∇Ψ_I(x_q) = ∮ Ψ_I n ds`` for every dof, the boundary integral taken with
        the integrator's own boundary rule (P1 shape functions: Gauss cells satisfy it
        exactly, nodal cells by the divergence theorem) — the condition of an exact linear
        patch test."""
        check_integration_constraint(integrator, discretisation, basis)

    def test_rule_carries_shape_functions(self, integrator, discretisation, basis):
        rule = integrator.prepare(discretisation, basis)
        assert rule.shape.n_points == rule.n_points
        assert rule.shape.gradients is not None
