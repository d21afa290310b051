"""The example plugin's contract suite, as its author runs it: ``pytest contract_suite.py``
with the plugin installed."""

from tensionfield.plugin import (ApproximantContract, IntegratorContract, MaterialContract,
                                 WrinkleModelContract, get_registry)


class TestLameSVK(MaterialContract):
    name = "lame-svk"
    params = [{"lame_lambda": 60.0, "shear_modulus": 40.0, "thickness": 0.5},
              {"lame_lambda": -10.0, "shear_modulus": 30.0}]
    invalid = [{"shear_modulus": 0.0}, {"lame_lambda": -30.0}]


class TestPipkin(WrinkleModelContract):
    """Pipkin over every registered material, the plugin's own included."""

    name = "pipkin"
    options = {"relaxation_tolerance": 1e-13}


class TestSlackExtendedRelaxesTheNewMaterial(WrinkleModelContract):
    name = "slack-extended"


class TestLinearMls(ApproximantContract):
    """The approximant, on both backends and both sizings of the windows."""

    name = "example-mls"
    params = [{}, {"backend": "numpy", "support_sizing": "uniform", "support": 2.5}]


class TestEdgeMidpoint(IntegratorContract):
    """The integrator: exact to its degree, the integration constraint with an interpolating
    basis, shape functions on its points."""

    name = "edge-midpoint"


def test_both_are_registered_from_the_entry_point():
    registry = get_registry()
    assert "entry point" in registry.source("material", "lame-svk")
    assert "entry point" in registry.source("wrinkle_model", "pipkin")


def test_the_approximant_and_integrator_are_registered_from_the_entry_point():
    assert "entry point" in get_registry().source("approximant", "example-mls")
    assert "entry point" in get_registry().source("integrator", "edge-midpoint")
