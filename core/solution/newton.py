"""The globalised Newton iteration of one load increment (:func:`iterate`).

The unknowns are the dof coefficients ``d`` and, with multipliers, ``λ``.  At load factor ``s``
the equations are ``R = f_int(d) - s f_ext + Gᵀλ = 0`` and ``G d = g(s)`` (penalty:
``R = f_int - s f_ext + α Gᵀ(G d - g)``).  Prescribed displacements, rotations and loads all
scale with ``s`` (load or displacement control alike).

**Convergence** (:func:`_converged`): the relative residual ``‖R‖ / max(‖s f_ext‖, ‖r‖)``
(``r`` the reactions: the force actually carried; at least ``unrelaxed_share`` of the force of
the unrelaxed law, the scale of a membrane that carries nothing) and the relative constraint
violation are within ``tolerance`` (or the residual is at the round-off of the forces summed)
*and* the energy norm ``|Δd·R|`` of the last Newton correction, relative to the first of the
increment, is within ``energy_tolerance`` (both recorded per iteration).

**The Levenberg–Marquardt shift** (:func:`_shift`): each correction solves
``(K + μ K0) δ = −R`` in the metric of the undeformed tangent ``K0``, ``μ = θ min(r, 1)``:
proportional to the residual (Fan & Yuan 2005, "On the quadratic convergence of the
Levenberg–Marquardt method without nonsingularity assumption", *Computing* 74:23), so the final
convergence stays quadratic where the relaxed energy is twice differentiable at the solution
(where points sit on a state transition there, free corners at the wrinkled/slack border, it
is linear).  A correction must be a descent direction of the total potential ``Π``
(:meth:`Equilibrium.evaluate` returns it with the residual, its gradient), else ``θ`` grows
and the system is solved again.

**Globalisation by the total potential** (``[solver] globalisation``): the energy line search
(:func:`_line_search`, Armijo backtracking with quadratic interpolation: Nocedal & Wright,
*Numerical Optimization*, 2nd ed. 2006, Section 3.5), whose full step's ratio ``ρ`` of the
actual to the predicted energy decrease adapts ``θ`` (a trust region in the metric ``K0``:
Moré 1978, "The Levenberg–Marquardt algorithm: implementation and theory"); or the
trust-region step alone (:func:`_trust_region_step`, Nocedal & Wright Algorithm 4.1).
``line_search = false`` keeps the earlier fixed rule (full steps, no shift for an
increment's first correction, ``damping · min(r, 0.1)`` after it).

The Newton system is solved by :meth:`Equilibrium.direction` (sparse factorisations, later
tangents first by GMRES on the last one, to ``linear_tolerance``).  An increment whose
iterations fail (no convergence within ``max_iterations``, non-finite values, a relative
residual above ``1e8``) raises :class:`IterationsFailed`; what is tried then (continuation,
dynamic relaxation, cut-backs, a regularised run) is :mod:`tensionfield.solution.strategies`
and :mod:`tensionfield.solution.stepping`.  Every tuning value is a field of
:class:`~tensionfield.solution.settings.NewtonSettings`.
"""

from __future__ import annotations

import numpy as np

from .equilibrium import TAUT_FLAG, Equilibrium, Evaluation, _relative
from .records import (SOLVER_STAGES, Attempt, IncrementFailed, IterationsFailed, StepResult,
                      configured_residual_stiffness, residual_energy_of)
from .settings import NewtonSettings

# the records and the evaluator are re-exported for the importers of this module's earlier
# layout (tensionfield.solution.newton.IncrementFailed, .StepResult, .Equilibrium, ...)
__all__ = ["SOLVER_STAGES", "Attempt", "Equilibrium", "Evaluation", "IncrementFailed",
           "IterationsFailed", "StepResult", "TAUT_FLAG", "configured_residual_stiffness",
           "iterate", "residual_energy_of"]


def _converged(ev: Evaluation, energy: float, settings: NewtonSettings, floored: int = 0,
               linear: bool = False) -> bool:
    """Relative residual and constraint violation within ``tolerance`` and the relative energy
    of the last correction within ``energy_tolerance``.

    ``linear``: the problem is linear (its tangent is exact everywhere, so a correction lands
    on the solution up to the round-off of the solve): the residual alone decides, and one
    correction, confirmed by the residual after it, is the whole solve.  The energy test guards
    the nonlinear iteration against a small residual that still moves the membrane far; a
    linear problem has no such direction.

    ``floored``: the corrections in a row that left the residual at its round-off floor (a
    floor below ``tolerance``: a meaningful one).  After ``floored_corrections`` of them the
    energy ratio is waived: relative to a first correction that was small itself (a
    continuation level next to its answer), it measures round-off, and no iteration lowers
    it."""
    tolerance = settings.tolerance
    return (ev.relative_residual <= max(tolerance, ev.floor)
            and ev.relative_violation <= tolerance
            and (linear or energy <= settings.energy_tolerance
                 or floored >= settings.floored_corrections))


def _shift(eq: Equilibrium, ev: Evaluation, settings: NewtonSettings, first: bool) -> float:
    """The LM shift ``μ = θ min(r, 1)`` (Fan & Yuan 2005: proportional to the residual, so the
    final convergence stays quadratic), at least ``shift_floor``.

    Without the globalisation (``line_search = false``) the earlier fixed rule: no shift for
    an increment's first correction, ``damping · min(r, 0.1)`` after it (the published studies'
    configs use it, and reproduce their recorded numbers)."""
    if eq.problem.model.is_linear:
        return 0.0
    if not settings.line_search:
        return 0.0 if first else settings.damping * min(ev.merit, 0.1)
    return max(eq.gain * min(ev.merit, 1.0), settings.shift_floor)


def _merit_change(ev: Evaluation, trial: Evaluation, step) -> float:
    """The change of the merit from ``ev`` to ``trial`` (a ``step`` apart): the potential's,
    plus the path integral of the residual's non-gradient part along the step (trapezoidal),
    so that the merit's slope is the residual's (Nitsche under finite strain,
    :meth:`tensionfield.physics.nitsche.NitscheTerms.non_gradient`)."""
    change = trial.potential - ev.potential
    if ev.non_gradient is not None and trial.non_gradient is not None:
        change += 0.5 * float((ev.non_gradient + trial.non_gradient) @ step)
    return change


def _energy_ratio(change: float, predicted: float, noise: float) -> float:
    """The trust region's ratio of the actual to the predicted decrease of the potential for
    a step that changed it by ``change`` where the quadratic model predicted a decrease
    ``predicted``, both measured to ``noise`` (the round-off of the potentials compared).

    A prediction below the round-off cannot be judged, and counts as good (1) unless the
    potential rose beyond its round-off: then the step was a poor one (negative), however large
    that round-off.  A huge step along a soft direction can raise the potential by orders of
    magnitude, and the round-off of the potential it reached then exceeds the prediction;
    read as 1, that lowered the gain to its floor and the iterations stalled at line-search
    steps of 1e-5 (docs/decisions.md, "A poor step read as a good one").

    >>> _energy_ratio(-0.9, 1.0, 1e-12)
    0.9
    >>> _energy_ratio(1e22, 1.0, 3.6e9) < 0.0
    True
    >>> _energy_ratio(1e-13, 1e-13, 1e-12)
    1.0
    """
    if predicted > noise:
        return -change / predicted
    if change > noise:
        return -change / predicted if predicted > 0.0 else -np.inf
    return 1.0


def _line_search(eq: Equilibrium, d, lam, delta, ev: Evaluation, s, slope: float,
                 curvature: float, settings: NewtonSettings):
    """Energy line search along ``delta`` (a descent direction, ``slope = R·Δd < 0``):
    backtracking to the Armijo condition (Nocedal & Wright 2006, Section 3.5, with ``armijo``
    as ``c₁``).

    A trial point is accepted when the potential decreased by the Armijo fraction of its
    first-order prediction (up to the potential's round-off), or, at the full step, when the
    residual fell tenfold (the Newton step near convergence, where the energy differences are at
    round-off); otherwise the step shrinks to the minimiser of the quadratic through ``Π(0)``,
    ``Π'(0)`` and the trial value, within ``[0.1, 0.5]`` of it, for at most
    ``line_search_trials`` trial points.  Returns ``(d, λ, evaluation, α, energy ratio)``;
    ``α = 0`` when no trial point decreased the energy."""
    n = eq.n
    alpha = 1.0
    full_ratio = None           # actual over predicted decrease of the full step
    for _ in range(settings.line_search_trials):
        d_try = d + alpha * delta[:n]
        if eq.method == "penalty":
            trial = eq.evaluate(d_try, lam, s)
        elif alpha == 1.0:
            trial = eq.evaluate(d_try, lam + delta[n:], s)
        else:
            trial = eq.evaluate(d_try, lam, s, fit_multipliers=True)
        lam_try = trial.multipliers
        change = _merit_change(ev, trial, alpha * delta[:n])
        noise = max(ev.energy_noise, trial.energy_noise)
        predicted = -(alpha * slope + 0.5 * alpha**2 * curvature)
        if full_ratio is None:
            full_ratio = (_energy_ratio(change, predicted, noise)
                          if np.isfinite(change) and np.isfinite(trial.merit) else -np.inf)
        if not np.isfinite(ev.potential) and np.isfinite(trial.potential) \
                and np.isfinite(trial.merit):
            # from an inadmissible state (a correction that was not globalised folded a
            # point): any admissible trial is a decrease
            return d_try, lam_try, trial, alpha, full_ratio
        if np.isfinite(trial.merit) and np.isfinite(change):
            if change <= settings.armijo * alpha * slope + noise or (
                    alpha == 1.0 and trial.merit <= 0.1 * ev.merit):
                return d_try, lam_try, trial, alpha, full_ratio
            denominator = 2.0 * (change - slope * alpha)
            guess = -slope * alpha**2 / denominator if denominator > 0 else 0.5 * alpha
            alpha = float(np.clip(guess, 0.1 * alpha, 0.5 * alpha))
        else:
            alpha *= 0.1
    return d, lam, ev, 0.0, full_ratio


def _trust_region_step(eq: Equilibrium, d, lam, delta, ev: Evaluation, s, slope: float,
                       curvature: float, settings: NewtonSettings):
    """The trust-region test of a correction ``delta`` (``[solver] globalisation =
    "trust-region"``): Nocedal & Wright, *Numerical Optimization* (2nd ed., 2006), Algorithm
    4.1, with the subproblem solved by the shifted system ``(K + μ K0) δ = −R`` (Levenberg–
    Marquardt read as a trust region in the metric ``K0``, Moré 1978; ``μ`` proportional to the
    residual, Fan & Yuan 2005).  The full step is taken where the ratio ``ρ`` of the actual to
    the predicted decrease ``−(R·δ + ½ δᵀKδ)`` exceeds ``accept_ratio`` (a prediction below
    the potential's round-off counts as ``ρ = 1``, :func:`_energy_ratio`), else the state stays
    and only ``μ`` grows (the caller adapts it from ``ρ``).  No line search.  Returns
    ``(d, λ, evaluation, ρ)``."""
    n = eq.n
    d_try = d + delta[:n]
    lam_try = lam + delta[n:] if eq.method != "penalty" else lam
    trial = eq.evaluate(d_try, lam_try, s)
    if not (np.isfinite(trial.merit) and np.isfinite(trial.potential)):
        return d, lam, ev, -np.inf
    if not np.isfinite(ev.potential):
        # from an inadmissible state (a correction that was not globalised folded a point):
        # any admissible trial is a decrease
        return d_try, lam_try, trial, 1.0
    change = _merit_change(ev, trial, delta[:n])
    noise = max(ev.energy_noise, trial.energy_noise)
    ratio = _energy_ratio(change, -(slope + 0.5 * curvature), noise)
    if ratio > settings.accept_ratio:
        return d_try, lam_try, trial, ratio
    return d, lam, ev, ratio


def _adapt_gain(eq: Equilibrium, ratio: float, settings: NewtonSettings) -> None:
    """The trust region: the full step's energy ratio ``ρ`` adapts the gain ``θ`` (down by
    ``gain_down`` after a good step, up by ``gain_up`` after a poor one, ``gain_up²`` after
    one that raised the potential), within ``[gain_min, gain_max]``."""
    if ratio > settings.ratio_good:
        eq.gain = max(eq.gain * settings.gain_down, settings.gain_min)
    elif ratio < settings.ratio_poor:
        eq.gain = min(eq.gain * (settings.gain_up if ratio > 0.0 else settings.gain_up**2),
                      settings.gain_max)


def _descent(eq: Equilibrium, ev: Evaluation, settings: NewtonSettings, solves: int,
             linear: bool, feasible: bool):
    """The correction from ``ev``: solved with the shift of :func:`_shift`, and again with a
    16 times larger gain while it is not a descent direction of the potential (the tangent is
    indefinite there), up to ``gain_max`` or the iteration budget.  Returns ``(δ, solves,
    slope)``, ``solves`` counting this correction's solve (its re-solves are not counted
    apart: they are one correction)."""
    while True:
        delta = eq.direction(ev, _shift(eq, ev, settings, solves == 0),
                             0.0 if linear else settings.linear_tolerance)
        solves += 1
        slope = float(delta[:eq.n] @ ev.residual)
        if linear or not feasible or slope < 0.0 or eq.gain >= settings.gain_max:
            return delta, solves, slope
        # not a descent direction: the tangent is indefinite here; shift more
        eq.gain = min(eq.gain * settings.gain_up * 4, settings.gain_max)
        if solves >= settings.max_iterations:
            return delta, solves, slope


def _admissible(d, lam, ev: Evaluation, solves: int):
    """The converged increment, unless the membrane turned inside out somewhere."""
    if ev.inverted:
        raise IterationsFailed(f"the equilibrium found turns the membrane inside out (det F <= 0 "
                               f"at {ev.inverted} integration points): no admissible "
                               f"equilibrium was reached")
    return d, lam, ev, solves


def iterate(eq: Equilibrium, d, lam, s, settings: NewtonSettings, history: list,
            energies: list):
    """Newton iterations at load factor ``s`` from ``(d, λ)``: the converged
    ``(d, λ, evaluation, solves)``, or :class:`IterationsFailed` (an ``ArithmeticError``)
    when the iterations fail.  The merit of each iterate is appended to ``history``, the
    relative energy of each correction to ``energies`` (one per linear solve: what a step
    counts).

    Each correction solves ``(K + μ K0) δ = −R`` (with the constraint rows), ``μ`` from
    :func:`_shift`.  With multipliers the first correction imposes the increment's prescribed
    motion and is taken in full; every later one stays on the constraints and is globalised by
    the total potential: it must be a descent direction (:func:`_descent`), the energy line
    search or the trust-region test picks the step, and the ratio of the actual to the
    predicted energy decrease adapts ``θ`` (:func:`_adapt_gain`).  Every strategy runs this
    function; :func:`tensionfield.solution.solver.solve` takes a replacement (``iterate=``)
    that wraps it, to observe the solves or to force a failure."""
    n = eq.n
    linear = eq.problem.model.is_linear
    # an attempt starts with a gain no larger than the configured one (start_gain_ratio)
    eq.gain = min(eq.gain, settings.start_gain_ratio * float(settings.damping))
    ev = eq.evaluate(d, lam, s)
    start_potential = ev.potential
    first_energy = None
    energy = 1.0                # relative energy of the last correction (none yet)
    solves = 0
    # with multipliers (lagrange, weak-lagrange) the first correction imposes the increment's
    # prescribed motion; the energy globalises only the corrections on the constraints
    feasible = eq.method == "penalty" or not len(ev.violation) or \
        ev.relative_violation <= settings.tolerance
    if ev.relative_residual <= ev.floor and ev.relative_violation <= settings.tolerance \
            and np.isfinite(ev.potential):
        # already in equilibrium to round-off (a continuation level whose band no longer
        # changes the answer): corrections would be round-off, their energies meaningless
        history.append(ev.merit)
        return _admissible(d, lam, ev, 0)
    floored = 0
    for _ in range(settings.max_iterations):
        history.append(ev.merit)
        if solves > 0 and _converged(ev, energy, settings, floored, linear):
            return _admissible(d, lam, ev, solves)
        delta, solves, slope = _descent(eq, ev, settings, solves, linear, feasible)
        work = abs(float(delta @ np.concatenate([ev.residual, ev.violation])))
        first_energy = work if first_energy is None else first_energy
        energy = _relative(work, first_energy) if first_energy else 0.0
        energies.append(energy)
        if linear or not feasible or not settings.line_search:
            d = d + delta[:n]
            lam = lam + delta[n:] if eq.method != "penalty" else lam
            ev = eq.evaluate(d, lam, s)
            feasible = True
        else:
            curvature = float(delta[:n] @ (eq.hessian @ delta[:n]))
            step = (_trust_region_step if settings.globalisation == "trust-region"
                    else _line_search)
            d, lam, ev, *_, ratio = step(eq, d, lam, delta, ev, s, slope, curvature, settings)
            _adapt_gain(eq, ratio, settings)
        if not np.isfinite(ev.merit) or ev.merit > 1e8:
            raise IterationsFailed(f"the relative residual grew to {ev.merit:.3e}")
        floored = floored + 1 if ev.relative_residual <= ev.floor <= settings.tolerance else 0
        if solves >= settings.max_iterations:
            break
    history.append(ev.merit)
    if _converged(ev, energy, settings, floored):
        return _admissible(d, lam, ev, solves)
    raise IterationsFailed(f"no convergence within {settings.max_iterations} iterations "
                           f"(relative residual {history[-1]:.3e}, energy {energy:.3e})"
                           + _mechanism(eq, d, start_potential, ev, settings), (d, lam))


def _mechanism(eq: Equilibrium, d, start_potential: float, ev: Evaluation,
               settings: NewtonSettings) -> str:
    """A note for the failure message when the iterations look like a mechanism: the
    potential fell while the membrane moved by more than ``mechanism_span`` times its size."""
    nodes = eq.problem.discretisation.nodes
    size = float(np.ptp(nodes, axis=0).max())
    moved = float(np.abs(d).max(initial=0.0))
    if size > 0 and moved > settings.mechanism_span * size and ev.potential < start_potential:
        return (f"; the potential kept falling while the membrane moved {moved / size:.3g} "
                f"times its size: no equilibrium, a mechanism (a load on a part that is free "
                f"to move, or held only by a slack zone); support it")
    return ""
