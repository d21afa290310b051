"""From a validated config to a solution: build the problem once, then solve in load steps.

:func:`build_problem` resolves every component through the registry and evaluates everything
that does not change between iterations (discretisation, shape functions at quadrature,
constraint and probe points, load vectors, sparse assembly structure).  :func:`solve` runs
Newton iterations on ``R(d) = f_int(d) - s f_ext`` with the constraints ``G d = s g``; for the
linear small-strain problem the first iteration is exact and the second only confirms it.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable

import attrs
import numpy as np

from ..discretisation.approximant import Approximant, ShapeFunctions
from ..physics.assembly import Assembler
from ..physics.boundary import ConstraintSystem
from ..problem.config import Config
from ..physics.constitutive import ConstitutiveModel, build_constitutive_model
from ..discretisation.nodes import Discretisation
from ..errors import ConfigError
from ..discretisation.integration import QuadratureRule
from .conditions import essential_conditions, external_force, finished_model, model_of
from .conditions import pressure as pressure_load
from .curved import check_curved_reference, probe_points
from .flat_start import with_start
from .determinacy import Determinacy, determinacy
from .equilibrium import Equilibrium
from .linear_solvers import CHOLMOD_MISSING, cholmod_available
from .newton import iterate as newton_iterate
from .adjoint import derivatives
from .arc_length import arc_length_steps
from .records import (SOLVE_FAILURES, Derivatives, IncrementFailed, RegularisationEffect,
                      StepLog, StepResult)
from .scales import ProblemScales
from .settings import NewtonSettings
from .stepping import solve_steps
from .strategies import Continuation, Trial, solve_increment, strategies_of
from ..physics.nitsche import NitscheTerms
from ..physics.pressure import Pressure
from ..plugin_framework.registry import get_registry


@attrs.frozen(eq=False)
class Problem:
    """Everything a solve needs, built once."""

    config: Config
    discretisation: Discretisation
    approximant: Approximant
    rule: QuadratureRule
    model: ConstitutiveModel
    assembler: Assembler
    constraints: ConstraintSystem
    external_force: np.ndarray
    node_shape: ShapeFunctions
    probe_shape: ShapeFunctions
    probe_names: tuple[str, ...]
    probe_positions: np.ndarray
    timings: dict
    nitsche: NitscheTerms | None = None
    #: the wrinkle model with ``settings.auto_residual_stiffness``, for a run the exact energy
    #: cannot finish
    #: (``[wrinkling] residual_stiffness`` left out and the model honours it); else None
    regularised_model: ConstitutiveModel | None = None
    #: the length and stiffness the solver's unknowns are measured in
    #: (:class:`~tensionfield.solution.scales.ProblemScales`)
    scales: ProblemScales = ProblemScales(1.0, 1.0)
    #: what the Newton solver reads: the ``[solver]`` keys and its tuning values (a variant
    #: with other tuning values: ``attrs.evolve(problem, settings=attrs.evolve(...))``)
    settings: NewtonSettings = attrs.field(default=attrs.Factory(
        lambda self: NewtonSettings.from_config(self.config["solver"]), takes_self=True))
    #: the boundary rule of each ``load.traction`` item (a load vector of other values is
    #: assembled on them: :func:`tensionfield.solution.conditions.with_config`)
    traction_rules: tuple = ()
    #: the follower pressures ([[load.pressure]], a spatial membrane), or None
    pressure: Pressure | None = None
    #: an isotropic membrane force whose geometric stiffness joins the damping metric K0 (the
    #: start of a flat spatial membrane, :mod:`tensionfield.solution.flat_start`)
    metric_prestress: float = 0.0

    @property
    def dimension(self) -> int:
        """Components of the displacement: 2 in-plane, 3 for a spatial membrane."""
        return self.config["analysis"].get("dimension", 2)

    @property
    def constraint_names(self) -> list[str]:
        """Names of every essential condition: the constraint rows' first, then Nitsche's."""
        names = [c.name for c in self.constraints.constraints]
        if self.nitsche is not None:
            names += [c.name for c in self.nitsche.conditions]
        return names


@attrs.frozen(eq=False)
class Solution:
    """A problem and its converged steps, with what the result file reports of them, each
    computed once when first asked for (the writer, :mod:`tensionfield.output.results`,
    computes nothing of its own)."""

    problem: Problem
    steps: tuple[StepResult, ...]
    timings: dict
    #: where the solver regularised the run: the estimate of what that did to the reactions
    regularisation: RegularisationEffect | None = None
    #: ``[record] derivatives``: the outputs' derivatives at the last step (the adjoint's)
    derivatives: Derivatives | None = None

    @functools.cached_property
    def reactions(self) -> tuple:
        """Per step, the constraints' reaction forces and moments
        (:func:`constraint_reactions`)."""
        return tuple(constraint_reactions(self, step) for step in self.steps)

    @functools.cached_property
    def strain_energy(self) -> np.ndarray:
        """Per step, the stored energy ``∫ W(F) dA`` (NaN for a model that offers no energy
        density)."""
        return np.array([_strain_energy(self.problem, step) for step in self.steps])

    @functools.cached_property
    def determinacy(self) -> tuple[Determinacy, ...]:
        """Per step, the nodes whose displacement its equilibrium does not determine
        (:func:`tensionfield.solution.determinacy.determinacy`, of the energy the step was
        solved with)."""
        return tuple(determinacy(self.problem, step) for step in self.steps)


def _strain_energy(problem: Problem, step: StepResult) -> float:
    """Stored energy ``∫ W(F) dA`` of a step (NaN for a model that offers no energy density)."""
    rule = problem.rule
    if step.response.energy is not None:
        # the density the step converged with (a regularised run's steps were solved with a
        # model of their own, not the problem's)
        return float(rule.weights @ step.response.energy)
    H = problem.assembler.displacement_gradient(step.coefficients)
    try:
        return float(np.sum(rule.weights * problem.model.energy_density(
            H, cells=rule.cells, weights=rule.weights)))
    except NotImplementedError:
        return float("nan")


def _timed(timings: dict, key: str, start: float) -> float:
    now = time.perf_counter()
    timings[key] = timings.get(key, 0.0) + now - start
    return now


@attrs.frozen(eq=False)
class Components:
    """The resolved parts of a problem, before anything is evaluated at quadrature points."""

    discretisation: Discretisation
    regions: dict
    traction_regions: list
    approximant: Approximant
    integrator: object
    model: ConstitutiveModel
    regularised_model: ConstitutiveModel | None = None


def build_components(config: Config, timings: dict | None = None) -> Components:
    """Discretise, select every region and build approximant, integrator and material.

    Cheap relative to a solve, and it raises every input error that needs the geometry (empty
    regions, a support below a_min, an integrator too weak for the approximant): ``tensionfield
    check`` stops here.
    """
    from ..problem.config import point_positions
    from ..problem.geometry import build_discretisation, check_positions
    from ..problem.memory import check_memory
    from ..problem.regions import select_region

    registry = get_registry()
    timings = {} if timings is None else timings
    t = time.perf_counter()
    disc = build_discretisation(config["geometry"], config["nodes"], base_dir=config.base_dir)
    check_curved_reference(config, disc)
    # point loads and probes against the domain (validation tested them for the exact
    # geometries; a mesh's triangles are known only now)
    check_positions(config["geometry"], point_positions(config.tables), disc)
    t = _timed(timings, "discretisation", t)
    bc = config["boundary"]
    regions = {}
    for group in ("fixed", "displacement", "rotation"):
        for k, item in enumerate(bc[group]):
            regions[(group, k)] = select_region(disc, item["on"], f"boundary.{group}[{k}].on")
    if disc.kind == "mesh":
        _check_every_piece_is_held(disc, regions)
    traction_regions = []
    for k, item in enumerate(config["load"]["traction"]):
        region = select_region(disc, item["on"], f"load.traction[{k}].on")
        if len(region.edges) == 0:
            raise ConfigError(f"load.traction[{k}].on = {item['on']} selects no boundary edge; "
                              f"a traction needs an edge or boundary region")
        traction_regions.append(region)
    check_linear_solver(config)
    model = model_of(config)
    regularised = regularised_model(config)
    table = dict(config["integration"])
    integrator = registry.get("integrator", table.pop("type")).factory(**table)
    check_curved_reference(config, disc, integrator)
    t = _timed(timings, "regions", t)
    table = dict(config["approximant"])
    approximant = registry.get("approximant", table.pop("type")).factory(disc, **table)
    t = _timed(timings, "approximant", t)
    if integrator.exact_degree < approximant.required_quadrature_degree:
        raise ConfigError(
            f"[integration] integrates polynomials of degree {integrator.exact_degree} exactly, "
            f"but {approximant.name} {approximant.describe().get('order', '')} needs degree "
            f"{approximant.required_quadrature_degree} (else the stiffness is singular); use "
            f"[integration] type = \"gauss\" with enough points per cell (points = 3 "
            f"integrates degree 2)")
    integrator.check_approximant(approximant)
    components = Components(disc, regions, traction_regions, approximant, integrator, model,
                            regularised)
    # the memory of the stencils, integration points and tangent, refused before any of them
    # is built where the machine cannot hold it
    check_memory(components)
    return components


def _check_every_piece_is_held(disc, regions: dict) -> None:
    """A mesh read from a file may hold separate pieces; one that no boundary condition
    touches is free to move as a rigid body, and the solve would end in a singular system.
    Refused here, naming the piece."""
    from ..problem.meshes import pieces

    labels = pieces(disc.n_nodes, disc.triangles)
    if labels.max(initial=0) == 0:
        return
    held = np.zeros(labels.max() + 1, dtype=bool)
    for region in regions.values():
        held[labels[np.asarray(region.nodes, dtype=np.int64)]] = True
    if not held.all():
        free = int(np.flatnonzero(~held)[0])
        where = disc.nodes[labels == free].mean(axis=0)
        raise ConfigError(
            f"the mesh has {len(held)} separate pieces, and the piece around "
            f"({where[0]:.4g}, {where[1]:.4g}) ({int((labels == free).sum())} nodes) has no "
            f"boundary condition: it is free to move as a rigid body; hold it in "
            f"[boundary] (fixed, displacement or rotation) or remove it from the mesh")


def check_linear_solver(config: Config) -> None:
    """Refuse, before any work, a ``[solver] linear_solver`` that cannot solve this problem's
    Newton systems: ``amg`` (conjugate gradients) and ``cholesky`` need them symmetric positive
    definite, which multipliers (``lagrange``, ``weak-lagrange``: a saddle point) never are,
    and ``cholesky`` needs a CHOLMOD binding installed."""
    kind = config["solver"]["linear_solver"]
    method = config["boundary"]["method"]
    if kind in ("amg", "cholesky") and method in ("lagrange", "weak-lagrange"):
        what = "conjugate gradients" if kind == "amg" else "a Cholesky factorisation"
        raise ConfigError(
            f"solver.linear_solver = {kind!r} ({what}) needs a symmetric positive "
            f"definite system, and boundary.method = {method!r} makes a saddle point; use "
            f"boundary.method = 'penalty' or 'nitsche' with {kind}, or linear_solver = 'auto'")
    if kind == "cholesky" and not cholmod_available():
        raise ConfigError(f"solver.linear_solver = 'cholesky' needs CHOLMOD, which is not "
                          f"installed: {CHOLMOD_MISSING}")


def regularised_model(config: Config):
    """The wrinkle model of ``config`` keeping ``auto_residual_stiffness``
    (:class:`~tensionfield.solution.settings.NewtonSettings`) of its residual energy (the
    model's own option, as configured), when ``[wrinkling] residual_stiffness`` is left out,
    the model relaxes (its record's ``relaxes``) and ``regularisation`` is among the
    strategies; None where it is not, or where the model refuses the option."""
    wrinkling = config["wrinkling"]
    if wrinkling.get("residual_stiffness", 0.0) is not None or wrinkling["type"] is None \
            or not get_registry().get("wrinkle_model", wrinkling["type"]).relaxes \
            or "regularisation" not in config["solver"]["strategies"]:
        return None
    eps = NewtonSettings.from_config(config["solver"]).auto_residual_stiffness
    try:
        return finished_model(build_constitutive_model(
            config["material"], {**wrinkling, "residual_stiffness": eps},
            config["analysis"]["kinematics"], config["solver"]["regularization"]), config)
    except ConfigError:
        return None


def build_problem(config: Config) -> Problem:
    """Resolve components and precompute everything that is fixed per discretisation."""
    timings: dict[str, float] = {}
    parts = build_components(config, timings)
    disc, approximant, model = parts.discretisation, parts.approximant, parts.model
    t = time.perf_counter()
    rule = parts.integrator.prepare(disc, approximant)
    t = _timed(timings, "shape_functions", t)

    d = config["analysis"]["dimension"]
    H_rest = np.zeros((rule.n_points, d, 2))
    rest_tangent = model.evaluate(H_rest, cells=rule.cells, weights=rule.weights).tangent
    system, nitsche = essential_conditions(config, parts, rule, rest_tangent)
    traction_rules = tuple(
        parts.integrator.boundary_rule(disc, approximant, rule, region.edges, item["quadrature"])
        for item, region in zip(config["load"]["traction"], parts.traction_regions))
    external = external_force(config, approximant, rule, traction_rules)

    node_shape = approximant.evaluate(disc.nodes, derivatives=0)
    probes = config["output"]["probes"]
    probe_positions, chart = probe_points(disc, probes)
    probe_shape = approximant.evaluate(chart, derivatives=0)
    t = _timed(timings, "shape_functions", t)
    assembler = Assembler(rule.shape, rule.weights, positions=rule.points, components=d)
    _timed(timings, "assembly", t)
    return with_start(Problem(config, disc, approximant, rule, model, assembler, system,
                              external, node_shape, probe_shape,
                              tuple(p["name"] for p in probes), probe_positions, timings,
                              nitsche, parts.regularised_model,
                              ProblemScales.of(disc.nodes, rest_tangent),
                              traction_rules=traction_rules,
                              pressure=pressure_load(config, rule, assembler, approximant,
                                                     disc, parts.integrator, parts.regions)))


def solve(problem: Problem, progress=None, *, iterate: Callable = newton_iterate) -> Solution:
    """Newton–Raphson in load steps (:mod:`tensionfield.solution.stepping`), along an
    arc-length path with ``[solver] control = "arc-length"``
    (:mod:`tensionfield.solution.arc_length`), or dynamic relaxation
    (:mod:`tensionfield.solution.dynamic_relaxation`) with ``[solver] type =
    "dynamic-relaxation"``.

    ``progress(index, n_steps, step)`` is called after each converged load step.  Raises
    :class:`~tensionfield.solution.records.IncrementFailed` (a :class:`SolverError`) when an
    increment fails after every cut-back; its ``solution`` holds the converged steps.

    ``iterate`` is the Newton iteration of one increment that every strategy runs
    (:func:`tensionfield.solution.newton.iterate`, whose signature it has): a replacement that
    wraps it observes each Newton solve, or makes chosen ones fail (the tests of the
    strategies do), without touching the solver's modules.
    """
    timings = dict(problem.timings)
    solver = problem.config["solver"]
    try:
        if solver["type"] == "dynamic-relaxation":
            from .dynamic_relaxation import relax_steps

            steps = relax_steps(problem, timings, tolerance=solver["relaxation_tolerance"],
                                max_iterations=solver["relaxation_iterations"])
            if progress is not None:
                for index, step in enumerate(steps):
                    progress(index, len(steps), step)
        elif solver["control"] == "arc-length":
            steps = arc_length_steps(problem, timings, progress, iterate=iterate)
        else:
            steps = solve_steps(problem, timings, progress, iterate=iterate)
    except IncrementFailed as exc:
        exc.solution = Solution(problem, exc.steps, timings) if exc.steps else None
        raise
    solution = Solution(problem, steps, timings)
    start = time.perf_counter()
    effect = regularisation_effect(solution, iterate)
    if effect is not None:
        # the estimate's cost is the solution's, kept apart from the solve's own
        timings["regularisation_check"] = time.perf_counter() - start
        solution = attrs.evolve(solution, timings=timings, regularisation=effect)
    if not problem.config.tables.get("record", {}).get("derivatives"):
        return solution
    start = time.perf_counter()
    found = derivatives(solution)           # [record] derivatives: the adjoint's, at the end
    timings["derivatives"] = time.perf_counter() - start
    return attrs.evolve(solution, timings=timings, derivatives=found)


def regularisation_effect(solution: Solution, iterate: Callable = newton_iterate
                          ) -> RegularisationEffect | None:
    """Where the solver chose a residual stiffness ``ε`` (``[wrinkling] residual_stiffness``
    left out and the exact energy failed), the change of the last step's reactions when ``ε``
    is multiplied by ``regularisation_check_ratio`` (divided by ten): the configured
    strategies of an increment (Newton, its continuation, dynamic relaxation) from the
    regularised answer at the same load factor, with the model of ``ε/10``; the change of the
    nodal displacements is given too.  Its time is the solution's
    ``timings["regularisation_check"]``.  ``ε`` is small, so the answer is about linear in it
    there, and the change estimates nine tenths of the regularisation's own effect.  None for a
    run that was not regularised by the solver."""
    problem, step = solution.problem, solution.steps[-1]
    config, settings = problem.config, problem.settings
    eps = step.residual_stiffness
    if not eps or config["wrinkling"].get("residual_stiffness") is not None:
        return None
    smaller = settings.regularisation_check_ratio * eps
    model = model_of(config, smaller)
    variant = attrs.evolve(problem, model=model)
    eq = Equilibrium(variant, {})
    d = np.asarray(step.coefficients, dtype=float).ravel()
    lam = (np.zeros(eq.G.shape[0]) if eq.method == "penalty"
           else np.asarray(step.multipliers, dtype=float))
    trial = Trial(eq, d, lam, step.load_factor, settings, StepLog(attempts=None), iterate,
                  rescues=frozenset({Continuation.name}))
    chain = tuple(s for s in strategies_of(settings.strategies) if s.scope == "increment")
    try:
        d, lam, ev, _ = solve_increment(trial, chain)
    except SOLVE_FAILURES as exc:
        return RegularisationEffect(eps, smaller, None, None, str(exc).split(":", 1)[0])
    checked = attrs.evolve(step, coefficients=d.reshape(-1, problem.dimension).copy(), response=ev.response,
                           multipliers=eq.multipliers(d, lam, step.load_factor),
                           residual_stiffness=smaller)
    before, _ = constraint_reactions(solution, step)
    after, _ = constraint_reactions(Solution(variant, (checked,), {}), checked)
    change = after - before
    size = float(np.linalg.norm(before))
    relative = float(np.linalg.norm(change)) / size if size > 0.0 else float("inf")
    nodal = problem.node_shape.interpolate
    largest = float(np.linalg.norm(nodal(step.coefficients), axis=1).max(initial=0.0))
    moved = float(np.linalg.norm(nodal(checked.coefficients - step.coefficients),
                                 axis=1).max(initial=0.0))
    displaced = moved / largest if largest > 0.0 else float("inf")
    return RegularisationEffect(eps, smaller, change, relative, displacement_change=displaced)


def stencil_sizes(problem: Problem) -> tuple[float, int]:
    """Mean and largest number of dofs coupled at an integration point (the non-zero shape
    functions or gradients per point): the cost figure of a basis."""
    shape = problem.rule.shape
    live = shape.values != 0
    if shape.gradients is not None:
        live |= np.any(shape.gradients != 0, axis=-1)
    counts = live.sum(axis=1)
    return float(counts.mean()), int(counts.max(initial=0))


def method_summary(problem: Problem) -> str:
    """One line: approximant, recipe, integrator, boundary method, support and stencil."""
    cfg = problem.config
    info = problem.approximant.describe()
    approx = cfg["approximant"]
    parts = [f"{info['name']}"
             + (f" degree {approx['degree']}" if "degree" in approx else "")
             + (f" order {approx['order']}" if "order" in approx else "")
             + (f" (recipe {approx['recipe']})" if "recipe" in approx else ""),
             f"{cfg['integration']['type']} integration", f"{cfg['boundary']['method']} "
             f"conditions"]
    if info.get("support_sizing"):
        parts.append(f"{info['support_sizing']} supports {info['support_factor']:g} x a_min "
                     f"(window radius mean {info['window_radius_mean']:.4g}, max "
                     f"{info['window_radius_max']:.4g})")
    mean, largest = stencil_sizes(problem)
    parts.append(f"stencil mean {mean:.1f}, max {largest} nodes per point")
    return "; ".join(parts)


def equilibrium_balance(solution: Solution, step: StepResult) -> tuple[float, float]:
    """``(|Σ reactions + Σ loads|, scale)`` of a converged step: the global imbalance and the
    size of the forces that cancel (reactions, loads, and the terms summed into the internal
    force, of the unrelaxed law where a membrane is slack); a consistent method balances to the
    solver's tolerance times the scale."""
    problem = solution.problem
    force, _ = constraint_reactions(solution, step)
    # Σ_I Ψ_I = 1: the resultant of the consistent load vector is the sum of its entries
    external = step.load_factor * problem.external_force
    if problem.pressure is not None:
        external = external + problem.pressure.force(step.coefficients, step.load_factor)
    load = external.reshape(-1, problem.dimension).sum(axis=0)
    internal = problem.assembler.internal_force_magnitude(step.response.membrane_force)
    if step.response.reference_force is not None:
        internal = max(internal, problem.assembler.internal_force_magnitude(
            step.response.reference_force))
    scale = max(float(np.abs(force).sum()), float(np.abs(load).sum()), internal, 1e-300)
    return float(np.abs(force.sum(axis=0) + load).max()), scale


def constraint_reactions(solution: Solution, step: StepResult):
    """Per-constraint reaction force ``(n, d)`` and moment about the origin's z axis, deformed
    positions."""
    problem = solution.problem
    deformed = []
    for constraint in problem.constraints.constraints:
        shape = problem.approximant.evaluate(constraint.samples, derivatives=0)
        u = shape.interpolate(step.coefficients)
        samples = np.zeros_like(u)     # the plane reference, or a curved one's element maps
        samples[:, :2] = constraint.samples
        if problem.discretisation.curved_reference:
            samples = shape.interpolate(problem.approximant.reference_positions)
        deformed.append(samples + u)
    force, moment = problem.constraints.reactions(step.multipliers, deformed)
    if problem.nitsche is not None:
        f, m = problem.nitsche.reactions(step.coefficients.reshape(-1), step.load_factor,
                                         step.response)
        force, moment = np.concatenate([force, f]), np.concatenate([moment, m])
    return force, moment
