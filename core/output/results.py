"""The result dataset (CF-conventional xarray) and its atomic netCDF writer.

Variable names are a contract read by studies, sweeps and users' scripts:
``reference_position``, ``displacement`` (the approximated field at the nodes, not the nodal
coefficients), ``point_position``, ``point_weight``, ``stress``, ``strain``, ``reaction``,
``reaction_moment``, ``probe_displacement`` and the solver statistics.

The writer computes nothing of the solution's: reactions, strain energy and which
displacements are determined are the :class:`~tensionfield.solution.solver.Solution`'s
(computed there once, when first asked for); it only reads the solver's records and names.
"""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from .. import __version__
from ..physics.spatial import stretch_factor
from ..problem.config import plain_data
from ..solution.records import (DERIVATIVE_FLAGS, SOLVER_STAGES, STEP_STRATEGIES,
                                factorisation_summary)

if TYPE_CHECKING:
    from ..solution.solver import Solution

TENSOR_COMPONENTS = ["xx", "yy", "xy"]
#: ``residual_energy`` per step, a CF flag variable (the flag is the index into "none" and the
#: energies the steps kept, as the wrinkle model names them: ``StepResult.residual_energy``,
#: "" for none, the exact energy)
NO_RESIDUAL_ENERGY = "none"


def variable_units(quantity: str, units: dict) -> str:
    """The ``units`` attribute (UDUNITS) of a variable of the given kind of ``quantity``, in
    the config's ``[units]`` (``{"length": ..., "force": ...}``); "1" for dimensionless ones.

    The one table of result units: results and sweeps (their axes) both use it.

    >>> variable_units("stress", {"length": "mm", "force": "N"})
    'N mm-2'
    >>> variable_units("strain", {"length": "m", "force": "kN"})
    '1'
    """
    length, force = units["length"], units["force"]
    return {"length": length, "area": f"{length}2", "force": force,
            "moment": f"{force} {length}", "stress": f"{force} {length}-2",
            "membrane_force": f"{force} {length}-1", "strain": "1", "dimensionless": "1",
            "angle": "rad", "flag": "1", "energy": f"{force} {length}", "time": "s"}[quantity]


def area_ratio(problem, step) -> np.ndarray:
    """``det F`` at the integration points of a converged step (finite kinematics):
    negative where the in-plane map folds the membrane over; for a spatial membrane
    (``F`` 3 × 2) ``J = √det C``, never negative."""
    H = problem.assembler.displacement_gradient(step.coefficients.reshape(-1))
    if H.shape[1] == 3:
        _, R_I = stretch_factor(H)
        return (1.0 + R_I[:, 0, 0]) * (1.0 + R_I[:, 1, 1])
    return (1.0 + H[:, 0, 0]) * (1.0 + H[:, 1, 1]) - H[:, 0, 1] * H[:, 1, 0]


def spatial_positions(points: np.ndarray, dimension: int) -> np.ndarray:
    """Reference positions ``(n, 2)`` with the components of the displacement: a spatial
    membrane's plane reference at ``z = 0``."""
    points = np.asarray(points, dtype=float)
    if dimension == points.shape[-1]:
        return points
    return np.concatenate([points, np.zeros((len(points), dimension - points.shape[-1]))],
                          axis=-1)


def folded(problem, step) -> np.ndarray:
    """Which integration points of positive weight ``step`` folds over (``det F <= 0``);
    none under small kinematics."""
    if problem.model.kinematics != "finite":
        return np.zeros(len(problem.rule.weights), dtype=bool)
    return (area_ratio(problem, step) <= 0.0) & (problem.rule.weights > 0.0)


def folded_points(problem, step) -> int:
    """How many integration points ``step`` folds over (:func:`folded`)."""
    return int(np.count_nonzero(folded(problem, step)))


def _symmetric(tensors: np.ndarray) -> np.ndarray:
    return np.stack([tensors[..., 0, 0], tensors[..., 1, 1], tensors[..., 0, 1]], axis=-1)


def _factorisations(data: dict, coords: dict, steps) -> list[str]:
    """The variable ``factorisations(step, linear_solver)`` (each step's factorisations by the
    solver that made them, :attr:`StepResult.factorised_by`) and its coordinate added where the
    run factorised at all; the solvers' labels."""
    labels = list(dict.fromkeys(label for s in steps for label, _ in s.factorised_by))
    if labels:
        counts = np.zeros((len(steps), len(labels)), dtype=np.int32)
        for k, s in enumerate(steps):
            for label, count in s.factorised_by:
                counts[k, labels.index(label)] = count
        data["factorisations"] = (
            ("step", "linear_solver"), counts,
            {"units": "1", "long_name": "factorisations of the Newton systems in the step, by "
                                        "the linear solver (and its library) that made them"})
        coords["linear_solver"] = ("linear_solver", labels,
                                   {"long_name": "linear solver (library)", "units": "1"})
    return labels


def to_dataset(solution: Solution) -> xr.Dataset:
    """Assemble the CF dataset of a solution."""
    problem = solution.problem
    cfg = problem.config
    units = cfg["units"]
    u = lambda q: variable_units(q, units)  # noqa: E731
    disc, rule = problem.discretisation, problem.rule
    steps = solution.steps
    names = problem.constraint_names

    disp = np.stack([problem.node_shape.interpolate(s.coefficients) for s in steps])
    probe = np.stack([problem.probe_shape.interpolate(s.coefficients) for s in steps])
    reactions = solution.reactions
    dimension = problem.dimension
    at = lambda points: spatial_positions(points, dimension)  # noqa: E731
    # a curved reference: positions in space (the rule's points by the element maps); the
    # stresses, strains and ray angles are components in the points' tangent frames
    curved = disc.curved_reference
    points = (rule.shape.interpolate(problem.approximant.reference_positions) if curved
              else rule.points)
    force = np.stack([r[0] for r in reactions]).reshape(len(steps), len(names), dimension)
    moment = np.stack([r[1] for r in reactions]).reshape(len(steps), len(names))
    energy = solution.strain_energy

    data = {
        "reference_position": (("node", "component"), at(disc.positions),
                               {"units": u("length"), "long_name": "node position in the "
                                                                   "reference configuration"}),
        "displacement": (("step", "node", "component"), disp,
                         {"units": u("length"),
                          "long_name": "displacement field evaluated at the nodes"}),
        "displacement_coefficient": (("step", "dof", "component"),
                                     np.stack([s.coefficients for s in steps]),
                                     {"units": u("length"),
                                      "long_name": "coefficients of the approximant's shape "
                                                   "functions (not nodal displacements unless "
                                                   "the basis interpolates)"}),
        "dof_position": (("dof", "component"), at(problem.approximant.reference_positions),
                         {"units": u("length"), "long_name": "position of each degree of freedom"}),
        "cell_node": (("cell", "vertex"), disc.triangles.astype(np.int32),
                      {"units": "1", "long_name": "node indices of the background triangles"}),
        "point_position": (("point", "component"), at(points),
                           {"units": u("length"), "long_name": "integration point position"}),
        "point_weight": (("point",), rule.weights,
                         {"units": u("area"), "long_name": "integration weight"}),
        "point_cell": (("point",), rule.point_cells.astype(np.int32),
                       {"units": "1", "long_name": "background cell of the integration point"}),
        "reaction": (("step", "constraint", "component"), force,
                     {"units": u("force"), "long_name": "reaction force of the constraint on "
                                                        "the body"}),
        "reaction_moment": (("step", "constraint"), moment,
                            {"units": u("moment"), "long_name": "moment of the reaction forces "
                             "about the origin, deformed configuration"}),
        "probe_displacement": (("step", "probe", "component"), probe,
                               {"units": u("length"), "long_name": "displacement at the probes"}),
        "probe_position": (("probe", "component"), at(problem.probe_positions),
                           {"units": u("length"), "long_name": "probe position"}),
        "load_factor": (("step",), np.array([s.load_factor for s in steps]),
                        {"units": "1", "long_name": "load factor"}),
        "iterations": (("step",), np.array([s.iterations for s in steps], dtype=np.int32),
                       {"units": "1", "long_name": "Newton iterations (linear solves)"}),
        "residual_norm": (("step",), np.array([s.residual_history[-1] for s in steps]),
                          {"units": "1", "long_name": "final relative residual"}),
        "strain_energy": (("step",), energy,
                          {"units": u("energy"), "long_name": "stored strain energy"}),
    }
    data["cutbacks"] = (("step",), np.array([s.cutbacks for s in steps], dtype=np.int32),
                        {"units": "1", "long_name": "increment cut-backs"})
    width = max(max((len(s.increments) for s in steps), default=1), 1)
    reached = np.full((len(steps), width), np.nan)
    for k, s in enumerate(steps):
        reached[k, :len(s.increments)] = s.increments
    data["increment_load_factor"] = (
        ("step", "increment"), reached,
        {"units": "1", "long_name": "load factor of each converged increment of the step "
                                    "(adaptive stepping; NaN past the step's last)"})
    data["residual_stiffness"] = (
        ("step",), np.array([s.residual_stiffness for s in steps]),
        {"units": "1", "long_name": "fraction of an elastic energy the wrinkle model kept "
                                    "in every state (0: the exact relaxed energy)"})
    meanings = (NO_RESIDUAL_ENERGY,
                *dict.fromkeys(s.residual_energy for s in steps if s.residual_energy))
    data["residual_energy"] = (
        ("step",), np.array([meanings.index(s.residual_energy or NO_RESIDUAL_ENERGY)
                             for s in steps], dtype=np.int8),
        {"units": "1", "long_name": "energy the residual stiffness kept, as the wrinkle model "
                                    "names it (none: the exact relaxed energy)",
         "flag_values": np.arange(len(meanings), dtype=np.int8),
         "flag_meanings": " ".join(meanings)})
    data["solves_by_stage"] = (
        ("step", "solver_stage"),
        np.array([[s.solves_by_stage()[k] for k in SOLVER_STAGES] for s in steps],
                 dtype=np.int32),
        {"units": "1", "long_name": "Newton corrections (linear solves) of the step by "
                                    "stage: from the predicted start, with the exact energy "
                                    "from the last state, through the continuation, after "
                                    "the relaxation fallback (they add up to iterations; "
                                    "dynamic relaxation alone: none)"})
    configured = cfg["wrinkling"].get("residual_stiffness")
    relaxation = cfg["solver"]["type"] == "dynamic-relaxation"
    data["strategy"] = (
        ("step",), np.array([STEP_STRATEGIES.index(s.strategy(configured, relaxation))
                             for s in steps], dtype=np.int8),
        {"units": "1",
         "long_name": "the most escalated solver strategy that produced the step (README, "
                      "Solver)",
         "flag_values": np.arange(len(STEP_STRATEGIES), dtype=np.int8),
         "flag_meanings": " ".join(STEP_STRATEGIES)})
    data["failed_solves"] = (
        ("step",), np.array([s.failed_solves for s in steps], dtype=np.int32),
        {"units": "1", "long_name": "Newton corrections of the step in attempts whose state "
                                    "was not kept: failed ones, and the levels of a "
                                    "continuation that failed further down (part of "
                                    "iterations)"})
    data["energy_norm"] = (("step",), np.array([s.energy_history[-1] if s.energy_history
                                                else 0.0 for s in steps]),
                           {"units": "1", "long_name": "energy norm |Δd·R| of the last Newton "
                                                       "increment relative to the first"})
    for key, field in steps[0].response.fields.items():
        values = np.stack([s.response.fields[key].values for s in steps])
        attrs = {"units": u(field.quantity), "long_name": field.long_name,
                 **{k: v for k, v in field.attributes.items() if k != "dims"}}
        dims: tuple[str, ...] = ("step", "point")
        if "dims" in field.attributes:
            dims += tuple(field.attributes["dims"])
        elif values.ndim == 4 and values.shape[-2:] == (2, 2):
            values = _symmetric(values)
            dims += ("tensor_component",)
        elif values.ndim == 3 and values.shape[-1] == 2:
            dims += ("component",)
        if field.quantity == "flag":
            attrs.pop("units")
            values = values.astype(np.int8)
        data[key] = (dims, values, attrs)
    if problem.model.kinematics == "finite":
        ratio = np.stack([area_ratio(problem, s) for s in steps])
        data["area_ratio"] = (
            ("step", "point"), ratio,
            {"units": "1", "long_name": "det F: deformed over reference area of the in-plane "
                                        "map at the integration point (negative where the "
                                        "membrane is folded over; wrinkled and slack points "
                                        "fold at no cost, and so may taut ones where the "
                                        "model's energy allows it: its fold_rule)"})
    if "state" in steps[0].response.fields:
        data.update(_wrinkling_summaries(problem, steps, data))
        judged = solution.determinacy
        data["displacement_determined"] = (
            ("step", "node"),
            np.stack([j.determined.astype(np.int8) if j.known
                      else np.full(len(j.determined), -1, dtype=np.int8) for j in judged]),
            {"long_name": "whether the equilibrium determines the node's displacement (0: it "
                          "does not; a flat direction of the relaxed energy moves it, slack or "
                          "following a slack zone, with the stresses, reactions and energy "
                          "unchanged; -1: it could not be judged)",
             "flag_values": np.array([-1, 0, 1], dtype=np.int8),
             "flag_meanings": "unknown undetermined determined"})
    coords = {
        "component": ("component", ["x", "y", "z"][:dimension],
                      {"long_name": "vector component", "units": "1"}),
        "tensor_component": ("tensor_component", TENSOR_COMPONENTS,
                             {"long_name": "symmetric tensor component", "units": "1"}),
        "constraint": ("constraint", names, {"long_name": "essential boundary condition",
                                             "units": "1"}),
        "probe": ("probe", list(problem.probe_names), {"long_name": "probe", "units": "1"}),
        "principal": ("principal", ["minor", "major"], {"long_name": "principal value",
                                                       "units": "1"}),
        "membrane_state": ("membrane_state", ["taut", "wrinkled", "slack"],
                           {"long_name": "membrane state", "units": "1"}),
        "solver_stage": ("solver_stage", list(SOLVER_STAGES),
                         {"long_name": "stage of the Newton solves of an increment",
                          "units": "1"}),
    }
    labels = _factorisations(data, coords, steps)
    if solution.derivatives is not None:
        _derivatives(data, coords, solution.derivatives, units)
    ds = xr.Dataset({k: xr.Variable(*v) for k, v in data.items()}, coords=coords)
    stamp = datetime.now(timezone.utc).isoformat(timespec="seconds")
    ds.attrs = {
        "Conventions": "CF-1.10",
        "title": "tensionfield membrane analysis",
        "source": f"tensionfield {__version__}",
        "history": f"{stamp} tensionfield {__version__} run of {cfg.source}",
        "software_version": __version__,
        "tensionfield_config": json.dumps(plain_data(cfg.tables), sort_keys=True),
        "approximant": json.dumps(problem.approximant.describe(), sort_keys=True),
        "timings": json.dumps({k: round(v, 6) for k, v in solution.timings.items()}),
        "factorisations": factorisation_summary(
            steps, "lu" if labels and cfg["solver"]["linear_solver"] == "auto" else ""),
    }
    notes = [f"step {k + 1}: {s.note}" for k, s in enumerate(steps) if s.note]
    if notes:
        ds.attrs["solver_notes"] = "\n".join(notes)
    effect = solution.regularisation
    if effect is not None:
        ds.attrs["regularisation_effect"] = effect.summary
        shape = (len(names), problem.dimension)
        change = (np.full(shape, np.nan) if effect.reaction_change is None
                  else np.asarray(effect.reaction_change).reshape(shape))
        ds["regularisation_reaction_change"] = xr.Variable(
            ("constraint", "component"), change,
            {"units": u("force"),
             "long_name": f"change of the last step's reaction force when the residual "
                          f"stiffness the solver chose ({effect.residual_stiffness:g}) is "
                          f"divided by ten (NaN: unknown, that solve did not converge)"})
        ds["regularisation_relative_change"] = xr.Variable(
            (), np.nan if effect.relative_change is None else effect.relative_change,
            {"units": "1", "long_name": "norm of regularisation_reaction_change over that of "
                                        "the reactions (NaN: unknown)"})
        moved = effect.displacement_change
        ds["regularisation_displacement_change"] = xr.Variable(
            (), np.nan if moved is None else moved,
            {"units": "1", "long_name": "largest change of a nodal displacement over the "
                                        "largest nodal displacement, same continuation "
                                        "(NaN: unknown)"})
    return ds


def derivative_units(output: str, parameter: str | None, units: dict) -> str | None:
    """UDUNITS of ``d(output)/d(parameter)`` from their kinds of quantity (None: the
    parameter's units are not known).

    >>> derivative_units("length", "stress", {"length": "mm", "force": "N"})
    'mm/(N mm-2)'
    >>> derivative_units("force", "dimensionless", {"length": "m", "force": "N"})
    'N'
    >>> derivative_units("force", "length", {"length": "m", "force": "N"})
    'N/m'
    """
    if parameter is None:
        return None
    top = variable_units(output, units)
    bottom = "degree" if parameter == "angle_degree" else variable_units(parameter, units)
    if bottom == "1":
        return top
    return f"{top}/({bottom})" if " " in bottom else f"{top}/{bottom}"


def _derivatives(data: dict, coords: dict, found, units: dict) -> None:
    """``derivative(output, parameter)`` at the last step and its flag per output
    (:class:`~tensionfield.solution.records.Derivatives`)."""
    data["derivative"] = (
        ("output", "parameter"), np.asarray(found.values, dtype=float),
        {"units": "1", "long_name": "derivative of the recorded scalar output by the config "
                                    "parameter at the last step (adjoint); its units are "
                                    "derivative_units(output, parameter)",
         "method": "adjoint: one solve with the transposed converged tangent per output; "
                   "dR/dp and dJ/dp by central differences of the residual and outputs at the "
                   "converged state, h = eps^(1/3) max(|p|, p_typical)",
         "ancillary_variables": "derivative_flag", "points_near_state_switch": found.near_switch,
         "adjoint_solves": found.adjoint_solves})
    table = [[derivative_units(o, q, units) or "" for q in found.parameter_quantities]
             for o in found.output_quantities]
    data["derivative_units"] = (
        ("output", "parameter"), np.array(table, dtype=str),
        {"long_name": "UDUNITS of each derivative (units of the output over those of the "
                      "parameter; empty where the parameter's units are not known)"})
    data["derivative_flag"] = (
        ("output",), np.asarray(found.flags, dtype=np.int8),
        {"long_name": "whether the output is differentiable at the solution (near_state_switch: "
                      "a point's membrane state is within the tolerance of a switch, the "
                      "derivative is one-sided; argmax_tie: the largest beta1 is reached at "
                      "points of different strains; piecewise_constant: an area fraction, "
                      "zero where defined; singular_tangent: the converged tangent is singular "
                      "to working precision, the derivative is NaN)",
         "flag_values": np.arange(len(DERIVATIVE_FLAGS), dtype=np.int8),
         "flag_meanings": " ".join(DERIVATIVE_FLAGS)})
    data["derivative_step"] = (
        ("parameter",), np.asarray(found.steps, dtype=float),
        {"units": "1", "long_name": "central-difference step of each parameter, in its own "
                                    "units (of the residual and outputs at the fixed state)"})
    coords["output"] = ("output", list(found.outputs),
                        {"long_name": "recorded scalar output", "units": "1"})
    coords["parameter"] = ("parameter", list(found.parameters),
                           {"long_name": "config path differentiated by", "units": "1"})


def _wrinkling_summaries(problem, steps, data) -> dict:
    """Area fractions per state and the nodal β fields (L2 projection with the approximant's
    own shape functions, evaluated at the nodes)."""
    rule = problem.rule
    w = rule.weights
    state = data["state"][1]
    fractions = np.stack([[np.sum(w * (st == k)) / np.sum(w) for k in range(3)]
                          for st in state])
    out = {"area_fraction": (("step", "membrane_state"), fractions,
                             {"units": "1", "long_name": "area fraction of each membrane state"})}
    project = l2_projector(rule)
    for name in ("beta1", "beta2"):
        nodal = np.stack([problem.node_shape.interpolate(project(values))
                          for values in data[name][1]])
        out[f"nodal_{name}"] = (("step", "node"), nodal,
                                {"units": "1", "long_name": f"{name} projected onto the "
                                 "approximant (least squares), at the nodes"})
    return out


def l2_projector(rule):
    """``f -> c`` with ``Σ_J (∫ Ψ_I Ψ_J) c_J = ∫ Ψ_I f``: the least-squares projection of values
    at the quadrature points onto the approximant (mass matrix factorised once)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    N = rule.shape.matrix("values")
    mass = (N.T @ (N.multiply(rule.weights[:, None]))).tocsc()
    mass = mass + 1e-12 * float(np.mean(mass.diagonal())) * sp.identity(mass.shape[0])
    lu = spla.splu(mass.tocsc())
    return lambda values: lu.solve(N.T @ (rule.weights * values))


def write_dataset(ds: xr.Dataset, path: str | Path) -> Path:
    """Write whole or not at all (:func:`tensionfield.output.safe_output.atomic_path`: a temporary
    file beside the target, then renamed; symlinks written through; the umask honoured)."""
    from ..errors import OutputError
    from .safe_output import atomic_path

    import dask

    try:
        # dask's synchronous scheduler: on a sweep's dask worker xarray would otherwise guard
        # each variable it writes with a distributed lock, a round trip to the scheduler (350
        # of them per case file, 0.8 s of a case's 0.9 s); the dataset holds numpy arrays and
        # the temporary file is this process's alone, so a local lock is all it needs
        with atomic_path(path) as tmp, dask.config.set(scheduler="synchronous"):
            ds.to_netcdf(tmp, engine="netcdf4")
    except (OSError, RuntimeError) as exc:
        # netCDF-C reports a full disk as "NetCDF: HDF error" (RuntimeError) or ENOSPC
        if isinstance(exc, OutputError):
            raise
        reason = getattr(exc, "strerror", None) or str(exc).splitlines()[0][:120]
        raise OutputError(f"could not write {path} ({reason}): the disk may be full or the "
                          f"file system failing; nothing was written there; free space and "
                          f"run again") from None
    return Path(path)
