"""Dynamic relaxation with kinetic damping: an explicit, factorisation-free equilibrium solver.

Barnes (1999, *Int. J. Space Struct.* 14:89, "Form finding and analysis of tension structures by
dynamic relaxation") finds the static equilibrium ``R(d) = 0`` of a membrane as the rest state of
fictitious dynamics ``M v' = -R(d)``, integrated by central differences (leapfrog) with the time
step ``Δt = 1``::

    v_{t+1/2} = v_{t-1/2} - Δt M⁻¹ R(d_t),        d_{t+1} = d_t + Δt v_{t+1/2}.

*Kinetic damping*: no viscous damping; the kinetic energy ``T = ½ vᵀ M v`` is tracked, and when
it falls (it has passed a peak, where the potential energy has a minimum along the path) the
velocities are set to zero and the motion restarts from the estimated position of the peak,
Barnes' quadratic correction ``d* = d_{t+1} - (3/2) Δt v_{t+1/2} + (1/2) Δt² M⁻¹ (-R_t)``
(which is ``d_t - ½ Δt v_{t-1/2}``); the first half step after a restart is
``v_{1/2} = ½ Δt M⁻¹ (-R)``.

The lumped masses are chosen for stability: ``m_i = (Δt²/2) Σ_j |K_ij|`` from the tangent ``K``
(Gershgorin: the largest eigenvalue of ``M⁻¹K`` is at most ``2/Δt²``, half the central-difference
limit ``4/Δt²``), floored at ``MASS_FLOOR`` times their median (a dof without stiffness keeps a
finite mass).  With ``mass_update="reset"`` they are recomputed from the current tangent at the
start of each load step and at every reset (a stiffening membrane outgrows its initial masses),
and never below those of the undeformed tangent ``K0``: the tangent of a wrinkled or slack
region is only the regularisation (``[solver] regularization`` times the taut one), and masses
taken from it go unstable the moment the region pulls taut again (on a sheared square of linear triangles, 16
mass doublings and 98 000 iterations without the ``K0`` bound, 700 with it).  Should the motion
become unstable all the same (the norm of the projected force ``BLOW_UP`` times its smallest in
the step, or not finite), it restarts from the last reset position with doubled masses.

Constraint rows ``G d = g(s)`` (collocated and weak-Lagrange conditions; Nitsche terms are inside
the residual) are honoured exactly by constrained dynamics in the metric of the masses: the
force is ``-(R + Gᵀμ)`` with ``μ = -(G M⁻¹ Gᵀ)⁻¹ G M⁻¹ R`` (``G M⁻¹ Gᵀ`` factorised whenever the
masses change), so every acceleration and velocity satisfies ``G v = 0``; at the start of a
load step the position is moved onto the constraints by ``d += M⁻¹Gᵀ(G M⁻¹ Gᵀ)⁻¹(g - G d)``.
The projection in the metric of the masses keeps the rest points those of equilibrium,
``R + Gᵀλ = 0``, for any ``G`` and unequal masses (the Euclidean ``P = I - Gᵀ(GGᵀ)⁻¹G`` applied
to the velocities alone rests where ``P M⁻¹R = 0``, i.e. ``R`` in ``M range(Gᵀ)``, which is not
equilibrium when rows mix dofs of unequal mass), and the spectrum of the constrained motion
lies inside the unconstrained one, so the masses stay stable.  The
multipliers are accumulated into the ``λ`` at which the residual is evaluated, so at a rest
point they are the reactions; the relative residual is Newton's
(:attr:`~tensionfield.solution.equilibrium.Evaluation.relative_residual`, with those multipliers).

Penalty conditions are not supported: their stiffness ``α GᵀG`` would make the constrained dofs
``α`` times heavier than the rest and the condition number of ``M⁻¹K`` (so the iterations) grow
with ``α``.

Load steps are those of Newton (``[solver] load_factors`` or ``steps``), each relaxed from the
previous converged state.  The convergence is linear (the number of iterations grows like the
square root of the condition number of ``M⁻¹K`` per decade of residual), hence a tolerance of
its own.
"""

from __future__ import annotations

import time

import attrs
import numpy as np
import scipy.sparse as sp

from ..errors import ConfigError
from .linear_solvers import factorise
from .equilibrium import Equilibrium
from .records import (IncrementFailed, StepResult, configured_residual_stiffness,
                      residual_energy_of)

#: masses are floored at this fraction of their median (slack dofs have no stiffness)
MASS_FLOOR = 1e-6
#: a residual this many times the smallest of the step marks an unstable motion
BLOW_UP = 1e4
#: an unstable motion doubles the masses at most this many times per step
MAX_MASS_DOUBLINGS = 20
#: every this many iterations, a residual and a kinetic energy go into the step's histories
HISTORY_STRIDE = 100
MASS_UPDATES = ("reset", "step", "initial")


@attrs.frozen(eq=False)
class RelaxationStep(StepResult):
    """A :class:`~tensionfield.solution.records.StepResult` with the statistics of the relaxation.

    ``iterations`` counts residual evaluations; ``residual_history`` and ``energy_history``
    (kinetic energy) hold every ``HISTORY_STRIDE``-th iteration and the last.
    """

    resets: int = 0                  # kinetic-energy peaks (velocity resets)
    mass_updates: int = 0            # times the masses were computed
    mass_doublings: int = 0          # unstable motions restarted with doubled masses


class ConstraintProjection:
    """Constraint rows ``G`` in the metric of the masses: projection and correction."""

    def __init__(self, G: sp.csr_array):
        self.G = sp.csr_array(G)
        self.GT = sp.csr_array(self.G.T)
        self.active = self.G.shape[0] > 0
        self._solve = None
        self._inverse_mass = None

    def set_masses(self, mass: np.ndarray) -> None:
        """Factorise ``G M⁻¹ Gᵀ`` for the masses ``mass``."""
        self._inverse_mass = 1.0 / mass
        if self.active:
            A = (self.G * self._inverse_mass) @ self.GT
            self._solve = factorise(sp.csc_array(A), "auto", symmetric=True).solve

    def multiplier_increment(self, residual: np.ndarray) -> np.ndarray:
        """``μ = -(G M⁻¹ Gᵀ)⁻¹ G M⁻¹ R``: ``R + Gᵀμ`` is M-orthogonal to the constraints."""
        if not self.active:
            return np.zeros(0)
        return -self._solve(self.G @ (self._inverse_mass * residual))

    def correction(self, d: np.ndarray, g: np.ndarray) -> np.ndarray:
        """``M⁻¹Gᵀ(G M⁻¹ Gᵀ)⁻¹(g - G d)``: the lightest-mass move onto ``G d = g``."""
        if not self.active:
            return np.zeros_like(d)
        return self._inverse_mass * (self.GT @ self._solve(g - self.G @ d))


def lumped_masses(K: sp.sparray, time_step: float = 1.0) -> np.ndarray:
    """Stable fictitious masses ``m_i = (Δt²/2) Σ_j |K_ij|``, floored at ``MASS_FLOOR`` times
    their median.

    Parameters
    ----------
    K
        Tangent stiffness (sparse, square).
    time_step
        The fictitious time step ``Δt``.

    Returns
    -------
    numpy.ndarray
        One mass per dof.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> lumped_masses(sp.csr_array([[2.0, -1.0], [-1.0, 2.0]])).tolist()
    [1.5, 1.5]
    """
    mass = 0.5 * time_step ** 2 * np.asarray(abs(K).sum(axis=1)).ravel()
    positive = mass[mass > 0]
    floor = MASS_FLOOR * (float(np.median(positive)) if len(positive) else 1.0)
    return np.maximum(mass, floor)


def _converged(ev, tolerance: float) -> bool:
    """Newton's residual criterion (without its energy norm): relative residual within the
    tolerance or at its round-off floor, constraint violation within the tolerance."""
    floor = ev.floor if np.isfinite(ev.floor) else 0.0     # nothing carried yet: no floor
    return (ev.relative_residual <= max(tolerance, floor)
            and ev.relative_violation <= tolerance)


def relax_increment(eq: Equilibrium, cons: ConstraintProjection, d, lam, s, tolerance, max_iterations,
           mass_update, mass, timings):
    """Kinetic-damping iterations at load factor ``s`` from rest at ``(d, λ)``.

    Returns ``(d, λ, ev, mass, statistics)``; raises ``ArithmeticError`` when they fail.
    """
    start = time.perf_counter()
    evaluating = timings.get("constitutive", 0.0) + timings.get("assembly", 0.0)
    stats = {"iterations": 0, "resets": 0, "mass_updates": 0, "mass_doublings": 0}
    residuals, energies = [], []
    scale = 1.0                  # mass multiplier after unstable motions
    initial_mass = lumped_masses(eq.initial_tangent())
    if mass is None or mass_update in ("reset", "step"):
        mass = _masses(eq, eq.evaluate(d, lam, s), scale, initial_mass, timings, stats)
    d, lam, ev = _at_rest(eq, cons, d, lam, s, mass)
    v = np.zeros_like(d)
    energy_previous = 0.0
    restart_d, restart_lam = d, lam
    best = np.inf
    for k in range(max_iterations):
        stats["iterations"] = k + 1
        if k % HISTORY_STRIDE == 0:
            residuals.append(ev.merit)
            energies.append(energy_previous)
        if _converged(ev, tolerance):
            break
        mu = cons.multiplier_increment(ev.residual)
        force = -(ev.residual + cons.GT @ mu) if cons.active else -ev.residual
        size = float(np.linalg.norm(force))
        if not np.isfinite(size) or size > BLOW_UP * best:
            # unstable (the tangent outgrew the masses): back to the last restart, heavier
            stats["mass_doublings"] += 1
            if stats["mass_doublings"] > MAX_MASS_DOUBLINGS:
                raise ArithmeticError(f"the motion stayed unstable after doubling the masses "
                                      f"{MAX_MASS_DOUBLINGS} times")
            scale *= 2.0
            mass = 2.0 * mass
            cons.set_masses(mass)
            d, lam = restart_d, restart_lam
            ev = eq.evaluate(d, lam, s)
            v = np.zeros_like(d)
            energy_previous = 0.0
            continue
        best = min(best, size)
        acceleration = force / mass
        lam = lam + mu
        v = v + acceleration if energy_previous > 0.0 else 0.5 * acceleration
        energy = 0.5 * float(v @ (mass * v))
        if energy < energy_previous:
            # past a kinetic-energy peak: restart from rest at Barnes' estimate of the peak,
            # d_{t+1} - 3/2 v_{t+1/2} + 1/2 a_t  (= d_t - 1/2 v_{t-1/2})
            d = (d + v) - 1.5 * v + 0.5 * acceleration
            v = np.zeros_like(d)
            energy_previous = 0.0
            stats["resets"] += 1
            ev = eq.evaluate(d, lam, s)
            if mass_update == "reset":
                mass = _masses(eq, ev, scale, initial_mass, timings, stats)
                cons.set_masses(mass)
            restart_d, restart_lam = d, lam
            continue
        d = d + v
        energy_previous = energy
        ev = eq.evaluate(d, lam, s)
    else:
        raise ArithmeticError(
            f"no convergence within {max_iterations} iterations (relative residual "
            f"{ev.merit:.3e} against the tolerance {tolerance:.1e})")
    residuals.append(ev.merit)
    energies.append(energy_previous)
    stats["residual_history"] = tuple(residuals)
    stats["energy_history"] = tuple(energies)
    _time_relaxation(timings, start, evaluating)
    return d, lam, ev, mass, stats


def _masses(eq: Equilibrium, ev, scale: float, initial_mass, timings: dict, stats: dict):
    """The lumped masses of the tangent at ``ev`` times ``scale`` (the doublings after
    unstable motions), never lighter than those of the undeformed (taut) membrane: a slack or
    wrinkled region that pulls taut again would otherwise outgrow its masses by
    1/regularization."""
    t = time.perf_counter()
    m = scale * np.maximum(lumped_masses(eq.tangent(ev)), initial_mass)
    timings["assembly"] = timings.get("assembly", 0.0) + time.perf_counter() - t
    stats["mass_updates"] += 1
    return m


def _at_rest(eq: Equilibrium, cons: ConstraintProjection, d, lam, s, mass):
    """The start of an increment's motion: the masses set, ``d`` moved onto the constraints
    at load factor ``s`` (the motion keeps ``G v = 0``) and ``λ`` given the reactions of that
    position; returns ``(d, λ, evaluation)``."""
    cons.set_masses(mass)
    d = d + cons.correction(d, eq.problem.constraints.values(s))
    if cons.active:
        # the reactions of this position, so that the residual is measured against them
        lam = lam + cons.multiplier_increment(eq.evaluate(d, lam, s).residual)
    return d, lam, eq.evaluate(d, lam, s)


def _time_relaxation(timings: dict, start: float, evaluating: float) -> None:
    """The time of the explicit updates and projections since ``start`` under "relaxation"
    (the residuals and tangents are timed by Equilibrium under "constitutive" and "assembly",
    which summed to ``evaluating`` at the start)."""
    evaluating = timings.get("constitutive", 0.0) + timings.get("assembly", 0.0) - evaluating
    timings["relaxation"] = (timings.get("relaxation", 0.0) + time.perf_counter() - start
                             - evaluating)


def _check_relaxation(problem, tolerance, max_iterations, mass_update) -> None:
    """Refuse what :func:`relax_steps` cannot do, before any work."""
    if mass_update not in MASS_UPDATES:
        raise ConfigError(f"mass_update must be one of {', '.join(MASS_UPDATES)}, got "
                          f"{mass_update!r}")
    if not tolerance > 0:
        raise ConfigError(f"tolerance must be > 0, got {tolerance}")
    if int(max_iterations) < 1:
        raise ConfigError(f"max_iterations must be >= 1, got {max_iterations}")
    if problem.config["boundary"]["method"] == "penalty":
        raise ConfigError("dynamic relaxation does not take penalty conditions (their "
                          "stiffness alpha G^T G would make the constrained dofs alpha times "
                          "heavier and the iterations grow with alpha); use [boundary] method = "
                          "\"lagrange\", \"weak-lagrange\" or \"nitsche\"")


def relax_steps(problem, timings: dict, tolerance: float = 1e-8,
                max_iterations: int = 200_000, mass_update: str = "reset"
                ) -> tuple[RelaxationStep, ...]:
    """Dynamic relaxation with kinetic damping in the configured load steps.

    The drop-in alternative to :func:`tensionfield.solution.stepping.solve_steps`: same load
    factors, same residual and records, no linear solve of the tangent (only of ``G M⁻¹ Gᵀ``, the
    size of the constraint rows).

    Parameters
    ----------
    problem
        A :class:`tensionfield.solution.solver.Problem`; its ``[solver] load_factors`` or ``steps``
        give the load steps.
    timings
        Seconds per phase, accumulated: ``constitutive`` and ``assembly`` (residuals and
        tangents), ``relaxation`` (the explicit updates and the constraint projections).
    tolerance
        Relative residual (and constraint violation) at which a step has converged, Newton's
        measure; the round-off floor of the residual is respected as in Newton.
    max_iterations
        Residual evaluations allowed per load step.
    mass_update
        ``"reset"``: masses from the current tangent at the start of each step and at every
        kinetic-energy reset; ``"step"``: at the start of each step only; ``"initial"``: from
        the tangent at the start of the first step, kept.  Never lighter than the masses of
        the undeformed tangent (see the module docstring).

    Returns
    -------
    tuple of RelaxationStep
        One per load step (``iterations``: time steps, one residual evaluation each;
        ``cutbacks`` and ``factorisations`` are 0; ``resets``, ``mass_updates`` and
        ``mass_doublings`` besides).

    Raises
    ------
    ConfigError
        Penalty boundary conditions, an unknown ``mass_update``, or non-positive
        ``tolerance`` / ``max_iterations``.
    IncrementFailed
        A step did not converge within ``max_iterations`` or its motion stayed unstable; its
        ``steps`` hold the converged ones.
    """
    eps = configured_residual_stiffness(problem)       # recorded with every step
    _check_relaxation(problem, tolerance, max_iterations, mass_update)
    factors = problem.settings.load_factors
    eq = Equilibrium(problem, timings)
    cons = ConstraintProjection(eq.G)
    d = np.zeros(eq.n)
    lam = np.zeros(eq.G.shape[0])
    mass = None
    steps = []
    for target in factors:
        try:
            d, lam, ev, mass, stats = relax_increment(eq, cons, d, lam, float(target), tolerance,
                                             int(max_iterations), mass_update, mass, timings)
        except (ArithmeticError, FloatingPointError) as exc:
            raise IncrementFailed(
                f"dynamic relaxation failed at load factor {target:.6g}: {exc}; use more load "
                f"steps, a larger max_iterations or a looser tolerance (or Newton)",
                tuple(steps)) from None
        steps.append(RelaxationStep(
            load_factor=float(target), coefficients=d.reshape(-1, problem.dimension).copy(),
            response=ev.response, multipliers=lam.copy(), iterations=stats["iterations"],
            cutbacks=0, residual_history=stats["residual_history"],
            energy_history=stats["energy_history"], factorisations=0,
            residual_stiffness=eps, residual_energy=residual_energy_of(problem.model, eps),
            resets=stats["resets"], mass_updates=stats["mass_updates"],
            mass_doublings=stats["mass_doublings"]))
    return tuple(steps)
