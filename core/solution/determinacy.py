"""Where an equilibrium's displacements are not determined by the problem.

The exact relaxed energy of tension field theory is flat in some directions: a slack zone can
move in any way that keeps it unstretched, and a wrinkled zone whose tension rays end in such
a zone can follow it.  There the equilibrium is not isolated: another one with the same
potential, the same stresses and reactions, has other displacements (measured:
``studies/robustness/non_unique.py``, two exact equilibria of one case whose displacements
differ by up to 0.13 of the largest, at the same potential to 2e-16).  Which one a run ends at
depends on its path, down to round-off.

To second order those directions are the null space of the consistent tangent on the
admissible variations (those the constraints allow): ``K v = 0``, ``G v = 0``.  Two
equilibria of one problem solved twice differ by a vector that lies in it to round-off (its
share outside the modes of ``K v = κ K0 v`` with ``κ < 1e-10`` is below 1e-4, with a gap of
six decades to the next modes: a swinging sheet with P2, 100 of 324 modes null;
``studies/robustness/non_unique.py``).

The null space is found without an eigensolver: the filter ``x ← μ (K + μ K0)⁻¹ K0 x`` (the
constrained solve) keeps a null mode as it is and multiplies a mode of stiffness ``κ`` (relative
to ``K0``) by ``μ / (κ + μ)``; a few passes from random vectors leave their projection onto
the modes softer than ``μ``.  A random combination of the null modes is non-zero, almost
surely, at every degree of freedom some null mode moves, so the nodes where the filtered
vectors' displacement is non-zero are the nodes whose displacement is not determined.  The
cost is one factorisation and :data:`PASSES` solves with :data:`PROBES` right-hand sides.
Modes softer than about 5.6e-8 of ``K0`` count as free (:data:`SHIFT`).
"""

from __future__ import annotations

import attrs
import numpy as np

from ..errors import SolverError
from .linear_solvers import factorise
from .equilibrium import TAUT_FLAG, Equilibrium
from .records import StepResult, step_problem

#: the filter's shift μ, relative to the undeformed tangent K0: the softness below which a mode
#: counts as free.  The exact slack and zero-tension modes are 0 to round-off; a mode of 1e-8
#: lets a residual at the default tolerance (1e-10 of the force carried) move the nodes by
#: about 1e-2 of their scale, so its displacements are not determined either
SHIFT = 1e-8
#: filter passes: a mode of relative stiffness κ keeps (μ / (κ + μ))^PASSES of its share, so
#: that with :data:`AMPLITUDE_TOLERANCE` the modes softer than about 5.6 μ are flagged and a
#: mode of 100 μ keeps 1e-16
PASSES = 8
#: random vectors filtered (the largest amplitude over them is reported)
PROBES = 2
#: a node whose filtered amplitude exceeds this (the probes' entries are standard normal) has
#: a displacement the problem does not determine
AMPLITUDE_TOLERANCE = 1e-6


@attrs.frozen(eq=False)
class Determinacy:
    """The nodes whose displacement a step's equilibrium does not determine."""

    #: per node, the largest displacement of the filtered probes (0 where determined)
    amplitude: np.ndarray
    #: per node, whether its displacement is determined (amplitude within the tolerance)
    determined: np.ndarray
    #: the filtered probes, ``(2 n_dofs, PROBES)`` coefficient vectors: directions along which
    #: the energy is flat to second order (None where nothing was computed)
    directions: np.ndarray | None = None
    #: False where the filter could not be computed: then no node is said to be determined
    known: bool = True

    @property
    def undetermined(self) -> int:
        """How many nodes' displacements are not determined (0 where that is unknown)."""
        return int(np.count_nonzero(~self.determined)) if self.known else 0


def determinacy(problem, step: StepResult, seed: int = 0) -> Determinacy:
    """Which nodes' displacements the equilibrium of ``step`` determines (module docstring).

    ``problem`` is the configured one; where the solver regularised the run, the step's
    tangent is that of the model it was solved with.  A membrane taut everywhere (or a model
    without membrane states) has no flat direction where the problem is well posed: every node
    is determined, and nothing is computed.  Where the filter cannot be computed (a system
    that cannot be factorised, non-finite values) the answer is unknown
    (:attr:`Determinacy.known` False), never a guess.  ``seed`` fixes the random probes, so
    that the answer is reproducible."""
    n_nodes = problem.discretisation.n_nodes
    state = step.response.fields.get("state")
    if state is None or not np.any(np.asarray(state.values) != TAUT_FLAG):
        return Determinacy(np.zeros(n_nodes), np.ones(n_nodes, dtype=bool))
    # the tangent of the energy the step was solved with (a regularised run's, if it was)
    problem = step_problem(problem, step)
    try:
        x = _filtered(problem, step, np.random.default_rng(seed))
        nodal = np.stack([problem.node_shape.interpolate(x[:, k].reshape(-1, problem.dimension))
                          for k in range(PROBES)])
    except (SolverError, ArithmeticError, np.linalg.LinAlgError):
        nodal = np.full((PROBES, n_nodes, problem.dimension), np.nan)
        x = None
    amplitude = np.linalg.norm(nodal, axis=-1).max(axis=0)
    if not np.all(np.isfinite(amplitude)):
        return Determinacy(np.full(n_nodes, np.nan), np.zeros(n_nodes, dtype=bool), None,
                           known=False)
    return Determinacy(amplitude, amplitude <= AMPLITUDE_TOLERANCE, x)


def _filtered(problem, step: StepResult, rng) -> np.ndarray:
    """:data:`PROBES` random vectors after :data:`PASSES` passes of the filter
    ``x ← μ (K + μ K0)⁻¹ K0 x`` on the admissible variations, ``(2 n_dofs, PROBES)``."""
    eq = Equilibrium(problem, {})
    d = np.asarray(step.coefficients, dtype=float).ravel()
    lam = np.asarray(step.multipliers, dtype=float)
    if eq.method == "penalty":
        lam = np.zeros(eq.G.shape[0])
    ev = eq.evaluate(d, lam, step.load_factor)
    system = eq.system(ev, SHIFT)
    # Cholesky where the shifted system is positive definite, else LU (at once for the saddle
    # point of multipliers)
    solver = factorise(system, "auto", definite=False if eq.saddle_point else None)
    K0 = eq.initial_tangent()
    n = eq.n
    x = rng.standard_normal((n, PROBES))
    rhs = np.zeros((system.shape[0], PROBES))
    with np.errstate(over="raise", invalid="raise"):
        for _ in range(PASSES):
            # (the system is in the problem's dimensionless units: the tangent over k)
            rhs[:n] = SHIFT * (K0 @ x) / problem.scales.stiffness
            x = solver.solve(rhs)[:n]
    return x
