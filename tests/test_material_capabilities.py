"""Material capabilities (:mod:`tensionfield.physics.material_protocol`): a declared closed
form is checked by the material contract, and the wrinkle models take it by the declaration,
not by the record's class."""

from __future__ import annotations

import attrs
import pytest

from tensionfield.physics.constitutive import constant_moduli_response
from tensionfield.physics.material_protocol import ISOTROPIC_SVK, has_capability
from tensionfield.testing.membranes import check_capabilities, membrane_states_sample



@attrs.frozen
class DeclaredSVK:
    """A third party's record declaring the isotropic St. Venant–Kirchhoff capability; with
    ``stiffer`` its law is twice that one (a false declaration)."""

    name = "declared-svk"
    capabilities = frozenset({ISOTROPIC_SVK})
    youngs_modulus: float
    poisson_ratio: float
    thickness: float = 1.0
    stiffer: bool = False

    def response(self, green_strain):
        from tensionfield.physics.constitutive import isotropic_tensor, plane_stress_moduli

        factor = 2.0 if self.stiffer else 1.0
        moduli = factor * self.thickness * isotropic_tensor(
            *plane_stress_moduli(self.youngs_modulus, self.poisson_ratio))
        return constant_moduli_response(moduli, green_strain, self.thickness)


def test_a_declared_capability_is_checked():
    E = membrane_states_sample(12, seed=5)
    check_capabilities(DeclaredSVK(100.0, 0.3), E)
    with pytest.raises(AssertionError, match="declares 'isotropic-svk'"):
        check_capabilities(DeclaredSVK(100.0, 0.3, stiffer=True), E)
    with pytest.raises(ValueError, match="not one the core defines"):
        has_capability(DeclaredSVK(100.0, 0.3), "isotropic")


@pytest.mark.parametrize("wrinkle_model", ["roddeman", "beta-continuous", "slack-extended"])
def test_wrinkle_models_take_the_closed_form_by_capability_not_by_class(wrinkle_model):
    """Any record declaring ``isotropic-svk`` is relaxed in closed form (no numerical
    relaxation), one without it numerically: the wrinkle models ask the record, not its type."""
    from tensionfield.plugin_framework.registry import get_registry
    from tensionfield_wrinkle_models import NumericalRelaxation

    factory = get_registry().get("wrinkle_model", wrinkle_model).factory
    closed = factory(DeclaredSVK(100.0, 0.3))
    assert not isinstance(closed, NumericalRelaxation)
    assert closed.youngs_modulus == 100.0 and closed.poisson_ratio == 0.3

    @attrs.frozen
    class Undeclared(DeclaredSVK):
        capabilities = frozenset()

    assert isinstance(factory(Undeclared(100.0, 0.3)), NumericalRelaxation)


# -- the wrinkle-model interface (tensionfield.physics.material_protocol.WrinkleModel) ---------

def test_the_interface_check_catches_a_half_smoothed_model():
    """A model with ``smoothing`` but no ``configured_smoothing`` (the solver's continuation
    would skip it while it evaluates smoothed), or without ``strain``, fails the check."""
    from tensionfield.testing.membranes import check_wrinkle_model_interface, material_model

    model = material_model("linear-elastic", {"youngs_modulus": 100.0, "poisson_ratio": 0.3},
                           "finite", "slack-extended", {})
    check_wrinkle_model_interface(model)

    class HalfSmoothed:
        def __init__(self, inner):
            self._inner, self.smoothing = inner, 0.01

        def __getattr__(self, name):
            if name == "configured_smoothing":
                raise AttributeError(name)
            return getattr(self._inner, name)

    with pytest.raises(AssertionError, match="both or neither"):
        check_wrinkle_model_interface(HalfSmoothed(model))

    class NoStrain(HalfSmoothed):
        def __getattr__(self, name):
            if name in ("strain", "smoothing", "configured_smoothing"):
                raise AttributeError(name)
            return getattr(self._inner, name)

    with pytest.raises(AssertionError, match="lacks strain"):
        check_wrinkle_model_interface(NoStrain(model))
