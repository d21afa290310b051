"""Adaptive load stepping and the per-step progress lines."""

from __future__ import annotations

import io

import attrs
import numpy as np
import pytest

from tensionfield.errors import ConfigError
from tensionfield.problem.config import STRATEGIES, load_config
from tensionfield.solution.equilibrium import Equilibrium
from tensionfield.solution.newton import iterate
from tensionfield.solution.progress import StepProgress, step_line
from tensionfield.solution.records import SOLVER_STAGES, IncrementFailed, IterationsFailed
from tensionfield.solution.solver import build_problem, constraint_reactions, solve

# The synthetic failures below are forced through ``solve(..., iterate=...)``: the Newton
# iteration every strategy runs, wrapped (tensionfield.solution.solver.solve documents it).
# The tuning values a test changes are the problem's settings, varied by attrs.evolve.



def without(*names):
    """``[solver] strategies`` with ``names`` dropped (the canonical order kept)."""
    return [name for name in STRATEGIES if name not in names]


def tuned(problem, **values):
    """``problem`` with some of its solver's tuning values changed."""
    return attrs.evolve(problem, settings=attrs.evolve(problem.settings, **values))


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


def test_increments_shrink_on_failure_and_grow_after_easy_ones():
    """An increment longer than 0.3 fails (a synthetic hard stretch); the increment size is
    halved on failure and grows by ``growth`` after each easy success, so the step is reached
    with increments that both shrink and grow, none longer than 0.3."""
    reached = [0.0]

    def hard_beyond(eq, d, lam, s, settings, history, energies):
        if s - reached[0] > 0.3 + 1e-12:
            raise ArithmeticError("synthetic: increment too long")
        out = iterate(eq, d, lam, s, settings, history, energies)
        reached[0] = s
        return out

    # every converged increment is easy
    problem = tuned(build_problem(load_config(plate(steps=1))), easy_solves=100)
    solution = solve(problem, iterate=hard_beyond)
    step = solution.steps[-1]
    sizes = np.diff([0.0, *step.increments])
    assert step.increments[-1] == 1.0 and step.cutbacks > 0
    assert np.all(sizes <= 0.3 + 1e-12)
    # grew after an easy one
    assert np.any(sizes[1:] > sizes[:-1] * (problem.settings.growth - 1e-9))
    assert len(step.increments) >= 4


def costing(hard_at, too_long=None):
    """A Newton iteration whose converged solves at the load factors ``hard_at`` cost
    ``hard_solves`` corrections in all and elsewhere one more than ``easy_solves`` (neither
    easy nor hard); with ``too_long``, an increment longer than that from the last converged
    state fails."""
    reached = [0.0]

    def run(eq, d, lam, s, settings, history, energies):
        if too_long is not None and s - reached[0] > too_long + 1e-12:
            raise IterationsFailed("synthetic: increment too long", (d, lam))
        spent = len(energies)
        out = iterate(eq, d, lam, s, settings, history, energies)
        target = (settings.hard_solves if round(s, 9) in hard_at
                  else settings.easy_solves + 1)
        # the step counts corrections by their energies: pad (or cut) them to the cost
        del energies[spent + target:]
        energies.extend([0.0] * (spent + target - len(energies)))
        reached[0] = s
        return out

    return run


def test_a_hard_first_increment_leaves_the_next_a_later_hard_one_shrinks_it():
    """The run's first increment (from the stress-free state) costing ``hard_solves`` keeps
    the next at full size; a later one that hard halves the next (no growth: every other
    increment neither easy nor hard)."""
    problem = build_problem(load_config(plate(steps=4)))
    steps = solve(problem, iterate=costing({0.25, 0.5})).steps
    settings = problem.settings
    assert [s.increments for s in steps] == [(0.25,), (0.5,), (0.625, 0.75), (0.875, 1.0)]
    assert [s.iterations for s in steps] == [settings.hard_solves] * 2 + \
        [2 * (settings.easy_solves + 1)] * 2


def test_within_the_first_step_only_the_first_increment_is_spared():
    """One step reached through cut-backs (increments over 0.3 fail until one converges): the
    first converged increment costing ``hard_solves`` keeps the size, the second halves it.
    (No dynamic relaxation: it would be finished by the same failing Newton.)"""
    config = load_config(plate(steps=1, max_cutbacks=4,
                               strategies=without("dynamic-relaxation")))
    step = solve(build_problem(config), iterate=costing({0.25, 0.5}, too_long=0.3)).steps[-1]
    assert step.increments == (0.25, 0.5, 0.625, 0.75, 0.875, 1.0)
    assert step.cutbacks == 2


def test_adapted_increment_carries_to_the_next_step():
    """After a step that needed a cut-back, the next starts from the adapted (smaller but
    grown) increment instead of its whole span."""
    reached = [0.0]
    tried = []

    def hard_first(eq, d, lam, s, settings, history, energies):
        tried.append(s - reached[0])
        if reached[0] == 0.0 and s > 0.3:
            raise ArithmeticError("synthetic: first increment too long")
        out = iterate(eq, d, lam, s, settings, history, energies)
        reached[0] = s
        return out

    problem = tuned(build_problem(load_config(plate(steps=2))), easy_solves=100)
    solution = solve(problem, iterate=hard_first)
    second = solution.steps[1]
    # the first step: 0.5 fails, 0.25 converges, the size grows to 0.375 and the next try is
    # clipped at the step's end 0.5
    assert solution.steps[0].increments == (0.25, 0.5)
    assert solution.steps[0].cutbacks == 1
    # the second step starts from the carried size (0.5625 > its span): one increment
    assert second.increments == (1.0,) and second.cutbacks == 0
    # after the first increment failed the whole load is tried (the whole-load-first strategy: 1.0 from
    # the unloaded state, failing too), then the cut-back
    assert tried[:4] == [0.5, 1.0, 0.25, 0.25]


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


def test_each_step_records_where_its_solves_went():
    """A step's attempts account for every linear solve it counts, and their converged exact
    ones are its increments: one per increment, at its load factor, in order; after the first
    increment they start from the predicted state."""
    solution = solve(build_problem(load_config(hub_sheet())))
    for step in solution.steps:
        assert sum(a.solves for a in step.attempts) == step.iterations
        assert sum(step.solves_by_stage().values()) == step.iterations
        assert {a.stage for a in step.attempts} <= set(SOLVER_STAGES)
        finished = [a.load_factor for a in step.attempts if a.converged and a.smoothing == 0.0]
        assert tuple(finished) == step.increments
        assert step.failed_solves == sum(a.solves for a in step.attempts if not a.converged)
    later = [a.stage for step in solution.steps[1:] for a in step.attempts]
    assert later and set(later) == {"predicted"}
    assert solution.steps[0].attempts[0].stage == "exact"


def test_a_predicted_start_newton_cannot_finish_is_dropped_for_the_last_state():
    """Where Newton fails from the predicted state, the increment is solved from the last
    converged state instead, without a cut-back."""
    starts = []

    def fails_when_predicted(eq, d, lam, s, settings, history, energies):
        predicted = bool(starts) and starts[-1][1] == s    # a second call at the same s
        starts.append((d.copy(), s))
        if len(starts) >= 2 and not predicted and s > 0.2:
            # the first call at a new load factor is the predicted start: fail it
            raise IterationsFailed("synthetic: predicted start", (d, lam))
        return iterate(eq, d, lam, s, settings, history, energies)

    solution = solve(build_problem(load_config(hub_sheet())), iterate=fails_when_predicted)
    assert [s.cutbacks for s in solution.steps] == [0] * 6
    # every later step called Newton twice at its load factor: predicted, then from the last
    factors = [s for _, s in starts]
    assert all(factors.count(f) == 2 for f in factors if f > 0.2)
    # and the steps say so: a failed predicted attempt, then the exact one from the last state
    for step in solution.steps[1:]:
        stages = [(a.stage, a.converged) for a in step.attempts]
        assert stages[:2] == [("predicted", False), ("exact", True)], stages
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


@pytest.mark.slow
def test_under_loads_the_predictor_is_used_where_it_lowers_the_potential():
    """Under loads the predicted start is taken only where its potential is below the last
    state's at the new load factor, and the answer is the one without it.  (Whether it saves
    solves depends on the path: on this plate 85 against 95 in steps 2-6 while a hard
    increment halved the next, 66 against 64 since the run's first no longer does; the saving
    is asserted on the hub sheet above.)"""
    used, last = [], [None]

    def recording(eq, d, lam, s, settings, history, energies):
        prepared = eq.prepared
        if prepared is not None and prepared[0] is d:
            # a predicted start (the predictor evaluated it ahead): against the last state,
            # the evaluation put back for the increment to start on
            used.append(prepared[3].potential < eq.evaluate(*last[0], s).potential)
            eq.prepared = prepared
        out = iterate(eq, d, lam, s, settings, history, energies)
        if not getattr(eq.problem.model, "smoothing", 0.0):
            last[0] = out[:2]                 # a converged increment (no continuation level)
        return out

    with_it = solve(build_problem(load_config(pulled_plate())), iterate=recording)
    without = solve(build_problem(load_config(pulled_plate(predictor=False))))
    assert used and all(used)
    ours, theirs = with_it.steps[-1], without.steps[-1]
    # the same equilibrium: the forces to 1e-8; the displacements to 1e-6 (the plate is
    # wrinkled almost everywhere, and along the wrinkles its stiffness is so small that a
    # residual within the tolerance leaves them uncertain to ~1e-7: 1.2e-7 measured)
    force = [constraint_reactions(run, run.steps[-1])[0] for run in (with_it, without)]
    assert np.abs(force[0] - force[1]).max() <= 1e-8 * np.abs(force[1]).max()
    scale = np.abs(theirs.coefficients).max()
    assert np.abs(ours.coefficients - theirs.coefficients).max() <= 1e-6 * scale


def test_the_predicted_start_is_evaluated_once():
    """The predictor evaluates its state to check it; the increment that starts there takes
    that evaluation instead of computing it again, and only that one: an evaluation of other
    arrays or another load factor drops it and is computed."""
    problem = build_problem(load_config(hub_sheet()))
    eq = Equilibrium(problem, {})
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
    predicted = []

    def checking(eq, d, lam, s, settings, history, energies):
        if eq.prepared is not None and eq.prepared[0] is d:
            predicted.append(eq.prepared[2] == s)
        return iterate(eq, d, lam, s, settings, history, energies)

    solve(problem, iterate=checking)
    assert predicted and all(predicted)


def synthetic_increments(fails, message, spent=0):
    """A Newton iteration that spends ``spent`` corrections and raises ``IterationsFailed``
    where ``fails(s, reached)`` holds (``reached``: the last load factor it converged at), and
    otherwise solves.  (The configs using it leave dynamic relaxation out: it would be
    finished by the same failing Newton.)"""
    reached = [0.0]

    def run(eq, d, lam, s, settings, history, energies):
        if fails(s, reached[0]):
            energies.extend([1.0] * spent)
            raise IterationsFailed(f"synthetic: {message}", (d, lam))
        out = iterate(eq, d, lam, s, settings, history, energies)
        reached[0] = s
        return out

    return run


def limit_point(step_end_fails=False):
    """Every increment ending between 0.3 and 1 fails (and the whole load from the unloaded
    state), however small, as past a limit point the load path cannot follow; ending at 1 from
    above 0 it converges, unless ``step_end_fails``."""
    def fails(s, reached):
        at_end = abs(s - 1.0) < 1e-12
        return (0.3 < s and not at_end) or (at_end and (reached == 0.0 or step_end_fails))

    return synthetic_increments(fails, "past the limit point")


def limit_plate(**solver):
    """The plate of the limit-point tests: one step, three cut-backs, no relaxation."""
    return plate(steps=1, max_cutbacks=3, strategies=without("dynamic-relaxation"), **solver)


def test_where_the_cut_backs_are_exhausted_one_increment_to_the_step_end_is_tried():
    """Past 0.25 every increment fails however small, the one to the step's end converges:
    the step is reached by that jump (the jump-to-step-end strategy), its note says so, and the answer is
    the plain run's (the sheared plate has one equilibrium)."""
    config = load_config(limit_plate())
    plain = solve(build_problem(config)).steps[-1]
    step = solve(build_problem(config), iterate=limit_point()).steps[-1]
    assert step.increments == (0.25, 1.0)
    assert step.cutbacks == 4
    assert len(step.increment_solves) == 2 and sum(step.increment_solves) == step.iterations
    assert "reached in one increment from load factor 0.25" in step.note
    np.testing.assert_allclose(step.coefficients, plain.coefficients, atol=1e-8)


def test_where_the_jump_fails_too_the_run_fails_and_says_so():
    """The increment to the step's end failing as well, the run fails with a message saying
    where, that the jump was tried, and what to change."""
    with pytest.raises(IncrementFailed) as failed:
        solve(build_problem(load_config(limit_plate())), iterate=limit_point(True))
    message = str(failed.value)
    assert "(from 0.25, after 3 cut-backs)" in message
    assert "one increment to the step's end (1) failed too" in message
    assert "use more load steps" in message


def test_only_the_last_resort_run_jumps():
    """The jump is tried only in the run whose failure is the solve's: not in the exact attempt
    of a run that is regularised on failure, but in the regularised run (whose increments fail
    alike here, so the solve fails after one jump)."""
    raw = limit_plate()
    del raw["wrinkling"]["residual_stiffness"]
    problem = build_problem(load_config(raw))
    assert problem.regularised_model is not None
    with pytest.raises(IncrementFailed) as failed:
        solve(problem, iterate=limit_point(True))
    message = str(failed.value)
    assert message.startswith("the exact relaxed energy")
    assert message.count("one increment to the step's end (1) failed too") == 1
    assert message.index("one increment to the step") > message.index("the regularised run")


def test_each_increment_counts_its_solves_failed_tries_included():
    """An increment longer than 0.3 spends 3 corrections and fails.  Each converged increment
    counts its own solves and those of every try that failed since the increment before (the
    attempts between, in order); the counts add up to the step's solves."""
    too_long = synthetic_increments(lambda s, reached: s - reached > 0.3 + 1e-12,
                                    "increment too long", spent=3)
    config = load_config(plate(steps=2, strategies=without("continuation",
                                                           "dynamic-relaxation")))
    solution = solve(build_problem(config), iterate=too_long)
    failed = 0
    for step in solution.steps:
        groups, spent = [], 0
        for attempt in step.attempts:
            spent += attempt.solves
            if attempt.converged:
                groups.append(spent)
                spent = 0
        assert step.increment_solves == tuple(groups)
        assert len(step.increment_solves) == len(step.increments)
        assert sum(step.increment_solves) == step.iterations
        failed += step.failed_solves
    assert failed >= 3 and failed % 3 == 0          # the synthetic failures were counted
