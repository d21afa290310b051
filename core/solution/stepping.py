"""Load stepping: the configured load factors reached by adaptive increments
(:func:`solve_steps`).

Each step (a configured load factor, ``[solver] load_factors`` or ``steps``) is reached by one
or more increments, each solved by the increment's strategies
(:func:`tensionfield.solution.strategies.solve_increment`: Newton, then the continuation and
the dynamic-relaxation fallback).  **The step rule** is the standard automatic increment
control (Crisfield, *Non-linear Finite Element Analysis of Solids and Structures*, vol. 1,
1991): the size **grows** (by ``growth``, 1.5) after an easy increment (at most ``easy_solves``
linear solves) and is **halved** after a failed one (a cut-back, from the last converged
state, at most ``max_cutbacks`` times per step).  Besides, as the code does it:

* an increment costing at least ``hard_solves`` makes the next ``shrink`` (0.5) of its size,
  except the run's first (from the stress-free state, where the state pattern emerges from
  nothing; docs/decisions.md, "Where the solves go");
* an increment's cost counts every attempt of its try (a failed predicted start, a failed
  exact attempt before the continuation or the fallback);
* the size adapts from the size tried, not the one taken: clipping an increment at a step's
  end does not shrink the next; a halving is of the increment tried;
* the first increment is the whole first step, and the adapted size carries over to the next
  step; an increment never passes a step's load factor, and one that would leave a sliver of
  less than half its size before it is taken to it;
* after a jump to the step's end (:class:`~tensionfield.solution.strategies.JumpToStepEnd`)
  the size is the jump's.

From the second converged increment on, an increment starts from the **secant predictor**
(:func:`_predicted`; predictor–corrector continuation, Allgower & Georg, *Introduction to
Numerical Continuation Methods*, 1990) where it is admissible, and from the last converged
state where it is not, or Newton fails from it, or after a cut-back (``[solver] predictor``).

Where an increment fails, a step's strategies are tried
(:class:`~tensionfield.solution.strategies.WholeLoadFirst`,
:class:`~tensionfield.solution.strategies.JumpToStepEnd`), then the run is given up to be
regularised (below), or the increment is cut back, or the run fails
(:class:`~tensionfield.solution.records.IncrementFailed`, with the steps converged).

With ``[wrinkling] residual_stiffness`` left out (``problem.regularised_model``), a run whose
increment the exact energy fails after the cut-backs that may use the continuation and the
fallback (``NewtonSettings.regularise_after``; the fallback then short,
``exact_fallback_iterations``), or whose step spends more than ``exact_step_solves`` on it, is
solved again from the start by the run's strategy
(:class:`~tensionfield.solution.strategies.Regularisation`), and says so.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import attrs
import numpy as np

from .equilibrium import Equilibrium, Evaluation
from .flat_start import start_state
from .newton import iterate as newton_iterate
from .records import (SOLVE_FAILURES, IncrementFailed, StepLog, StepResult,
                      configured_residual_stiffness)
from .settings import NewtonSettings
from .strategies import (Continuation, DynamicRelaxation, Rerun, Rescue, Run,
                         Stall, strategies_of)


def solve_steps(problem, timings: dict, progress=None,
                iterate: Callable = newton_iterate) -> tuple:
    """Run the configured load steps; return the converged :class:`StepResult` tuple.

    The steps follow the step rule of the module docstring, each recording its Newton
    solves (:attr:`StepResult.attempts`).  Where the exact relaxed energy cannot finish an
    increment and ``[wrinkling] residual_stiffness`` is left out, the whole run is solved again
    with ``auto_residual_stiffness`` (``problem.regularised_model``; the problem's own model is
    never changed), one energy for every step; each step records the value, the first a note
    saying why (:attr:`StepResult.note`).  ``progress(index, n_steps,
    result)``, if given, is called after every converged step (and ``progress.restart(note)``,
    if it has one, before a run is solved again).  ``iterate`` is the Newton iteration every
    strategy runs (:func:`tensionfield.solution.newton.iterate`).
    """
    settings = problem.settings
    strategies = strategies_of(settings.strategies)

    def run(variant, residual_stiffness, note="", regularise=False, last_resort=True):
        return _steps(Run(variant, settings, Equilibrium(variant, timings), strategies,
                          iterate, progress, residual_stiffness, note, regularise,
                          last_resort))

    def again(model, note, last_resort):
        if progress is not None and hasattr(progress, "restart"):
            progress.restart(note)
        # the stiffness the model was built with is the one its steps record
        eps = float(getattr(model, "residual_stiffness", settings.auto_residual_stiffness))
        return run(attrs.evolve(problem, model=model), eps, note, last_resort=last_resort)

    reruns = [s for s in strategies if s.scope == "run" and s.model_of(problem) is not None]
    try:
        return run(problem, configured_residual_stiffness(problem), regularise=bool(reruns),
                   last_resort=not reruns)
    except _Regularise as switch:
        return _rerun(problem, switch, reruns, again, settings)


class _Regularise(Exception):
    """The exact relaxed energy failed an increment: solve the run again, regularised."""

    def __init__(self, note: str, steps: tuple):
        super().__init__(note)
        self.note = note
        self.steps = steps

    @classmethod
    def because(cls, reason: str, steps, settings: NewtonSettings) -> "_Regularise":
        """The switch, its note the ``reason`` the exact energy was given up and what that
        means for the answer."""
        eps = settings.auto_residual_stiffness
        return cls(f"{reason}; the run was solved again from the start with residual_stiffness "
                   f"= {eps:g} of an elastic energy kept in every state (slack and wrinkled "
                   f"zones then carry {eps:g} of the unrelaxed stress: the answers change by "
                   f"about that times the unrelaxed over the carried stress; set [wrinkling] "
                   f"residual_stiffness = 0 to insist on the exact energy)", tuple(steps))


def _rerun(problem, switch: _Regularise, reruns, again, settings) -> tuple:
    """The run solved again by each of ``reruns`` (the run's strategies that apply, in order)
    until one finishes; the last one's run is the last resort.  Where all fail, the failure
    says what each did, with the most steps any of them converged."""
    failure = previous = None
    for k, strategy in enumerate(reruns):
        solve = functools.partial(again, last_resort=k == len(reruns) - 1)
        try:
            return strategy.attempt(Rerun(problem, switch.note, previous, solve, settings))
        except IncrementFailed as exc:
            before = switch.steps if failure is None else failure.steps
            steps = exc.steps if len(exc.steps) >= len(before) else before
            failure = IncrementFailed(f"{switch.note if failure is None else failure}; "
                                      f"{strategy.failed_too}: {exc}", steps)
            previous = exc
    raise failure


@attrs.define(eq=False)
class _Path:
    """Where the run has got to: the last converged state (mutable: the step loop advances
    it)."""

    d: np.ndarray
    lam: np.ndarray
    s: float = 0.0
    #: its evaluation (None before the first increment)
    ev: Evaluation | None = None
    #: ``(s, d, λ)`` of the converged increment before the last (the secant's other end)
    before: tuple | None = None
    #: the adapted increment size, carried from step to step
    carried: float | None = None


def _steps(run: Run) -> tuple:
    """The load-step loop of :func:`solve_steps` for one run (the exact energy's, or one
    solved again): one :class:`StepResult` per load factor, or the steps a step's strategy
    reached them by.  Raises :class:`_Regularise` where the run gives the exact energy up,
    :class:`IncrementFailed` where a step fails."""
    d, lam, note = start_state(run)
    if note:
        run = attrs.evolve(run, note=f"{run.note}; {note}" if run.note else note)
    path = _Path(d, lam)
    steps = []
    factors = run.settings.load_factors
    for index, target in enumerate(factors):
        outcome = _step(run, path, steps, index, target)
        if isinstance(outcome, Rescue):
            return outcome.steps
        steps.append(outcome)
        if run.progress is not None:
            run.progress(index, len(factors), outcome)
    return tuple(steps)


def _step(run: Run, path: _Path, steps: list, index: int, target) -> StepResult | Rescue:
    """Step ``index`` of the run, from ``path`` to load factor ``target`` by adaptive
    increments: its record, or the rescue that reached the whole run's steps."""
    settings, eq = run.settings, run.eq
    log = StepLog(eq.factorisations)
    notes = [run.note] if run.note and index == 0 else []
    jumped = False
    span = target - path.s
    ds = span if path.carried is None else path.carried
    # growth and shrinking never take the size below the smallest the cut-backs allow
    smallest = span * 0.5 ** settings.max_cutbacks
    while path.s < target - 1e-14 * max(1.0, abs(target)):
        s_try = path.s + ds
        if target - s_try < 0.5 * ds:      # no sliver before the step's end: take it
            s_try = target
        attempted = s_try - path.s
        try:
            d, lam, ev, cost = _try_increment(run, path, log, s_try)
        except SOLVE_FAILURES as failure:
            log.cutbacks += 1
            rescue = _after_failure(run, path, log, steps, index, target, s_try, failure)
            if rescue is None:
                ds = 0.5 * attempted            # cut back
                continue
            if rescue.steps is not None:
                return rescue
            # the step's end reached in one go: the next step starts from this increment's
            # size, and without the secant predictor (the path has jumped)
            notes.append(rescue.note)
            jumped = True
            ds = target - path.s
            (path.d, path.lam, path.ev), path.s, path.before = rescue.state, target, None
            log.converged(target)
            continue
        path.before = (path.s, path.d, path.lam)
        path.d, path.lam, path.ev, path.s = d, lam, ev, s_try
        log.converged(s_try)
        _check_exact_budget(run, log, steps, path.s, index, target)
        ds = _next_size(ds, cost, attempted, smallest,
                        spared=not (steps or len(log.increments) > 1), settings=settings)
    if path.ev is None or not log.increments:
        # a step that coincides with the last (to 1e-14): its state, evaluated there
        path.ev = eq.evaluate(path.d, path.lam, target)
        log.history.append(path.ev.merit)
    path.s = max(path.s, target)
    if log.increments:
        path.carried = ds
    # one energy per linear solve, failed attempts included
    return log.result(eq, target, path.d, path.lam, path.ev, run.residual_stiffness,
                      "; ".join(notes), "jump-to-step-end" if jumped else "")


def _next_size(ds: float, cost: int, attempted: float, smallest: float, spared: bool,
               settings: NewtonSettings) -> float:
    """The step rule after a converged increment of ``cost`` solves (``attempted`` long, the
    size ``ds``): grown by ``growth`` after an easy one, ``shrink`` of the size tried after a
    hard one (not at least ``smallest``; ``spared``: the run's first, which never shrinks the
    next), else kept."""
    if cost <= settings.easy_solves:
        return ds * settings.growth
    if cost >= settings.hard_solves and not spared:
        return max(settings.shrink * attempted, smallest)
    return ds


def _try_increment(run: Run, path: _Path, log: StepLog, s_try) -> tuple:
    """One try of the increment from ``path`` to ``s_try``: ``(d, λ, evaluation, cost)``,
    its cost every linear solve of the try.  The continuation at the first attempts and the
    last, the fallback after the first cut-back and at the last (``continuation_at``,
    ``fallback_at``; the fallback only where the continuation may run, and short while the
    run may still be regularised); the predictor only for an increment's first try."""
    settings = run.settings
    last = log.cutbacks == settings.max_cutbacks
    rescues = ()
    if log.cutbacks in settings.continuation_at or last:
        fallback = log.cutbacks in settings.fallback_at or last
        rescues = (Continuation.name,) + ((DynamicRelaxation.name,) if fallback else ())
    budget = (min(settings.exact_fallback_iterations, settings.fallback_iterations)
              if run.regularise else None)
    start = (_predicted(run.eq, path.before, path.d, path.lam, path.s, s_try, settings)
             if log.cutbacks == 0 and settings.predictor else None)
    spent = len(log.energies)
    d, lam, ev, _ = run.solve(log, path.d, path.lam, s_try, rescues, start, budget)
    return d, lam, ev, len(log.energies) - spent


def _after_failure(run: Run, path: _Path, log: StepLog, steps: list, index: int, target,
                   s_try, failure: Exception) -> Rescue | None:
    """What a failed try leads to: a step's strategy that rescued it, the run given up to be
    regularised (:class:`_Regularise`), the run's failure (:class:`IncrementFailed`, once
    the cut-backs are exhausted), or None: cut back.  (The jump to the step's end runs in
    the last-resort run only, the regularisation in the run that may be regularised: never
    both.)"""
    settings = run.settings
    stall = Stall(run, path.d, path.lam, path.s, target, log.cutbacks, failure, tuple(steps),
                  log)
    tried = ""
    for strategy in run.scoped("step"):
        rescue = strategy.attempt(stall)
        if rescue is not None and (rescue.steps is not None or rescue.state is not None):
            return rescue
        if rescue is not None and rescue.failed:
            tried += f"; {rescue.failed}"
    if run.regularise and log.cutbacks > settings.regularise_after:
        # the exact relaxed energy failed, rescue included: the run is solved again from the
        # start with a residual stiffness, and says so
        spent = sum(len(r.energy_history) for r in steps) + len(log.energies)
        raise _Regularise.because(
            f"the exact relaxed energy (with its continuation) did not converge at load factor "
            f"{s_try:.6g} (step {index + 1}, {spent} Newton corrections spent on it): "
            f"{failure}", steps, settings) from None
    if log.cutbacks > settings.max_cutbacks:
        raise IncrementFailed(
            f"Newton diverged at load factor {s_try:.6g} (from {path.s:.6g}, after "
            f"{log.cutbacks - 1} cut-backs): {failure}" + tried
            + "; use more load steps or a larger max_iterations, or solver.control = "
              "\"arc-length\" if the load passes a maximum here (a limit point: load control "
              "finds no equilibrium beyond it)"
            + ("" if run.residual_stiffness else
               " (where zones carry no stiffness, [wrinkling] residual_stiffness > 0 "
               "helps, at the price of a changed answer)"),
            tuple(steps)) from None
    return None


def _check_exact_budget(run: Run, log: StepLog, steps: list, s, index: int, target) -> None:
    """A step of the run that may be regularised that has spent more than
    ``exact_step_solves`` on the exact energy and is not finished: the exact problem is taken
    to be nearly singular, and the run regularised (:class:`_Regularise`)."""
    settings = run.settings
    if run.regularise and len(log.energies) > settings.exact_step_solves \
            and s < target - 1e-14 * max(1.0, abs(target)):
        spent = sum(len(r.energy_history) for r in steps) + len(log.energies)
        raise _Regularise.because(
            f"the exact relaxed energy needed more than {settings.exact_step_solves} Newton "
            f"corrections in step {index + 1} and had reached load factor {s:.6g} "
            f"of {target:.6g} ({spent} spent on it): the exact problem is nearly "
            f"singular here", steps, settings)


def _predicted(eq: Equilibrium, before, d, lam, s, s_try, settings: NewtonSettings):
    """The secant predictor of an increment: the last two converged states extrapolated
    linearly in the load factor towards ``s_try``, ``d + r (d − d₀)`` with
    ``r = min((s_try − s)/(s − s₀), predictor_max_ratio)`` (and so the multipliers), or None
    where there is no earlier state, the predicted one is inadmissible (a fold, a non-finite
    energy) or, where the prescribed values do not change over the increment (loads only: the
    last state meets the constraints as well), its potential is not lower than the last
    state's; a linear model needs none.  Prescribed translations are linear in the load factor,
    so there the predicted state meets the increment's constraints; a prescribed rotation is
    not, and the first correction imposes it, as it does from the last state."""
    if before is None or eq.problem.model.is_linear:
        return None
    s0, d0, lam0 = before
    if s - s0 <= 0.0:
        return None
    ratio = min((s_try - s) / (s - s0), settings.predictor_max_ratio)
    d_p, lam_p = d + ratio * (d - d0), lam + ratio * (lam - lam0)
    try:
        start = eq.evaluate(d_p, lam_p, s_try)
        if not np.isfinite(start.potential):
            return None
        constraints = eq.problem.constraints
        if np.array_equal(constraints.values(s), constraints.values(s_try)):
            # both starts meet the constraints: the predictor must lower the potential
            if not start.potential < eq.evaluate(d, lam, s_try).potential:
                return None
    except (ArithmeticError, FloatingPointError):
        return None             # a state the model cannot evaluate: no prediction
    eq.prepared = (d_p, lam_p, s_try, start)     # the increment starts there: evaluated once
    return d_p, lam_p
