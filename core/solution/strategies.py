"""What an increment, a load step or a run may try when Newton fails: one class per entry of
``[solver] strategies``, in its canonical order (README, Solver).

Each strategy declares its ``name`` (its ``[solver] strategies`` entry) and its ``scope``
(what it rescues) and evaluates one method, ``attempt(context)``:

* :class:`Newton` (increment): Newton from the predicted start, then from the last state;
* :class:`Continuation` (increment): Newton through smoothed energies driven to the exact one;
* :class:`DynamicRelaxation` (increment): kinetic damping from the last state, Newton to finish;
* :class:`WholeLoadFirst` (step): the whole load at once, the earlier steps by unloading;
* :class:`JumpToStepEnd` (step): one increment past a stall to the step's end;
* :class:`Regularisation` (run): the run again with a residual stiffness (of the configured
  residual energy);

An increment's strategies (:class:`Trial` context) return the converged ``(d, λ, evaluation,
solves)`` or raise :class:`~tensionfield.solution.records.IterationsFailed`, the failure the
next one starts from (:func:`solve_increment`); a step's (:class:`Stall`) return a
:class:`Rescue` or None where they do not apply; a run's (:class:`Rerun`) return the run's
steps or raise :class:`~tensionfield.solution.records.IncrementFailed`.  Which of an increment's
rescues a try may use (the cut-back count decides) and when a run is regularised is the step
loop's (:mod:`tensionfield.solution.stepping`).  Every Newton solve runs ``iterate``
(:func:`tensionfield.solution.newton.iterate`, or a replacement given to ``solve``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import attrs
import numpy as np

from . import dynamic_relaxation
from .equilibrium import Equilibrium
from .records import SOLVE_FAILURES, Attempt, IncrementFailed, IterationsFailed, StepLog
from .settings import NewtonSettings


def _smoothing(eq: Equilibrium) -> float:
    """The smoothing width the model solves with now (0 for a model without one)."""
    return float(getattr(eq.problem.model, "smoothing", 0.0))


def _headline(failure: Exception) -> str:
    """A failure's message up to its first colon: what failed, for a step's note."""
    return str(failure).split(":", 1)[0]


# -- the contexts ---------------------------------------------------------------------------

@attrs.frozen(eq=False)
class Trial:
    """One try of an increment: from the converged state ``(d, λ)`` to load factor ``s``."""

    eq: Equilibrium
    d: np.ndarray
    lam: np.ndarray
    s: float
    settings: NewtonSettings
    #: the step's log, which every Newton solve of the try appends to
    log: StepLog
    #: the Newton iteration (:func:`tensionfield.solution.newton.iterate`)
    iterate: Callable
    #: the secant predictor's start ``(d, λ)``, or None
    start: tuple | None = None
    #: the names of the rescues this try may use after Newton failed
    rescues: frozenset = frozenset()
    #: the dynamic-relaxation fallback's budget (None: ``[solver] fallback_iterations``)
    fallback_iterations: int | None = None
    #: the failure of the strategy before (None for the first)
    failure: IterationsFailed | None = None

    def newton(self, stage: str, d, lam, settings: NewtonSettings | None = None):
        """``iterate`` from ``(d, λ)`` at the try's load factor, recorded in the log as an
        :class:`~tensionfield.solution.records.Attempt` of ``stage`` whether it converged or
        failed, with the model's smoothing width at the time; its solves are the corrections
        it appended to the log's energies."""
        log = self.log
        spent = len(log.energies)
        smoothing = _smoothing(self.eq)
        try:
            result = self.iterate(self.eq, d, lam, self.s, settings or self.settings,
                                  log.history, log.energies)
        except SOLVE_FAILURES:
            if log.attempts is not None:
                log.attempts.append(Attempt(float(self.s), stage, smoothing,
                                            len(log.energies) - spent, False))
            raise
        if log.attempts is not None:
            log.attempts.append(Attempt(float(self.s), stage, smoothing,
                                        len(log.energies) - spent, True))
        return result


def solve_increment(trial: Trial, strategies) -> tuple:
    """The increment solved by the first of ``strategies`` (an increment's, canonical order)
    that converges: the first (Newton) always, each later one where ``trial.rescues`` lists
    it, from the failure of the one before.  Returns ``(d, λ, evaluation, solves)``; raises
    the last :class:`IterationsFailed` when everything failed (other solve failures, a
    non-finite linear solve, end the increment at once)."""
    failure = None
    for strategy in strategies:
        if failure is not None and strategy.name not in trial.rescues:
            continue
        try:
            return strategy.attempt(attrs.evolve(trial, failure=failure))
        except IterationsFailed as exc:
            failure = exc
    raise failure


@attrs.frozen(eq=False)
class Run:
    """One run of the load steps: a problem (its model the one this run solves with), its
    evaluator and the strategies configured."""

    problem: object
    settings: NewtonSettings
    eq: Equilibrium
    #: the strategy objects of ``[solver] strategies`` (:func:`strategies_of`)
    strategies: tuple
    iterate: Callable
    #: ``progress(index, n_steps, step)`` after every converged step, or None
    progress: Callable | None
    #: the model's residual stiffness, recorded with every step
    residual_stiffness: float
    #: the run's note, on its first step's record
    note: str = ""
    #: the exact energy's run, which a failure makes regularised
    regularise: bool = False
    #: the run whose failure is the solve's (no other energy is tried after it)
    last_resort: bool = False

    def scoped(self, scope: str) -> tuple:
        """The configured strategies of ``scope`` ("increment", "step", "run"), in order."""
        return tuple(s for s in self.strategies if s.scope == scope)

    def solve(self, log: StepLog, d, lam, s, rescues=(), start=None,
              fallback_iterations: int | None = None) -> tuple:
        """:func:`solve_increment` of one try of this run (``rescues``: the names it may
        use)."""
        trial = Trial(self.eq, d, lam, s, self.settings, log, self.iterate, start,
                      frozenset(rescues), fallback_iterations)
        return solve_increment(trial, self.scoped("increment"))


@attrs.frozen(eq=False)
class Stall:
    """A step whose increment failed: from the converged ``(d, λ)`` at ``s`` towards
    ``target``, after ``cutbacks`` failures in the step (this one counted)."""

    run: Run
    d: np.ndarray
    lam: np.ndarray
    s: float
    target: float
    cutbacks: int
    failure: Exception
    #: the steps converged before this one
    steps: tuple
    log: StepLog


@attrs.frozen(eq=False)
class Rescue:
    """What a step's strategy achieved: the run's steps (``steps``), or the step's end
    reached (``state``: ``(d, λ, evaluation)``, with a ``note`` for the step); neither where
    it was tried and failed, ``failed`` saying so for the run's failure message."""

    steps: tuple | None = None
    state: tuple | None = None
    note: str = ""
    failed: str = ""


@attrs.frozen(eq=False)
class Rerun:
    """A run the exact energy could not finish, to be solved again: the configured
    ``problem``, why the exact energy was given up (``reason``), the failure of the run
    before (None for the first rerun) and ``solve(model, note)``, which runs the steps with
    another wrinkle model and returns them."""

    problem: object
    reason: str
    previous: IncrementFailed | None
    solve: Callable
    settings: NewtonSettings


# -- an increment's strategies ---------------------------------------------------------------

@attrs.frozen
class Newton:
    """Newton on the configured energy: from the secant predictor's start where there is one
    (its trust-region gain restored if it fails), then from the last converged state."""

    name: ClassVar[str] = "newton"
    scope: ClassVar[str] = "increment"

    def attempt(self, trial: Trial) -> tuple:
        if trial.start is not None:
            gain = trial.eq.gain
            try:
                return trial.newton("predicted", *trial.start)
            except SOLVE_FAILURES:
                # from the last state instead, as without the predictor: the trust region's
                # gain as it was
                trial.eq.gain = gain
        return trial.newton("exact", trial.d, trial.lam)


def _strain_scale(eq: Equilibrium, d) -> float:
    """Weighted RMS of the strain's principal values at ``d`` (0 if not finite), in the
    model's own strain measure (a wrinkle model's ``strain``)."""
    p = eq.problem
    E = p.model.strain(p.assembler.displacement_gradient(d))
    w = p.rule.weights
    value = float(np.sqrt((w @ np.einsum("nij,nij->n", E, E)) / max(w.sum(), 1e-300)))
    return value if np.isfinite(value) else 0.0


def _level_settings(settings: NewtonSettings) -> NewtonSettings:
    """The settings of an intermediate continuation level: the tolerances loosened to
    ``level_tolerance`` (never tightened)."""
    return attrs.evolve(settings, tolerance=max(settings.tolerance, settings.level_tolerance),
                        energy_tolerance=max(settings.energy_tolerance,
                                             settings.level_tolerance))


@attrs.frozen
class Continuation:
    """The increment solved again from its start through smoothed energies (a model with a
    smoothing width), bands ``w0, w0 r, w0 r², ...`` (``continuation_start`` times the RMS
    strain of the failed iterate, ratio ``continuation_ratio``, at most
    ``continuation_levels``), each solve starting from the last, the levels before the last
    to ``level_tolerance``, and finally the configured energy: homotopy continuation (Allgower
    & Georg, *Introduction to Numerical Continuation Methods*, 1990).  A chain that fails
    keeps none of its levels."""

    name: ClassVar[str] = "continuation"
    scope: ClassVar[str] = "increment"

    def attempt(self, trial: Trial) -> tuple:
        eq, failure, settings = trial.eq, trial.failure, trial.settings
        model = eq.problem.model
        scale = 0.0
        if hasattr(model, "configured_smoothing"):
            scale = max(_strain_scale(eq, failure.state[0]) if failure.state else 0.0,
                        _strain_scale(eq, trial.d))
        if not scale > 0.0:
            raise failure
        final = model.configured_smoothing
        widths = [w for w in (settings.continuation_start * scale
                              * settings.continuation_ratio**k
                              for k in range(settings.continuation_levels)) if w > final]
        widths.append(final)
        level = _level_settings(settings)
        attempts = trial.log.attempts
        chain = len(attempts) if attempts is not None else 0
        d, lam, total = trial.d, trial.lam, 0
        try:
            for width in widths:
                model.smoothing = width
                d, lam, ev, solves = trial.newton("continuation", d, lam,
                                                  settings if width == final else level)
                total += solves
            return d, lam, ev, total
        except IterationsFailed as exc:
            if attempts is not None:
                # the levels before the one that failed were thrown away with it
                attempts[chain:] = [attrs.evolve(a, converged=False) for a in attempts[chain:]]
            raise IterationsFailed(f"{failure}; with continuation, at smoothing "
                                   f"{width:.2e}: {exc}", failure.state) from None
        finally:
            model.smoothing = final


@attrs.frozen
class DynamicRelaxation:
    """The increment relaxed from its start by kinetic damping
    (:func:`tensionfield.solution.dynamic_relaxation.relax_increment`, no tangent solve) to
    ``fallback_tolerance``, within the try's budget of time steps, then finished by Newton
    from there (its tolerance, quadratic convergence near the solution).  Not for penalty
    conditions."""

    name: ClassVar[str] = "dynamic-relaxation"
    scope: ClassVar[str] = "increment"

    def attempt(self, trial: Trial) -> tuple:
        eq, failure, log = trial.eq, trial.failure, trial.log
        if eq.method == "penalty":
            raise failure
        iterations = (trial.settings.fallback_iterations if trial.fallback_iterations is None
                      else trial.fallback_iterations)
        if eq.projection is None:
            eq.projection = dynamic_relaxation.ConstraintProjection(eq.G)
        relaxed = None              # the relaxation's attempt, once it converged
        try:
            d, lam, _, _, stats = dynamic_relaxation.relax_increment(
                eq, eq.projection, trial.d, trial.lam, trial.s,
                trial.settings.fallback_tolerance, iterations, "reset", None, eq.timings)
            relaxed = Attempt(float(trial.s), "fallback", _smoothing(eq))  # time steps, no solve
            if log.attempts is not None:
                log.attempts.append(relaxed)
            log.history.extend(stats["residual_history"])
            return trial.newton("fallback", d, lam)
        except ArithmeticError as exc:
            if log.attempts is not None:
                if relaxed is None:
                    log.attempts.append(Attempt(float(trial.s), "fallback", _smoothing(eq), 0,
                                                False))
                else:               # relaxed, but the polish failed: its state was not kept
                    where = max(k for k, a in enumerate(log.attempts) if a is relaxed)
                    log.attempts[where] = attrs.evolve(relaxed, converged=False)
            raise IterationsFailed(f"{failure}; then dynamic relaxation: {exc}",
                                   failure.state) from None


# -- a step's strategies -------------------------------------------------------------------

@attrs.frozen
class WholeLoadFirst:
    """Where a run's first increment fails from the unloaded state: the whole load in one
    increment (the continuation, no fallback), then each earlier load factor in turn from the
    one above it, an unloading increment halved where it fails (``max_cutbacks``).  For a
    load that must first swing the membrane round, a cut-back makes the increment no easier.
    Only in a run that will not be solved again (in the exact attempt of a run that may still
    be regularised it rescued nothing and cost time: docs/decisions.md, "The whole load
    first").  Where the whole load or an unloading increment fails, the solves spent are
    added to the first step's log and the step loop cuts back as before."""

    name: ClassVar[str] = "whole-load-first"
    scope: ClassVar[str] = "step"

    def attempt(self, stall: Stall) -> Rescue | None:
        run, log = stall.run, stall.log
        factors = run.settings.load_factors
        if run.regularise or stall.cutbacks != 1 or stall.steps or stall.s != 0.0 \
                or len(factors) <= 1:
            return None
        final = factors[-1]
        whole = StepLog(run.eq.factorisations, log.history, log.energies, log.attempts)
        try:
            d, lam, ev, _ = run.solve(whole, stall.d, stall.lam, final, {Continuation.name})
        except SOLVE_FAILURES:
            return None
        why = (f"reached by unloading from the whole load (load factor {final:.6g}, solved "
               f"first): the first increment found no equilibrium from the unloaded state "
               f"({_headline(stall.failure)})")
        whole.cutbacks = 1
        whole.converged(final)
        results = {final: whole.result(run.eq, final, d, lam, ev, run.residual_stiffness,
                                       why, self.name)}
        s_done = final
        for target in reversed(factors[:-1]):
            step = StepLog(run.eq.factorisations)
            reached = _unload(run, step, d, lam, ev, s_done, target)
            if reached is None:
                # no way down from the whole load: every solve spent here counts towards the
                # first step the caller goes on with (the whole load's own are in it already)
                for spent in [results[f] for f in results if f != final] + [step]:
                    log.add(spent)
                return None
            d, lam, ev, s_done = reached
            # the run's note (why it is regularised) on its first step, as without the rule
            note = "; ".join(n for n in (run.note if target == factors[0] else "", why) if n)
            results[target] = step.result(run.eq, target, d, lam, ev, run.residual_stiffness,
                                          note, self.name)
        steps = tuple(results[f] for f in factors)
        if run.progress is not None:
            for index, step in enumerate(steps):
                run.progress(index, len(factors), step)
        return Rescue(steps=steps)


def _unload(run: Run, log: StepLog, d, lam, ev, s, target):
    """Increments from the converged ``(d, λ)`` (evaluated as ``ev``) at ``s`` down to
    ``target``, each halved where it fails (the fallback at the attempts ``fallback_at``), up to
    ``max_cutbacks`` times: ``(d, λ, evaluation, s)`` reached, or None."""
    settings = run.settings
    ds = target - s
    while s > target + 1e-14 * max(1.0, abs(target)):
        s_try = max(s + ds, target)
        rescues = {Continuation.name}
        if log.cutbacks in settings.fallback_at:
            rescues.add(DynamicRelaxation.name)
        try:
            d_new, lam_new, ev, _ = run.solve(log, d, lam, s_try, rescues)
        except SOLVE_FAILURES:
            log.cutbacks += 1
            if log.cutbacks > settings.max_cutbacks:
                return None
            ds *= 0.5
            continue
        d, lam, s = d_new, lam_new, s_try
        log.converged(s_try)
    return d, lam, ev, s


@attrs.frozen
class JumpToStepEnd:
    """Where a step's cut-backs are exhausted part-way (above load factor 0) in the run whose
    failure would be the solve's: one more increment from the last converged state to the
    step's end, with the continuation and the full fallback.  At a limit point of the load
    path a smaller increment is no easier, a longer one may land past it; tried in the
    earlier runs as well it rescued nothing there and cost time (docs/decisions.md, "One
    increment past a stall")."""

    name: ClassVar[str] = "jump-to-step-end"
    scope: ClassVar[str] = "step"

    def attempt(self, stall: Stall) -> Rescue | None:
        run = stall.run
        if not (stall.cutbacks > run.settings.max_cutbacks and run.last_resort
                and stall.s > 0.0):
            return None
        try:
            d, lam, ev, _ = run.solve(stall.log, stall.d, stall.lam, stall.target,
                                      {Continuation.name, DynamicRelaxation.name})
        except SOLVE_FAILURES:
            return Rescue(failed=f"one increment to the step's end ({stall.target:.6g}) "
                                 f"failed too")
        return Rescue(state=(d, lam, ev), note=(
            f"reached in one increment from load factor {stall.s:.6g}, where the increments "
            f"beyond it failed however small ({stall.cutbacks - 1} cut-backs: "
            f"{_headline(stall.failure)}), as at a limit point of the load path, where the "
            f"tangent is singular and the membrane may snap to another equilibrium"))


# -- a run's strategies ---------------------------------------------------------------------

@attrs.frozen
class Regularisation:
    """The whole run solved again from the start with ``auto_residual_stiffness`` of the
    model's residual energy kept in every state (``problem.regularised_model``: ``[wrinkling]
    residual_stiffness`` left out and the model honours it), one energy for every step; its
    first step's note says why (docs/decisions.md, "A regularisation by default where the
    exact energy fails")."""

    name: ClassVar[str] = "regularisation"
    scope: ClassVar[str] = "run"
    #: how a failure of its run reads in the solve's failure message
    failed_too: ClassVar[str] = "the regularised run failed too"

    @staticmethod
    def model_of(problem):
        """The wrinkle model this run solves with (None: the strategy does not apply)."""
        return problem.regularised_model

    def attempt(self, rerun: Rerun) -> tuple:
        return rerun.solve(self.model_of(rerun.problem), rerun.reason)


#: every strategy, in the canonical order of ``[solver] strategies``
STRATEGIES = (Newton, Continuation, DynamicRelaxation, WholeLoadFirst, JumpToStepEnd,
              Regularisation)


def strategies_of(names) -> tuple:
    """The strategy objects of ``[solver] strategies`` (validated names), in their order."""
    known = {strategy.name: strategy for strategy in STRATEGIES}
    return tuple(known[name]() for name in names)
