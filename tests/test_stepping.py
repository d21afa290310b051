"""Adaptive load stepping and the per-step progress lines."""

from __future__ import annotations

import io

import numpy as np
import pytest

import tensionfield.solution.newton as newton
from tensionfield.errors import ConfigError
from tensionfield.problem.config import load_config
from tensionfield.solution.progress import StepProgress, step_line
from tensionfield.solution.solver import build_problem, solve


def plate(steps=1, **solver):
    """A sheared plate; the exact energy insisted on (residual_stiffness = 0): the synthetic
    failures of these tests must be cut back, never regularised."""
    return {
        "geometry": {"kind": "rectangle", "size": [2.0, 1.0]},
        "nodes": {"spacing": 0.25},
        "approximant": {"type": "fem", "order": 1},
        "material": {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3},
        "wrinkling": {"type": "slack-extended", "residual_stiffness": 0.0},
        "boundary": {"fixed": [{"on": {"edge": "left"}}],
                     "displacement": [{"on": {"edge": "right"}, "value": [0.1, 0.02]}]},
        "solver": {**({} if "load_factors" in solver else {"steps": steps}), **solver},
    }


def test_increments_shrink_on_failure_and_grow_after_easy_ones(monkeypatch):
    """An increment longer than 0.3 fails (a synthetic hard stretch); the increment size is
    halved on failure and grows by GROWTH after each easy success, so the step is reached
    with increments that both shrink and grow, none longer than 0.3."""
    original = newton._increment
    reached = [0.0]

    def hard_beyond(eq, d, lam, s, solver, history, energies):
        if s - reached[0] > 0.3 + 1e-12:
            raise ArithmeticError("synthetic: increment too long")
        out = original(eq, d, lam, s, solver, history, energies)
        reached[0] = s
        return out

    monkeypatch.setattr(newton, "_increment", hard_beyond)
    monkeypatch.setattr(newton, "EASY_SOLVES", 100)      # every converged increment is easy
    solution = solve(build_problem(load_config(plate(steps=1))))
    step = solution.steps[-1]
    sizes = np.diff([0.0, *step.increments])
    assert step.increments[-1] == 1.0 and step.cutbacks > 0
    assert np.all(sizes <= 0.3 + 1e-12)
    assert np.any(sizes[1:] > sizes[:-1] * (newton.GROWTH - 1e-9))   # grew after an easy one
    assert len(step.increments) >= 4


def test_adapted_increment_carries_to_the_next_step(monkeypatch):
    """After a step that needed a cut-back, the next starts from the adapted (smaller but
    grown) increment instead of its whole span."""
    original = newton._increment
    reached = [0.0]
    tried = []

    def hard_first(eq, d, lam, s, solver, history, energies):
        tried.append(s - reached[0])
        if reached[0] == 0.0 and s > 0.3:
            raise ArithmeticError("synthetic: first increment too long")
        out = original(eq, d, lam, s, solver, history, energies)
        reached[0] = s
        return out

    monkeypatch.setattr(newton, "_increment", hard_first)
    monkeypatch.setattr(newton, "EASY_SOLVES", 100)
    solution = solve(build_problem(load_config(plate(steps=2))))
    second = solution.steps[1]
    # the first step: 0.5 fails, 0.25 converges, the size grows to 0.375 and the next try is
    # clipped at the step's end 0.5
    assert solution.steps[0].increments == (0.25, 0.5)
    assert solution.steps[0].cutbacks == 1
    # the second step starts from the carried size (0.5625 > its span): one increment
    assert second.increments == (1.0,) and second.cutbacks == 0
    assert tried[:3] == [0.5, 0.25, 0.25]


def test_nearly_equal_load_factors_do_not_crash():
    """Two load factors 1e-15 apart: the second step takes the state of the first.

    Validation refuses such factors (increments below 1e-9 of the last, tests/test_bad_inputs);
    the step loop must still not crash on them, so they are put into a validated config."""
    factors = [0.5, 0.5 + 1e-15, 1.0]
    with pytest.raises(ConfigError, match="at least 1e-09 of the last"):
        load_config(plate(load_factors=factors))
    config = load_config(plate(load_factors=[0.5, 1.0]))
    config["solver"]["load_factors"] = factors
    solution = solve(build_problem(config))
    assert [s.load_factor for s in solution.steps] == [0.5, 0.5 + 1e-15, 1.0]
    np.testing.assert_array_equal(solution.steps[1].coefficients, solution.steps[0].coefficients)


def test_progress_prints_one_line_per_step_when_enabled():
    problem = build_problem(load_config(plate(steps=3)))
    stream = io.StringIO()
    with StepProgress(problem.rule, enabled=True, stream=stream) as progress:
        solution = solve(problem, progress)
    text = stream.getvalue()
    for k in range(3):
        assert f"step {k + 1}/3" in text
    assert "taut/wrinkled/slack" in text
    assert step_line(2, 3, solution.steps[-1], problem.rule).startswith("step 3/3  load factor 1")


def test_progress_is_silent_when_disabled_or_not_a_terminal():
    problem = build_problem(load_config(plate(steps=2)))
    for enabled in (False, None):          # None: a StringIO is not a terminal
        stream = io.StringIO()
        with StepProgress(problem.rule, enabled=enabled, stream=stream) as progress:
            solve(problem, progress)
        assert stream.getvalue() == ""


def hub_sheet(**solver):
    """A square sheet clamped on the left, its right edge pulled and sheared in 6 steps:
    wrinkled, smooth in the load factor (the predictor's case); exact energy."""
    raw = plate(steps=6, **solver)
    raw["boundary"]["displacement"][0]["value"] = [0.2, 0.15]
    return raw


def test_the_secant_predictor_saves_solves_and_leaves_the_answer():
    """Starting each increment from the last two states extrapolated in the load factor costs
    fewer linear solves over a smooth load path than starting from the last state, and the
    converged answer is the same to the tolerance."""
    with_it = solve(build_problem(load_config(hub_sheet())))
    without = solve(build_problem(load_config(hub_sheet(predictor=False))))
    ours, theirs = with_it.steps[-1], without.steps[-1]
    scale = np.abs(theirs.coefficients).max()
    assert np.abs(ours.coefficients - theirs.coefficients).max() <= 1e-8 * scale
    solves = [sum(s.iterations for s in run.steps[1:]) for run in (with_it, without)]
    assert solves[0] < solves[1], solves


def test_a_predicted_start_newton_cannot_finish_is_dropped_for_the_last_state(monkeypatch):
    """Where Newton fails from the predicted state, the increment is solved from the last
    converged state instead, without a cut-back."""
    original = newton._increment
    starts = []

    def fails_when_predicted(eq, d, lam, s, solver, history, energies):
        predicted = bool(starts) and starts[-1][1] == s    # a second call at the same s
        starts.append((d.copy(), s))
        if len(starts) >= 2 and not predicted and s > 0.2:
            # the first call at a new load factor is the predicted start: fail it
            raise newton.IterationsFailed("synthetic: predicted start", (d, lam))
        return original(eq, d, lam, s, solver, history, energies)

    monkeypatch.setattr(newton, "_increment", fails_when_predicted)
    solution = solve(build_problem(load_config(hub_sheet())))
    assert [s.cutbacks for s in solution.steps] == [0] * 6
    # every later step called Newton twice at its load factor: predicted, then from the last
    factors = [s for _, s in starts]
    assert all(factors.count(f) == 2 for f in factors if f > 0.2)
    monkeypatch.setattr(newton, "_increment", original)
    reference = solve(build_problem(load_config(hub_sheet(predictor=False)))).steps[-1]
    scale = np.abs(reference.coefficients).max()
    assert np.abs(solution.steps[-1].coefficients - reference.coefficients).max() <= 1e-8 * scale


def pulled_plate(**solver):
    """The plate under loads only: a traction (3, 1) N/mm on its right edge, no prescribed
    motion, so the last state meets the constraints and the predictor must lower the
    potential to be used."""
    raw = plate(steps=6, **solver)
    raw["boundary"] = {"fixed": [{"on": {"edge": "left"}}]}
    raw["load"] = {"traction": [{"on": {"edge": "right"}, "vector": [3.0, 1.0]}]}
    return raw


def test_under_loads_the_predictor_is_used_where_it_lowers_the_potential(monkeypatch):
    """Under loads the predicted start is taken only where its potential is below the last
    state's at the new load factor; there it saves solves, and the answer is the one without
    it."""
    used = []
    original = newton._predicted

    def recording(eq, before, d, lam, s, s_try):
        start = original(eq, before, d, lam, s, s_try)
        if start is not None:
            last = eq.evaluate(d, lam, s_try).potential
            used.append(eq.evaluate(*start, s_try).potential < last)
        return start

    monkeypatch.setattr(newton, "_predicted", recording)
    with_it = solve(build_problem(load_config(pulled_plate())))
    without = solve(build_problem(load_config(pulled_plate(predictor=False))))
    assert used and all(used)
    ours, theirs = with_it.steps[-1], without.steps[-1]
    scale = np.abs(theirs.coefficients).max()
    assert np.abs(ours.coefficients - theirs.coefficients).max() <= 1e-8 * scale
    solves = [sum(s.iterations for s in run.steps[1:]) for run in (with_it, without)]
    assert solves[0] < solves[1], solves


def test_the_predicted_start_is_evaluated_once(monkeypatch):
    """The predictor evaluates its state to check it; the increment that starts there takes
    that evaluation instead of computing it again, and only that one: an evaluation of other
    arrays or another load factor drops it and is computed."""
    problem = build_problem(load_config(hub_sheet()))
    eq = newton.Equilibrium(problem, {})
    d, lam = np.full(eq.n, 1e-3), np.zeros(eq.G.shape[0])
    ev = eq.evaluate(d, lam, 0.5)
    eq.prepared = (d, lam, 0.5, ev)
    assert eq.evaluate(d, lam, 0.5) is ev
    assert eq.evaluate(d, lam, 0.5) is not ev                 # taken once
    eq.prepared = (d, lam, 0.5, ev)
    fresh = eq.evaluate(d.copy(), lam, 0.5)
    assert fresh is not ev and eq.prepared is None
    np.testing.assert_array_equal(fresh.residual, ev.residual)
    eq.prepared = (d, lam, 0.5, ev)
    assert eq.evaluate(d, lam, 0.6) is not ev and eq.prepared is None
    # in a run: every increment from a predicted state starts on the prepared evaluation
    original, predicted = newton._increment, []

    def checking(eq, d, lam, s, solver, history, energies):
        if eq.prepared is not None and eq.prepared[0] is d:
            predicted.append(eq.prepared[2] == s)
        return original(eq, d, lam, s, solver, history, energies)

    monkeypatch.setattr(newton, "_increment", checking)
    solve(problem)
    assert predicted and all(predicted)
