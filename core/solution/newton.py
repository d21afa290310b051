"""Newton–Raphson with load steps, energy-based globalisation, continuation and cut-back.

The unknowns are the dof coefficients ``d`` and, with multipliers, ``λ``.  At load factor ``s``
the equations are ``R = f_int(d) - s f_ext + Gᵀλ = 0`` and ``G d = g(s)`` (penalty:
``R = f_int - s f_ext + α Gᵀ(G d - g)``).  Prescribed displacements, rotations and loads all
scale with ``s`` (load or displacement control alike).

An increment has converged when the relative residual ``‖R‖ / max(‖s f_ext‖, ‖r‖)`` (``r``
the reactions: the force actually carried; at least :data:`UNRELAXED_SHARE` of the force of
the unrelaxed law, which is the scale of a membrane that carries nothing) and the relative
constraint violation are within ``tolerance`` (or the residual is at the round-off of the forces
summed) *and* the energy norm ``|Δd·R|`` of the last Newton correction, relative to the first of
the increment, is within ``energy_tolerance`` (both recorded per iteration).

Globalisation by the total potential ``Π`` (:meth:`Equilibrium.evaluate` returns it with the
residual, whose gradient it is): each correction solves ``(K + μ K0) δ = −R`` (Levenberg–
Marquardt in the metric of the undeformed tangent ``K0``, ``μ = θ min(r, 1)``, see
:func:`_shift`), must be a descent direction of ``Π``, and is scaled by the energy line search
(:func:`_line_search`); the ratio of the actual to the predicted energy decrease of the full
step adapts ``θ`` (a trust region).  The shift vanishing with the residual keeps the final
convergence quadratic where the relaxed energy is twice differentiable at the solution; where
points sit on a state transition there (free corners at the wrinkled/slack border) it is linear.
An increment the exact energy fails is solved again through smoothed energies driven to the
exact one (continuation), and then by dynamic relaxation finished by Newton (the fallback), see
:func:`_solve_increment`.  From the second converged increment on, an increment starts from
the secant predictor (:func:`_predicted`) where it is admissible, and from the last converged
state where it is not or Newton fails from it (``[solver] predictor``).  ``line_search =
false`` keeps the earlier fixed rule (full steps, no
shift for an increment's first correction, ``damping · min(r, 0.1)`` after it).

The Newton system is factorised by :func:`tensionfield.solution.linear_solvers.factorise`
(``[solver] linear_solver``: by default sparse Cholesky where the system is symmetric and
scikit-sparse is installed, else SuperLU, in reverse Cuthill–McKee order for the wide mesh-free
stencils, COLAMD for sparse ones); later tangents are first solved by GMRES preconditioned with the
last LU, to ``LINEAR_TOLERANCE``, and factorised afresh only when that takes more than about half a
factorisation's worth of LU solves.  An increment whose iterations fail (no convergence within
``max_iterations``, non-finite values, a residual ``1e8`` times its start), after the
continuation (and, after the first cut-back and at the last attempt, the fallback), is cut in
half and retried from the last converged state, up to ``max_cutbacks`` times; then
:class:`IncrementFailed` reports the load factor, with the steps already converged.  With
``[wrinkling] residual_stiffness`` left out, a run whose increment the exact energy fails twice
in a step is solved again from the start with a residual stiffness
(:data:`AUTO_RESIDUAL_STIFFNESS`), and says so (:func:`solve_steps`).
"""

from __future__ import annotations

import attrs
import numpy as np

from ..errors import SolverError
from .equilibrium import LINEAR_TOLERANCE, TAUT_FLAG, Equilibrium, Evaluation, _relative
from .records import (SOLVER_STAGES, Attempt, IncrementFailed, IterationsFailed, StepResult,
                      configured_residual_stiffness, residual_energy_of)

__all__ = ["AUTO_RESIDUAL_STIFFNESS", "SOLVER_STAGES", "Attempt", "Equilibrium", "Evaluation",
           "IncrementFailed", "IterationsFailed", "StepResult", "TAUT_FLAG",
           "configured_residual_stiffness", "residual_energy_of", "solve_steps"]


def _converged(ev: Evaluation, energy: float, solver, floored: int = 0,
               linear: bool = False) -> bool:
    """Relative residual and constraint violation within ``tolerance`` and the relative energy
    of the last correction within ``energy_tolerance``.

    ``linear``: the problem is linear (its tangent is exact everywhere, so a correction lands
    on the solution up to the round-off of the solve): the residual alone decides, and one
    correction, confirmed by the residual after it, is the whole solve.  The energy test guards
    the nonlinear iteration against a small residual that still moves the membrane far; a
    linear problem has no such direction.

    ``floored``: the corrections in a row that left the residual at its round-off floor (a
    floor below ``tolerance``: a meaningful one).  After
    :data:`FLOORED_CORRECTIONS` of them the energy ratio is waived: relative to a first
    correction that was small itself (a continuation level next to its answer), it measures
    round-off, and no iteration lowers it."""
    tolerance = solver["tolerance"]
    return (ev.relative_residual <= max(tolerance, ev.floor)
            and ev.relative_violation <= tolerance
            and (linear or energy <= solver["energy_tolerance"]
                 or floored >= FLOORED_CORRECTIONS))


#: corrections in a row at the residual's round-off floor after which the energy ratio is waived
FLOORED_CORRECTIONS = 3
#: Levenberg–Marquardt gain bounds and its adaptation by the energy ratio ρ (actual over
#: predicted decrease): θ ← θ·GAIN_DOWN when ρ > RATIO_GOOD, θ ← θ·GAIN_UP when ρ < RATIO_POOR
GAIN_MIN, GAIN_MAX = 1e-8, 1e8
GAIN_DOWN, GAIN_UP = 0.25, 4.0
RATIO_GOOD, RATIO_POOR = 0.75, 0.25
#: the smallest shift (relative to K0): keeps the system regular where a slack zone carries no
#: stiffness (its points then follow their neighbours as the undeformed membrane would)
SHIFT_FLOOR = 1e-10
#: an increment's attempt starts with a gain of at most this multiple of ``[solver] damping``
START_GAIN_RATIO = 1.0
#: Armijo constant of the energy line search, and the most trial points it evaluates
ARMIJO, LINE_SEARCH_TRIALS = 1e-4, 10


def _shift(eq: Equilibrium, ev: Evaluation, solver, first: bool) -> float:
    """The LM shift ``μ = θ min(r, 1)`` (Fan & Yuan: proportional to the residual, so the final
    convergence stays quadratic), at least :data:`SHIFT_FLOOR`.

    Without the globalisation (``line_search = false``) the earlier fixed rule: no shift for
    an increment's first correction, ``damping · min(r, 0.1)`` after it (the published studies'
    configs use it, and reproduce their recorded numbers)."""
    if eq.problem.model.is_linear:
        return 0.0
    if not solver["line_search"]:
        return 0.0 if first else solver["damping"] * min(ev.merit, 0.1)
    return max(eq.gain * min(ev.merit, 1.0), SHIFT_FLOOR)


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
                 curvature: float):
    """Energy line search along ``delta`` (a descent direction, ``slope = R·Δd < 0``).

    A trial point is accepted when the potential decreased by the Armijo fraction of its
    first-order prediction (up to the potential's round-off), or, at the full step, when the
    residual fell tenfold (the Newton step near convergence, where the energy differences are at
    round-off); otherwise the step shrinks to the minimiser of the quadratic through ``Π(0)``,
    ``Π'(0)`` and the trial value, within ``[0.1, 0.5]`` of it.  Returns ``(d, λ, evaluation,
    α, energy ratio)``; ``α = 0`` when no trial point decreased the energy."""
    n = eq.n
    alpha = 1.0
    full_ratio = None           # actual over predicted decrease of the full step
    for _ in range(LINE_SEARCH_TRIALS):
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
            if change <= ARMIJO * alpha * slope + noise or (
                    alpha == 1.0 and trial.merit <= 0.1 * ev.merit):
                return d_try, lam_try, trial, alpha, full_ratio
            denominator = 2.0 * (change - slope * alpha)
            guess = -slope * alpha**2 / denominator if denominator > 0 else 0.5 * alpha
            alpha = float(np.clip(guess, 0.1 * alpha, 0.5 * alpha))
        else:
            alpha *= 0.1
    return d, lam, ev, 0.0, full_ratio


#: a trust-region step is taken where the actual decrease of the potential is more than this
#: fraction of the predicted one (η of Nocedal & Wright, Algorithm 4.1: any η in [0, 1/4))
ACCEPT_RATIO = 1e-4


def _trust_region_step(eq: Equilibrium, d, lam, delta, ev: Evaluation, s, slope: float,
                       curvature: float):
    """The trust-region test of a correction ``delta`` (``[solver] globalisation =
    "trust-region"``): Nocedal & Wright, *Numerical Optimization* (2nd ed., 2006), Algorithm
    4.1, with the subproblem solved by the shifted system ``(K + μ K0) δ = −R`` (Levenberg–
    Marquardt read as a trust region in the metric ``K0``, Moré 1978; ``μ`` proportional to the
    residual, Fan & Yuan 2005).  The full step is taken where the ratio ``ρ`` of the actual to
    the predicted decrease ``−(R·δ + ½ δᵀKδ)`` exceeds :data:`ACCEPT_RATIO` (a prediction below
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
    if ratio > ACCEPT_RATIO:
        return d_try, lam_try, trial, ratio
    return d, lam, ev, ratio


def _admissible(d, lam, ev: Evaluation, solves: int):
    """The converged increment, unless the membrane turned inside out somewhere."""
    if ev.inverted:
        raise IterationsFailed(f"the equilibrium found turns the membrane inside out (det F <= 0 "
                               f"at {ev.inverted} integration points): no admissible "
                               f"equilibrium was reached")
    return d, lam, ev, solves


def _increment(eq: Equilibrium, d, lam, s, solver, history, energies):
    """Newton iterations at load factor ``s`` from ``(d, λ)``; returns the converged state or
    raises ``ArithmeticError`` when the iterations fail.

    Each correction solves ``(K + μ K0) δ = −R`` (with the constraint rows), ``μ`` from
    :func:`_shift`.  With multipliers the first correction imposes the increment's prescribed
    motion and is taken in full; every later one stays on the constraints and is globalised by
    the total potential: it must be a descent direction (else ``θ`` grows and the system is
    solved again), the energy line search picks the step, and the ratio of the actual to the
    predicted energy decrease adapts ``θ`` (a trust region in the metric ``K0``).
    """
    n = eq.n
    linear = eq.problem.model.is_linear
    # an attempt starts with a gain no larger than the configured one: a gain grown by the
    # attempt before (one that failed, stalled at GAIN_MAX) says nothing about this one, which
    # starts from another state or with another energy, and coming down from GAIN_MAX by
    # GAIN_DOWN per good correction costs a dozen solves of tiny steps (docs/decisions.md,
    # "Compiled tangent assembly and the gain cap")
    eq.gain = min(eq.gain, START_GAIN_RATIO * float(solver["damping"]))
    ev = eq.evaluate(d, lam, s)
    start_potential = ev.potential
    first_energy = None
    energy = 1.0                # relative energy of the last correction (none yet)
    solves = 0
    # with multipliers (lagrange, weak-lagrange) the first correction imposes the increment's
    # prescribed motion; the energy globalises only the corrections on the constraints
    feasible = eq.method == "penalty" or not len(ev.violation) or \
        ev.relative_violation <= solver["tolerance"]
    if ev.relative_residual <= ev.floor and ev.relative_violation <= solver["tolerance"] \
            and np.isfinite(ev.potential):
        # already in equilibrium to round-off (a continuation level whose band no longer
        # changes the answer): corrections would be round-off, their energies meaningless
        history.append(ev.merit)
        return _admissible(d, lam, ev, 0)
    floored = 0
    for _ in range(solver["max_iterations"]):
        history.append(ev.merit)
        if solves > 0 and _converged(ev, energy, solver, floored, linear):
            return _admissible(d, lam, ev, solves)
        while True:
            delta = eq.direction(ev, _shift(eq, ev, solver, solves == 0),
                                 0.0 if linear else LINEAR_TOLERANCE)
            solves += 1
            slope = float(delta[:n] @ ev.residual)
            if linear or not feasible or slope < 0.0 or eq.gain >= GAIN_MAX:
                break
            # not a descent direction: the tangent is indefinite here; shift more
            eq.gain = min(eq.gain * GAIN_UP * 4, GAIN_MAX)
            if solves >= solver["max_iterations"]:
                break
        work = abs(float(delta @ np.concatenate([ev.residual, ev.violation])))
        first_energy = work if first_energy is None else first_energy
        energy = _relative(work, first_energy) if first_energy else 0.0
        energies.append(energy)
        if linear or not feasible or not solver["line_search"]:
            d = d + delta[:n]
            lam = lam + delta[n:] if eq.method != "penalty" else lam
            ev = eq.evaluate(d, lam, s)
            feasible = True
        else:
            curvature = float(delta[:n] @ (eq.hessian @ delta[:n]))
            if solver["globalisation"] == "trust-region":
                d, lam, ev, ratio = _trust_region_step(eq, d, lam, delta, ev, s, slope,
                                                       curvature)
            else:
                d, lam, ev, alpha, ratio = _line_search(eq, d, lam, delta, ev, s, slope,
                                                        curvature)
            # the trust region: the full step's energy ratio adapts the shift
            if ratio > RATIO_GOOD:
                eq.gain = max(eq.gain * GAIN_DOWN, GAIN_MIN)
            elif ratio < RATIO_POOR:
                eq.gain = min(eq.gain * (GAIN_UP if ratio > 0.0 else GAIN_UP**2), GAIN_MAX)
        if not np.isfinite(ev.merit) or ev.merit > 1e8:
            raise IterationsFailed(f"the relative residual grew to {ev.merit:.3e}")
        floored = floored + 1 if ev.relative_residual <= ev.floor <= solver["tolerance"] else 0
        if solves >= solver["max_iterations"]:
            break
    history.append(ev.merit)
    if _converged(ev, energy, solver, floored):
        return _admissible(d, lam, ev, solves)
    raise IterationsFailed(f"no convergence within {solver['max_iterations']} iterations "
                           f"(relative residual {history[-1]:.3e}, energy {energy:.3e})"
                           + _mechanism(eq, d, start_potential, ev), (d, lam))


#: a failed increment whose displacements exceed this multiple of the body's size while its
#: potential fell is reported as a mechanism
MECHANISM_SPAN = 10.0


def _mechanism(eq: Equilibrium, d, start_potential: float, ev: Evaluation) -> str:
    """A note for the failure message when the iterations look like a mechanism: the
    potential fell while the membrane moved by many times its own size."""
    nodes = eq.problem.discretisation.nodes
    size = float(np.ptp(nodes, axis=0).max())
    moved = float(np.abs(d).max(initial=0.0))
    if size > 0 and moved > MECHANISM_SPAN * size and ev.potential < start_potential:
        return (f"; the potential kept falling while the membrane moved {moved / size:.3g} "
                f"times its size: no equilibrium, a mechanism (a load on a part that is free "
                f"to move, or held only by a slack zone); support it")
    return ""


#: continuation: the first smoothing band is this fraction of the RMS principal strain of the
#: failed attempt's last iterate; each next band is CONTINUATION_RATIO of the last, down to
#: CONTINUATION_LEVELS bands, then the exact energy
CONTINUATION_START, CONTINUATION_RATIO, CONTINUATION_LEVELS = 0.5, 0.1, 4


#: the tolerance (relative residual and energy) of a continuation level before the last: such
#: a level only starts the next one, and only the last (the configured energy, solved to
#: ``[solver] tolerance``) is the answer; a first level held to the full tolerance can exhaust
#: its iterations short of it and fail the whole chain (docs/decisions.md, "Looser
#: intermediate continuation levels")
LEVEL_TOLERANCE = 1e-4


def _level_solver(solver):
    """The solver settings of an intermediate continuation level: ``solver`` with its
    tolerances loosened to :data:`LEVEL_TOLERANCE` (never tightened)."""
    return {**solver,
            "tolerance": max(solver["tolerance"], LEVEL_TOLERANCE),
            "energy_tolerance": max(solver["energy_tolerance"], LEVEL_TOLERANCE)}


def _strain_scale(eq: Equilibrium, d) -> float:
    """Weighted RMS of the strain's principal values at ``d`` (0 if not finite), in the
    model's own strain measure (a wrinkle model's ``strain``)."""
    p = eq.problem
    E = p.model.strain(p.assembler.displacement_gradient(d))
    w = p.rule.weights
    value = float(np.sqrt((w @ np.einsum("nij,nij->n", E, E)) / max(w.sum(), 1e-300)))
    return value if np.isfinite(value) else 0.0


#: what a failed solve raises (an increment's attempt, then the step's retry, catch these)
SOLVE_FAILURES = (ArithmeticError, SolverError)


def _smoothing(eq: Equilibrium) -> float:
    """The smoothing width the model solves with now (0 for a model without one)."""
    return float(getattr(eq.problem.model, "smoothing", 0.0))


def _tracked(attempts, stage: str, s: float, eq: Equilibrium, energies, solve):
    """``solve()`` (a Newton solve of the increment at ``s``), recorded in ``attempts`` as an
    :class:`Attempt` whether it converged or failed (``attempts`` None: not recorded), with the
    model's smoothing width at the time.  Its solves are the corrections it appended to
    ``energies``, as a step counts them."""
    spent = len(energies)
    smoothing = _smoothing(eq)
    try:
        result = solve()
    except SOLVE_FAILURES:
        if attempts is not None:
            attempts.append(Attempt(float(s), stage, smoothing, len(energies) - spent, False))
        raise
    if attempts is not None:
        attempts.append(Attempt(float(s), stage, smoothing, len(energies) - spent, True))
    return result


def _solve_increment(eq: Equilibrium, d, lam, s, solver, history, energies,
                     rescue: bool = True, fallback_iterations: int | None = None,
                     fallback: bool = True, attempts: list | None = None):
    """:func:`_increment` with the exact relaxed energy; if it fails, the continuation (when
    the model has a smoothed energy): the increment is solved again from its start with
    smoothing bands ``w0, w0 r, w0 r², ...`` (each solve starting from the last) and finally
    exactly; if that fails too, the fallback (:func:`_fall_back`).  ``rescue=False``: Newton
    only; ``fallback=False``: no fallback; ``fallback_iterations``: the fallback's budget, if
    not ``[solver] fallback_iterations`` (a run that may still be regularised tries a short
    one, see :data:`EXACT_FALLBACK_ITERATIONS`).  Each Newton solve is recorded in
    ``attempts`` (if given).  Raises :class:`IterationsFailed` when everything failed."""
    model = eq.problem.model
    try:
        return _tracked(attempts, "exact", s, eq, energies,
                        lambda: _increment(eq, d, lam, s, solver, history, energies))
    except IterationsFailed as exc:
        failure = exc
    if not rescue:
        raise failure
    scale = 0.0
    if "continuation" in solver["strategies"] and hasattr(model, "configured_smoothing"):
        scale = max(_strain_scale(eq, failure.state[0]) if failure.state else 0.0,
                    _strain_scale(eq, d))
    if scale > 0.0:
        final = model.configured_smoothing
        widths = [w for w in (CONTINUATION_START * scale * CONTINUATION_RATIO**k
                              for k in range(CONTINUATION_LEVELS)) if w > final] + [final]
        total = 0
        d_c, lam_c = d, lam
        chain = len(attempts) if attempts is not None else 0
        try:
            for width in widths:
                model.smoothing = width
                level = solver if width == final else _level_solver(solver)
                d_c, lam_c, ev, solves = _tracked(
                    attempts, "continuation", s, eq, energies,
                    lambda: _increment(eq, d_c, lam_c, s, level, history, energies))
                total += solves
            return d_c, lam_c, ev, total
        except IterationsFailed as exc:
            if attempts is not None:
                # the levels before the one that failed were thrown away with it
                attempts[chain:] = [attrs.evolve(a, converged=False) for a in attempts[chain:]]
            failure = IterationsFailed(f"{failure}; with continuation, at smoothing "
                                       f"{width:.2e}: {exc}", failure.state)
        finally:
            model.smoothing = final
    if not fallback:
        raise failure
    return _fall_back(eq, d, lam, s, solver, history, energies, failure,
                      solver["fallback_iterations"] if fallback_iterations is None
                      else fallback_iterations, attempts)


#: the fallback relaxes to this relative residual before Newton polishes the state
FALLBACK_TOLERANCE = 1e-6


def _fall_back(eq: Equilibrium, d, lam, s, solver, history, energies, failure,
               iterations: int, attempts: list | None = None):
    """``[solver] fallback = "dynamic-relaxation"``: relax the increment from its start by
    kinetic damping (:mod:`tensionfield.solution.dynamic_relaxation`, no tangent solve) to
    :data:`FALLBACK_TOLERANCE`, within ``iterations`` time steps, then finish with
    Newton from there (its tolerance, quadratic convergence near the solution).  Not for penalty
    conditions.  Re-raises ``failure`` (amended) when it does not converge."""
    if "dynamic-relaxation" not in solver["strategies"] or eq.method == "penalty":
        raise failure
    from .dynamic_relaxation import ConstraintProjection, relax_increment

    if eq.projection is None:
        eq.projection = ConstraintProjection(eq.G)
    relaxed = None              # the relaxation's attempt, once it converged
    try:
        d_r, lam_r, ev, _, stats = relax_increment(
            eq, eq.projection, d, lam, s, FALLBACK_TOLERANCE, iterations, "reset", None,
            eq.timings)
        relaxed = Attempt(float(s), "fallback", _smoothing(eq))    # time steps, no solve
        if attempts is not None:
            attempts.append(relaxed)
        history.extend(stats["residual_history"])
        d_n, lam_n, ev, solves = _tracked(
            attempts, "fallback", s, eq, energies,
            lambda: _increment(eq, d_r, lam_r, s, solver, history, energies))
    except ArithmeticError as exc:
        if attempts is not None:
            if relaxed is None:
                attempts.append(Attempt(float(s), "fallback", _smoothing(eq), 0, False))
            else:               # relaxed, but the polish failed: its state was not kept
                where = max(k for k, a in enumerate(attempts) if a is relaxed)
                attempts[where] = attrs.evolve(relaxed, converged=False)
        raise IterationsFailed(f"{failure}; then dynamic relaxation: {exc}",
                               failure.state) from None
    return d_n, lam_n, ev, solves


#: an increment converged in at most this many linear solves lets the next grow by GROWTH; one
#: needing at least HARD_SOLVES makes it shrink by SHRINK (a failed one is cut in half).  The
#: relaxed energy is homogeneous of degree 2 in small strain (a smaller load is the same
#: problem scaled), so the state pattern of a tension field makes even a small increment cost
#: 15-30 solves: shrinking on those only multiplies the increments, and the run's first
#: increment (from the stress-free state, where the pattern emerges from nothing) says nothing
#: of the load path's and never shrinks the next; an increment of 5-8 solves, the usual cost of
#: the exact relaxed energy, lets the next grow (docs/decisions.md, "Where the solves go; the
#: first increment does not halve the next; an untimed GMRES reuse budget" and "Increments of
#: 5-8 solves grow the next")
EASY_SOLVES, HARD_SOLVES = 8, 25
#: the attempts of a step (counted by the cut-backs before them) that may use the continuation,
#: and those that may use the fallback, besides the last.  The continuation from the first: an
#: increment the exact energy fails at one size it usually fails at half that size too, so the
#: plain attempt at half size is spent for nothing (docs/decisions.md, "The continuation at
#: once").  The fallback (dynamic relaxation, up to [solver] fallback_iterations time steps)
#: only from the second: a large increment may only need cutting, which is cheaper
CONTINUATION_AT, FALLBACK_AT = (0, 1), (1,)
GROWTH, SHRINK = 1.5, 0.5
#: ``[wrinkling] residual_stiffness`` absent: the residual stiffness the run is solved again with
#: when the exact relaxed energy fails an increment twice in a step (with the continuation).  The
#: exact discrete problem can be nearly singular (a near-flat valley of the energy, where
#: proximal iterations converge like 1/k and wrinkled points fold over); 1e-4 already needs
#: hundreds of solves per step where 1e-3 needs 20-30 (docs/decisions.md, "A regularisation by
#: default where the exact energy fails"); its effect on an answer is estimated with every
#: regularised run (:func:`tensionfield.solution.solver.regularisation_effect`)
AUTO_RESIDUAL_STIFFNESS = 1e-3
#: the dynamic-relaxation fallback's budget while a run may still be regularised: enough for a
#: purely slack membrane to relax and Newton to finish it exactly, short of the full budget's
#: cost where the exact energy fails anyway (docs/decisions.md, "A regularisation by default
#: where the exact energy fails")
EXACT_FALLBACK_ITERATIONS = 2_000
#: linear solves a load step may spend on the exact energy while a run may still be
#: regularised: past them the exact problem is taken to be nearly singular and the run is
#: regularised (the exact steps measured needed at most about 200; docs/decisions.md, "The
#: secant predictor and a neo-Hookean last resort")
EXACT_STEP_SOLVES = 1_000


def solve_steps(problem, timings: dict, progress=None) -> tuple:
    """Run the configured load steps; return the converged :class:`StepResult` tuple.

    Each step (a configured load factor) is reached by one or more increments whose size
    adapts: the first is the whole first step; the size grows by :data:`GROWTH` after an easy
    increment, shrinks to :data:`SHRINK` of a hard one (but not after the run's first, see
    :data:`HARD_SOLVES`; an increment's cost counts every attempt of its try: a failed
    predicted start, a failed exact attempt before the continuation or the fallback), is
    halved after a failed one (up to ``max_cutbacks`` failures per step), and carries over to
    the next step; an increment never passes the step's load factor, where the results are
    reported.  Each step records its Newton solves (:attr:`StepResult.attempts`).

    With ``[wrinkling] residual_stiffness`` left out, when the exact relaxed energy cannot
    finish an increment (twice in a step: the second time with the continuation and a short
    dynamic-relaxation fallback, :data:`EXACT_FALLBACK_ITERATIONS`) the whole run is solved
    again from the start with
    :data:`AUTO_RESIDUAL_STIFFNESS` (``problem.regularised_model``; the problem's own model is
    never changed), one energy for every step; each step records the value, the first a note
    saying why (:attr:`StepResult.note`).  If that run fails as well, it is solved once more
    with the neo-Hookean residual energy (``problem.fold_free_model``), and the note says so.
    ``progress(index, n_steps, result)``, if given, is called after every converged step.
    """
    solver = problem.config["solver"]
    factors = solver["load_factors"] or list(
        np.linspace(0.0, 1.0, solver["steps"] + 1)[1:])
    exact = configured_residual_stiffness(problem)
    try:
        return _steps(problem, solver, factors, Equilibrium(problem, timings),
                      problem.regularised_model is not None, progress, exact,
                      last_resort=problem.regularised_model is None)
    except _Regularise as switch:
        # the whole run again, with one energy for every step
        if progress is not None and hasattr(progress, "restart"):
            progress.restart(switch.note)
        regularised = attrs.evolve(problem, model=problem.regularised_model)
        try:
            return _steps(regularised, solver, factors, Equilibrium(regularised, timings), False,
                          progress, AUTO_RESIDUAL_STIFFNESS, switch.note,
                          last_resort=problem.fold_free_model is None)
        except IncrementFailed as exc:
            # the exact steps that converged, if the regularised run got no further
            steps = exc.steps if len(exc.steps) >= len(switch.steps) else switch.steps
            failure = IncrementFailed(f"{switch.note}; the regularised run failed too: {exc}",
                                      steps)
            where = str(exc).split(":", 1)[0]
        if problem.fold_free_model is None:
            raise failure
        # the taut share failed as well (its iterates fold where point loads meet slack
        # zones): once more with the neo-Hookean share, whose barrier keeps them from folding
        note = (f"{switch.note}; that run failed too ({where}), so "
                f"it was solved again with the neo-Hookean residual energy (residual_energy = "
                f"\"neo-hookean\": a fold barrier, which changes the answer by more than "
                f"{AUTO_RESIDUAL_STIFFNESS:g} where a zone is strongly crushed)")
        if progress is not None and hasattr(progress, "restart"):
            progress.restart(note)
        fold_free = attrs.evolve(problem, model=problem.fold_free_model)
        try:
            return _steps(fold_free, solver, factors, Equilibrium(fold_free, timings), False,
                          progress, AUTO_RESIDUAL_STIFFNESS, note, last_resort=True)
        except IncrementFailed as exc:
            steps = max((exc.steps, failure.steps), key=len)
            raise IncrementFailed(f"{failure}; with the neo-Hookean residual energy too: {exc}",
                                  steps) from None


class _Regularise(Exception):
    """The exact relaxed energy failed an increment: solve the run again, regularised."""

    def __init__(self, note: str, steps: tuple):
        super().__init__(note)
        self.note = note
        self.steps = steps

    @classmethod
    def because(cls, reason: str, steps) -> "_Regularise":
        """The switch, its note the ``reason`` the exact energy was given up and what that
        means for the answer."""
        return cls(f"{reason}; the run was solved again from the start with residual_stiffness "
                   f"= {AUTO_RESIDUAL_STIFFNESS:g} of an elastic energy kept in every state "
                   f"(slack and wrinkled zones then carry {AUTO_RESIDUAL_STIFFNESS:g} of the "
                   f"unrelaxed stress: the answers change by about that times the unrelaxed "
                   f"over the carried stress; set [wrinkling] residual_stiffness = 0 to insist "
                   f"on the exact energy)", tuple(steps))


#: the secant predictor extrapolates at most this multiple of the last increment (after a
#: short increment clipped at a step's end, or between uneven load factors, a longer secant
#: would magnify the last increment's convergence error)
PREDICTOR_MAX_RATIO = 2.0


def _predicted(eq: Equilibrium, before, d, lam, s, s_try):
    """The secant predictor of an increment: the last two converged states extrapolated
    linearly in the load factor towards ``s_try``, ``d + r (d − d₀)`` with
    ``r = min((s_try − s)/(s − s₀), PREDICTOR_MAX_RATIO)`` (and so the multipliers), or None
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
    ratio = min((s_try - s) / (s - s0), PREDICTOR_MAX_RATIO)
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


def _steps(problem, solver, factors, eq, regularise, progress, residual_stiffness,
           note="", last_resort=False) -> tuple:
    """The load-step loop of :func:`solve_steps`: ``regularise``, raise :class:`_Regularise`
    where the exact energy fails; ``residual_stiffness``, the model's, recorded per step;
    ``note``, for the first step's record; ``last_resort``, the run's failure is the solve's
    (no other energy is tried after it: the step-end jump may run)."""
    d = np.zeros(eq.n)
    lam = np.zeros(eq.G.shape[0])
    s_done = 0.0
    steps = []
    carried = None                  # the adapted increment size, carried from step to step
    ev = None
    before = None                   # (s, d, λ) of the converged increment before the last
    for index, target in enumerate(factors):
        history, energies, attempts = [], [], []
        notes = [note] if note and index == 0 else []
        cutbacks = 0
        jumped_to_end = False
        factorised = eq.factorisations
        span = target - s_done
        ds = span if carried is None else carried
        # growth and shrinking never take the size below the smallest the cut-backs allow
        smallest = span * 0.5 ** solver["max_cutbacks"]
        increments, increment_solves = [], []
        while s_done < target - 1e-14 * max(1.0, abs(target)):
            s_try = s_done + ds
            if target - s_try < 0.5 * ds:      # no sliver before the step's end: take it
                s_try = target
            attempted = s_try - s_done
            try:
                # the continuation at the first attempts and the last, the fallback after the
                # first cut-back and at the last (CONTINUATION_AT, FALLBACK_AT)
                last = cutbacks == solver["max_cutbacks"]
                rescue = cutbacks in CONTINUATION_AT or last
                fallback = cutbacks in FALLBACK_AT or last
                budget = (min(EXACT_FALLBACK_ITERATIONS, solver["fallback_iterations"])
                          if regularise else None)
                # the predictor only for an increment's first try (after a cut-back the
                # increment starts from the last state)
                start = (_predicted(eq, before, d, lam, s_done, s_try)
                         if cutbacks == 0 and solver["predictor"] else None)
                # the increment's cost, every attempt of this try included (a failed
                # predicted start, a failed exact attempt before the continuation or the
                # fallback): what sizes the next
                spent = len(energies)
                if start is not None:
                    gain = eq.gain
                    try:
                        d_new, lam_new, ev, _ = _tracked(
                            attempts, "predicted", s_try, eq, energies,
                            lambda: _increment(eq, *start, s_try, solver, history, energies))
                    except SOLVE_FAILURES:
                        # from the last state instead, as without the predictor: the trust
                        # region's gain as it was
                        start, eq.gain = None, gain
                if start is None:
                    d_new, lam_new, ev, _ = _solve_increment(
                        eq, d, lam, s_try, solver, history, energies, rescue,
                        fallback_iterations=budget, fallback=fallback, attempts=attempts)
                cost = len(energies) - spent
            except SOLVE_FAILURES as exc:
                cutbacks += 1
                # (the run's first failure: once per run)
                if "whole-load-first" in solver["strategies"] and not regularise \
                        and cutbacks == 1 and not steps \
                        and s_done == 0.0 and len(factors) > 1:
                    whole = _whole_load_first(problem, solver, factors, eq, progress,
                                              residual_stiffness, note, history, energies,
                                              attempts, d, lam, exc)
                    if whole is not None:
                        return whole
                if regularise and cutbacks > min(max(CONTINUATION_AT[-1], FALLBACK_AT[-1]),
                                                 solver["max_cutbacks"]):
                    # the exact relaxed energy failed, rescue included: the run is solved
                    # again from the start with a residual stiffness, and says so
                    spent = sum(len(r.energy_history) for r in steps) + len(energies)
                    raise _Regularise.because(
                        f"the exact relaxed energy (with its continuation) did not converge at "
                        f"load factor {s_try:.6g} (step {index + 1}, {spent} Newton corrections "
                        f"spent on it): {exc}", steps) from None
                if cutbacks > solver["max_cutbacks"]:
                    jumped = ("jump-to-step-end" in solver["strategies"] and last_resort
                              and s_done > 0.0)
                    jump = (_jump_to_step_end(eq, d, lam, s_done, target, solver, history,
                                              energies, attempts) if jumped else None)
                    if jump is not None:
                        d, lam, ev = jump
                        jumped_to_end = True
                        notes.append(
                            f"reached in one increment from load factor {s_done:.6g}, where "
                            f"the increments beyond it failed however small ({cutbacks - 1} "
                            f"cut-backs: {_headline(exc)}), as at a limit point of "
                            f"the load path, where the tangent is singular and the membrane "
                            f"may snap to another equilibrium")
                        # the next step starts from this increment's size, and without the
                        # secant predictor (the path has jumped)
                        before, ds, s_done = None, target - s_done, target
                        increments.append(float(target))
                        increment_solves.append(len(energies) - sum(increment_solves))
                        continue
                    raise IncrementFailed(
                        f"Newton diverged at load factor {s_try:.6g} (from {s_done:.6g}, after "
                        f"{cutbacks - 1} cut-backs): {exc}"
                        + (f"; one increment to the step's end ({target:.6g}) failed too"
                           if jumped else "")
                        + "; use more load steps or a larger max_iterations"
                        + ("" if residual_stiffness else
                           " (where zones carry no stiffness, [wrinkling] residual_stiffness > 0 "
                           "helps, at the price of a changed answer)"),
                        tuple(steps)) from None
                ds = 0.5 * attempted
                continue
            before = (s_done, d, lam)
            d, lam, s_done = d_new, lam_new, s_try
            increments.append(float(s_try))
            increment_solves.append(len(energies) - sum(increment_solves))
            if regularise and len(energies) > EXACT_STEP_SOLVES \
                    and s_done < target - 1e-14 * max(1.0, abs(target)):
                spent = sum(len(r.energy_history) for r in steps) + len(energies)
                raise _Regularise.because(
                    f"the exact relaxed energy needed more than {EXACT_STEP_SOLVES} Newton "
                    f"corrections in step {index + 1} and had reached load factor {s_done:.6g} "
                    f"of {target:.6g} ({spent} spent on it): the exact problem is nearly "
                    f"singular here", steps)
            # the size adapts from the one tried (clipping at a step's end does not shrink it)
            # (the run's first increment never shrinks the next, see HARD_SOLVES)
            if cost <= EASY_SOLVES:
                ds *= GROWTH
            elif cost >= HARD_SOLVES and (steps or len(increments) > 1):
                ds = max(SHRINK * attempted, smallest)
        if ev is None or not increments:
            # a step that coincides with the last (to 1e-14): its state, evaluated there
            ev = eq.evaluate(d, lam, target)
            history.append(ev.merit)
        s_done = max(s_done, target)
        if increments:
            carried = ds
        # one energy per linear solve, failed attempts included
        steps.append(StepResult(float(target), d.reshape(-1, 2).copy(), ev.response,
                                eq.multipliers(d, lam, target), len(energies), cutbacks,
                                tuple(history), tuple(energies),
                                eq.factorisations - factorised, tuple(increments),
                                float(residual_stiffness), "; ".join(notes),
                                residual_energy_of(problem.model, residual_stiffness),
                                tuple(attempts), tuple(increment_solves),
                                "jump-to-step-end" if jumped_to_end else ""))
        if progress is not None:
            progress(index, len(factors), steps[-1])
    return tuple(steps)


#: where a step's cut-backs are exhausted part-way (from a load factor above 0) in the run whose
#: failure would be the solve's (the last resort: the neo-Hookean share's run by default, or a
#: run with the residual stiffness configured), one more increment from the last converged
#: state to the step's end (:func:`_jump_to_step_end`) before giving up (``[solver] strategies`` lists
#: "jump-to-step-end").  At a limit point of the load path a smaller increment is no easier, a
#: longer one may land past it; tried in the earlier runs as well it rescued nothing there and
#: cost time (docs/decisions.md, "One increment past a stall")


def _headline(failure: Exception) -> str:
    """A failure's message up to its first colon: what failed, for a step's note."""
    return str(failure).split(":", 1)[0]


def _jump_to_step_end(eq, d, lam, s, target, solver, history, energies, attempts):
    """The increment from the converged state ``(d, λ)`` at load factor ``s`` to ``target``
    in one go, with the continuation and the full fallback (``[solver] fallback_iterations``):
    ``(d, λ, evaluation)``, or None where it fails too (its solves are in ``energies``)."""
    try:
        d_new, lam_new, ev, _ = _solve_increment(eq, d, lam, target, solver, history, energies,
                                                 True, fallback=True, attempts=attempts)
    except SOLVE_FAILURES:
        return None
    return d_new, lam_new, ev


#: when a run's first increment fails from the unloaded state, try the whole load at once and
#: reach the earlier load factors by unloading from it (:func:`_whole_load_first`).  For a load
#: that must first swing the membrane round a cut-back makes the increment no easier.  Only in
#: a run that will not be solved again (regularised, or with the residual stiffness
#: configured; ``[solver] strategies`` lists "whole-load-first"): in the exact attempt of a run
#: that may still be regularised it rescued nothing and cost time (docs/decisions.md, "The
#: whole load first")


def _whole_load_first(problem, solver, factors, eq, progress, residual_stiffness, note,
                      history, energies, attempts, d0, lam0, first_failure):
    """The run's steps reached through the whole load: one increment from the unloaded state
    to ``factors[-1]`` (the continuation, no fallback), then each earlier load factor in turn
    from the one above it, halving an unloading increment that fails (``max_cutbacks``).
    Returns the steps in the order of ``factors``, or None where the whole load or an
    unloading increment fails (the caller then cuts back from the unloaded state as before;
    the solves spent here are added to its ``history``, ``energies`` and ``attempts``, so the
    run's count stays whole)."""
    spent_on_first = (history, energies, attempts)
    final = factors[-1]
    factorised = eq.factorisations
    try:
        d, lam, ev, _ = _solve_increment(eq, d0, lam0, final, solver, history, energies, True,
                                         fallback=False, attempts=attempts)
    except SOLVE_FAILURES:
        return None
    why = (f"reached by unloading from the whole load (load factor {final:.6g}, solved first): "
           f"the first increment found no equilibrium from the unloaded state "
           f"({_headline(first_failure)})")
    results = {final: StepResult(float(final), d.reshape(-1, 2).copy(), ev.response,
                                 eq.multipliers(d, lam, final), len(energies), 1,
                                 tuple(history), tuple(energies),
                                 eq.factorisations - factorised, (float(final),),
                                 float(residual_stiffness), why,
                                 residual_energy_of(problem.model, residual_stiffness),
                                 tuple(attempts), (len(energies),), "whole-load-first")}
    s_done = final
    for target in reversed(factors[:-1]):
        history, energies, attempts, increments, increment_solves = [], [], [], [], []
        factorised = eq.factorisations
        cutbacks = 0
        ds = target - s_done
        while s_done > target + 1e-14 * max(1.0, abs(target)):
            s_try = max(s_done + ds, target)
            try:
                d_new, lam_new, ev, _ = _solve_increment(
                    eq, d, lam, s_try, solver, history, energies, True,
                    fallback=cutbacks in FALLBACK_AT, attempts=attempts)
            except SOLVE_FAILURES:
                cutbacks += 1
                if cutbacks > solver["max_cutbacks"]:
                    # no way down from the whole load: every solve spent here counts
                    # towards the first step the caller goes on with
                    # (the whole load's own solves are in them already)
                    unloaded = [(r.residual_history, r.energy_history, r.attempts)
                                for f, r in results.items() if f != final]
                    for lists in unloaded + [(history, energies, attempts)]:
                        for first, spent in zip(spent_on_first, lists):
                            first.extend(spent)
                    return None
                ds *= 0.5
                continue
            d, lam, s_done = d_new, lam_new, s_try
            increments.append(float(s_try))
            increment_solves.append(len(energies) - sum(increment_solves))
        results[target] = StepResult(float(target), d.reshape(-1, 2).copy(), ev.response,
                                     eq.multipliers(d, lam, target), len(energies), cutbacks,
                                     tuple(history), tuple(energies),
                                     eq.factorisations - factorised, tuple(increments),
                                     float(residual_stiffness),
                                     # the run's note (why it is regularised) on its first
                                     # step, as in a run without the rule
                                     "; ".join(n for n in (note if target == factors[0]
                                                           else "", why) if n),
                                     residual_energy_of(problem.model, residual_stiffness),
                                     tuple(attempts), tuple(increment_solves),
                                     "whole-load-first")
    steps = tuple(results[f] for f in factors)
    if progress is not None:
        for index, step in enumerate(steps):
            progress(index, len(factors), step)
    return steps
