"""Newton–Raphson with load steps, line search and automatic cut-back.

The unknowns are the dof coefficients ``d`` and, with multipliers, ``λ``.  At load factor ``s``
the equations are ``R = f_int(d) - s f_ext + Gᵀλ = 0`` and ``G d = g(s)`` (penalty:
``R = f_int - s f_ext + α Gᵀ(G d - g)``).  Prescribed displacements, rotations and loads all
scale with ``s`` (load or displacement control alike).

Per iteration the relative residual ``‖R‖ / max(‖s f_ext‖, ‖f_int‖, ‖Gᵀλ‖)`` and the relative
constraint violation are checked against ``tolerance``; the energy norm ``|Δd·R|`` of every
Newton increment, relative to the first of the step, is recorded beside them.  A backtracking
line search halves the step while the residual norm does not decrease.  An increment whose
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

EPS = np.finfo(float).eps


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
    iterations: int                   # linear solves in this step (all sub-increments)
    cutbacks: int
    residual_history: tuple[float, ...]
    energy_history: tuple[float, ...]


def _relative(value: float, scale: float) -> float:
    """``value / scale``, infinite for a non-zero value on a vanishing scale."""
    if value == 0.0:
        return 0.0
    return float(value / scale) if scale > 1e-280 else float("inf")


def _factorise(matrix: sp.spmatrix):
    try:
        # COLAMD with partial pivoting: on wrinkled tangents (near-zero stiffness across the
        # wrinkles) it gave a quarter of the time and half the fill of symmetric-mode minimum
        # degree, which was only ~30% faster on taut saddle points
        return spla.splu(matrix.tocsc(), permc_spec="COLAMD")
    except RuntimeError as exc:
        raise SolverError(
            f"the linear system is singular ({exc}): the boundary conditions leave a rigid-body "
            f"motion free, or some degree of freedom carries no stiffness (a slack region "
            f"without regularization); constrain more or set [solver] regularization > 0"
        ) from None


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
        residual = f_int - f_ext + reaction
        scale = max(np.linalg.norm(f_ext), np.linalg.norm(f_int), np.linalg.norm(reaction))
        reference = response.membrane_force
        if response.reference_force is not None:
            # a relaxed (slack) membrane may carry no force at all: measure the residual against
            # the force the unrelaxed law would carry at the same deformation
            reference = response.reference_force
            scale = max(scale, np.linalg.norm(p.assembler.internal_force(reference)))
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

    def direction(self, ev: Evaluation) -> np.ndarray:
        """Newton correction ``(Δd, Δλ)`` from the consistent tangent."""
        p = self.problem
        t = time.perf_counter()
        if self._lu is None or not p.model.is_linear:
            K = p.assembler.tangent(ev.response.tangent, ev.response.cell_tangent)
            t = self._time("assembly", t)
            if self.method == "penalty":
                self._system = (K + self.penalty * (self.G.T @ self.G)).tocsc()
            else:
                self._system = sp.block_array([[K, self.G.T], [self.G, None]], format="csc")
            self._lu = _factorise(self._system)
        rhs = -np.concatenate([ev.residual, ev.violation])
        delta = self._lu.solve(rhs)
        # one step of iterative refinement recovers the accuracy lost to threshold pivoting
        delta += self._lu.solve(rhs - self._system @ delta)
        self._time("solve", t)
        if not np.all(np.isfinite(delta)):
            raise FloatingPointError("the linear solve gave non-finite values")
        return delta

    def multipliers(self, d, lam, s) -> np.ndarray:
        if self.method == "penalty":
            return self.penalty * (self.G @ d - self.problem.constraints.values(s))
        return lam.copy()


def _converged(ev: Evaluation, tolerance: float) -> bool:
    return (ev.relative_residual <= max(tolerance, ev.floor)
            and ev.relative_violation <= tolerance)


def _increment(eq: Equilibrium, d, lam, s, solver, history, energies):
    """Newton iterations at load factor ``s`` from ``(d, λ)``; returns the converged state or
    raises ``ArithmeticError`` when the iterations fail."""
    n = eq.n
    tol = solver["tolerance"]
    ev = eq.evaluate(d, lam, s)
    first_energy = None
    solves = 0
    for _ in range(solver["max_iterations"]):
        history.append(ev.merit)
        if solves > 0 and _converged(ev, tol):
            return d, lam, ev, solves
        delta = eq.direction(ev)
        solves += 1
        energy = abs(float(delta @ np.concatenate([ev.residual, ev.violation])))
        first_energy = energy if first_energy is None else first_energy
        energies.append(_relative(energy, first_energy) if first_energy else 0.0)
        # the first correction of an increment imposes the prescribed motion in full (the
        # constraints are linear); later ones are damped while the merit does not decrease
        search = solver["line_search"] and solves > 1
        alpha, trial = 1.0, None
        for _ in range(8 if search else 1):
            d_try = d + alpha * delta[:n]
            lam_try = lam + alpha * delta[n:] if eq.method != "penalty" else lam
            trial = eq.evaluate(d_try, lam_try, s)
            if not search or trial.merit < (1 - 1e-4 * alpha) * ev.merit \
                    or _converged(trial, tol):
                break
            alpha *= 0.5
        d, lam, ev = d_try, lam_try, trial
        if not np.isfinite(ev.merit) or ev.merit > 1e8:
            raise ArithmeticError(f"the relative residual grew to {ev.merit:.3e}")
    history.append(ev.merit)
    if _converged(ev, tol):
        return d, lam, ev, solves
    raise ArithmeticError(f"no convergence within {solver['max_iterations']} iterations "
                          f"(relative residual {history[-1]:.3e})")


def solve_steps(problem, timings: dict) -> tuple:
    """Run the configured load steps; return the converged :class:`StepResult` tuple."""
    solver = problem.config["solver"]
    factors = solver["load_factors"] or list(
        np.linspace(0.0, 1.0, solver["steps"] + 1)[1:])
    eq = Equilibrium(problem, timings)
    d = np.zeros(eq.n)
    lam = np.zeros(eq.G.shape[0])
    s_done = 0.0
    steps = []
    for target in factors:
        history, energies = [], []
        solves = cutbacks = 0
        ds = target - s_done
        while s_done < target - 1e-14 * max(1.0, abs(target)):
            s_try = min(target, s_done + ds) if ds > 0 else max(target, s_done + ds)
            try:
                d_new, lam_new, ev, k = _increment(eq, d, lam, s_try, solver, history,
                                                   energies)
            except (ArithmeticError, FloatingPointError, SolverError) as exc:
                cutbacks += 1
                if cutbacks > solver["max_cutbacks"]:
                    raise IncrementFailed(
                        f"Newton diverged at load factor {s_try:.6g} (from {s_done:.6g}, after "
                        f"{cutbacks - 1} cut-backs): {exc}; use more load steps, a larger "
                        f"max_iterations or [solver] regularization", tuple(steps)) from None
                ds *= 0.5
                continue
            solves += k
            d, lam, s_done = d_new, lam_new, s_try
        steps.append(StepResult(float(target), d.reshape(-1, 2).copy(), ev.response,
                                eq.multipliers(d, lam, target), solves, cutbacks,
                                tuple(history), tuple(energies)))
    return tuple(steps)
