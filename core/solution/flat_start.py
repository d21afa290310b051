"""The start of a flat spatial membrane (``[prestress] start``).

At rest a flat membrane has no stiffness out of its plane: the tangent's z block is zero, and
so is that of the undeformed tangent ``K0``, the metric of the Levenberg–Marquardt shift
``K + μ K0`` (:mod:`tensionfield.solution.newton`), so Newton cannot take its first step.
Two remedies with an isotropic membrane force ``n₀`` (a geometric stiffness
``n₀ δ_ik δ_JL``):

* ``"auto"`` (the default): ``n₀``'s geometric stiffness joins the metric ``K0``
  (:attr:`~tensionfield.solution.solver.Problem.metric_prestress`).  The residual is the
  exact one; the shift, ``μ = θ min(r, 1)``, vanishes as the residual does, so the final
  convergence stays quadratic, and the energy globalisation chooses the steps.  It needs no
  held edge: a membrane free in its plane along an edge is started alike.  (Without the
  globalisation, ``[solver] line_search = false``, the first correction takes no shift, and a
  flat start needs ``"prestressed"``.)
* ``"prestressed"``: the first load step solved first with ``n₀`` added to ``S``
  (:class:`~tensionfield.physics.prestress.Prestressed`), then with ``n₀ / 10``, then
  without it from there.  A prestress pulls at a free edge, which a relaxed membrane cannot
  resist: for membranes held in their plane all round.
* ``"dynamic-relaxation"``: the first increment relaxed from rest by kinetic damping
  (:func:`tensionfield.solution.dynamic_relaxation.relax_increment`, Barnes 1999; no tangent
  is solved, so the zero out-of-plane stiffness at rest does not matter) to the fallback's
  tolerance, then finished by Newton from there, the classical start of form finding.  Its
  time steps are many (6957 on Hencky's disk, against 6–7 Newton solves with ``"auto"``), so
  it is offered, not the default.  Not with penalty conditions.

``n₀`` is derived from the load, not fitted to a case: ``[prestress] start_force``, or by
default the membrane force of Hencky's pressurised disk, ``E t (p a / E t)^(2/3)``, with ``p``
the largest pressure plus the resultant of the dead loads over the area, ``a`` the half-width
of the membrane (the smaller half-side of its bounding box) and ``E t`` its membrane
stiffness at rest (the largest entry of the tangent); a membrane without loads (driven by
its conditions) takes ``p a / E t = 1e-6``.  The number of Newton solves changes little with
it (docs/decisions.md, "The flat start of a spatial membrane").
"""

from __future__ import annotations

import attrs
import numpy as np

from ..errors import ConfigError
from ..physics.nitsche import NitscheTerms
from ..physics.prestress import Prestressed
from ..physics.spatial import SpatialModel
from . import dynamic_relaxation
from .equilibrium import Equilibrium
from .records import StepLog

#: the prestress is divided by this at each level of the prestressed start
START_RATIO = 10.0
#: levels of the prestressed start with a prestress (then one without)
START_LEVELS = 2
#: ``p a / E t`` of a spatial membrane without loads
UNLOADED = 1e-6


def _area(problem) -> float:
    return float(problem.rule.weights.sum())


def start_force(problem, load_factor: float, kind: str) -> float | None:
    """The start's ``n₀`` at ``load_factor`` (the module note), or None where the start is not
    ``kind`` or none is needed: a plane membrane, a prestressed membrane."""
    table = problem.config.tables.get("prestress", {})
    if problem.dimension != 3 or table.get("start", "auto") != kind or table.get("force"):
        return None
    if table.get("start_force") is not None:
        return float(table["start_force"])
    pressures = [abs(float(t["value"])) for t in problem.config["load"]["pressure"]]
    resultant = np.linalg.norm(problem.external_force.reshape(-1, 3).sum(axis=0))
    pressure = abs(load_factor) * (max(pressures, default=0.0)
                                   + resultant / max(_area(problem), 1e-300))
    rest = np.zeros((len(problem.rule.weights), 3, 2))
    stiffness = float(np.abs(problem.model.evaluate(
        rest, cells=problem.rule.cells, weights=problem.rule.weights).tangent).max())
    half_width = 0.5 * float(np.ptp(problem.discretisation.nodes, axis=0).min())
    if not stiffness > 0.0:
        return None
    load = pressure * half_width / stiffness if pressure > 0.0 else UNLOADED
    return stiffness * load ** (2.0 / 3.0)


def with_start(problem):
    """``problem`` with the default start's metric prestress (``[prestress] start = "auto"``,
    the largest load factor's ``n₀``)."""
    force = start_force(problem, max(problem.settings.load_factors, key=abs), "auto")
    if force is None:
        for kind in ("prestressed", "dynamic-relaxation"):
            force = start_force(problem, max(problem.settings.load_factors, key=abs), kind)
            if force is not None:
                return with_normal_nitsche(problem, force)
        return problem
    return with_normal_nitsche(attrs.evolve(problem, metric_prestress=force), force)


def with_normal_nitsche(problem, force: float):
    """``problem`` with its Nitsche conditions' ``β`` out of the plane scaled by the membrane
    force ``n₀`` of the load (:class:`~tensionfield.physics.nitsche.NitscheTerms`)."""
    nitsche = problem.nitsche
    if nitsche is None:
        return problem
    rule = problem.rule
    rest = problem.model.evaluate(np.zeros((rule.n_points, 3, 2)), cells=rule.cells,
                                  weights=rule.weights).tangent
    return attrs.evolve(problem, nitsche=NitscheTerms(
        list(nitsche.conditions), problem.approximant, rule, rest, nitsche.parameter,
        normal_force=force))


def start_state(run) -> tuple[np.ndarray, np.ndarray, str]:
    """``(d, λ, note)``: where the run's first increment starts, rest (zeros, no note) unless
    ``[prestress] start = "prestressed"`` or ``"dynamic-relaxation"``."""
    eq = run.eq
    rest = (np.zeros(eq.n), np.zeros(eq.G.shape[0]), "")
    target = float(run.settings.load_factors[0])
    if start_force(run.problem, target, "dynamic-relaxation") is not None:
        return _relaxed_start(run, target)
    force = start_force(run.problem, target, "prestressed")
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


def _relaxed_start(run, target: float) -> tuple[np.ndarray, np.ndarray, str]:
    """The first increment relaxed from rest by kinetic damping (``start =
    "dynamic-relaxation"``), Newton taking it from there."""
    eq, settings = run.eq, run.settings
    if eq.method == "penalty":
        raise ConfigError('[prestress] start = "dynamic-relaxation" cannot relax penalty '
                          'conditions; use start = "auto", or [boundary] method = "nitsche" or '
                          '"lagrange"')
    if eq.projection is None:
        eq.projection = dynamic_relaxation.ConstraintProjection(eq.G)
    d, lam, _, _, stats = dynamic_relaxation.relax_increment(
        eq, eq.projection, np.zeros(eq.n), np.zeros(eq.G.shape[0]), target,
        settings.fallback_tolerance, settings.fallback_iterations, "reset", None, eq.timings)
    return d, lam, (f"flat start: the first step relaxed from rest by kinetic damping "
                    f"({stats['iterations']} time steps), Newton from there")
