"""The assembled tangent against finite differences of the residual, and Newton's convergence
(VERIFICATION F)."""

from __future__ import annotations

import numpy as np
import pytest

from tensionfield.config import load_config
from tensionfield.newton import Equilibrium
from tensionfield.solver import build_problem

STATES = {"taut": [[1.01, 0.0], [0.0, 1.004]], "wrinkled": [[1.0, 0.05], [0.0, 1.0]],
          "slack": [[0.99, 0.0], [0.0, 0.995]]}
APPROXIMANTS = [{"type": "fem"}, {"type": "fem", "order": 2}, {"type": "erkm", "degree": 2},
                {"type": "mls", "degree": 1}, {"type": "rkpm", "degree": 1},
                {"type": "erkm", "degree": 1, "gradients": "direct", "window": "quartic-spline"}]


def small_problem(approximant, wrinkling, regularization=0.0):
    raw = {
        "geometry": {"kind": "rectangle", "size": [1.0, 1.0]},
        "nodes": {"spacing": 0.25, "layout": "scattered", "seed": 1},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3},
        "wrinkling": {"type": wrinkling},
        "boundary": {"fixed": [{"on": {"edge": "left"}}]},
        "solver": {"regularization": regularization},
    }
    return build_problem(load_config(raw))


@pytest.mark.parametrize("state", list(STATES))
@pytest.mark.parametrize("wrinkling", ["slack-extended", "roddeman", "beta-continuous"])
@pytest.mark.parametrize("approximant", APPROXIMANTS,
                         ids=lambda a: "-".join(map(str, a.values())))
def test_tangent_is_the_derivative_of_the_residual(approximant, wrinkling, state):
    problem = small_problem(approximant, wrinkling)
    eq = Equilibrium(problem, {})
    rng = np.random.default_rng(0)
    X = problem.approximant.dof_positions
    F = np.array(STATES[state])
    # the homogeneous state plus a quadratic field, so that the designated state dominates but
    # the others appear too (a fully slack panel has a zero tangent: nothing to check)
    quadratic = 0.006 * np.column_stack([X[:, 0] * X[:, 1], X[:, 0] ** 2])
    d = ((X @ (F - np.eye(2)).T) + quadratic + 1e-4 * rng.standard_normal(X.shape)).ravel()
    lam = np.zeros(problem.constraints.n_rows)
    ev = eq.evaluate(d, lam, 1.0)
    states = ev.response.fields["state"].values
    assert np.mean(states == list(STATES).index(state)) > 0.25
    assert np.abs(ev.response.tangent).max() > 0
    K = problem.assembler.tangent(ev.response.tangent, ev.response.cell_tangent)
    for k in range(3):
        v = rng.standard_normal(d.shape)
        h = 1e-7 * np.linalg.norm(d) / np.linalg.norm(v)
        plus = eq.evaluate(d + h * v, lam, 1.0).residual
        minus = eq.evaluate(d - h * v, lam, 1.0).residual
        fd = (plus - minus) / (2 * h)
        Kv = K @ v
        assert np.linalg.norm(fd - Kv) < 1e-5 * np.linalg.norm(Kv)


def annulus_torsion(approximant, angle=0.92, steps=1, spacing=25.0):
    return {
        "geometry": {"kind": "annulus", "inner_radius": 50.0, "outer_radius": 300.0},
        "nodes": {"spacing": spacing},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": 1002.6, "poisson_ratio": 0.267,
                     "thickness": 1.0},
        "wrinkling": {"type": "slack-extended"},
        "boundary": {"fixed": [{"name": "rim", "on": {"boundary": "outer"}}],
                     "rotation": [{"name": "hub", "on": {"boundary": "inner"},
                                   "angle_deg": angle, "center": [0.0, 0.0]}]},
        "solver": {"steps": steps, "tolerance": 1e-12},
    }


@pytest.mark.parametrize("approximant", [{"type": "fem"}, {"type": "erkm", "degree": 2}],
                         ids=["fem", "erkm"])
def test_newton_converges_quadratically(approximant, capsys):
    """Wrinkled hub torsion: once in the basin each residual is about the square of the last."""
    from tensionfield.solver import solve

    problem = build_problem(load_config(annulus_torsion(approximant, spacing=40.0)))
    solution = solve(problem)
    history = solution.steps[-1].residual_history
    with capsys.disabled():
        print(f"\n  Newton residual history ({approximant['type']}): "
              + " ".join(f"{r:.1e}" for r in history))
    assert solution.steps[-1].iterations <= 8
    # the last ratios log(r_k+1)/log(r_k) approach 2 (quadratic) where not at round-off
    r = np.array([h for h in history if h > 1e-13])
    assert len(r) >= 3
    orders = np.log(r[2:]) / np.log(r[1:-1]) if r[1] < 1 else np.log(r[2:] / r[1:-1]) \
        / np.log(r[1:-1] / r[:-2])
    assert np.max(orders[-2:]) > 1.6
