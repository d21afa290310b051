"""Newton–Raphson with load steps, line search and automatic cut-back.

The unknowns are the dof coefficients ``d`` and, with multipliers, ``λ``.  At load factor ``s``
the equations are ``R = f_int(d) - s f_ext + Gᵀλ = 0`` and ``G d = g(s)`` (penalty:
``R = f_int - s f_ext + α Gᵀ(G d - g)``).  Prescribed displacements, rotations and loads all
scale with ``s`` (load or displacement control alike).

An increment has converged when the relative residual ``‖R‖ / max(‖s f_ext‖, ‖r‖)`` (``r``
the reactions: the force actually carried) and the relative constraint violation are within
``tolerance`` (or the residual is at the round-off of the forces summed) *and* the energy norm
``|Δd·R|`` of the last Newton correction, relative to the first of the increment, is within
``energy_tolerance`` (both recorded per iteration).  After an increment's first correction the
tangent is damped, ``K + μ K0`` with ``μ = damping · min(r, 0.1)`` (Levenberg–Marquardt in the
metric of the undeformed tangent ``K0``, vanishing with the residual ``r``): without it the
near-free directions of a wrinkled tangent let whole rows of points along a tension ray be
predicted taut, and the state pattern then corrects by one cell per iteration (18–25 first-step
iterations on the hub-torsion annulus at h = 10–5 mm; 8–10 with it).  A backtracking line
search halves the step while the residual norm does not decrease.  The Newton system is
factorised by :func:`tensionfield.linear_solvers.factorise` (``[solver] linear_solver``: by
default sparse Cholesky where the system is symmetric and scikit-sparse is installed, else
SuperLU, in reverse Cuthill–McKee order for the wide mesh-free stencils, COLAMD for sparse ones); later tangents are first solved by GMRES preconditioned with the last LU, to
``LINEAR_TOLERANCE``, and factorised afresh only when that takes more than about half a
factorisation's worth of LU solves.  An increment whose
iterations fail (no convergence within ``max_iterations``, non-finite values, a residual
``1e8`` times its start) is cut in half and retried from the last converged state, up to
``max_cutbacks`` times; then :class:`IncrementFailed` reports the load factor, with the steps
already converged.
"""

from __future__ import annotations

import time

import attrs
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .assembly import displacement_gradient
from .constitutive import IDENTITY, MaterialResponse
from .errors import SolverError
from .linear_solvers import factorise, fill_reducing_ordering

EPS = np.finfo(float).eps
#: relative residual to which a Newton system is solved when GMRES (preconditioned by an earlier
#: LU) replaces a factorisation: far below any Newton tolerance, so the iterates are those of
#: the exact method
LINEAR_TOLERANCE = 1e-10


class IncrementFailed(SolverError):
    """Newton failed after every cut-back; ``steps`` holds the converged load steps."""

    def __init__(self, message: str, steps: tuple):
        super().__init__(message)
        self.steps = steps


@attrs.frozen(eq=False)
class StepResult:
    load_factor: float
    coefficients: np.ndarray          # (n_dofs, 2)
    response: MaterialResponse
    multipliers: np.ndarray           # (n_rows,) constraint-row reaction intensities
    iterations: int                   # linear solves in this step (every attempt and
    cutbacks: int                     # sub-increment, failed ones included)
    residual_history: tuple[float, ...]
    energy_history: tuple[float, ...]
    factorisations: int = 0           # of those solves, the ones that factorised the tangent
    increments: tuple[float, ...] = ()   # load factors of the converged sub-increments


def _relative(value: float, scale: float) -> float:
    """``value / scale``, infinite for a non-zero value on a vanishing scale."""
    if value == 0.0:
        return 0.0
    return float(value / scale) if scale > 1e-280 else float("inf")


@attrs.frozen(eq=False)
class Evaluation:
    response: MaterialResponse
    residual: np.ndarray        # equilibrium part, length 2 n_dofs
    violation: np.ndarray       # constraint part
    relative_residual: float
    relative_violation: float
    floor: float                # round-off floor of the relative residual

    @property
    def merit(self) -> float:
        """Dimensionless size of the residual: force and displacement parts each relative."""
        return max(self.relative_residual, self.relative_violation)


class Equilibrium:
    """Residual and tangent of a problem at given unknowns; caches what does not change."""

    def __init__(self, problem, timings: dict):
        self.problem = problem
        self.timings = timings
        cfg = problem.config
        self.method = cfg["boundary"]["method"]
        self.G = problem.constraints.matrix
        self.abs_G = abs(self.G)
        self.row_mass = float(np.mean(self.abs_G.sum(axis=1))) if self.G.shape[0] else 0.0
        self.n = 2 * problem.approximant.n_dofs
        self.penalty = None
        self._lu = None
        self._system = None
        self._order = False          # chosen at the first factorisation (the pattern is fixed)
        self._initial_tangent = None
        self.factorisations = self.reuses = 0
        self.factor_time = self.solve_time = 0.0

    def _time(self, key, start):
        now = time.perf_counter()
        self.timings[key] = self.timings.get(key, 0.0) + now - start
        return now

    def evaluate(self, d, lam, s) -> Evaluation:
        p = self.problem
        t = time.perf_counter()
        F = IDENTITY + displacement_gradient(p.rule.shape, d.reshape(-1, 2))
        response = p.model.evaluate(F, cells=p.rule.cells, weights=p.rule.weights)
        t = self._time("constitutive", t)
        f_int = p.assembler.internal_force(response.membrane_force)
        weak = None
        if p.nitsche is not None:
            weak = p.nitsche.force(d, s, response)
        if self.method == "penalty" and self.penalty is None:
            K = p.assembler.tangent(response.tangent, response.cell_tangent)
            self.penalty = (p.config["boundary"]["penalty"]
                            * float(np.mean(np.abs(K.diagonal()))))
        self._time("assembly", t)
        g = p.constraints.values(s)
        f_ext = s * p.external_force
        violation = self.G @ d - g
        if self.method == "penalty":
            reaction = self.penalty * (self.G.T @ violation)
        else:
            reaction = self.G.T @ lam
        if weak is not None:
            reaction = reaction + weak
        residual = f_int - f_ext + reaction
        # the force actually carried: the loads and the reactions (not the unrelaxed force a
        # wrinkled membrane does not carry, which made the test up to 270x looser than it read)
        scale = max(np.linalg.norm(f_ext), np.linalg.norm(reaction))
        reference = response.membrane_force
        if response.reference_force is not None:
            # a relaxed (slack) membrane may carry no force at all: the round-off floor is set
            # by the force the unrelaxed law would carry at the same deformation
            reference = response.reference_force
        floor = _relative(1e3 * EPS * p.assembler.internal_force_magnitude(reference), scale)
        if self.method == "penalty":
            # α Gᵀ(G d - g) carries round-off ~ α·eps relative to the reactions; the violation
            # is O(1/α) by design and is no convergence criterion
            floor = max(floor, 100 * EPS * p.config["boundary"]["penalty"])
            rel_c = 0.0
        else:
            # relative to the prescribed values or to the size of the displacements (a clamp
            # prescribes zeros: its violation is measured against how far the body moved)
            u_scale = max(np.linalg.norm(g), np.linalg.norm(self.abs_G @ np.abs(d)),
                          np.sqrt(len(g)) * self.row_mass * np.abs(d).max(initial=0.0))
            rel_c = _relative(np.linalg.norm(violation), u_scale) if len(g) else 0.0
        return Evaluation(response, residual,
                          violation if self.method != "penalty" else np.zeros(0),
                          _relative(np.linalg.norm(residual), scale), rel_c, floor)

    def initial_tangent(self) -> sp.csr_array:
        """Tangent of the undeformed state ``K0`` (the damping metric), assembled once."""
        if self._initial_tangent is None:
            p = self.problem
            t = time.perf_counter()
            F = np.broadcast_to(IDENTITY, (len(p.rule.weights), 2, 2))
            response = p.model.evaluate(F, cells=p.rule.cells, weights=p.rule.weights)
            t = self._time("constitutive", t)
            self._initial_tangent = self._with_weak_terms(
                p.assembler.tangent(response.tangent, response.cell_tangent), None)
            self._time("assembly", t)
        return self._initial_tangent

    def direction(self, ev: Evaluation, damping: float = 0.0,
                  forcing: float = 0.0) -> np.ndarray:
        """Newton correction ``(Δd, Δλ)`` from the consistent tangent, plus ``damping`` times
        the undeformed tangent (Levenberg–Marquardt; zero gives the plain Newton step).

        With ``forcing > 0`` the system may be solved iteratively, to ``‖A δ + r‖ <= forcing
        ‖r‖``, by GMRES preconditioned with the LU of an earlier tangent (inexact Newton); the
        tangent is factorised afresh when that does not converge within a few LU solves.
        """
        p = self.problem
        t = time.perf_counter()
        rhs = -np.concatenate([ev.residual, ev.violation])
        if self._lu is None or not p.model.is_linear:
            if damping > 0.0:
                K0 = self.initial_tangent()
                t = time.perf_counter()
            K = self._with_weak_terms(
                p.assembler.tangent(ev.response.tangent, ev.response.cell_tangent), ev.response)
            if damping > 0.0:
                K = K + damping * K0
            t = self._time("assembly", t)
            if self.method == "penalty":
                system = (K + self.penalty * (self.G.T @ self.G)).tocsc()
            elif self.G.shape[0] == 0:
                system = K.tocsc()
            else:
                system = sp.block_array([[K, self.G.T], [self.G, None]], format="csc")
            delta = None
            if self._lu is not None and forcing > 0.0:
                delta = self._reuse(system, rhs, forcing)
            if delta is None:
                if self._order is False:
                    self._order = fill_reducing_ordering(system)
                start = time.perf_counter()
                self._lu = factorise(system, p.config["solver"]["linear_solver"],
                                     order=self._order)
                self.factor_time = time.perf_counter() - start
                self.factorisations += 1
            self._system = system
        else:
            delta = None
        if delta is None:
            start = time.perf_counter()
            # (with one step of iterative refinement, which recovers the accuracy lost to
            # threshold pivoting)
            delta = self._lu.solve(rhs)
            self.solve_time = time.perf_counter() - start
        self._time("solve", t)
        if not np.all(np.isfinite(delta)):
            raise FloatingPointError("the linear solve gave non-finite values")
        return delta

    def tangent(self, ev: Evaluation) -> sp.csr_array:
        """The Jacobian of :attr:`Evaluation.residual` by the coefficients: the assembled
        tangent plus the Nitsche terms (not the constraint rows)."""
        p = self.problem
        return self._with_weak_terms(
            p.assembler.tangent(ev.response.tangent, ev.response.cell_tangent), ev.response)

    def _with_weak_terms(self, K: sp.csr_array, response) -> sp.csr_array:
        """``K`` plus the Nitsche Jacobian (``response`` None: at rest)."""
        p = self.problem
        if p.nitsche is not None:
            K = K + p.nitsche.stiffness(response, linear=p.model.is_linear,
                                        assembler=p.assembler)
        return sp.csr_array(K)

    def _reuse(self, system, rhs, forcing) -> np.ndarray | None:
        """GMRES on ``system`` preconditioned by the last LU; ``None`` if it did not converge
        within the LU solves that cost about half a factorisation."""
        budget = int(np.clip(0.5 * self.factor_time / max(self.solve_time, 1e-9), 4, 40))
        n = system.shape[0]
        preconditioner = spla.LinearOperator((n, n), matvec=self._lu.apply, dtype=float)
        target = forcing * np.linalg.norm(rhs)
        delta, _ = spla.gmres(system, rhs, M=preconditioner, rtol=forcing, atol=0.0,
                              restart=budget, maxiter=1)
        if np.all(np.isfinite(delta)) and np.linalg.norm(system @ delta - rhs) <= target:
            self.reuses += 1
            return delta
        return None

    def multipliers(self, d, lam, s) -> np.ndarray:
        if self.method == "penalty":
            return self.penalty * (self.G @ d - self.problem.constraints.values(s))
        return lam.copy()


def _converged(ev: Evaluation, energy: float, solver) -> bool:
    """Relative residual and constraint violation within ``tolerance`` and the relative energy
    of the last correction within ``energy_tolerance``."""
    tolerance = solver["tolerance"]
    return (ev.relative_residual <= max(tolerance, ev.floor)
            and ev.relative_violation <= tolerance
            and energy <= solver["energy_tolerance"])


def _increment(eq: Equilibrium, d, lam, s, solver, history, energies):
    """Newton iterations at load factor ``s`` from ``(d, λ)``; returns the converged state or
    raises ``ArithmeticError`` when the iterations fail."""
    n = eq.n
    linear = eq.problem.model.is_linear
    ev = eq.evaluate(d, lam, s)
    first_energy = None
    energy = 1.0                # relative energy of the last correction (none yet)
    solves = 0
    for _ in range(solver["max_iterations"]):
        history.append(ev.merit)
        if solves > 0 and _converged(ev, energy, solver):
            return d, lam, ev, solves
        # the first correction of an increment imposes the prescribed motion in full (the
        # constraints are linear); later ones are damped (LM, K + μ K0) in proportion to the
        # residual, which keeps the wrinkled tangent's near-free directions from being
        # overshot and leaves the quadratic convergence intact (μ ~ r); the line search
        # halves a step while the merit does not decrease
        damping = 0.0 if solves == 0 or linear else solver["damping"] * min(ev.merit, 0.1)
        delta = eq.direction(ev, damping, 0.0 if linear else LINEAR_TOLERANCE)
        solves += 1
        work = abs(float(delta @ np.concatenate([ev.residual, ev.violation])))
        first_energy = work if first_energy is None else first_energy
        energy = _relative(work, first_energy) if first_energy else 0.0
        energies.append(energy)
        search = solver["line_search"] and solves > 1
        alpha, trial = 1.0, None
        for _ in range(8 if search else 1):
            d_try = d + alpha * delta[:n]
            lam_try = lam + alpha * delta[n:] if eq.method != "penalty" else lam
            trial = eq.evaluate(d_try, lam_try, s)
            if not search or trial.merit < (1 - 1e-4 * alpha) * ev.merit \
                    or _converged(trial, energy, solver):
                break
            alpha *= 0.5
        d, lam, ev = d_try, lam_try, trial
        if not np.isfinite(ev.merit) or ev.merit > 1e8:
            raise ArithmeticError(f"the relative residual grew to {ev.merit:.3e}")
    history.append(ev.merit)
    if _converged(ev, energy, solver):
        return d, lam, ev, solves
    raise ArithmeticError(f"no convergence within {solver['max_iterations']} iterations "
                          f"(relative residual {history[-1]:.3e}, energy {energy:.3e})")


#: an increment converged in at most this many linear solves lets the next grow by GROWTH; one
#: needing at least HARD_SOLVES makes it shrink by SHRINK (a failed one is cut in half)
EASY_SOLVES, HARD_SOLVES = 4, 12
GROWTH, SHRINK = 1.5, 0.5


def solve_steps(problem, timings: dict, progress=None) -> tuple:
    """Run the configured load steps; return the converged :class:`StepResult` tuple.

    Each step (a configured load factor) is reached by one or more increments whose size
    adapts: the first is the whole first step; the size grows by :data:`GROWTH` after an easy
    increment, shrinks to :data:`SHRINK` of a hard one, is halved after a failed one (up to
    ``max_cutbacks`` failures per step), and carries over to the next step; an increment never
    passes the step's load factor, where the results are reported.
    ``progress(index, n_steps, result)``, if given, is called after every converged step.
    """
    solver = problem.config["solver"]
    factors = solver["load_factors"] or list(
        np.linspace(0.0, 1.0, solver["steps"] + 1)[1:])
    eq = Equilibrium(problem, timings)
    d = np.zeros(eq.n)
    lam = np.zeros(eq.G.shape[0])
    s_done = 0.0
    steps = []
    carried = None                  # the adapted increment size, carried from step to step
    ev = None
    for index, target in enumerate(factors):
        history, energies = [], []
        cutbacks = 0
        factorised = eq.factorisations
        span = target - s_done
        ds = span if carried is None else carried
        # growth and shrinking never take the size below the smallest the cut-backs allow
        smallest = span * 0.5 ** solver["max_cutbacks"]
        increments = []
        while s_done < target - 1e-14 * max(1.0, abs(target)):
            s_try = s_done + ds
            if target - s_try < 0.5 * ds:      # no sliver before the step's end: take it
                s_try = target
            attempted = s_try - s_done
            try:
                d_new, lam_new, ev, solves = _increment(eq, d, lam, s_try, solver, history,
                                                        energies)
            except (ArithmeticError, FloatingPointError, SolverError) as exc:
                cutbacks += 1
                if cutbacks > solver["max_cutbacks"]:
                    raise IncrementFailed(
                        f"Newton diverged at load factor {s_try:.6g} (from {s_done:.6g}, after "
                        f"{cutbacks - 1} cut-backs): {exc}; use more load steps, a larger "
                        f"max_iterations, [solver] damping or regularization",
                        tuple(steps)) from None
                ds = 0.5 * attempted
                continue
            d, lam, s_done = d_new, lam_new, s_try
            increments.append(float(s_try))
            # the size adapts from the one tried (clipping at a step's end does not shrink it)
            if solves <= EASY_SOLVES:
                ds *= GROWTH
            elif solves >= HARD_SOLVES:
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
                                eq.factorisations - factorised, tuple(increments)))
        if progress is not None:
            progress(index, len(factors), steps[-1])
    return tuple(steps)
