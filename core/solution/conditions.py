"""What a problem's numbers prescribe: the essential conditions' displacements and the load
vector, from a config, on parts built once; the constraint rows, Nitsche terms and pressures
built from them, for displacements of ``d`` components (2 in-plane, 3 spatial).

:func:`tensionfield.solution.solver.build_problem` builds the geometric parts (constraint
rows, boundary rules, shape functions) once; the functions here give what the config's values
make of them, so that a problem with other material constants, loads or prescribed values
(:func:`with_config`, the adjoint's perturbations of :mod:`tensionfield.solution.adjoint`)
shares every geometric part with the problem it varies.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import attrs
import numpy as np

from ..errors import ConfigError
from ..physics.boundary import (COMPONENT_INDEX, Constraint, ConstraintSystem,
                                affine_displacement, build_constraint_system,
                                collocation_operator, collocation_points,
                                free_rigid_body_modes, multiplier_field_operator, rigid_rotation)
from ..physics.constitutive import build_constitutive_model
from ..physics.loads import body_force_vector, point_load_vector, traction_vector
from ..physics.nitsche import NitscheCondition, NitscheTerms
from ..physics.pressure import (Pressure, VolumeBoundary, pressure_masks, stacked_operator,
                                volume_apex)
from ..physics.prestress import prestressed
from ..physics.spatial import spatial_model

#: the ``[boundary]`` groups of essential conditions, in the order their rows are built
GROUPS = ("fixed", "displacement", "rotation")


def condition_name(group: str, k: int, item: dict) -> str:
    """The name of ``boundary.<group>[k]``: its own, or ``group[k]``."""
    return item["name"] or f"{group}[{k}]"


def dimension_of(config) -> int:
    """Components of the displacement of a resolved config (``[analysis] dimension``)."""
    return config["analysis"].get("dimension", 2)


def _spatial(prescribed, d: int):
    """A prescribed displacement of ``d`` components from one that may give two (an in-plane
    rotation of a spatial membrane: zero out of the plane)."""
    def padded(points, load_factor):
        u = np.asarray(prescribed(points, load_factor), dtype=float)
        if u.shape[-1] == d:
            return u
        return np.concatenate([u, np.zeros(u.shape[:-1] + (d - u.shape[-1],))], axis=-1)
    return padded if d != 2 else prescribed


def prescribed_displacement(group: str, item: dict, d: int = 2
                            ) -> Callable[[np.ndarray, float], np.ndarray]:
    """``ū(X, s)`` of one condition of ``[boundary]``, of ``d`` components."""
    if group == "fixed":
        return affine_displacement([0.0] * d, None)
    if group == "rotation":
        return _spatial(rigid_rotation(item["angle_deg"], item["center"]), d)
    return _spatial(affine_displacement(item["value"], item["gradient"]), d)


def prescribed_by_name(config) -> dict[str, Callable]:
    """``{condition name: ū}`` of every essential condition of a resolved config."""
    bc, d = config["boundary"], dimension_of(config)
    return {condition_name(group, k, item): prescribed_displacement(group, item, d)
            for group in GROUPS for k, item in enumerate(bc[group])}


def external_force(config, approximant, rule, traction_rules) -> np.ndarray:
    """The load vector ``f_ext`` at load factor 1: point loads, tractions (on their boundary
    rules, one per ``load.traction`` item) and the body force (the dead loads; pressures
    follow the surface: :func:`pressure`)."""
    loads, d = config["load"], dimension_of(config)
    external = np.zeros(d * approximant.n_dofs)
    if loads["point"]:
        external += point_load_vector(approximant, [p["at"] for p in loads["point"]],
                                      [p["force"] for p in loads["point"]])
    for item, brule in zip(loads["traction"], traction_rules):
        external += traction_vector(approximant, brule, item["vector"], item["normal"], d)
    if loads["body"] is not None:
        external += body_force_vector(rule, loads["body"], d)
    return external


def essential_conditions(config, parts, rule, rest_tangent
                         ) -> tuple[ConstraintSystem, NitscheTerms | None]:
    """The constraint rows and the Nitsche terms of ``[boundary]``; refuses conditions that
    leave a rigid-body motion free."""
    bc, d = config["boundary"], dimension_of(config)
    disc, approximant = parts.discretisation, parts.approximant
    method = bc["method"]
    constraints, nitsche_conditions, names = [], [], set()
    for (group, k), region in parts.regions.items():
        item = bc[group][k]
        name = condition_name(group, k, item)
        if name in names:
            raise ConfigError(f"boundary.{group}[{k}]: constraint name {name!r} is used twice; "
                              f"give each condition its own name")
        names.add(name)
        prescribed = prescribed_displacement(group, item, d)
        default = ["x", "y", "z"][:d]
        components = tuple(COMPONENT_INDEX[c] for c in item.get("components", default))
        if method == "nitsche" and len(region.edges):
            brule = parts.integrator.boundary_rule(disc, approximant, rule, region.edges)
            pairs = disc.boundary_edges[region.edges]
            length = np.linalg.norm(disc.nodes[pairs[:, 1]] - disc.nodes[pairs[:, 0]], axis=1)
            nitsche_conditions.append(NitscheCondition(name, brule, components, prescribed,
                                                       length[brule.edge]))
            continue
        # an interpolating basis is enforced exactly (and consistently) by collocation; its
        # trace has no room for the corner-split multiplier field (the saddle point would be
        # singular), so weak-lagrange applies to non-interpolating bases only
        if (method == "weak-lagrange" and len(region.edges)
                and not approximant.interpolating):
            samples, weights = multiplier_field_operator(disc, region.edges)
        else:
            samples, weights = collocation_operator(
                collocation_points(disc, approximant, region.nodes, region.edges))
        constraints.append(Constraint(name, samples, weights, components, prescribed))
    system = build_constraint_system(approximant, constraints, d)
    nitsche = (NitscheTerms(nitsche_conditions, approximant, rule, rest_tangent,
                            bc["nitsche_parameter"]) if nitsche_conditions else None)
    free = free_rigid_body_modes(system, approximant.reference_positions,
                                 None if nitsche is None else nitsche.seen_rows(), d)
    if free:
        raise ConfigError(f"the boundary conditions leave rigid-body motion free "
                          f"({', '.join(free)}); constrain more components in [boundary]")
    return system, nitsche


def pressure(config, rule, assembler, approximant=None, discretisation=None,
             integrator=None, regions=None) -> Pressure | None:
    """The ``[[load.pressure]]`` loads on the points of the domain's rule, or None (on a
    curved reference the points' positions in space come from ``approximant``; a part of the
    membrane selected by a mesh group needs ``discretisation``).  A pressure on the whole of
    a plane reference takes the variational form (:mod:`tensionfield.physics.pressure`), its
    boundary term on the points of ``integrator``'s boundary rule.  The volume's apex comes
    from the components the conditions of ``[boundary]`` hold on their ``regions``
    (:func:`volume_apex`; the boundary's centroid without them)."""
    tables = config["load"]["pressure"]
    if not tables:
        return None
    positions = None
    if rule.shape.frames is not None:
        positions = rule.shape.interpolate(approximant.reference_positions)
    apex = np.zeros(3)
    if discretisation is not None:
        apex = _apex(config, discretisation, approximant, regions or {}, positions is not None)
    load = Pressure.of(rule, assembler.gradient_operator_t.T.tocsr(), tables,
                       pressure_masks(rule, tables, discretisation), positions, apex)
    whole = all(table["on"] is None for table in tables)
    if whole and positions is None and integrator is not None and discretisation is not None:
        edges = np.arange(len(discretisation.boundary_edges))
        boundary = integrator.boundary_rule(discretisation, approximant, rule, edges, None)
        load = attrs.evolve(load, boundary=VolumeBoundary.of(
            boundary, approximant, sum(float(t["value"]) for t in tables), apex),
            stacked=stacked_operator(load.values, load.gradient))
    return load


def _apex(config, discretisation, approximant, regions: dict, curved: bool) -> np.ndarray:
    """The volume's apex (:func:`volume_apex`) from the boundary edges at rest and the
    components each condition of ``regions`` holds along its edges."""
    pairs = np.asarray(discretisation.boundary_edges)
    ends, local = np.unique(pairs, return_inverse=True)        # the boundary's nodes only
    nodes = np.asarray(discretisation.nodes, dtype=float)[ends]
    if curved:
        nodes = approximant.evaluate(nodes, derivatives=0).interpolate(
            approximant.reference_positions)
    nodes = np.column_stack([nodes, np.zeros((len(nodes), 3 - nodes.shape[1]))])
    local = local.reshape(pairs.shape)
    free = np.ones((len(pairs), 3), dtype=bool)
    bc = config["boundary"]
    for (group, k), region in regions.items():
        held = [COMPONENT_INDEX[c] for c in bc[group][k].get("components", ["x", "y", "z"])]
        free[np.ix_(np.asarray(region.edges, dtype=int), held)] = False
    return volume_apex(nodes[local[:, 0]], nodes[local[:, 1]], free)


def model_of(config, residual_stiffness: float | None = None):
    """The constitutive model of a resolved config (with ``[prestress] force``, for
    displacements of ``[analysis] dimension`` components); ``residual_stiffness`` (not None)
    replaces ``[wrinkling] residual_stiffness`` (the value a regularised step was solved
    with)."""
    wrinkling = dict(config["wrinkling"])
    if residual_stiffness is not None:
        wrinkling["residual_stiffness"] = residual_stiffness
    return finished_model(build_constitutive_model(config["material"], wrinkling,
                                                   config["analysis"]["kinematics"],
                                                   config["solver"]["regularization"]), config)


def finished_model(model, config):
    """A built model with the config's ``[prestress] force``, for displacements of its
    ``[analysis] dimension`` components."""
    try:
        force = config["prestress"]["force"]
    except KeyError:                     # a config resolved before [prestress] existed
        force = None
    return spatial_model(prestressed(model, force), dimension_of(config))


def with_config(problem, config, residual_stiffness: float | None = None):
    """``problem`` with the values of ``config`` (the same geometry, discretisation and regions:
    other material constants, loads or prescribed values): its model, the prescribed
    displacements of its constraint rows and Nitsche conditions, Nitsche's ``β`` and ``C₀``
    (of the new material at rest) and its load vector are rebuilt, every geometric part is
    shared."""
    same_material = all(config[k] == problem.config[k]
                        for k in ("material", "wrinkling", "analysis", "solver"))
    model = problem.model if same_material and residual_stiffness is None \
        else model_of(config, residual_stiffness)
    prescribed = prescribed_by_name(config)
    system = problem.constraints
    system = attrs.evolve(system, constraints=tuple(
        attrs.evolve(c, prescribed=prescribed[c.name]) for c in system.constraints))
    nitsche = problem.nitsche
    conditions = None if nitsche is None else [attrs.evolve(c, prescribed=prescribed[c.name])
                                               for c in nitsche.conditions]
    if nitsche is not None and same_material \
            and config["boundary"]["nitsche_parameter"] == nitsche.parameter:
        # β and C₀ are the material's: the terms are shared, their prescribed values not
        nitsche = copy.copy(nitsche)
        nitsche.conditions = tuple(conditions)
    elif nitsche is not None:
        rule = problem.rule
        rest = model.evaluate(np.zeros((rule.n_points, dimension_of(config), 2)), cells=rule.cells,
                              weights=rule.weights).tangent
        nitsche = NitscheTerms(conditions, problem.approximant, rule, rest,
                               config["boundary"]["nitsche_parameter"])
    external = external_force(config, problem.approximant, problem.rule,
                              problem.traction_rules)
    return attrs.evolve(problem, config=config, model=model, constraints=system,
                        nitsche=nitsche, external_force=external)
