"""The contract of membrane materials and wrinkle models, as checks and pytest test classes.

Every registered material and wrinkle model must pass these; a third-party plugin author runs
the same suite::

    from tensionfield.testing.membranes import MaterialContract, WrinkleModelContract

    class TestMyFabric(MaterialContract):
        name = "my-fabric"              # the registered material; params: its spec's example

    class TestMyWrinkles(WrinkleModelContract):
        name = "my-wrinkles"            # relaxes every registered material at its example

The project's own tests run the classes over every registered material and wrinkle model
(``tests/test_contract.py``).  Each ``check_*`` raises ``AssertionError`` with a message that
says what failed.  Finite differences are
judged by their order, not by a fixed tolerance: central differences converge at second order,
so halving the step must divide the error by about 4 until round-off (``~ eps |value| / h``)
is reached, while a wrong derivative stalls at its error.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..physics.constitutive import (TAUT, WRINKLED, build_constitutive_model, gradient_of,
                                    green_strain)
from ..plugin_framework.registry import get_registry
from . import import_pytest
from .contract import (check_cell_tangent_by_finite_differences, check_response_shapes,
                       check_spatial_frame_indifference,
                       check_spatial_tangent_by_finite_differences,
                       check_tangent_by_finite_differences,
                       check_undeformed_state_is_stress_free, spatial_sample)

pytest = import_pytest(__name__)

EPS = np.finfo(float).eps


def symmetric_unit(K: int, L: int) -> np.ndarray:
    """``sym(e_K ⊗ e_L)``: the perturbation of E along the component ``KL``."""
    D = np.zeros((2, 2))
    D[K, L] += 0.5
    D[L, K] += 0.5
    return D


def finite_difference_tangent(response: Callable, E: np.ndarray, h: float) -> np.ndarray:
    """``(S(E + h D) − S(E − h D)) / 2h`` for ``D = sym(e_K ⊗ e_L)``: ``C_IJKL`` of a tangent
    with the minor symmetries; ``response(E)`` returns anything with ``second_piola``."""
    out = np.empty(E.shape + (2, 2))
    for K in range(2):
        for L in range(2):
            D = h * symmetric_unit(K, L)
            out[..., K, L] = (response(E + D).second_piola
                              - response(E - D).second_piola) / (2 * h)
    return out


def finite_difference_stress(response: Callable, E: np.ndarray, h: float) -> np.ndarray:
    """``(W(E + h D) − W(E − h D)) / 2h``: ``S_KL`` for a symmetric ``S = ∂W/∂E``."""
    out = np.empty(E.shape)
    for K in range(2):
        for L in range(2):
            D = h * symmetric_unit(K, L)
            out[:, K, L] = (response(E + D).energy - response(E - D).energy) / (2 * h)
    return out


def check_second_order(exact: np.ndarray, differences: Callable[[float], np.ndarray], h: float,
                       what: str) -> tuple[float, float]:
    """Central differences at ``h`` and ``h/2`` approach ``exact`` at second order (the finer
    error at most a third of the coarser) or lie within a hundred times round-off.  Returns the
    two errors."""
    coarse = float(np.abs(exact - differences(h)).max())
    fine = float(np.abs(exact - differences(h / 2)).max())
    roundoff = 100 * EPS / (h / 2) * float(np.abs(exact).max())
    assert fine <= max(coarse / 3, roundoff), (
        f"{what}: central differences do not converge to it (error {coarse:.3e} at h = {h:g}, "
        f"{fine:.3e} at h/2; round-off {roundoff:.1e})")
    return coarse, fine


def check_material(material, F: np.ndarray, h: float = 1e-3) -> None:
    """The material contract at deformation gradients ``F (n, 2, 2)``: ``∂S/∂E`` and
    ``S = ∂W/∂E`` against central differences, the minor and major symmetries of the tangent,
    frame indifference (``F → QF`` leaves ``W`` and ``S`` alone) and zero stress at rest."""
    E = green_strain(F)
    here = material.response(E)
    check_second_order(here.material_tangent,
                       lambda step: finite_difference_tangent(material.response, E, step), h,
                       f"{material.name} tangent dS/dE")
    check_second_order(here.second_piola,
                       lambda step: finite_difference_stress(material.response, E, step), h,
                       f"{material.name} stress dW/dE")
    C = here.material_tangent
    for axes, kind in (((0, 2, 1, 3, 4), "minor (IJ)"), ((0, 1, 2, 4, 3), "minor (KL)"),
                       ((0, 3, 4, 1, 2), "major")):
        gap = np.abs(C - C.transpose(axes)).max()
        assert gap <= 10 * EPS * np.abs(C).max(), f"{material.name} tangent lacks {kind} symmetry"
    angles = np.linspace(0.1, 6.0, len(F))
    Q = np.stack([[np.cos(angles), -np.sin(angles)], [np.sin(angles), np.cos(angles)]])
    turned = material.response(green_strain(np.einsum("ijn,njk->nik", Q, F)))
    for field in ("energy", "second_piola"):
        a, b = getattr(here, field), getattr(turned, field)
        assert np.abs(a - b).max() <= 100 * EPS * np.abs(a).max(), (
            f"{material.name} {field} changes under a rigid rotation of the deformed membrane")
    rest = material.response(np.zeros((1, 2, 2)))
    assert np.all(rest.second_piola == 0.0) and np.all(rest.energy == 0.0), (
        f"{material.name} is stressed at rest")


def check_relaxed(result, F: np.ndarray, scale: float, slack: bool = True) -> None:
    """A relaxed state at ``F``: nothing is carried across the wrinkles, ``σ n1 = 0`` in the
    current configuration (``n1 ⊥ F M``, ``M`` the reference tension ray), and with the slack
    extension no principal stress is compressive.  ``scale`` is the stress scale (a modulus
    times the thickness times a strain) against which 1e-12 counts as zero."""
    S = result.second_piola
    relaxed = result.state != TAUT
    current_ray = np.einsum("nij,nj->ni", F, result.major_direction)
    normal = np.stack([-current_ray[:, 1], current_ray[:, 0]], -1)
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    cauchy_force = np.einsum("niI,nIJ,njJ->nij", F, S, F) / np.linalg.det(F)[:, None, None]
    across = np.linalg.norm(np.einsum("nij,nj->ni", cauchy_force, normal), axis=1)[relaxed]
    assert across.size == 0 or across.max() <= 1e-12 * scale, (
        f"a relaxed state carries {across.max():.3e} across its wrinkles")
    if slack:
        minor = np.linalg.eigvalsh(cauchy_force)[:, 0]
        assert minor.min() >= -1e-12 * scale, (
            f"a relaxed state keeps a compressive principal stress {minor.min():.3e}")


# -- the ConstitutiveModel a material or a wrinkle model makes ---------------------------------

def rotation(angles: np.ndarray) -> np.ndarray:
    """Rotations ``(n, 2, 2)`` by ``angles``."""
    c, s = np.cos(angles), np.sin(angles)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def membrane_states_sample(n: int = 24, seed: int = 0, rotated: bool = True) -> np.ndarray:
    """Deformation gradients ``R V diag(λ1, λ2) Vᵀ`` (random rotations) of which a third are
    stretched both ways (taut), a third stretched one way and contracted across (wrinkled for
    an isotropic sheet) and a third contracted both ways (slack).  ``rotated=False``: ``R = I``
    (small kinematics, whose strain a finite rotation would swamp)."""
    rng = np.random.default_rng(seed)
    k = n // 3
    # the principal stretches kept apart (a ray near equal principal strains is nearly
    # undetermined, and the β-continuous energy has a kink there where slack)
    major = np.concatenate([rng.uniform(1.04, 1.08, 2 * k), rng.uniform(0.95, 0.99, n - 2 * k)])
    minor = np.concatenate([rng.uniform(1.005, 1.03, k), rng.uniform(0.85, 0.97, k),
                            rng.uniform(0.85, 0.92, n - 2 * k)])
    R, V = rotation(rng.uniform(-np.pi, np.pi, n)), rotation(rng.uniform(-np.pi, np.pi, n))
    U = V @ (np.stack([minor, major], -1)[:, :, None] * np.swapaxes(V, 1, 2))
    return R @ U if rotated else U


def check_energy_consistency(model, F: np.ndarray, h: float = 1e-4) -> None:
    """``P = ∂W/∂F``: the membrane force is the gradient of the model's stored energy (the
    solver's merit), judged by second-order convergence of central differences."""
    response = model.evaluate(gradient_of(F))
    assert response.energy is not None, f"{model.name}: no energy (the Newton merit)"

    def differences(step):
        out = np.empty_like(response.membrane_force)
        for k in range(2):
            for L in range(2):
                dF = np.zeros((2, 2))
                dF[k, L] = step
                out[:, k, L] = (model.evaluate(gradient_of(F + dF)).energy
                                - model.evaluate(gradient_of(F - dF)).energy) / (2 * step)
        return out

    check_second_order(response.membrane_force, differences, h, f"{model.name} force dW/dF")
    density = model.energy_density(gradient_of(F))
    assert np.abs(density - response.energy).max() <= 1e-12 * np.abs(response.energy).max() \
        + 1e-300, f"{model.name}: energy_density differs from the response's energy"


def check_model_frame_indifference(model, F: np.ndarray) -> None:
    """``F → QF`` (finite kinematics): ``P → QP``, the energy and the states unchanged."""
    Q = rotation(np.linspace(0.3, 5.9, len(F)))
    here, turned = model.evaluate(gradient_of(F)), model.evaluate(gradient_of(Q @ F))
    P = here.membrane_force
    gap = np.abs(Q @ P - turned.membrane_force).max()
    assert gap <= 1e-10 * np.abs(P).max(), (
        f"{model.name}: P does not rotate with the deformed membrane (off by {gap:.2e})")
    assert np.abs(here.energy - turned.energy).max() <= 1e-10 * np.abs(here.energy).max(), (
        f"{model.name}: the energy changes under a rigid rotation")
    if "state" in here.fields:
        assert np.array_equal(here.fields["state"].values, turned.fields["state"].values), (
            f"{model.name}: states change under a rigid rotation")


def check_relaxed_model(model, F: np.ndarray, scale: float, slack_carries_nothing: bool = True,
                        tolerance: float = 1e-10) -> None:
    """A wrinkle model's response at ``F``: where wrinkled or slack, nothing is carried across
    the wrinkles (the Cauchy membrane force ``σ = P Fᵀ / J`` has ``σ n1 = 0``, ``n1 ⊥ F M``,
    ``M`` the reported reference tension ray); no principal stress is compressive where
    wrinkled, nor where slack if the model says slack carries nothing.  ``scale`` is the force
    scale (of the unrelaxed law) against which ``tolerance`` counts."""
    response = model.evaluate(gradient_of(F))
    state = np.asarray(response.fields["state"].values)
    angle = np.asarray(response.fields["tension_ray_angle"].values)
    Fk = F if model.kinematics == "finite" else np.broadcast_to(np.eye(2), F.shape)
    sigma = np.einsum("niJ,njJ->nij", response.membrane_force, Fk) / np.linalg.det(Fk)[:, None,
                                                                                         None]
    ray = np.einsum("nij,nj->ni", Fk, np.stack([np.cos(angle), np.sin(angle)], -1))
    normal = np.stack([-ray[:, 1], ray[:, 0]], -1) / np.linalg.norm(ray, axis=1)[:, None]
    relaxed = state != TAUT
    across = np.linalg.norm(np.einsum("nij,nj->ni", sigma, normal), axis=1)[relaxed]
    assert across.size == 0 or across.max() <= tolerance * scale, (
        f"{model.name}: a relaxed point carries {across.max():.3e} across its wrinkles")
    minor = np.linalg.eigvalsh(0.5 * (sigma + np.swapaxes(sigma, 1, 2)))[:, 0]
    checked = relaxed if slack_carries_nothing else state == WRINKLED
    assert not checked.any() or minor[checked].min() >= -tolerance * scale, (
        f"{model.name}: a relaxed point keeps a compressive principal stress "
        f"{minor[checked].min():.3e}")


def check_taut_points_keep_the_material(model, plain, F: np.ndarray) -> None:
    """Where the wrinkle model reports taut, its force is the plain material's."""
    response = model.evaluate(gradient_of(F))
    taut = np.asarray(response.fields["state"].values) == TAUT
    P, P0 = response.membrane_force[taut], plain.evaluate(gradient_of(F)).membrane_force[taut]
    assert taut.any(), f"{model.name}: no taut point in the sample"
    gap = np.abs(P - P0).max()
    assert gap <= 1e-12 * np.abs(P0).max(), (
        f"{model.name}: a taut point's force differs from the material's by {gap:.2e}")


def check_uniform_cells_are_pointwise(model, F: np.ndarray) -> None:
    """Cells whose points share one deformation gradient respond as the points do alone (a
    cell-uniform relaxation of a uniform cell is the pointwise one)."""
    pointwise = model.evaluate(gradient_of(F)).membrane_force
    repeated = np.repeat(F, 3, axis=0)
    cells = np.repeat(np.arange(len(F)), 3)
    weights = np.tile([0.2, 0.5, 0.3], len(F))
    grouped = model.evaluate(gradient_of(repeated), cells=cells, weights=weights).membrane_force
    gap = np.abs(grouped - np.repeat(pointwise, 3, axis=0)).max()
    assert gap <= 1e-10 * np.abs(pointwise).max(), (
        f"{model.name}: uniform cells differ from the pointwise response by {gap:.2e}")


def check_spatial_membrane(model, F: np.ndarray) -> None:
    """The spatial model of ``model`` (issue 29): frame indifference in 3-D, pointwise and in
    cells, and its tangent against finite differences, pointwise and in cells."""
    cells, weights = np.array([4, 4, 4, 1, 1, 1, 7, 7, 9]), np.linspace(0.5, 1.3, 9)
    check_spatial_frame_indifference(model, F)
    check_spatial_frame_indifference(model, F, cells, weights)
    spatial = spatial_sample(F, seed=2, out_of_plane=0.05)
    check_spatial_tangent_by_finite_differences(model, spatial)
    check_spatial_tangent_by_finite_differences(model, spatial, cells, weights)


def material_model(material: str, params: dict, kinematics: str, wrinkle_model=None,
                   options: dict | None = None):
    """The ConstitutiveModel the solver builds for ``[material] type = material`` (its
    ``params`` validated by its schema) and ``[wrinkling] type = wrinkle_model``."""
    registry = get_registry()
    table = {"type": material,
             **registry.get("material", material).schema.validate(dict(params), "material")}
    wrinkling = None
    if wrinkle_model is not None:
        spec = registry.get("wrinkle_model", wrinkle_model)
        wrinkling = {"type": wrinkle_model, "residual_stiffness": 0.0, "smoothing": 0.0,
                     **spec.schema.validate(dict(options or {}), "wrinkling")}
    return build_constitutive_model(table, wrinkling, kinematics)


def _example(name: str) -> dict:
    return dict(get_registry().get("material", name).example)


def check_capabilities(material, E: np.ndarray) -> None:
    """Assert that ``material`` satisfies :class:`MembraneMaterial` and that each capability it
    declares is one the core defines and holds at Green strains ``E``."""
    from ..physics.constitutive import isotropic_tensor, plane_stress_moduli
    from ..physics.material_protocol import CAPABILITIES, ISOTROPIC_SVK, MembraneMaterial

    assert isinstance(material, MembraneMaterial), \
        f"{material!r} lacks a member of the material protocol (name, thickness, response)"
    declared = frozenset(getattr(material, "capabilities", ()) or ())
    unknown = declared - set(CAPABILITIES)
    assert not unknown, f"{material.name}: unknown capabilities {sorted(unknown)}"
    if ISOTROPIC_SVK in declared:
        moduli = material.thickness * isotropic_tensor(
            *plane_stress_moduli(material.youngs_modulus, material.poisson_ratio))
        r = material.response(E)
        S = np.einsum("IJKL,nKL->nIJ", moduli, E)
        scale = np.abs(S).max()
        assert np.abs(r.second_piola - S).max() <= 1e-12 * scale, \
            f"{material.name} declares {ISOTROPIC_SVK!r} and its stress is not that law's"
        assert np.abs(r.energy - 0.5 * np.einsum("nIJ,nIJ->n", S, E)).max() <= 1e-12 * scale


def check_wrinkle_model_interface(model) -> None:
    """Assert that ``model`` has the members of
    :class:`~tensionfield.physics.material_protocol.WrinkleModel` that the solver reads, and of
    the smoothed energy both members or neither (:class:`SmoothedWrinkleModel`)."""
    from ..physics.constitutive import FOLD_RULES
    from ..physics.material_protocol import WrinkleModel

    missing = [m for m in ("name", "kinematics", "fold_rule", "is_linear", "evaluate",
                           "energy_density", "strain") if not hasattr(model, m)]
    assert not missing and isinstance(model, WrinkleModel), \
        f"{model!r} lacks {', '.join(missing)} of the wrinkle-model interface"
    assert model.kinematics in ("small", "finite"), f"{model.name}: kinematics {model.kinematics!r}"
    assert model.fold_rule in FOLD_RULES, f"{model.name}: fold_rule {model.fold_rule!r}"
    has = [hasattr(model, m) for m in ("smoothing", "configured_smoothing")]
    assert has[0] == has[1], (f"{model.name}: has one of smoothing and configured_smoothing; "
                              f"the continuation needs both or neither")
    if all(has):
        assert model.smoothing == model.configured_smoothing >= 0.0, \
            f"{model.name}: built with smoothing {model.smoothing!r} != configured " \
            f"{model.configured_smoothing!r}"
    energy = getattr(model, "residual_energy", "taut")
    from ..output.results import NO_RESIDUAL_ENERGY

    assert isinstance(energy, str) and energy and energy.isprintable() and " " not in energy \
        and energy != NO_RESIDUAL_ENERGY, \
        f"{model.name}: residual_energy {energy!r} must be one word other than " \
        f"{NO_RESIDUAL_ENERGY!r} (it is a CF flag meaning beside the exact energy's)"


class MaterialContract:
    """Contract tests for one registered material; set ``name``, optionally ``params`` (a
    list of parameter sets; default: the spec's example) and ``invalid`` (overrides of the
    first parameter set that the record must refuse with ``ValueError``)."""

    name: str = ""
    params: list[dict] | None = None
    invalid: list[dict] = []
    kinematics: tuple[str, ...] = ("small", "finite")

    def pytest_generate_tests(self, metafunc):
        params = self.params if self.params is not None else [_example(self.name)]
        if "material_params" in metafunc.fixturenames:
            metafunc.parametrize("material_params", params,
                                 ids=[str(i) for i in range(len(params))])
        if "kinematics_name" in metafunc.fixturenames:
            metafunc.parametrize("kinematics_name", self.kinematics)
        if "invalid_params" in metafunc.fixturenames:
            metafunc.parametrize("invalid_params", self.invalid or [None],
                                 ids=[",".join(map(str, p)) for p in self.invalid] or ["none"])

    @pytest.fixture
    def sample(self, kinematics_name):
        return lambda n, seed=0: membrane_states_sample(n, seed, kinematics_name == "finite")

    @pytest.fixture
    def record(self, material_params):
        spec = get_registry().get("material", self.name)
        return spec.factory(**spec.schema.validate(dict(material_params), "material"))

    @pytest.fixture
    def model(self, material_params, kinematics_name):
        return material_model(self.name, material_params, kinematics_name)

    def test_record(self, record):
        assert record.name == self.name, f"registered as {self.name!r}, record says " \
                                         f"{record.name!r}"
        assert record.thickness > 0
        description = get_registry().get("material", self.name).description
        assert description, f"{self.name}: no description"

    def test_kernel(self, record):
        """FD tangent and energy gradient, tangent symmetries, frame indifference, rest."""
        check_material(record, membrane_states_sample(30, seed=4))

    def test_declared_capabilities_hold(self, record):
        """The record satisfies the material protocol, and a capability it declares is true
        of it (a wrinkle model trusts it to take a closed form)."""
        check_capabilities(record, membrane_states_sample(12, seed=5))

    def test_model_tangent(self, model, sample):
        check_tangent_by_finite_differences(model, sample(12))

    def test_model_shapes_and_rest(self, model, sample):
        check_response_shapes(model, sample(7))
        check_undeformed_state_is_stress_free(model)

    def test_model_energy(self, model, sample):
        check_energy_consistency(model, sample(12))

    def test_spatial_membrane(self, model, sample, kinematics_name):
        """In space: turned plane states give the turned response, and the spatial tangent is
        the derivative of the spatial membrane force."""
        if kinematics_name == "finite":
            check_spatial_membrane(model, sample(9, 6))

    def test_invalid_parameters_are_refused(self, invalid_params):
        if invalid_params is None:
            return
        params = self.params[0] if self.params else _example(self.name)
        spec = get_registry().get("material", self.name)
        with pytest.raises(ValueError, match="|".join(invalid_params)):
            spec.factory(**spec.schema.validate({**params, **invalid_params}, "material"))


class WrinkleModelContract:
    """Contract tests for one registered wrinkle model over every registered material (at
    its example parameters) under both kinematics; set ``name``, optionally ``options`` (its
    own ``[wrinkling]`` keys)."""

    name: str = ""
    options: dict = {}
    kinematics: tuple[str, ...] = ("small", "finite")

    def pytest_generate_tests(self, metafunc):
        if "material_name" in metafunc.fixturenames:
            metafunc.parametrize("material_name", get_registry().names("material"))
        if "kinematics_name" in metafunc.fixturenames:
            metafunc.parametrize("kinematics_name", self.kinematics)

    @pytest.fixture
    def sample(self, kinematics_name):
        return lambda n, seed=0: membrane_states_sample(n, seed, kinematics_name == "finite")

    @pytest.fixture
    def spec(self):
        return get_registry().get("wrinkle_model", self.name)

    @pytest.fixture
    def model(self, material_name, kinematics_name):
        return material_model(material_name, _example(material_name), kinematics_name,
                              self.name, self.options)

    @pytest.fixture
    def plain(self, material_name, kinematics_name):
        return material_model(material_name, _example(material_name), kinematics_name)

    def test_tangent(self, model, sample):
        check_tangent_by_finite_differences(model, sample(12))

    def test_tangent_with_cells(self, model, sample):
        """Points grouped in cells: the tangent, with the cell coupling of a cell-uniform
        relaxation, is the derivative of the membrane forces."""
        F = sample(9, 1)
        cells = np.array([4, 4, 4, 1, 1, 1, 7, 7, 9])
        check_cell_tangent_by_finite_differences(model, F, cells, np.linspace(0.5, 1.3, 9))

    def test_shapes_and_rest(self, model, sample):
        check_response_shapes(model, sample(7))
        check_undeformed_state_is_stress_free(model)
        assert "state" in model.evaluate(gradient_of(sample(3))).fields

    def test_energy(self, model, sample):
        check_energy_consistency(model, sample(12))

    def test_frame_indifference(self, model, sample, kinematics_name):
        if kinematics_name == "finite":
            check_model_frame_indifference(model, sample(12))

    def test_relaxation(self, model, sample, plain, spec):
        """No compression and nothing across the wrinkles, where the model relaxes."""
        F = sample(30, 2)
        states = np.asarray(model.evaluate(gradient_of(F)).fields["state"].values)
        assert (states == WRINKLED).any(), f"{self.name}: no wrinkled point in the sample"
        if spec.relaxes:
            scale = np.abs(plain.evaluate(gradient_of(F)).membrane_force).max()
            check_relaxed_model(model, F, scale, spec.slack_carries_nothing)

    def test_taut_points_keep_the_material(self, model, sample, plain):
        check_taut_points_keep_the_material(model, plain, sample(30, 3))

    def test_uniform_cells(self, model, sample):
        check_uniform_cells_are_pointwise(model, sample(9, 5))

    def test_spatial_membrane(self, model, sample, kinematics_name):
        """In space (``F`` 3 × 2, issue 29's kinematics): turned plane states give the turned
        response, and the spatial tangent (with its cell coupling) is the derivative of the
        spatial membrane force."""
        if kinematics_name == "finite":
            check_spatial_membrane(model, sample(9, 6))

    def test_interface(self, model):
        """The members the solver reads (fold_rule, strain, smoothing, ...)."""
        check_wrinkle_model_interface(model)
