"""The plugin contract's checks fail where they should (tensionfield.testing tests what it
claims): a basis whose ``interpolating`` trait is false to what it does is caught either way."""

from __future__ import annotations

import pytest

from tensionfield.testing.contract import DISCRETISATIONS, build_approximant, check_interpolation


class Declared:
    """An approximant with its ``interpolating`` trait replaced (all else delegated)."""

    def __init__(self, approximant, interpolating: bool):
        self._inner, self.interpolating = approximant, interpolating

    def __getattr__(self, name):
        return getattr(self._inner, name)


@pytest.mark.parametrize("layout", list(DISCRETISATIONS))
@pytest.mark.parametrize("name,params,interpolates", [
    ("fem", {"order": 1}, True), ("fem", {"order": 2}, True),
    ("mls", {}, False), ("rkpm", {}, False), ("erkm", {}, False),
])
def test_interpolation_check_catches_a_false_trait(layout, name, params, interpolates):
    approximant = build_approximant(name, DISCRETISATIONS[layout](), params)
    assert approximant.interpolating is interpolates
    check_interpolation(approximant)                       # the true trait passes
    with pytest.raises(AssertionError, match="declares interpolating"):
        check_interpolation(Declared(approximant, not interpolates))


# -- the membrane checks (tensionfield.testing.membranes) catch what they claim ---------------

import attrs  # noqa: E402
import numpy as np  # noqa: E402

from tensionfield.physics.constitutive import gradient_of  # noqa: E402

from tensionfield.testing.membranes import (check_energy_consistency,  # noqa: E402
                                            check_model_frame_indifference,
                                            check_relaxed_model,
                                            check_taut_points_keep_the_material,
                                            check_uniform_cells_are_pointwise, material_model,
                                            membrane_states_sample)

ORTHO = {"youngs_modulus_1": 120.0, "youngs_modulus_2": 30.0, "shear_modulus_12": 15.0,
         "poisson_ratio_12": 0.35, "angle_deg": 25.0}


class Altered:
    """A model whose responses are passed through ``change(H, response)``."""

    def __init__(self, model, change):
        self._inner, self._change = model, change

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def evaluate(self, H, state=None, cells=None, weights=None):
        return self._change(H, self._inner.evaluate(H, cells=cells, weights=weights))


@pytest.mark.parametrize("material", ["linear-elastic", "orthotropic"])
def test_relaxation_check_catches_an_unrelaxed_model(material):
    """The plain law with the states classified (``none``) carries compression across its
    wrinkles: the check that passes slack-extended fails it."""
    params = ORTHO if material == "orthotropic" else {"youngs_modulus": 100.0,
                                                       "poisson_ratio": 0.3}
    F = membrane_states_sample(30, seed=2)
    relaxed = material_model(material, params, "finite", "slack-extended")
    plain = material_model(material, params, "finite", "none")
    scale = np.abs(plain.evaluate(gradient_of(F)).membrane_force).max()
    check_relaxed_model(relaxed, F, scale)
    with pytest.raises(AssertionError, match="across its wrinkles"):
        check_relaxed_model(plain, F, scale)


def test_energy_and_frame_checks_catch_wrong_models():
    model = material_model("neo-hookean", {"shear_modulus": 2.0}, "finite", "slack-extended")
    F = membrane_states_sample(12)
    check_energy_consistency(model, F)
    check_model_frame_indifference(model, F)
    scaled = Altered(model, lambda F, r: attrs.evolve(r, energy=1.01 * r.energy))
    with pytest.raises(AssertionError, match="force dW/dF"):
        check_energy_consistency(scaled, F)
    # a force that ignores the rotation of the deformed membrane (P = S, not F S)
    unrotated = Altered(model, lambda H, r: attrs.evolve(
        r, membrane_force=np.linalg.solve(np.eye(2) + H, r.membrane_force)))
    with pytest.raises(AssertionError, match="does not rotate"):
        check_model_frame_indifference(unrotated, F)


def test_taut_and_cell_checks_catch_wrong_models():
    model = material_model("orthotropic", ORTHO, "finite", "roddeman")
    plain = material_model("orthotropic", ORTHO, "finite")
    F = membrane_states_sample(30, seed=3)
    check_taut_points_keep_the_material(model, plain, F)
    stiffer = Altered(model, lambda F, r: attrs.evolve(r, membrane_force=1.001 * r.membrane_force))
    with pytest.raises(AssertionError, match="taut point"):
        check_taut_points_keep_the_material(stiffer, plain, F)
    check_uniform_cells_are_pointwise(model, F[:9])

    def first_point_of_each_cell(F, r):
        if r.cell_tangent is None:
            return r
        return attrs.evolve(r, membrane_force=r.membrane_force * (1.0 + 0.01 * (
            np.arange(len(F)) % 3 == 0))[:, None, None])
    with pytest.raises(AssertionError, match="uniform cells"):
        check_uniform_cells_are_pointwise(Altered(model, first_point_of_each_cell), F[:9])


def test_the_response_check_catches_an_unknown_fold_rule():
    """The solver reads ``fold_rule`` to decide where a fold is admissible; a model that names
    none of ``FOLD_RULES`` fails the contract (it would be read as "nowhere")."""
    from tensionfield.testing.contract import check_response_shapes
    from tensionfield_wrinkle_models.models import SlackExtended

    model = SlackExtended(100.0, 0.3, 1.0, kinematics="finite")
    F = np.eye(2)[None].repeat(3, axis=0) + 0.01
    check_response_shapes(model, F)
    model.fold_rule = "taut-only"
    with pytest.raises(AssertionError, match="fold_rule 'taut-only' is not one of"):
        check_response_shapes(model, F)


# -- without pytest: tensionfield.testing imports, and its suites say they need pytest --------

import subprocess  # noqa: E402
import sys  # noqa: E402

# In a fresh interpreter (this one has imported pytest), ``sys.modules["pytest"] = None`` makes
# ``import pytest`` fail as it does where pytest is not installed.  One interpreter for all three
# imports: starting one costs seconds.
WITHOUT_PYTEST = """
import sys
sys.modules["pytest"] = None
import tensionfield.testing, tensionfield.testing.fixtures as fixtures
print("fixtures", fixtures.rectangle_grid(1.0, 1.0, 3, 3).n_nodes)
for module in ("contract", "membranes"):
    try:
        __import__(f"tensionfield.testing.{module}")
    except ImportError as error:
        print(module, "refused:", error)
    else:
        print(module, "imported")
"""


@pytest.mark.slow
def test_testing_imports_without_pytest_and_its_suites_say_they_need_it():
    done = subprocess.run([sys.executable, "-c", WITHOUT_PYTEST], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "fixtures 9"
    for module, line in zip(("contract", "membranes"), lines[1:], strict=True):
        assert line.startswith(f"{module} refused:"), line
        assert "needs pytest" in line and "pip install pytest" in line, line
