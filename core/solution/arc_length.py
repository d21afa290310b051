"""Arc-length control (``[solver] control = "arc-length"``): the load factor an unknown, so
that the path passes limit points of the load (:func:`arc_length_steps`).

**The method** is Crisfield's cylindrical arc-length method (Crisfield, "A fast
incremental/iterative solution procedure that handles snap-through", *Computers & Structures*
13:55, 1981; *Non-linear Finite Element Analysis of Solids and Structures*, vol. 1, 1991,
§9.3: the spherical constraint with ``ψ = 0``).  Each increment of the path keeps the length
of its displacement increment, in the problem's dimensionless unknowns ``d̂ = d / L``
(:mod:`tensionfield.solution.scales`), equal to the arc length ``Δl``:

    ‖Δd̂‖ = Δl,

with the load factor ``s`` an unknown.  Every load scales with ``s`` (the loads, the follower
pressure ``s p``, the prescribed displacements: as under load control), so the residual is
affine in it, ``∂[R; c]/∂s = −q`` (:func:`load_vector`).  Each Newton iteration solves two
systems with one factorisation of the tangent ``A`` (with its constraint rows), ``A δ_R =
−[R; c]`` and ``A δ_F = q`` (:meth:`~tensionfield.solution.equilibrium.Equilibrium.solve_again`),
and the correction is ``δ = δ_R + δs δ_F``, ``δs`` a root of the quadratic the constraint
becomes: the root whose displacement increment makes the smaller angle with the increment so
far (with the increment before, at an increment's first iteration: Crisfield 1991, §9.4.2;
the predictor's sign so chosen follows the path through a limit point, where the determinant
changes sign, Feng, Perić & Owen 1996).  No real root: the increment fails.

**The iteration** is plain Newton with full corrections (Crisfield's): the energy line search
and the Levenberg–Marquardt shift of load control (:mod:`tensionfield.solution.newton`) do
not apply, the load factor being an unknown, the potential no merit of the bordered equations
and the constraint no gradient of it.  An increment converges by load control's test
(``tolerance``, ``energy_tolerance``; the energy of a correction ``|δ·(r − δs q)|`` =
``δᵀAδ``, relative to the first of the increment), within ``max_iterations``; a failed one is
tried again with half the arc length, at most ``max_cutbacks`` times, then the run fails
(:class:`~tensionfield.solution.records.IncrementFailed`, with the points converged).  After
``I`` solves the next arc length is ``Δl (I_d / I)^½`` (Crisfield 1991, eq. 9.40; ``I_d`` is
``[solver.arc_length] solves``), within the step rule's ``shrink`` and ``growth``.

**The start.**  A flat membrane under pressure has no stiffness out of its plane at rest
(:mod:`tensionfield.solution.flat_start`), and neither has the bordered system there: the
first point, at the first of ``load_factors``, is reached by load control (the whole load
stepping with its flat start and strategies), and its displacement sets the first arc length.
The path ends at the last of two ``load_factors`` (the crossing increment is replaced by load
control to it), after ``increments`` arc-length increments, or at the first point whose
largest nodal displacement exceeds ``max_displacement``.  Every converged point is a step
(:class:`~tensionfield.solution.records.StepResult`): the load factor of the steps rises and
falls.
"""

from __future__ import annotations

from collections.abc import Callable

import attrs
import numpy as np

from .equilibrium import Equilibrium
from .newton import _admissible, _converged
from .newton import iterate as newton_iterate
from .records import SOLVE_FAILURES, IncrementFailed, IterationsFailed, StepLog, step_problem
from .stepping import solve_steps


def load_vector(eq: Equilibrium, d: np.ndarray, response) -> tuple[np.ndarray, np.ndarray]:
    """``q = −∂[R; c]/∂s`` at ``d``: the loads at a unit load factor (the pressure's at the
    state), the penalty's and Nitsche's share of the prescribed values, and the prescribed
    values' rate ``g(1) − g(0)`` (empty with penalty conditions)."""
    p = eq.problem
    rate = p.constraints.values(1.0) - p.constraints.values(0.0)
    force = np.array(p.external_force, dtype=float)
    if p.pressure is not None:
        force = force + p.pressure.force(d, 1.0)
    if eq.method == "penalty":
        force = force + eq.penalty * (eq.G.T @ rate)
    if p.nitsche is not None:
        force = force - (p.nitsche.force(d, 1.0, response, assembler=p.assembler)
                         - p.nitsche.force(d, 0.0, response, assembler=p.assembler))
    return force, (np.zeros(0) if eq.method == "penalty" else rate)


def load_step(increment: np.ndarray, residual: np.ndarray, load: np.ndarray, arc: float,
              reference: np.ndarray) -> float:
    """``δs`` such that ``‖increment + residual + δs load‖ = arc`` (the cylindrical
    constraint), the root whose displacement increment makes the smaller angle with
    ``reference`` (Crisfield 1991, §9.4.2).  Raises :class:`IterationsFailed` where the
    quadratic has no real root.

    >>> load_step(np.zeros(2), np.zeros(2), np.array([0.0, 2.0]), 1.0, np.array([0.0, -1.0]))
    -0.5
    """
    base = increment + residual
    a = float(load @ load)
    b = 2.0 * float(load @ base)
    c = float(base @ base) - arc**2
    discriminant = b * b - 4.0 * a * c
    if not (a > 0.0 and discriminant >= 0.0):
        raise IterationsFailed(f"the arc-length constraint has no real root (discriminant "
                               f"{discriminant:.3e}): the arc length {arc:.3g} is too long "
                               f"for the curvature of the path here")
    # the roots without cancellation (Press et al., Numerical Recipes, §5.6)
    half = -0.5 * (b + np.copysign(np.sqrt(discriminant), b))
    roots = (half / a, c / half) if half != 0.0 else (0.0, 0.0)
    return float(max(roots, key=lambda root: float((base + root * load) @ reference)))


@attrs.frozen(eq=False)
class PathPoint:
    """A converged point of the path: coefficients, multipliers, load factor, evaluation."""

    d: np.ndarray
    lam: np.ndarray
    s: float
    ev: object


def arc_increment(eq: Equilibrium, start: PathPoint, previous: np.ndarray, arc: float,
                  settings, log: StepLog) -> tuple[PathPoint, int]:
    """One arc-length increment of length ``arc`` from ``start`` (``previous``: the scaled
    displacement increment before it): the converged point and its linear solves, or
    :class:`IterationsFailed`."""
    n, length = eq.n, eq.problem.scales.length
    d, lam, s, ev = start.d, start.lam, start.s, start.ev
    first = None
    for solves in range(1, settings.max_iterations + 1):
        residual = eq.direction(ev, 0.0, 0.0)
        q_force, q_rows = load_vector(eq, d, ev.response)
        load = eq.solve_again(q_force, q_rows)
        increment = (d - start.d) / length
        reference = increment if np.any(increment) else previous
        ds = load_step(increment, residual[:n] / length, load[:n] / length, arc, reference)
        delta = residual + ds * load
        work = abs(float(delta @ np.concatenate([ev.residual - ds * q_force,
                                                 ev.violation - ds * q_rows])))
        first = work if first is None else first
        energy = work / first if first > 0.0 else 0.0
        log.energies.append(energy)
        d = d + delta[:n]
        lam = lam + delta[n:] if eq.method != "penalty" else lam
        s = s + ds
        ev = eq.evaluate(d, lam, s)
        log.history.append(ev.merit)
        if not np.isfinite(ev.merit) or ev.merit > 1e8:
            raise IterationsFailed(f"the relative residual grew to {ev.merit:.3e}")
        if solves > 1 and _converged(ev, energy, settings):
            d, lam, ev, _ = _admissible(d, lam, ev, solves)
            return PathPoint(d, lam, s, ev), solves
    raise IterationsFailed(f"no convergence within {settings.max_iterations} iterations "
                           f"(relative residual {ev.merit:.3e}, energy {energy:.3e})")


def _largest_displacement(problem, d: np.ndarray) -> float:
    u = problem.node_shape.interpolate(d.reshape(-1, problem.dimension))
    return float(np.linalg.norm(u, axis=1).max(initial=0.0))


def arc_length_steps(problem, timings: dict, progress=None,
                     iterate: Callable = newton_iterate) -> tuple:
    """The path of ``[solver] control = "arc-length"`` (the module note): the first point by
    load control, then arc-length increments, each converged point a
    :class:`~tensionfield.solution.records.StepResult`.  ``progress(index, n, step)`` is
    called after each (``n`` the budget of points); raises
    :class:`~tensionfield.solution.records.IncrementFailed` with the points converged."""
    settings = problem.settings
    factors = settings.load_factors
    head = solve_steps(attrs.evolve(problem, settings=attrs.evolve(
        settings, load_factors=factors[:1])), timings, None, iterate)
    steps = list(head)
    budget = settings.arc_increments + 1
    if progress is not None:
        progress(0, budget, steps[0])
    variant = step_problem(problem, steps[0])
    eq = Equilibrium(variant, timings)
    d = np.asarray(steps[0].coefficients, dtype=float).ravel().copy()
    lam = (np.zeros(eq.G.shape[0]) if eq.method == "penalty"
           else np.asarray(steps[0].multipliers, dtype=float).copy())
    point = PathPoint(d, lam, steps[0].load_factor, eq.evaluate(d, lam, steps[0].load_factor))
    if not any(np.any(part) for part in load_vector(eq, d, point.ev.response)):
        raise IncrementFailed("solver.control = \"arc-length\" scales the loads and "
                              "prescribed values, and there are none", tuple(steps))
    previous = d / variant.scales.length
    arc = float(np.linalg.norm(previous))
    path = _Path(eq, settings, steps, point, previous, arc, iterate)
    ending = path.follow(factors[-1] if len(factors) > 1 else None, progress, budget)
    steps[-1] = attrs.evolve(steps[-1], note="; ".join(
        n for n in (steps[-1].note, f"the arc-length path ended: {ending}") if n))
    return tuple(steps)


@attrs.define(eq=False)
class _Path:
    """The arc-length path while it is followed (mutable: each increment advances it)."""

    eq: Equilibrium
    settings: object
    steps: list
    point: PathPoint
    #: the scaled displacement increment of the last increment
    previous: np.ndarray
    #: the arc length of the next increment (dimensionless)
    arc: float
    iterate: Callable

    def follow(self, end: float | None, progress, budget: int) -> str:
        """Increments until the path ends: why it ended."""
        settings, eq = self.settings, self.eq
        problem = eq.problem
        for index in range(1, budget):
            log = StepLog(eq.factorisations)
            point, solves = self._next(log, index)
            note, ending = "", ""
            if end is not None and self.point.s < end <= point.s:
                point = self._land(log, point, end)
                note = ending = (f"the load factor reached the last of load_factors, {end:g}"
                                 + ("" if point.s == end else f" (passed it, at {point.s:.6g}: "
                                    f"load control to it failed from there)"))
            log.converged(point.s)
            self.previous = (point.d - self.point.d) / problem.scales.length
            self.point = point
            self.steps.append(log.result(eq, point.s, point.d, point.lam, point.ev,
                                         self.steps[0].residual_stiffness, note))
            if progress is not None:
                progress(index, budget, self.steps[-1])
            if ending:
                return ending
            limit = settings.arc_max_displacement
            if limit is not None and _largest_displacement(problem, point.d) > limit:
                return f"the largest nodal displacement exceeds max_displacement = {limit:g}"
            ratio = np.sqrt(settings.arc_solves / max(solves, 1))
            self.arc *= float(np.clip(ratio, settings.shrink, settings.growth))
        return f"{budget - 1} arc-length increments ([solver.arc_length] increments)"

    def _next(self, log: StepLog, index: int) -> tuple[PathPoint, int]:
        """The next point, the arc length halved after each failure."""
        settings = self.settings
        while True:
            try:
                return arc_increment(self.eq, self.point, self.previous, self.arc, settings, log)
            except SOLVE_FAILURES as failure:
                log.cutbacks += 1
                if log.cutbacks > settings.max_cutbacks:
                    raise IncrementFailed(
                        f"arc-length increment {index} from load factor {self.point.s:.6g} "
                        f"failed after {settings.max_cutbacks} cut-backs of the arc length "
                        f"(to {self.arc:.3g}): {failure}; {len(self.steps)} points "
                        f"converged", tuple(self.steps)) from None
                self.arc *= 0.5

    def _land(self, log: StepLog, point: PathPoint, end: float) -> PathPoint:
        """The point at load factor ``end`` by load control from the arc-length point past
        it (that point itself where Newton fails from it)."""
        try:
            d, lam, ev, _ = self.iterate(self.eq, point.d, point.lam, end, self.settings,
                                         log.history, log.energies)
        except SOLVE_FAILURES:
            return point
        return PathPoint(d, lam, end, ev)
