"""What a problem's numbers prescribe: the essential conditions' displacements and the load
vector, from a config, on parts built once.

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

from ..physics.boundary import affine_displacement, rigid_rotation
from ..physics.constitutive import build_constitutive_model
from ..physics.loads import body_force_vector, point_load_vector, traction_vector
from ..physics.nitsche import NitscheTerms

#: the ``[boundary]`` groups of essential conditions, in the order their rows are built
GROUPS = ("fixed", "displacement", "rotation")


def condition_name(group: str, k: int, item: dict) -> str:
    """The name of ``boundary.<group>[k]``: its own, or ``group[k]``."""
    return item["name"] or f"{group}[{k}]"


def prescribed_displacement(group: str, item: dict) -> Callable[[np.ndarray, float], np.ndarray]:
    """``ū(X, s)`` of one condition of ``[boundary]``."""
    if group == "fixed":
        return affine_displacement([0.0, 0.0], None)
    if group == "rotation":
        return rigid_rotation(item["angle_deg"], item["center"])
    return affine_displacement(item["value"], item["gradient"])


def prescribed_by_name(config) -> dict[str, Callable]:
    """``{condition name: ū}`` of every essential condition of a resolved config."""
    bc = config["boundary"]
    return {condition_name(group, k, item): prescribed_displacement(group, item)
            for group in GROUPS for k, item in enumerate(bc[group])}


def external_force(config, approximant, rule, traction_rules) -> np.ndarray:
    """The load vector ``f_ext`` at load factor 1: point loads, tractions (on their boundary
    rules, one per ``load.traction`` item) and the body force."""
    loads = config["load"]
    external = np.zeros(2 * approximant.n_dofs)
    if loads["point"]:
        external += point_load_vector(approximant, [p["at"] for p in loads["point"]],
                                      [p["force"] for p in loads["point"]])
    for item, brule in zip(loads["traction"], traction_rules):
        external += traction_vector(approximant, brule, item["vector"], item["normal"])
    if loads["body"] is not None:
        external += body_force_vector(rule, loads["body"])
    return external


def model_of(config, residual_stiffness: float | None = None):
    """The constitutive model of a resolved config; ``residual_stiffness`` (not None) replaces
    ``[wrinkling] residual_stiffness`` (the value a regularised step was solved with)."""
    wrinkling = dict(config["wrinkling"])
    if residual_stiffness is not None:
        wrinkling["residual_stiffness"] = residual_stiffness
    return build_constitutive_model(config["material"], wrinkling,
                                    config["analysis"]["kinematics"],
                                    config["solver"]["regularization"])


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
        rest = model.evaluate(np.zeros((rule.n_points, 2, 2)), cells=rule.cells,
                              weights=rule.weights).tangent
        nitsche = NitscheTerms(conditions, problem.approximant, rule, rest,
                               config["boundary"]["nitsche_parameter"])
    external = external_force(config, problem.approximant, problem.rule,
                              problem.traction_rules)
    return attrs.evolve(problem, config=config, model=model, constraints=system,
                        nitsche=nitsche, external_force=external)
