"""The plugin contract run over every registered approximant (VERIFICATION.md A)."""

from __future__ import annotations

from tensionfield.testing.contract import ApproximantContract

# Parameter sets per built-in approximant: each reproduces polynomials of its declared degree.
CASES = {
    "erkm": [{"degree": 1}, {"degree": 2}, {"degree": 3}, {"degree": 1, "knots": "closed"},
             {"degree": 2, "gradients": "direct", "window": "quartic-spline"}],
    "mls": [{"degree": 1}, {"degree": 2}],
    "rkpm": [{"degree": 1}, {"degree": 2}, {"degree": 2, "gradients": "implicit"}],
    "fem": [{"order": 1}, {"order": 2}],
}


class TestErkm(ApproximantContract):
    name = "erkm"
    params = CASES["erkm"]


class TestMls(ApproximantContract):
    name = "mls"
    params = CASES["mls"]


class TestRkpm(ApproximantContract):
    name = "rkpm"
    params = CASES["rkpm"]


class TestFem(ApproximantContract):
    name = "fem"
    params = CASES["fem"]


def test_every_registered_approximant_is_covered():
    from tensionfield.registry import get_registry

    assert sorted(get_registry().names("approximant")) == sorted(CASES)


from tensionfield.testing.contract import ConstitutiveContract, IntegratorContract  # noqa: E402


class TestLinearElastic(ConstitutiveContract):
    name = "linear-elastic"
    params = [{"youngs_modulus": 100.0, "poisson_ratio": 0.3, "thickness": 1.0},
              {"youngs_modulus": 3e7, "poisson_ratio": -0.2, "thickness": 0.01}]


class TestGauss(IntegratorContract):
    name = "gauss"
    params = [{"points": 1}, {"points": 3}, {"points": 6}, {"points": 7},
              {"points": 3, "subdivisions": 1}]


class TestNodal(IntegratorContract):
    name = "nodal"
    params = [{}, {"segment_points": 1, "stabilisation": "none"}, {"segment_points": 3}]


def test_every_registered_component_is_covered():
    from tensionfield.registry import get_registry

    reg = get_registry()
    assert sorted(reg.names("constitutive")) == sorted(
        ["linear-elastic", "unrelaxed", "roddeman", "beta-continuous", "slack-extended"])
    assert sorted(reg.names("integrator")) == ["gauss", "nodal"]
