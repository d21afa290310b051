"""What a problem holds of its ``[boundary]`` and ``[load]`` tables, built once: the
constraint rows and Nitsche conditions, the external load vector and the pressures, for
displacements of ``d`` components (2 in-plane, 3 for a spatial membrane)."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..physics.boundary import (COMPONENT_INDEX, Constraint, ConstraintSystem,
                                affine_displacement, build_constraint_system,
                                collocation_operator, collocation_points,
                                free_rigid_body_modes, multiplier_field_operator, rigid_rotation)
from ..physics.loads import body_force_vector, point_load_vector, traction_vector
from ..physics.nitsche import NitscheCondition, NitscheTerms
from ..physics.pressure import Pressure, pressure_masks


def _spatial(prescribed, d: int):
    """A prescribed displacement of ``d`` components from one that may give two (an in-plane
    rotation of a spatial membrane: zero out of the plane)."""
    def padded(points, load_factor):
        u = np.asarray(prescribed(points, load_factor), dtype=float)
        if u.shape[-1] == d:
            return u
        return np.concatenate([u, np.zeros(u.shape[:-1] + (d - u.shape[-1],))], axis=-1)
    return padded if d != 2 else prescribed


def _prescribed(group: str, item: dict, d: int):
    if group == "fixed":
        return affine_displacement([0.0] * d, None)
    if group == "rotation":
        return _spatial(rigid_rotation(item["angle_deg"], item["center"]), d)
    return _spatial(affine_displacement(item["value"], item["gradient"]), d)


def essential_conditions(config, parts, rule, rest_tangent, d: int
                         ) -> tuple[ConstraintSystem, NitscheTerms | None]:
    """The constraint rows and the Nitsche terms of ``[boundary]``; refuses conditions that
    leave a rigid-body motion free."""
    bc = config["boundary"]
    disc, approximant = parts.discretisation, parts.approximant
    method = bc["method"]
    constraints, nitsche_conditions, names = [], [], set()
    for (group, k), region in parts.regions.items():
        item = bc[group][k]
        name = item["name"] or f"{group}[{k}]"
        if name in names:
            raise ConfigError(f"boundary.{group}[{k}]: constraint name {name!r} is used twice; "
                              f"give each condition its own name")
        names.add(name)
        prescribed = _prescribed(group, item, d)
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
    free = free_rigid_body_modes(system, approximant.dof_positions,
                                 None if nitsche is None else nitsche.seen_rows(), d)
    if free:
        raise ConfigError(f"the boundary conditions leave rigid-body motion free "
                          f"({', '.join(free)}); constrain more components in [boundary]")
    return system, nitsche


def external_force(config, parts, rule, d: int) -> np.ndarray:
    """The load vector at load factor 1 of the point loads, tractions and body force (the
    dead loads; pressures follow the surface: :func:`pressure`)."""
    loads = config["load"]
    disc, approximant = parts.discretisation, parts.approximant
    external = np.zeros(d * approximant.n_dofs)
    if loads["point"]:
        external += point_load_vector(approximant, [p["at"] for p in loads["point"]],
                                      [p["force"] for p in loads["point"]])
    for item, region in zip(loads["traction"], parts.traction_regions):
        brule = parts.integrator.boundary_rule(disc, approximant, rule, region.edges,
                                               item["quadrature"])
        external += traction_vector(approximant, brule, item["vector"], item["normal"], d)
    if loads["body"] is not None:
        external += body_force_vector(rule, loads["body"], d)
    return external


def pressure(config, rule, assembler) -> Pressure | None:
    """The ``[[load.pressure]]`` loads on the points of the domain's rule, or None."""
    tables = config["load"]["pressure"]
    if not tables:
        return None
    return Pressure.of(rule, assembler.gradient_operator_t.T.tocsr(), tables,
                       pressure_masks(rule, tables))
