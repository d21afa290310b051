"""From a validated config to a solution: build the problem once, then solve in load steps.

:func:`build_problem` resolves every component through the registry and evaluates everything
that does not change between iterations (discretisation, shape functions at quadrature,
constraint and probe points, load vectors, sparse assembly structure).  :func:`solve` runs
Newton iterations on ``R(d) = f_int(d) - s f_ext`` with the constraints ``G d = s g``; for the
linear small-strain problem the first iteration is exact and the second only confirms it.
"""

from __future__ import annotations

import time

import attrs
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .approximant import Approximant, ShapeFunctions
from .assembly import Assembler, displacement_gradient
from .boundary import (COMPONENT_INDEX, Constraint, ConstraintSystem, affine_displacement,
                       build_constraint_system, collocation_operator, collocation_points,
                       free_rigid_body_modes, multiplier_field_operator)
from .config import Config
from .constitutive import IDENTITY, ConstitutiveModel, MaterialResponse
from .discretisation import Discretisation
from .errors import ConfigError, SolverError
from .integration import QuadratureRule
from .loads import body_force_vector, point_load_vector, traction_vector
from .registry import get_registry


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


@attrs.frozen(eq=False)
class StepResult:
    load_factor: float
    coefficients: np.ndarray          # (n_dofs, 2)
    response: MaterialResponse
    multipliers: np.ndarray           # (n_rows,) constraint-row reaction intensities
    iterations: int
    residual_history: tuple[float, ...]


@attrs.frozen(eq=False)
class Solution:
    problem: Problem
    steps: tuple[StepResult, ...]
    timings: dict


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


def build_components(config: Config, timings: dict | None = None) -> Components:
    """Discretise, select every region and build approximant, integrator and material.

    Cheap relative to a solve, and it raises every input error that needs the geometry (empty
    regions, a support below a_min, an integrator too weak for the approximant): ``tensionfield
    check`` stops here.
    """
    from .geometry import build_discretisation
    from .regions import select_region

    registry = get_registry()
    timings = {} if timings is None else timings
    t = time.perf_counter()
    disc = build_discretisation(config["geometry"], config["nodes"], base_dir=config.base_dir)
    t = _timed(timings, "discretisation", t)
    bc = config["boundary"]
    regions = {}
    for group in ("fixed", "displacement"):
        for k, item in enumerate(bc[group]):
            regions[(group, k)] = select_region(disc, item["on"], f"boundary.{group}[{k}].on")
    traction_regions = []
    for k, item in enumerate(config["load"]["traction"]):
        region = select_region(disc, item["on"], f"load.traction[{k}].on")
        if len(region.edges) == 0:
            raise ConfigError(f"load.traction[{k}].on = {item['on']} selects no boundary edge; "
                              f"a traction needs an edge or boundary region")
        traction_regions.append(region)
    material = dict(config["material"])
    model = registry.get("constitutive", material.pop("type")).factory(
        kinematics=config["analysis"]["kinematics"], **material)
    table = dict(config["integration"])
    integrator = registry.get("integrator", table.pop("type")).factory(**table)
    t = _timed(timings, "regions", t)
    table = dict(config["approximant"])
    approximant = registry.get("approximant", table.pop("type")).factory(disc, **table)
    t = _timed(timings, "approximant", t)
    if integrator.exact_degree < approximant.required_quadrature_degree:
        raise ConfigError(
            f"[integration] integrates polynomials of degree {integrator.exact_degree} exactly, "
            f"but {approximant.name} {approximant.describe().get('order', '')} needs degree "
            f"{approximant.required_quadrature_degree} (else the stiffness is singular); use "
            f"more points per cell (points = 3 integrates degree 2)")
    return Components(disc, regions, traction_regions, approximant, integrator, model)


def build_problem(config: Config) -> Problem:
    """Resolve components and precompute everything that is fixed per discretisation."""
    timings: dict[str, float] = {}
    parts = build_components(config, timings)
    disc, approximant, model = parts.discretisation, parts.approximant, parts.model
    regions, traction_regions = parts.regions, parts.traction_regions
    bc, loads = config["boundary"], config["load"]
    t = time.perf_counter()
    rule = parts.integrator.prepare(disc, approximant)
    t = _timed(timings, "shape_functions", t)

    constraints = []
    names = set()
    for (group, k), region in regions.items():
        item = bc[group][k]
        name = item["name"] or f"{group}[{k}]"
        if name in names:
            raise ConfigError(f"boundary.{group}[{k}]: constraint name {name!r} is used twice")
        names.add(name)
        if group == "fixed":
            prescribed = affine_displacement([0.0, 0.0], None)
        else:
            prescribed = affine_displacement(item["value"], item["gradient"])
        if bc["method"] == "weak-lagrange" and len(region.edges):
            samples, weights = multiplier_field_operator(disc, region.edges)
        else:
            samples, weights = collocation_operator(
                collocation_points(disc, approximant, region.nodes, region.edges))
        constraints.append(Constraint(name, samples, weights,
                                      tuple(COMPONENT_INDEX[c] for c in item["components"]),
                                      prescribed))
    system = build_constraint_system(approximant, constraints)
    free = free_rigid_body_modes(system, approximant.dof_positions)
    if free:
        raise ConfigError(f"the boundary conditions leave rigid-body motion free "
                          f"({', '.join(free)}); constrain more components in [boundary]")

    external = np.zeros(2 * approximant.n_dofs)
    if loads["point"]:
        external += point_load_vector(approximant, [p["at"] for p in loads["point"]],
                                      [p["force"] for p in loads["point"]])
    for item, region in zip(loads["traction"], traction_regions):
        external += traction_vector(disc, approximant, region.edges, item["vector"],
                                    item["normal"], item["quadrature"])
    if loads["body"] is not None:
        external += body_force_vector(rule, loads["body"])

    node_shape = approximant.evaluate(disc.nodes, derivatives=0)
    probes = config["output"]["probes"]
    probe_positions = np.array([p["at"] for p in probes], dtype=float).reshape(-1, 2)
    probe_shape = approximant.evaluate(probe_positions, derivatives=0)
    t = _timed(timings, "shape_functions", t)
    assembler = Assembler(rule.shape, rule.weights, rule.test_gradients)
    _timed(timings, "assembly", t)
    return Problem(config, disc, approximant, rule, model, assembler, system, external,
                   node_shape, probe_shape, tuple(p["name"] for p in probes), probe_positions,
                   timings)


def _relative(value: float, scale: float) -> float:
    """``value / scale``, infinite for a non-zero value on a vanishing scale."""
    if value == 0.0:
        return 0.0
    return float(value / scale) if scale > 1e-280 else float("inf")


def _factorise(matrix: sp.csr_array):
    try:
        # the systems have symmetric structure (saddle-point or penalised stiffness): minimum
        # degree on AᵀA + A with preference for diagonal pivots gave the least fill in tests
        lu = spla.splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1,
                       options={"SymmetricMode": True})
    except RuntimeError as exc:
        raise SolverError(
            f"the linear system is singular ({exc}): the boundary conditions leave a rigid-body "
            f"motion free, or some degree of freedom carries no stiffness; constrain more "
            f"components or check the supports") from None
    return lu


def solve(problem: Problem) -> Solution:
    """Newton–Raphson in equal load steps with the configured enforcement of constraints."""
    cfg = problem.config
    solver = cfg["solver"]
    method = cfg["boundary"]["method"]
    n_dofs = problem.approximant.n_dofs
    G = problem.constraints.matrix
    n_rows = G.shape[0]
    abs_G = abs(G)
    timings = dict(problem.timings)
    d = np.zeros(2 * n_dofs)
    lam = np.zeros(n_rows)
    steps = []
    factors = np.linspace(0.0, 1.0, solver["steps"] + 1)[1:]
    model, rule, asm = problem.model, problem.rule, problem.assembler
    penalty = None
    lu = system = None
    tolerance = solver["tolerance"]
    if method == "penalty":
        # the penalty term α Gᵀ(G d - g) carries round-off of order α·eps relative to the
        # reactions, so the residual cannot fall below ~100·eps·(penalty factor); the constraint
        # violation is O(1/α) by design and is not a convergence criterion
        tolerance = max(tolerance, 100 * np.finfo(float).eps * cfg["boundary"]["penalty"])
    for s in factors:
        g = problem.constraints.values(s)
        f_ext = s * problem.external_force
        history = []
        for iteration in range(1, solver["max_iterations"] + 1):
            t = time.perf_counter()
            F = IDENTITY + displacement_gradient(rule.shape, d.reshape(-1, 2))
            response = model.evaluate(F, cells=rule.cells, weights=rule.weights)
            t = _timed(timings, "constitutive", t)
            f_int = asm.internal_force(response.membrane_force)
            K = None
            if method == "penalty" and penalty is None:
                K = asm.tangent(response.tangent)
                penalty = cfg["boundary"]["penalty"] * float(np.mean(np.abs(K.diagonal())))
            t = _timed(timings, "assembly", t)
            violation = G @ d - g
            if method != "penalty":
                residual = f_int - f_ext + G.T @ lam
            else:
                residual = f_int - f_ext + penalty * (G.T @ violation)
            scale = max(np.linalg.norm(f_ext), np.linalg.norm(f_int),
                        np.linalg.norm(G.T @ lam) if method != "penalty" else 0.0, 1e-300)
            rel = _relative(np.linalg.norm(residual), scale)
            # the size of the terms summed in G d (a zero prescribed value has no scale)
            u_scale = max(np.linalg.norm(g), np.linalg.norm(abs_G @ np.abs(d)), 1e-300)
            rel_c = _relative(np.linalg.norm(violation), u_scale) if n_rows else 0.0
            # round-off floor of the assembled residual, relative to its scale
            floor = 1e3 * np.finfo(float).eps * asm.internal_force_magnitude(
                response.membrane_force) / scale
            history.append(max(rel, rel_c))
            if iteration > 1 and rel <= max(tolerance, floor) and (method == "penalty"
                                                       or rel_c <= solver["tolerance"]):
                break
            rhs = -np.concatenate([residual, violation]) if method != "penalty" else -residual
            if lu is None or not model.is_linear:
                # the tangent only when another solve is needed; a linear model keeps its
                # factorised tangent for every iteration and step
                if K is None:
                    K = asm.tangent(response.tangent)
                    t = _timed(timings, "assembly", t)
                if method != "penalty":
                    system = sp.block_array([[K, G.T], [G, None]], format="csc")
                else:
                    system = (K + penalty * (G.T @ G)).tocsc()
                lu = _factorise(system)
            delta = lu.solve(rhs)
            # one step of iterative refinement recovers the accuracy lost to threshold pivoting
            delta += lu.solve(rhs - system @ delta)
            if not np.all(np.isfinite(delta)):
                raise SolverError(f"the linear solve at load factor {s:g} gave non-finite "
                                  f"values; the system is singular or badly scaled")
            d = d + delta[:2 * n_dofs]
            if method != "penalty":
                lam = lam + delta[2 * n_dofs:]
            t = _timed(timings, "solve", t)
        else:
            raise SolverError(f"Newton did not converge at load factor {s:g} within "
                              f"{solver['max_iterations']} iterations (relative residual "
                              f"{history[-1]:.3e}); use more load steps or a larger "
                              f"max_iterations")
        multipliers = lam.copy() if method != "penalty" else penalty * (G @ d - g)
        steps.append(StepResult(float(s), d.reshape(-1, 2).copy(), response, multipliers,
                                iteration - 1, tuple(history)))
    return Solution(problem, tuple(steps), timings)


def constraint_reactions(solution: Solution, step: StepResult):
    """Per-constraint reaction force ``(n, 2)`` and moment about the origin, deformed positions."""
    problem = solution.problem
    deformed = []
    for constraint in problem.constraints.constraints:
        shape = problem.approximant.evaluate(constraint.samples, derivatives=0)
        deformed.append(constraint.samples + shape.interpolate(step.coefficients))
    return problem.constraints.reactions(step.multipliers, deformed)
