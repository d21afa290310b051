"""Tension-field models: pointwise relaxation, tangents, homogeneous states (VERIFICATION C, F)."""

from __future__ import annotations

import numpy as np
import pytest

import tensionfield as tf
from tensionfield.physics.constitutive import LinearElastic, gradient_of
from tensionfield.testing.contract import (ConstitutiveContract,
                                           check_tangent_by_finite_differences, coupled_tangent)
from tensionfield_wrinkle_models import (SLACK, TAUT, WRINKLED, BetaContinuous, Roddeman,
                                         SlackExtended, Unrelaxed)

Y, NU, D0 = 100.0, 0.3, 1.0
F_TAUT = np.array([[1.02, 0.0], [0.0, 1.004]])
F_WRINKLED = np.array([[1.0, 0.05], [0.0, 1.0]])
F_SLACK = np.array([[0.99, 0.002], [0.0, 0.995]])


def svk_second_piola(F):
    E = 0.5 * (F.T @ F - np.eye(2))
    lam, mu = Y * NU / (1 - NU**2), Y / (2 * (1 + NU))
    return D0 * (lam * np.trace(E) * np.eye(2) + 2 * mu * E)


@pytest.mark.parametrize("F,state", [(F_TAUT, TAUT), (F_WRINKLED, WRINKLED), (F_SLACK, SLACK)])
def test_states_follow_table_1(F, state):
    r = SlackExtended(Y, NU, D0).relaxed(gradient_of(F[None]))
    assert r.state[0] == state


def test_undeformed_state_is_taut_with_a_tangent():
    r = SlackExtended(Y, NU, D0).relaxed(np.zeros((1, 2, 2)))
    assert r.state[0] == TAUT and np.abs(r.material_tangent).max() > 0


@pytest.mark.parametrize("seed", range(5))
def test_beta_continuous_is_the_fictive_gradient_construction(seed):
    """For wrinkled points the paper's construction F̄ = (I + β1 n̄1⊗n̄1) F, with β1 such that no
    stress acts across the wrinkles, gives P̄ = F̄ S̄(F̄) equal to the model's P, and
    n̄1·σ̄ n̄1 = 0: the pointwise relaxed (Pipkin) response."""
    rng = np.random.default_rng(seed)
    F = np.eye(2) + 0.04 * rng.standard_normal((200, 2, 2))
    model = BetaContinuous(Y, NU, D0, regularization=0.0)
    r = model.relaxed(gradient_of(F))
    P = model.evaluate(gradient_of(F)).membrane_force
    w = np.flatnonzero(r.state == WRINKLED)
    assert len(w) > 10
    for q in w:
        n1 = F[q] @ r.minor_direction[q]
        n1 /= np.linalg.norm(n1)
        Fbar = (np.eye(2) + r.beta1[q] * np.outer(n1, n1)) @ F[q]
        Sbar = svk_second_piola(Fbar)
        Pbar = Fbar @ Sbar
        np.testing.assert_allclose(P[q], Pbar, atol=1e-12 * Y)
        sigma = Fbar @ Sbar @ Fbar.T
        assert abs(n1 @ sigma @ n1) < 1e-12 * Y
        assert r.beta1[q] > 0


def test_pipkin_energy_bounds():
    """Relaxed energy never exceeds the plain one and equals it where taut (VERIFICATION F)."""
    rng = np.random.default_rng(7)
    F = np.eye(2) + 0.05 * rng.standard_normal((500, 2, 2))
    relaxed = SlackExtended(Y, NU, D0).energy_density(gradient_of(F))
    plain = LinearElastic(Y, NU, D0, kinematics="finite").energy_density(gradient_of(F))
    state = SlackExtended(Y, NU, D0).relaxed(gradient_of(F)).state
    assert np.all(relaxed <= plain + 1e-15)
    np.testing.assert_allclose(relaxed[state == TAUT], plain[state == TAUT], rtol=1e-12)
    assert np.all(relaxed[state == SLACK] == 0)


def test_relaxed_stress_is_the_energy_derivative():
    """S = dW/dE for Pipkin's relaxed energy, by finite differences of W."""
    rng = np.random.default_rng(3)
    F = np.eye(2) + 0.05 * rng.standard_normal((100, 2, 2))
    model = SlackExtended(Y, NU, D0, regularization=0.0)
    P = model.evaluate(gradient_of(F)).membrane_force
    h = 1e-7
    for k in range(2):
        for L in range(2):
            dF = np.zeros((2, 2))
            dF[k, L] = h
            fd = (model.energy_density(gradient_of(F + dF))
                  - model.energy_density(gradient_of(F - dF))) / (2 * h)
            np.testing.assert_allclose(fd, P[:, k, L], atol=1e-7 * Y)


def test_objectivity():
    """A rigid rotation rotates P = F S and changes neither S nor the energy."""
    rng = np.random.default_rng(5)
    F = np.eye(2) + 0.05 * rng.standard_normal((50, 2, 2))
    a = 0.7
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    model = SlackExtended(Y, NU, D0)
    base, rotated = model.evaluate(gradient_of(F)), model.evaluate(gradient_of(R @ F))
    np.testing.assert_allclose(rotated.membrane_force, R @ base.membrane_force, atol=1e-12)
    np.testing.assert_allclose(model.energy_density(gradient_of(R @ F)),
                               model.energy_density(gradient_of(F)), atol=1e-14)


@pytest.mark.parametrize("model_class", [SlackExtended, BetaContinuous, Roddeman, Unrelaxed])
@pytest.mark.parametrize("F", [F_TAUT, F_WRINKLED, F_SLACK], ids=["taut", "wrinkled", "slack"])
def test_tangent_in_each_state(model_class, F):
    """The consistent tangent (with the rotation of the tension ray) against central
    differences, without regularization, in each state."""
    model = model_class(Y, NU, D0, regularization=0.0)
    check_tangent_by_finite_differences(model, F[None].repeat(2, axis=0), rtol=1e-6)


class TestSlackExtendedContract(ConstitutiveContract):
    name, wrinkling = "linear-elastic", "slack-extended"
    params = [{"youngs_modulus": Y, "poisson_ratio": NU}]


class TestBetaContinuousContract(ConstitutiveContract):
    name, wrinkling = "linear-elastic", "beta-continuous"
    params = [{"youngs_modulus": Y, "poisson_ratio": NU}]


class TestRoddemanContract(ConstitutiveContract):
    name, wrinkling = "linear-elastic", "roddeman"
    params = [{"youngs_modulus": Y, "poisson_ratio": 0.25, "thickness": 0.1}]


class TestUnrelaxedContract(ConstitutiveContract):
    name, wrinkling = "linear-elastic", "none"
    params = [{"youngs_modulus": Y, "poisson_ratio": NU}]


# -- homogeneous states with the whole boundary prescribed (VERIFICATION C) ------------------

APPROXIMANTS = [
    ({"type": "fem"}, {}),
    ({"type": "fem", "order": 2}, {}),
    # mesh-free bases at their defaults (nodal integration, Nitsche)
    ({"type": "erkm", "degree": 2}, None),
    ({"type": "mls", "degree": 1}, None),
    ({"type": "rkpm", "degree": 2}, None),
]


def homogeneous(F, approximant, integration, wrinkling, W=2.0, H=1.0):
    raw = {
        "geometry": {"kind": "rectangle", "size": [W, H]},
        "nodes": {"spacing": 0.25},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": Y, "poisson_ratio": NU,
                     "thickness": D0},
        "wrinkling": {"type": wrinkling},
        **({} if integration is None else
           {"integration": {"type": "gauss", "points": 3, **integration}}),
        "boundary": {"displacement": [
                         {"name": "bottom", "on": {"edge": "bottom"},
                          "gradient": (F - np.eye(2)).tolist()},
                         {"name": "top", "on": {"edge": "top"},
                          "gradient": (F - np.eye(2)).tolist()},
                         {"name": "left", "on": {"edge": "left"},
                          "gradient": (F - np.eye(2)).tolist()},
                         {"name": "right", "on": {"edge": "right"},
                          "gradient": (F - np.eye(2)).tolist()}]},
        "solver": {"steps": 2},
    }
    return tf.run(raw)


def exact_relaxed(F):
    """Closed-form relaxed response of one homogeneous state, a few lines of numpy."""
    C = F.T @ F
    E = 0.5 * (C - np.eye(2))
    e, V = np.linalg.eigh(E)               # ascending: E1 <= E2
    N2 = V[:, 1] * np.sign(V[0, 1] if abs(V[0, 1]) > 1e-12 else V[1, 1])
    taut = e[0] + NU * e[1] >= 0
    if taut:
        S, b1, b2 = svk_second_piola(F), 0.0, 0.0
    elif e[1] > 0:
        S = D0 * Y * e[1] * np.outer(N2, N2)
        b1, b2 = np.sqrt(1 - 2 * NU * e[1]) / np.sqrt(1 + 2 * e[0]) - 1, 0.0
    else:
        S = np.zeros((2, 2))
        b1, b2 = 1 / np.sqrt(1 + 2 * e[0]) - 1, 1 / np.sqrt(1 + 2 * e[1]) - 1
    angle = np.arctan2(N2[1], N2[0])
    angle = angle - np.pi if angle > np.pi / 2 else angle + np.pi if angle <= -np.pi / 2 else angle
    return S, b1, b2, angle, (TAUT if taut else WRINKLED if e[1] > 0 else SLACK)


CASES = {
    "uniaxial-taut": np.array([[1.01, 0.0], [0.0, 1.0]]),
    "simple-shear-wrinkled": np.array([[1.0, 0.04], [0.0, 1.0]]),
    "equibiaxial-slack": np.array([[0.995, 0.0], [0.0, 0.995]]),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("approximant,integration", APPROXIMANTS,
                         ids=lambda v: "-".join(map(str, v.values())) if v else "gauss")
def test_homogeneous_states_are_exact(case, approximant, integration):
    F = CASES[case]
    ds = homogeneous(F, approximant, integration, "slack-extended")
    S, b1, b2, angle, state = exact_relaxed(F)
    last = ds.isel(step=-1)
    assert np.all(last.state.values == state)
    stress = last.stress.values
    np.testing.assert_allclose(stress[:, 0], S[0, 0] / D0, atol=1e-9 * Y)
    np.testing.assert_allclose(stress[:, 1], S[1, 1] / D0, atol=1e-9 * Y)
    np.testing.assert_allclose(stress[:, 2], S[0, 1] / D0, atol=1e-9 * Y)
    np.testing.assert_allclose(last.beta1.values, b1, atol=1e-9)
    np.testing.assert_allclose(last.beta2.values, b2, atol=1e-9)
    if state == WRINKLED:
        np.testing.assert_allclose(last.tension_ray_angle.values, angle, atol=1e-9)
        # VERIFICATION C: x-reaction on the top edge of a W-wide panel is W (F S)_12
        top = last.reaction.sel(constraint="top").values
        P = F @ S
        np.testing.assert_allclose(top, [2.0 * P[0, 1], 2.0 * P[1, 1]], rtol=1e-8, atol=1e-11)
    assert float(last.area_fraction.sel(membrane_state=["taut", "wrinkled", "slack"][state])) \
        == pytest.approx(1.0)


def test_beta_continuous_equals_pipkin_where_not_slack():
    """Pointwise, the β-continuous model is the derivative of Pipkin's relaxed energy wherever
    the membrane is taut or wrinkled; on slack points it keeps the uniaxial response."""
    rng = np.random.default_rng(11)
    F = np.eye(2) + 0.05 * rng.standard_normal((400, 2, 2))
    beta = BetaContinuous(Y, NU, D0, regularization=0.0)
    pipkin = SlackExtended(Y, NU, D0, regularization=0.0)
    state = pipkin.relaxed(gradient_of(F)).state
    P_beta = beta.evaluate(gradient_of(F)).membrane_force
    P_pipkin = pipkin.evaluate(gradient_of(F)).membrane_force
    keep = state != SLACK
    assert keep.sum() > 100 and (~keep).sum() > 20
    np.testing.assert_allclose(P_beta[keep], P_pipkin[keep], atol=1e-13 * Y)
    assert np.abs(P_beta[~keep]).max() > 0 and np.all(P_pipkin[~keep] == 0)


# -- Roddeman: relaxation uniform per cell -------------------------------------------------------

@pytest.mark.parametrize("F", [F_TAUT, F_WRINKLED, F_SLACK], ids=["taut", "wrinkled", "slack"])
def test_roddeman_with_a_uniform_cell_is_the_pointwise_relaxed_law(F):
    """Where F is uniform over a cell (P1 elements) the cell's relaxation is the point's."""
    cells, weights = np.zeros(3, dtype=int), np.array([0.2, 0.5, 0.3])
    rod = Roddeman(Y, NU, D0, regularization=0.0).evaluate(gradient_of(F[None].repeat(3, 0)),
                                                           cells=cells,
                                                           weights=weights)
    ref = SlackExtended(Y, NU, D0, regularization=0.0).evaluate(gradient_of(F[None].repeat(3, 0)))
    np.testing.assert_allclose(rod.membrane_force, ref.membrane_force, atol=1e-13)
    for name in ("state", "beta1", "beta2", "tension_ray_angle", "thickness"):
        np.testing.assert_allclose(rod.fields[name].values, ref.fields[name].values, atol=1e-13)
    np.testing.assert_allclose(coupled_tangent(rod, weights).sum(axis=3),
                               ref.tangent, atol=1e-10 * Y)


def test_roddeman_stress_is_the_gradient_of_the_cell_relaxed_energy():
    """Σ_q w_q P_q : δF_q = d/dε Σ_q w_q W_q(F + ε δF), with the energy of each cell relaxed as
    a whole (its share spread over its points); cells in different states."""
    rng = np.random.default_rng(11)
    F = np.eye(2) + 0.04 * rng.standard_normal((12, 2, 2))
    cells = np.repeat(np.arange(4), 3)
    weights = rng.uniform(0.5, 1.5, 12)
    model = Roddeman(Y, NU, D0, regularization=0.0)
    response = model.evaluate(gradient_of(F), cells=cells, weights=weights)
    assert len(set(response.fields["state"].values)) > 1
    for _ in range(3):
        dF = rng.standard_normal(F.shape)
        h = 1e-6

        def energy(G):
            return np.sum(weights * model.energy_density(gradient_of(G), cells=cells,
                                                         weights=weights))

        fd = (energy(F + h * dF) - energy(F - h * dF)) / (2 * h)
        work = np.sum(weights * np.einsum("qiJ,qiJ->q", response.membrane_force, dF))
        assert abs(fd - work) < 1e-7 * Y


def test_roddeman_equals_slack_extended_for_linear_elements():
    """P1 elements: F is constant per cell, so both models give the same solve (the annulus
    under hub torsion, wrinkled and taut zones)."""
    base = {"geometry": {"kind": "annulus", "inner_radius": 50.0, "outer_radius": 300.0},
            "nodes": {"spacing": 40.0}, "approximant": {"type": "fem"},
            "material": {"type": "linear-elastic", "youngs_modulus": 1002.6,
                         "poisson_ratio": 0.267},
            "boundary": {"fixed": [{"name": "rim", "on": {"boundary": "outer"}}],
                         "rotation": [{"name": "hub", "on": {"boundary": "inner"},
                                       "angle_deg": 0.92}]},
            "solver": {"steps": 1, "tolerance": 1e-9, "max_iterations": 60}}
    a = tf.run({**base, "wrinkling": {"type": "roddeman"}})
    b = tf.run({**base, "wrinkling": {"type": "slack-extended"}})
    assert (a.state.values == 1).any() and (a.state.values == 0).any()
    np.testing.assert_allclose(a.displacement, b.displacement, rtol=1e-7, atol=1e-10)
    np.testing.assert_array_equal(a.state, b.state)
