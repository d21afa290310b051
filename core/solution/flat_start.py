"""The start of a flat spatial membrane under pressure (``[prestress] start = "auto"``).

At rest a flat membrane has no stiffness out of its plane: the tangent's z block is zero and
Newton cannot take its first step.  The remedy here is the standard initial prestress: the
run's first load step is solved first with an isotropic membrane force ``n₀`` added to ``S``
(:class:`~tensionfield.physics.prestress.Prestressed`, a geometric stiffness ``n₀ δ_ik δ_JL``
out of the plane), then again from that solution with the prestress divided by
``start_ratio`` at each of ``start_levels`` levels, and finally without it: the curved,
stretched state is where the run's first increment starts (the answer is the unprestressed
membrane's; the prestress only finds the start).

``n₀`` is derived from the load, not fitted to a case: ``[prestress] start_force``, or by
default the membrane force of Hencky's pressurised disk, ``E t (p a / E t)^(2/3)``, with ``p``
the largest pressure of the first step, ``a`` the half-width of the membrane (the smaller
half-side of its bounding box) and ``E t`` its membrane stiffness at rest (the largest entry
of the tangent).  It is about twice the membrane force of the pressurised disk, so the
prestressed membrane deflects a good part of the way.
"""

from __future__ import annotations

import attrs
import numpy as np

from ..physics.prestress import Prestressed
from ..physics.spatial import SpatialModel
from .equilibrium import Equilibrium
from .records import StepLog

#: the prestress is divided by this at each level of the start
START_RATIO = 10.0
#: levels of the start with a prestress (then one without)
START_LEVELS = 2


def start_force(problem, load_factor: float) -> float | None:
    """The start prestress of ``problem`` at its first load factor (the module note), or None
    where no start is needed: a plane membrane, no pressure, a prestressed membrane or
    ``[prestress] start = "none"``."""
    table = problem.config.tables.get("prestress", {})
    if problem.pressure is None or problem.dimension != 3 or table.get("start") == "none" \
            or table.get("force"):
        return None
    if table.get("start_force") is not None:
        return float(table["start_force"])
    pressure = abs(load_factor) * max(abs(float(t["value"]))
                                      for t in problem.config["load"]["pressure"])
    rest = np.zeros((len(problem.rule.weights), problem.dimension, 2))
    stiffness = float(np.abs(problem.model.evaluate(
        rest, cells=problem.rule.cells, weights=problem.rule.weights).tangent).max())
    half_width = 0.5 * float(np.ptp(problem.discretisation.nodes, axis=0).min())
    if not pressure > 0.0 or not stiffness > 0.0:
        return None
    return stiffness * (pressure * half_width / stiffness) ** (2.0 / 3.0)


def start_state(run) -> tuple[np.ndarray, np.ndarray, str]:
    """``(d, λ, note)``: where the run's first increment starts, rest (zeros, no note) unless
    the problem needs the prestressed start."""
    eq = run.eq
    rest = (np.zeros(eq.n), np.zeros(eq.G.shape[0]), "")
    target = float(run.settings.load_factors[0])
    force = start_force(run.problem, target)
    if force is None:
        return rest
    d, lam = rest[0], rest[1]
    plane = run.problem.model.plane
    solves = 0
    for level in range(START_LEVELS):
        n0 = force / START_RATIO**level
        variant = attrs.evolve(run.problem, model=SpatialModel(Prestressed(plane, n0)))
        log = StepLog(attempts=None)
        d, lam, _, _ = attrs.evolve(run, problem=variant,
                                    eq=Equilibrium(variant, eq.timings)).solve(log, d, lam,
                                                                              target)
        solves += len(log.energies)
    note = (f"flat start: the first step solved first with a prestress n0 = {force:.4g} "
            f"(then / {START_RATIO:g}, {START_LEVELS} levels; {solves} linear solves), from "
            f"there without it")
    return d, lam, note
