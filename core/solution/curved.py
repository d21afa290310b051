"""What a curved reference (a 3-D triangle mesh) supports, refused before any work otherwise.

A curved reference (:mod:`tensionfield.problem.surfaces`) is analysed with a basis whose record
says it supports one (``ApproximantSpec.curved_reference``: the finite elements, P1 flat
facets or P2 isoparametric) and an integrator that serves one (Gauss cells), for a spatial
membrane (``[analysis] dimension = 3``).  Mesh-free bases work on plane references only (with
``dimension = 3`` for a spatial membrane over the plane).  What this first curved slice does not
yet carry into space is refused with a message that says what to use instead: Nitsche
conditions, tractions and point loads (edge normals, lengths and positions of the chart),
prescribed displacements that depend on the position (a gradient, a rotation, a
function), pressures on a box or a polygon (a mesh group is offered) and the adjoint's
derivatives.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..problem.surfaces import chart_positions
from ..plugin_framework.registry import get_registry


def check_curved_reference(config, discretisation, integrator=None) -> None:
    """Refuse a config a curved ``discretisation`` cannot serve (the module note); nothing
    for a plane one."""
    if not discretisation.curved_reference:
        return
    name = discretisation.description.get("file", "the mesh")
    dimension = config["analysis"].get("dimension", 2)
    if dimension != 3:
        raise ConfigError(f"geometry.file: mesh {name!r} is curved (its points leave the x-y "
                          f"plane), and [analysis] dimension = {dimension} allows in-plane "
                          f"displacements only; set [analysis] dimension = 3 for a curved "
                          f"reference, or export a plane mesh in the x-y plane")
    registry = get_registry()
    kind = config["approximant"]["type"]
    if not registry.get("approximant", kind).curved_reference:
        able = [e.spec.name for e in registry.entries("approximant") if e.spec.curved_reference]
        raise ConfigError(
            f"approximant.type = {kind!r} works on plane references only (a mesh or geometry "
            f"in the x-y plane, with [analysis] dimension = 3 for a spatial membrane); mesh "
            f"{name!r} is curved: use a basis that supports a curved reference "
            f"({', '.join(repr(a) for a in able) or 'none is registered'})")
    if integrator is not None and not type(integrator).curved_reference:
        raise ConfigError(f"[integration] type = {config['integration']['type']!r} cannot "
                          f"integrate over a curved reference; use [integration] type = "
                          f"\"gauss\"")
    _check_conditions(config)
    _check_loads(config)
    if config.tables.get("record", {}).get("derivatives"):
        raise ConfigError("record.derivatives: the adjoint's derivatives are not yet offered "
                          "on a curved reference; remove [record] derivatives")


def _check_conditions(config) -> None:
    bc = config["boundary"]
    if bc["method"] == "nitsche":
        raise ConfigError("boundary.method = 'nitsche' is not offered on a curved reference; "
                          "use 'lagrange' (the finite elements' default) or 'penalty'")
    if bc["rotation"]:
        raise ConfigError("boundary.rotation[0]: a prescribed rotation is not offered on a "
                          "curved reference; hold components with [[boundary.fixed]] or "
                          "prescribe constant ones with [[boundary.displacement]]")
    for k, item in enumerate(bc["displacement"]):
        if item["gradient"] is not None or callable(item["value"]):
            raise ConfigError(f"boundary.displacement[{k}]: on a curved reference a prescribed "
                              f"displacement is a constant value; remove its gradient (or "
                              f"function)")


def _check_loads(config) -> None:
    loads = config["load"]
    if loads["traction"]:
        raise ConfigError("load.traction: edge tractions are not yet offered on a curved "
                          "reference; use [[load.pressure]] or [load] body")
    if loads["point"]:
        raise ConfigError("load.point: point loads are not yet offered on a curved reference; "
                          "use [[load.pressure]] or [load] body")
    if callable(loads["body"]):
        raise ConfigError("load.body: on a curved reference the body force is a constant "
                          "vector [bx, by, bz] per unit reference area")
    for k, table in enumerate(loads["pressure"]):
        if table["on"] is not None and set(table["on"]) != {"group"}:
            raise ConfigError(f"load.pressure[{k}].on: on a curved reference a pressure loads "
                              f"the whole membrane or a surface group of the mesh, "
                              f"{{group = \"name\"}} (a box or a polygon would select in the "
                              f"mesh's plane chart, not in space)")


def probe_points(disc, probes) -> tuple[np.ndarray, np.ndarray]:
    """``(positions, chart points)`` of the probes: as given on a plane reference; on a curved
    one the feet of the given points on the surface (in space) and their chart points, where the
    basis is evaluated (:func:`tensionfield.problem.surfaces.chart_positions`)."""
    at = np.array([p["at"] for p in probes], dtype=float)
    if not disc.curved_reference:
        at = at.reshape(-1, 2)
        return at, at
    chart, feet = chart_positions(disc.surface, disc.triangles, disc.nodes, at.reshape(-1, 3),
                                  [f"output.probes[{k}].at" for k in range(len(probes))])
    return feet, chart
