"""The parameters a result may be differentiated by: ``[record] derivatives``.

A parameter is a number of the resolved config, named by its dotted path as a sweep's axis
is (``material.youngs_modulus``, ``load.traction.0.vector``): a path to a list of numbers
names each of them (``load.traction.0.vector.0``, ``load.traction.0.vector.1``), and may name
one of them directly.  Only the numbers whose change leaves the geometry and the
discretisation alone are parameters: the material's constants, the loads' values, and the
values of the prescribed displacements and rotations (:data:`DIFFERENTIABLE`).

>>> tables = {"material": {"type": "m", "youngs_modulus": 2.0, "thickness": 0.1},
...           "load": {"point": [], "traction": [{"vector": [1.0, 0.0], "normal": None}],
...                    "body": None},
...           "boundary": {"displacement": [], "rotation": []}}
>>> [p.name for p in derivative_parameters(tables, ["load.traction.0.vector"])]
['load.traction.0.vector.0', 'load.traction.0.vector.1']
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence

import attrs

from ..errors import ConfigError

#: where parameters live: a path pattern (``#`` an item of an array of tables, ``*`` any key
#: of the table) and the kind of quantity of its values (``None``: the material's own keys,
#: see :data:`MATERIAL_QUANTITIES`), for the derivatives' units
DIFFERENTIABLE = (
    (("material", "*"), None),
    (("load", "point", "#", "force"), "force"),
    (("load", "traction", "#", "vector"), "membrane_force"),
    (("load", "traction", "#", "normal"), "membrane_force"),
    (("load", "body"), "stress"),
    (("boundary", "displacement", "#", "value"), "length"),
    (("boundary", "displacement", "#", "gradient"), "dimensionless"),
    (("boundary", "rotation", "#", "angle_deg"), "angle_degree"),
    (("boundary", "rotation", "#", "center"), "length"),
)
#: the kinds of quantity of the material keys that have a known one (others: unknown units)
MATERIAL_QUANTITIES = {"youngs_modulus": "stress", "shear_modulus": "stress",
                       "poisson_ratio": "dimensionless", "thickness": "length",
                       "lame_lambda": "stress"}


@attrs.frozen
class Parameter:
    """One number of the config a result is differentiated by."""

    #: its dotted path, with each index of a list (``load.traction.0.vector.1``)
    name: str
    #: the keys and indices that reach it from the config's tables
    path: tuple
    value: float
    #: the kind of quantity (a key of the result units' table), or None where unknown
    quantity: str | None


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _leaves(value, path: tuple):
    """``(path, number)`` of every number in ``value`` (a number or nested lists of them)."""
    if _is_number(value):
        yield path, float(value)
    elif isinstance(value, (list, tuple)):
        for k, item in enumerate(value):
            yield from _leaves(item, path + (k,))


def _roots(tables: Mapping):
    """``(path, value, quantity)`` of every place in :data:`DIFFERENTIABLE` the config has."""
    for pattern, quantity in DIFFERENTIABLE:
        found = [((), tables)]
        for part in pattern:
            step = []
            for path, table in found:
                if part == "#" and isinstance(table, list):
                    step += [(path + (k,), item) for k, item in enumerate(table)]
                elif part == "*" and isinstance(table, Mapping):
                    step += [(path + (key,), item) for key, item in table.items()
                             if key != "type"]
                elif isinstance(table, Mapping) and part in table:
                    step.append((path + (part,), table[part]))
            found = step
        for path, value in found:
            kind = MATERIAL_QUANTITIES.get(path[-1]) if quantity is None else quantity
            yield path, value, kind


def dotted(path: tuple) -> str:
    return ".".join(str(part) for part in path)


def differentiable_paths(tables: Mapping) -> list[str]:
    """The paths a config may name in ``[record] derivatives`` (its numbers and lists of
    numbers among :data:`DIFFERENTIABLE`)."""
    return [dotted(path) for path, value, _ in _roots(tables) if list(_leaves(value, ()))]


def derivative_parameters(tables: Mapping, paths: Sequence[str]) -> tuple[Parameter, ...]:
    """The parameters ``paths`` name (each path a number or a list of them), in order, or a
    :class:`ConfigError` naming the first path that is none and the valid ones."""
    roots = {dotted(path): (path, value, kind) for path, value, kind in _roots(tables)}
    out: list[Parameter] = []
    for text in paths:
        match = None
        for name, (path, value, kind) in roots.items():
            for leaf, number in _leaves(value, path):
                if text == name or text == dotted(leaf):
                    match = match or []
                    match.append(Parameter(dotted(leaf), leaf, number, kind))
        if not match:
            valid = differentiable_paths(tables)
            why = (" (a callable has no value to differentiate by)"
                   if text in roots and callable(roots[text][1]) else "")
            raise ConfigError(
                f"record.derivatives: {text!r} is no number of this config that a result can "
                f"be differentiated by{why}; valid paths: {', '.join(valid) or 'none'} (the "
                f"material's constants, the loads, the prescribed displacements and rotations; "
                f"an index picks one number of a list, e.g. load.traction.0.vector.1)")
        out += [p for p in match if p.name not in {q.name for q in out}]
    return tuple(out)


def with_value(tables: Mapping, parameter: Parameter, value: float) -> dict:
    """A copy of the resolved ``tables`` with ``parameter`` set to ``value``."""
    out = {key: copy.deepcopy(table) if key in ("material", "load", "boundary") else table
           for key, table in tables.items()}
    holder = out
    for part in parameter.path[:-1]:
        holder = holder[part]
    holder[parameter.path[-1]] = float(value)
    return out
