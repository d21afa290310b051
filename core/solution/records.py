"""What a solve returns and raises: the records of converged load steps and of the Newton
solves that made them, shared by Newton (:mod:`.stepping`) and dynamic relaxation
(:mod:`.dynamic_relaxation`), and the log a step keeps while it is being solved."""

from __future__ import annotations

from collections import Counter

import attrs
import numpy as np

from ..errors import SolverError
from ..physics.constitutive import MaterialResponse


class IterationsFailed(ArithmeticError):
    """An increment's Newton iterations failed; ``state`` is the last iterate ``(d, λ)``."""

    def __init__(self, message: str, state=None):
        super().__init__(message)
        self.state = state


class IncrementFailed(SolverError):
    """Newton failed after every cut-back; ``steps`` holds the converged load steps."""

    def __init__(self, message: str, steps: tuple):
        super().__init__(message)
        self.steps = steps


#: what a failed solve raises (an increment's attempt, then the step's retry, catch these)
SOLVE_FAILURES = (ArithmeticError, SolverError)


#: the stages of an increment's Newton solves (:class:`Attempt`): from the predicted start,
#: with the exact relaxed energy from the last converged state, through the smoothed energies
#: of the continuation (its levels and the exact one that ends it), after the relaxation fallback
SOLVER_STAGES = ("predicted", "exact", "continuation", "fallback")


#: what may produce a step, from the least escalated to the most: Newton alone (from the
#: last converged state or the secant predictor), the continuation in the smoothing, the
#: dynamic-relaxation fallback, the whole load first (and unloading from it), one increment past
#: a stall, the run solved again with a residual stiffness
STEP_STRATEGIES = ("newton", "continuation", "dynamic-relaxation", "whole-load-first",
                   "jump-to-step-end", "regularisation")


#: the recorded scalar outputs of a result, in the order they are listed (a sweep records them
#: per case, :mod:`tensionfield.sweeps.sensitivity` ranks them, the adjoint differentiates
#: them); each component of a vector one is an output of its own, labelled
#: ``name.coordinate...`` (``probe_displacement.tip.x``, ``reaction.clamp.y``)
SCALAR_OUTPUTS = ("probe_displacement", "reaction", "reaction_moment", "strain_energy",
                  "area_fraction", "beta1_max", "mean_ray_angle")
#: ``mean_ray_angle`` (:func:`mean_ray_angle`): the direction of the tension rays over the
#: wrinkled zone, in radians from x in (−π/2, π/2]; NaN where no point is wrinkled (a
#: taut-only or taut-and-slack state has no rays)
MEAN_RAY_ANGLE = ("mean_ray_angle", "angle",
                  "area-weighted axial mean of the tension-ray angle over the wrinkled "
                  "integration points, from x (NaN where none is wrinkled)")
#: the membrane states whose area fraction is an output (taut is one less their sum)
AREA_STATES = ("wrinkled", "slack")
#: what a derivative of an output is (``derivative_flag(output)``, CF flags): differentiable;
#: computed, but some point's membrane state lies within the tolerance of a switch, where the
#: tangent jumps (a one-sided derivative, valid for smaller changes only); the largest β1 is
#: reached at points of different strains (a maximum of functions: not differentiable); and
#: piecewise constant (an area fraction: zero where defined, and it jumps)
DERIVATIVE_FLAGS = ("differentiable", "near_state_switch", "argmax_tie", "piecewise_constant",
                    "singular_tangent")


def ray_resultant(weights: np.ndarray, wrinkled: np.ndarray, angle: np.ndarray) -> complex:
    """``Z = Σ w e^{2iθ} / Σ w`` over the wrinkled points: the axial mean's resultant (a ray
    has no sense, so its angle is doubled); 0 where none is wrinkled."""
    w = np.where(np.asarray(wrinkled, dtype=bool), np.asarray(weights, dtype=float), 0.0)
    total = float(w.sum())
    if not total > 0.0:
        return 0j
    return complex(np.sum(w * np.exp(2j * np.asarray(angle, dtype=float))) / total)


def mean_ray_angle(weights: np.ndarray, wrinkled: np.ndarray, angle: np.ndarray) -> float:
    """The recorded output ``mean_ray_angle``: ``½ arg Z`` (:func:`ray_resultant`), the
    area-weighted axial mean of the tension-ray angles ``θ`` of the wrinkled integration
    points (weights ``w``), in (−π/2, π/2]; NaN where no point is wrinkled.  Parallel rays give
    their own angle; the doubled angle makes θ and θ + π the same ray.

    >>> round(float(np.degrees(mean_ray_angle([1.0, 1.0, 5.0], [True, True, False],
    ...                                       np.radians([40.0, 50.0, 0.0])))), 6)
    45.0
    >>> mean_ray_angle([1.0], [False], [0.3])
    nan
    """
    Z = ray_resultant(weights, wrinkled, angle)
    return float(0.5 * np.angle(Z)) if Z != 0 else float("nan")


@attrs.frozen(eq=False)
class Derivatives:
    """``d(output)/d(parameter)`` of the recorded scalar outputs at a solution's last step
    (:func:`tensionfield.solution.adjoint.derivatives`)."""

    outputs: tuple[str, ...]               # labels, as in SCALAR_OUTPUTS
    output_quantities: tuple[str, ...]     # kind of quantity of each (units)
    parameters: tuple[str, ...]            # dotted config paths
    parameter_quantities: tuple            # kind of quantity of each, None where unknown
    values: np.ndarray                     # (outputs, parameters)
    flags: np.ndarray                      # (outputs,) int8 index into DERIVATIVE_FLAGS
    steps: np.ndarray                      # (parameters,) central-difference step of each
    near_switch: int = 0                   # points within the tolerance of a state switch
    adjoint_solves: int = 0


@attrs.frozen
class Attempt:
    """One Newton solve of an increment, as a step records it: where its linear solves went."""

    load_factor: float
    stage: str = attrs.field(validator=attrs.validators.in_(SOLVER_STAGES))
    #: the smoothing width of the energy it solved (a continuation level's; else the configured
    #: one, 0 by default: the exact relaxed energy)
    smoothing: float = 0.0
    #: Newton corrections it spent, one linear solve each (a direction that was not a descent
    #: one is solved again with a larger shift: those re-solves are not counted; the fallback's
    #: relaxation, time steps and no solve, is an attempt of 0)
    solves: int = 0
    #: whether its state was kept: False for a failed solve and for the levels of a
    #: continuation that failed further down
    converged: bool = True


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
    #: the wrinkle model's residual stiffness eps in this step (0: the exact relaxed energy)
    residual_stiffness: float = 0.0
    note: str = ""                    # what the solver changed in this step, for the user
    #: the energy that share is of, as the wrinkle model names it (its ``residual_energy``);
    #: "" where there is none (the exact relaxed energy)
    residual_energy: str = ""
    #: every Newton solve of the step's increments in order, failed ones included (their
    #: ``solves`` add up to ``iterations``; none for dynamic relaxation alone, whose iterations
    #: are time steps): where the step's solves went
    attempts: tuple[Attempt, ...] = ()
    #: the linear solves of each converged increment (one per entry of ``increments``), every
    #: attempt since the increment before it included (its failed tries at larger sizes, its
    #: continuation and fallback); they add up to ``iterations``.  An increment is the
    #: adaptive stepping's own step: ``[solver] steps`` only sets where results are kept
    increment_solves: tuple[int, ...] = ()
    #: how the load path reached the step where it was not by increments from the step
    #: before: "" (it was), "whole-load-first" (the whole load solved first, the earlier
    #: steps reached by unloading from it), or "jump-to-step-end" (one increment past a stall)
    path: str = attrs.field(default="", validator=attrs.validators.in_(
        ("", "whole-load-first", "jump-to-step-end")))
    #: the step's factorisations by the solver that made them, ``((label, count), ...)`` in the
    #: order first used (labels as :attr:`~tensionfield.solution.linear_solvers.LinearSolve.label`:
    #: ``"cholesky (cholespy)"``, ``"lu"``, ``"dense"``); the counts add up to ``factorisations``
    factorised_by: tuple[tuple[str, int], ...] = ()

    def strategy(self, configured_residual_stiffness: float | None = None,
                 relaxation_only: bool = False) -> str:
        """The most escalated of :data:`STEP_STRATEGIES` that produced this step: the
        stages of its kept attempts (Newton from the last or the predicted state, the
        continuation, the relaxation fallback), its path, and a residual stiffness the solver
        chose (``configured_residual_stiffness`` None: ``[wrinkling] residual_stiffness`` left
        out, so a non-zero one on the step is the solver's regularisation).
        ``relaxation_only``: the run was dynamic relaxation (``[solver] type``)."""
        used = {"newton"}
        if relaxation_only:
            used = {"dynamic-relaxation"}
        for attempt in self.attempts:
            if attempt.converged and attempt.stage == "continuation":
                used.add("continuation")
            elif attempt.converged and attempt.stage == "fallback":
                used.add("dynamic-relaxation")
        if self.path:
            used.add(self.path)
        if self.residual_stiffness and configured_residual_stiffness is None:
            used.add("regularisation")
        return max(used, key=STEP_STRATEGIES.index)

    def solves_by_stage(self) -> dict[str, int]:
        """The step's linear solves by :data:`SOLVER_STAGES`."""
        totals = dict.fromkeys(SOLVER_STAGES, 0)
        for attempt in self.attempts:
            totals[attempt.stage] += attempt.solves
        return totals

    @property
    def failed_solves(self) -> int:
        """The step's linear solves in attempts whose state was not kept (failed ones, and the
        levels of a continuation that failed further down)."""
        return sum(a.solves for a in self.attempts if not a.converged)


@attrs.frozen(eq=False)
class RegularisationEffect:
    """How much a residual stiffness the solver chose changed the answer, estimated by
    continuing from the regularised answer to a ten times smaller one (README, Solver;
    :func:`tensionfield.solution.solver.regularisation_effect`).

    ``reaction_change`` ``(constraints, 2)`` is ``r(ε/10) − r(ε)`` at the last step, and
    ``relative_change`` its norm over that of ``r(ε)``; ``displacement_change`` the largest
    change of a nodal displacement over the largest nodal displacement (a statically determinate
    support's reaction is the load's whatever ``ε``: the displacements still show the effect).
    All are None where the continuation did not converge (the effect is then unknown, and
    ``message`` says why)."""

    residual_stiffness: float
    smaller: float
    reaction_change: np.ndarray | None
    relative_change: float | None
    message: str = ""
    displacement_change: float | None = None

    @property
    def summary(self) -> str:
        """One line for the CLI and the result's attributes."""
        if self.relative_change is None:
            return (f"the effect of residual_stiffness = {self.residual_stiffness:g} on the "
                    f"reactions is unknown: continuing to {self.smaller:g} did not converge "
                    f"({self.message})")
        moved = ("" if self.displacement_change is None else
                 f", the displacements by {self.displacement_change:.3g} of the largest")
        return (f"the reactions change by {self.relative_change:.3g} of their size{moved} "
                f"when the residual stiffness is divided by ten ({self.residual_stiffness:g} "
                f"-> {self.smaller:g})")


def residual_energy_of(model, residual_stiffness: float) -> str:
    """The residual energy a model with ``residual_stiffness`` keeps, "" where it keeps none:
    the model's ``residual_energy`` (the energy it keeps under its kinematics, as it names it),
    "taut" (a share of its own taut law) for a model that does not say."""
    if not residual_stiffness:
        return ""
    return str(getattr(model, "residual_energy", None) or "taut")


def configured_residual_stiffness(problem) -> float:
    """The residual stiffness the configured model uses (0 for the plain law and models
    without a ``[wrinkling] type``)."""
    wrinkling = problem.config["wrinkling"]
    if wrinkling["type"] is None:     # (the config refuses a stiffness for a model that does
        return 0.0                    # not relax)
    return float(wrinkling.get("residual_stiffness") or 0.0)


def step_problem(problem, step: StepResult):
    """The problem ``step`` was solved with: ``problem``, or the variant with the regularised
    wrinkle model where the solver switched to it (the step's residual stiffness says so;
    :func:`tensionfield.solution.stepping.solve_steps`)."""
    if problem.regularised_model is None or not step.residual_stiffness:
        return problem
    return attrs.evolve(problem, model=problem.regularised_model)


@attrs.define(eq=False)
class StepLog:
    """A load step while it is being solved: the lists its Newton solves append to, the
    increments converged so far and the cut-backs; :meth:`result` makes its
    :class:`StepResult`.  (Mutable: the step loop and the strategies fill it in.)"""

    #: the evaluator's factorisations when the step began
    factorised: int = 0
    #: the merit of every iterate, failed attempts included
    history: list = attrs.Factory(list)
    #: the relative energy of every correction: one per linear solve
    energies: list = attrs.Factory(list)
    #: the step's :class:`Attempt` records (None: not recorded)
    attempts: list | None = attrs.Factory(list)
    increments: list = attrs.Factory(list)
    increment_solves: list = attrs.Factory(list)
    cutbacks: int = 0

    def add(self, spent) -> None:
        """The histories, energies and attempts of ``spent`` (a log or a step's record)
        appended to this log's (solves spent on a path given up count towards this step)."""
        lists = ((spent.history, spent.energies, spent.attempts) if isinstance(spent, StepLog)
                 else (spent.residual_history, spent.energy_history, spent.attempts))
        for into, values in zip((self.history, self.energies, self.attempts), lists):
            into.extend(values)

    def converged(self, s) -> None:
        """An increment converged at load factor ``s``: it costs the solves since the last."""
        self.increments.append(float(s))
        self.increment_solves.append(len(self.energies) - sum(self.increment_solves))

    def result(self, eq, target, d, lam, ev, residual_stiffness: float, note: str = "",
               path: str = "") -> StepResult:
        """The step's record at load factor ``target``, state ``(d, λ)`` evaluated as ``ev``
        by ``eq`` (its problem's model says which residual energy ``residual_stiffness`` is
        of)."""
        d_nodal = d.reshape(-1, eq.problem.dimension).copy()
        return StepResult(float(target), d_nodal, ev.response,
                          eq.multipliers(d, lam, target), len(self.energies), self.cutbacks,
                          tuple(self.history), tuple(self.energies),
                          eq.factorisations - self.factorised, tuple(self.increments),
                          float(residual_stiffness), note,
                          residual_energy_of(eq.problem.model, residual_stiffness),
                          tuple(self.attempts), tuple(self.increment_solves), path,
                          factorised_by(eq.factorised_with[self.factorised:]))


def factorised_by(labels) -> tuple[tuple[str, int], ...]:
    """``((label, count), ...)`` of a sequence of factorisation labels, in the order first used.

    >>> factorised_by(["cholesky (cholespy)", "lu", "cholesky (cholespy)"])
    (('cholesky (cholespy)', 2), ('lu', 1))
    """
    return tuple(Counter(labels).items())        # (a Counter keeps the order first seen)


def factorisation_summary(steps, fallback: str = "") -> str:
    """One line of the run's factorisations, ``"factorised by cholesky (cholespy) 12 times, lu
    0 times"``: every solver the steps used, and ``fallback`` (the kind ``auto`` falls back to)
    with its count even where it is 0.

    >>> factorisation_summary([], "lu")
    'factorised by lu 0 times'
    """
    totals = Counter()
    for step in steps:
        totals.update(dict(step.factorised_by))
    if fallback:
        totals.setdefault(fallback, 0)
    if not totals:
        return "no factorisation"
    return "factorised by " + ", ".join(
        f"{label} {count} time{'' if count == 1 else 's'}" for label, count in totals.items())
