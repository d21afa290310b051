"""The Newton solver's settings: the ``[solver]`` keys it reads and the tuning values behind
them, in one frozen value (:class:`NewtonSettings`).

A user sets the first kind in the config (``tolerance``, ``damping``, ``max_iterations``, ...:
:data:`tensionfield.problem.config.SOLVER_SCHEMA` documents each); the second kind are the
algorithm's constants, each with its default and the reason for it below (the entries of
docs/decisions.md that measured them, where there are).  The problem is built with
``NewtonSettings.from_config(config["solver"])`` (``Problem.settings``); a study or a test that
varies a constant derives a variant with :func:`attrs.evolve`, never by patching a module.

>>> settings = NewtonSettings.from_config()
>>> settings.tolerance, settings.growth, settings.load_factors
(1e-10, 1.5, (1.0,))
>>> attrs.evolve(settings, easy_solves=100).easy_solves
100
"""

from __future__ import annotations

from collections.abc import Mapping

import attrs
import numpy as np

from ..problem.config import SOLVER_SCHEMA

_positive = attrs.validators.gt(0)
_non_negative = attrs.validators.ge(0)


def _fraction(instance, attribute, value):
    """A value in (0, 1)."""
    if not 0.0 < value < 1.0:
        raise ValueError(f"{attribute.name} must be in (0, 1), got {value!r}")


def _counts(instance, attribute, value):
    """A tuple of cut-back counts (non-negative integers), non-empty."""
    if not value or not all(isinstance(v, int) and v >= 0 for v in value):
        raise ValueError(f"{attribute.name} must be a non-empty tuple of counts >= 0, "
                         f"got {value!r}")


@attrs.frozen
class NewtonSettings:
    """What the Newton solver reads: the ``[solver]`` keys, then the tuning values."""

    # -- the [solver] keys (core/problem/config.py: SOLVER_SCHEMA documents each) ------------
    #: the load factors at which results are kept (``load_factors``, or ``steps`` equal ones)
    load_factors: tuple = attrs.field(converter=tuple)
    tolerance: float
    energy_tolerance: float
    max_iterations: int
    line_search: bool
    globalisation: str
    damping: float
    fallback_iterations: int
    predictor: bool
    #: the strategy names, a subsequence of the canonical order (core/solution/strategies.py)
    strategies: tuple = attrs.field(converter=tuple)
    max_cutbacks: int
    linear_solver: str
    #: ``[solver] control``: "load" (the load factor prescribed) or "arc-length"
    #: (:mod:`tensionfield.solution.arc_length`), with its ``[solver.arc_length]`` keys
    control: str = "load"
    arc_increments: int = 50
    arc_max_displacement: float | None = None
    arc_solves: int = 5

    # -- the convergence test (core/solution/newton.py) --------------------------------------
    #: corrections in a row at the residual's round-off floor after which the energy ratio is
    #: waived: relative to a first correction that was small itself (a continuation level
    #: next to its answer) it measures round-off, and no iteration lowers it
    floored_corrections: int = attrs.field(default=3, validator=_positive)
    #: the smallest force scale of the relative residual, as a share of the force magnitude of
    #: the unrelaxed law at the same deformation: binds only where the membrane carries almost
    #: nothing (a slack membrane has no force scale of its own; docs/decisions.md, "Adaptive
    #: increments and the residual relative to the force carried")
    unrelaxed_share: float = attrs.field(default=1e-3, validator=_positive)
    #: a failed increment whose displacements exceed this multiple of the body's size while
    #: its potential fell is reported as a mechanism
    mechanism_span: float = attrs.field(default=10.0, validator=_positive)

    # -- the Levenberg-Marquardt shift and its trust region (docs/decisions.md, "The energy
    # globalisation") -------------------------------------------------------------------------
    #: the gain θ stays within [gain_min, gain_max]; θ ← θ·gain_down when the energy ratio ρ
    #: (actual over predicted decrease) exceeds ratio_good, θ ← θ·gain_up when it is below
    #: ratio_poor (the usual trust-region constants: Nocedal & Wright 2006, Algorithm 4.1)
    gain_min: float = attrs.field(default=1e-8, validator=_positive)
    gain_max: float = attrs.field(default=1e8, validator=_positive)
    gain_down: float = attrs.field(default=0.25, validator=_fraction)
    gain_up: float = attrs.field(default=4.0, validator=_positive)
    ratio_good: float = 0.75
    ratio_poor: float = 0.25
    #: the smallest shift (relative to K0): keeps the system regular where a slack zone
    #: carries no stiffness (its points then follow their neighbours as the undeformed
    #: membrane would)
    shift_floor: float = attrs.field(default=1e-10, validator=_non_negative)
    #: an increment's attempt starts with a gain of at most this multiple of ``damping``: a
    #: gain grown by the attempt before (one that failed, stalled at gain_max) says nothing of
    #: this one, and coming down from gain_max by gain_down per good correction costs a dozen
    #: solves of tiny steps (docs/decisions.md, "Compiled tangent assembly and the gain cap")
    start_gain_ratio: float = attrs.field(default=1.0, validator=_positive)
    #: Armijo constant of the energy line search, and the most trial points it evaluates
    armijo: float = attrs.field(default=1e-4, validator=_fraction)
    line_search_trials: int = attrs.field(default=10, validator=_positive)
    #: a trust-region step is taken where the actual decrease of the potential is more than
    #: this fraction of the predicted one (η of Nocedal & Wright, Algorithm 4.1: any η in
    #: [0, 1/4))
    accept_ratio: float = attrs.field(default=1e-4, validator=_non_negative)

    # -- the linear solves (core/solution/equilibrium.py) -------------------------------------
    #: relative residual to which a Newton system is solved when GMRES (preconditioned by an
    #: earlier LU) replaces a factorisation: far below any Newton tolerance, so the iterates
    #: are those of the exact method
    linear_tolerance: float = attrs.field(default=1e-10, validator=_positive)
    #: the GMRES reuse of an earlier LU gets ``fill / (reuse_fill_ratio n)`` LU solves (4 to
    #: 40) before the tangent is factorised afresh: about half a factorisation's worth,
    #: estimated from the factor's fill per unknown and not timed, so that a run repeats
    #: exactly whatever the machine's load (docs/decisions.md, "Where the solves go; the first
    #: increment does not halve the next; an untimed GMRES reuse budget")
    reuse_fill_ratio: float = attrs.field(default=16.0, validator=_positive)
    #: a reuse is abandoned after reuse_abort_after inner GMRES iterations (or more) where the
    #: last iteration's rate, kept for the rest of its budget, would end above
    #: reuse_abort_margin times the target (docs/decisions.md, "Dense LU for small full
    #: systems; GMRES reuses abandoned early")
    reuse_abort_after: int = attrs.field(default=2, validator=_positive)
    reuse_abort_margin: float = attrs.field(default=1e4, validator=_positive)

    # -- the continuation (core/solution/strategies.py) ---------------------------------------
    #: the first smoothing band is continuation_start times the RMS principal strain of the
    #: failed attempt's last iterate; each next band is continuation_ratio of the last, down
    #: to continuation_levels bands, then the exact energy (docs/decisions.md, "The
    #: continuation at once": two levels of ratio 0.01 tried, not kept)
    continuation_start: float = attrs.field(default=0.5, validator=_positive)
    continuation_ratio: float = attrs.field(default=0.1, validator=_fraction)
    continuation_levels: int = attrs.field(default=4, validator=_positive)
    #: the tolerance (relative residual and energy) of a continuation level before the last:
    #: such a level only starts the next one; a first level held to the full tolerance can
    #: exhaust its iterations short of it and fail the whole chain (docs/decisions.md,
    #: "Looser intermediate continuation levels")
    level_tolerance: float = attrs.field(default=1e-4, validator=_positive)
    #: the attempts of a step (counted by the cut-backs before them) that may use the
    #: continuation, and those that may use the fallback (only where the continuation may
    #: too), besides the last.  The continuation from the first: an increment the exact
    #: energy fails at one size it usually fails at half that size too (docs/decisions.md,
    #: "The continuation at once").  The fallback only from the second: a large increment may
    #: only need cutting, which is cheaper
    continuation_at: tuple = attrs.field(default=(0, 1), converter=tuple, validator=_counts)
    fallback_at: tuple = attrs.field(default=(1,), converter=tuple, validator=_counts)

    # -- the dynamic-relaxation fallback -----------------------------------------------------
    #: the fallback relaxes to this relative residual before Newton polishes the state
    fallback_tolerance: float = attrs.field(default=1e-6, validator=_positive)

    # -- the adaptive increments (core/solution/stepping.py) ---------------------------------
    #: an increment converged in at most easy_solves linear solves lets the next grow by
    #: growth; one needing at least hard_solves makes it shrink to shrink of its size (a failed
    #: one is cut in half).  The state pattern of a tension field makes even a small increment
    #: cost 15-30 solves: shrinking on those only multiplies the increments, and the run's
    #: first increment never shrinks the next; an increment of 5-8 solves, the usual cost of
    #: the exact relaxed energy, lets the next grow (docs/decisions.md, "Where the solves go;
    #: the first increment does not halve the next; an untimed GMRES reuse budget" and
    #: "Increments of 5-8 solves grow the next")
    easy_solves: int = attrs.field(default=8, validator=_non_negative)
    hard_solves: int = attrs.field(default=25, validator=_positive)
    growth: float = attrs.field(default=1.5, validator=_positive)
    shrink: float = attrs.field(default=0.5, validator=_fraction)
    #: the secant predictor extrapolates at most this multiple of the last increment (after a
    #: short increment clipped at a step's end, or between uneven load factors, a longer
    #: secant would magnify the last increment's convergence error; docs/decisions.md, the
    #: 2026-12-22 entry on the secant predictor)
    predictor_max_ratio: float = attrs.field(default=2.0, validator=_positive)

    # -- the regularisation (``[wrinkling] residual_stiffness`` left out) ---------------------
    #: the residual stiffness the run is solved again with when the exact relaxed energy
    #: fails an increment twice in a step.  The exact discrete problem can be nearly singular
    #: (a near-flat valley of the energy); 1e-4 already needs hundreds of solves per step where
    #: 1e-3 needs 20-30 (docs/decisions.md, "A regularisation by default where the exact energy
    #: fails"); its effect on an answer is estimated with every regularised run
    auto_residual_stiffness: float = attrs.field(default=1e-3, validator=_fraction)
    #: the dynamic-relaxation fallback's budget while a run may still be regularised: enough
    #: for a purely slack membrane to relax and Newton to finish it exactly, short of the full
    #: budget's cost where the exact energy fails anyway (docs/decisions.md, "A regularisation
    #: by default where the exact energy fails")
    exact_fallback_iterations: int = attrs.field(default=2_000, validator=_positive)
    #: linear solves a load step may spend on the exact energy while a run may still be
    #: regularised: past them the exact problem is taken to be nearly singular (the exact steps
    #: measured needed at most about 200; docs/decisions.md, the 2026-12-22
    #: entry on the secant predictor)
    exact_step_solves: int = attrs.field(default=1_000, validator=_non_negative)
    #: a regularised answer is checked against the one with this fraction of its residual
    #: stiffness (``tensionfield.solution.solver.regularisation_effect``)
    regularisation_check_ratio: float = attrs.field(default=0.1, validator=_fraction)

    @classmethod
    def from_config(cls, solver: Mapping | None = None) -> "NewtonSettings":
        """The settings of a validated ``[solver]`` table (None: the defaults), the tuning
        values at their defaults."""
        if solver is None:
            solver = SOLVER_SCHEMA.validate({}, "solver")
        factors = solver["load_factors"] or np.linspace(0.0, 1.0, solver["steps"] + 1)[1:]
        keys = ("tolerance", "energy_tolerance", "max_iterations", "line_search",
                "globalisation", "damping", "fallback_iterations", "predictor", "strategies",
                "max_cutbacks", "linear_solver")
        arc = solver.get("arc_length") or {}
        return cls(load_factors=[float(f) for f in factors], **{key: solver[key] for key in keys},
                   control=solver.get("control", "load"),
                   arc_increments=arc.get("increments", 50),
                   arc_max_displacement=arc.get("max_displacement"),
                   arc_solves=arc.get("solves", 5))

    @property
    def regularise_after(self) -> int:
        """The cut-backs of a step after which a run that may be regularised gives up the
        exact energy: once the attempts that may use the continuation and the fallback have
        failed (within ``max_cutbacks``)."""
        return min(max(self.continuation_at[-1], self.fallback_at[-1]), self.max_cutbacks)
