"""Which solver strategy produced each step: recorded in the result (``strategy(step)``, CF
flags) and named on the CLI summary (README, Solver)."""

from __future__ import annotations

import numpy as np
import pytest

from tensionfield.output.results import to_dataset
from tensionfield.solution.records import STEP_STRATEGIES
from tensionfield.solution.solver import solve

from test_globalisation import sheet
from test_scale_invariance import membrane
from tensionfield.problem.config import load_config
from tensionfield.solution.solver import build_problem


def strategies(solution) -> list[str]:
    ds = to_dataset(solution)
    meanings = ds.strategy.attrs["flag_meanings"].split()
    assert meanings == list(STEP_STRATEGIES)
    assert list(ds.strategy.attrs["flag_values"]) == list(range(len(STEP_STRATEGIES)))
    return [meanings[int(k)] for k in ds.strategy.values]


def test_a_step_newton_finished_alone_says_newton():
    assert strategies(solve(build_problem(load_config(membrane("wrinkle-displacement"))))) \
        == ["newton"]


@pytest.mark.regularises
def test_a_step_the_solver_regularised_says_so_and_a_configured_stiffness_does_not():
    """Newton given four corrections per attempt cannot finish the sheared sheet with the exact
    energy, so the solver regularises the run; the same residual stiffness set by the user is
    the user's model, not a rescue."""
    regularised = solve(sheet({"type": "fem"}, spacing=0.1, max_iterations=4))
    assert regularised.steps[-1].residual_stiffness > 0.0
    assert strategies(regularised) == ["regularisation"]
    chosen = solve(sheet({"type": "fem"}, spacing=0.1, max_iterations=20,
                         residual_stiffness=regularised.steps[-1].residual_stiffness))
    assert strategies(chosen)[0] != "regularisation"


def test_dynamic_relaxation_runs_say_dynamic_relaxation():
    raw = membrane("wrinkle-displacement")
    raw["solver"] = {"type": "dynamic-relaxation", "relaxation_tolerance": 1e-6}
    solution = solve(build_problem(load_config(raw)))
    assert strategies(solution) == ["dynamic-relaxation"]
    assert np.all(np.isfinite(solution.steps[-1].coefficients))


@pytest.mark.regularises
def test_a_regularised_answer_carries_its_effect_on_the_reactions():
    """The solver regularised the run: the result says how much the reactions change when the
    residual stiffness is divided by ten, and that change is the one a run configured with the
    smaller stiffness gives (to its convergence)."""
    regularised = solve(sheet({"type": "fem"}, spacing=0.1, max_iterations=4))
    effect = regularised.regularisation
    eps = regularised.steps[-1].residual_stiffness
    assert effect is not None and effect.residual_stiffness == eps
    assert effect.smaller == pytest.approx(0.1 * eps)
    assert effect.relative_change is not None and 0.0 < effect.relative_change < 0.5
    ds = to_dataset(regularised)
    assert "divided by ten" in ds.attrs["regularisation_effect"]
    assert float(ds.regularisation_relative_change) == pytest.approx(effect.relative_change)
    smaller = solve(sheet({"type": "fem"}, spacing=0.1, residual_stiffness=effect.smaller))
    assert smaller.regularisation is None          # configured: the user's model
    direct = to_dataset(smaller).reaction.isel(step=-1).values \
        - ds.reaction.isel(step=-1).values
    np.testing.assert_allclose(ds.regularisation_reaction_change.values, direct,
                               atol=1e-6 * float(np.abs(ds.reaction.values).max()))
    # and the displacements: the same continuation against the configured run's answer
    u_reg = np.linalg.norm(ds.displacement.isel(step=-1).values, axis=-1)
    u_small = to_dataset(smaller).displacement.isel(step=-1).values
    moved = np.linalg.norm(u_small - ds.displacement.isel(step=-1).values, axis=-1).max()
    assert effect.displacement_change == pytest.approx(moved / u_reg.max(), rel=1e-3, abs=1e-9)
    assert float(ds.regularisation_displacement_change) == effect.displacement_change
    assert "the displacements by" in ds.attrs["regularisation_effect"]


def test_an_exact_run_carries_no_regularisation_estimate():
    solution = solve(build_problem(load_config(membrane("wrinkle-displacement"))))
    assert solution.regularisation is None
    assert "regularisation_effect" not in to_dataset(solution).attrs
