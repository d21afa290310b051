"""Boundary regions: the nodes and boundary edges a config's ``on = {...}`` selects.

Selectors (exactly one per region)::

    {edge = "bottom" | "right" | "top" | "left"}   rectangle sides
    {edge = K}                                      polygon edge K, from vertex K to K + 1 (0-based)
    {boundary = "all"}                              every boundary node and edge (any geometry)
    {boundary = "inner" | "outer"}                  annulus circles
    {point = [x, y]}                                the node at that position
    {box = [[x0, y0], [x1, y1]]}                    the nodes in a box (corners in any order)

On a curved reference (a 3-D mesh) ``point`` and ``box`` take positions in space,
``[x, y, z]`` and ``[[x0, y0, z0], [x1, y1, z1]]``.
    {group = "name"}                                a physical group of a mesh file

Positions are compared with a tolerance of :data:`TOLERANCE` times the domain size.  A region's
edges are the rows of ``discretisation.boundary_edges`` with both nodes in the region (for
``edge``/``boundary`` selectors: lying on that edge or circle).
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping

import attrs
import numpy as np

from ..discretisation.nodes import Discretisation
from ..errors import ConfigError
from .domains import segment_distance
from .geometry import TOLERANCE
from .schema import shown

__all__ = ["Region", "select_region", "outward_normals", "edge_lengths", "SELECTORS", "TOLERANCE"]

RECTANGLE_SIDES = ("bottom", "right", "top", "left")
#: the selectors each geometry kind understands
SELECTORS = {
    "rectangle": ("edge", "boundary", "point", "box"),
    "polygon": ("edge", "boundary", "point", "box"),
    "annulus": ("boundary", "point", "box"),
    "disk": ("boundary", "point", "box"),
    "mesh": ("group", "boundary", "point", "box"),
    "points": ("boundary", "point", "box"),
}
_USAGE = {"edge": {"rectangle": 'edge = "bottom" | "right" | "top" | "left"',
                   "polygon": "edge = K (0-based polygon edge, from vertex K to K + 1)"},
          "boundary": {"annulus": 'boundary = "inner" | "outer" | "all"', None: 'boundary = "all"'},
          "point": {None: "point = [x, y]"}, "box": {None: "box = [[x0, y0], [x1, y1]]"},
          "group": {None: 'group = "name" (a physical group of the mesh)'}}


def _index_array(value):
    out = np.array(value, dtype=np.int64).reshape(-1)
    out.setflags(write=False)
    return out


@attrs.frozen(eq=False)
class Region:
    """A named set of nodes and boundary edges.

    Attributes
    ----------
    name : a readable label of the selector, e.g. ``edge="left"``
    nodes : (n,) int, sorted node indices
    edges : (e,) int, row indices into ``discretisation.boundary_edges``
    spec : the selector table it was made from
    """

    name: str
    nodes: np.ndarray = attrs.field(converter=_index_array)
    edges: np.ndarray = attrs.field(converter=_index_array)
    spec: Mapping = attrs.field(factory=dict)


def _usage(key: str, kind: str) -> str:
    forms = _USAGE[key]
    return forms.get(kind, forms.get(None, ""))


def _article(kind: str) -> str:
    return f"{'an' if kind[:1] in 'aeiou' else 'a'} {kind}"


def _valid_selectors(kind: str) -> str:
    return "; ".join(_usage(k, kind) for k in SELECTORS.get(kind, SELECTORS["points"]))


def select_region(discretisation: Discretisation, spec: Mapping, where: str) -> Region:
    """The region a selector table picks out of a discretisation.

    Parameters
    ----------
    discretisation : the nodes and background mesh
    spec : one-key table such as ``{"edge": "left"}`` (see the module docstring)
    where : the config key of ``spec`` for messages, e.g. ``"boundary.fixed[0].on"``

    Raises
    ------
    ConfigError
        for a malformed selector, one the geometry does not have, or a region without nodes.
    """
    kind = discretisation.kind
    valid = SELECTORS.get(kind, SELECTORS["points"])
    if not isinstance(spec, Mapping) or len(spec) != 1:
        raise ConfigError(f"{where} must be a table with exactly one selector, got {shown(spec)}; "
                          f"valid for {_article(kind)} geometry: {_valid_selectors(kind)}")
    key, value = next(iter(spec.items()))
    if key not in valid:
        near = difflib.get_close_matches(str(key), valid, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ConfigError(f"{where}: {shown(key, 60)} is not a selector for {_article(kind)} "
                          f"geometry{hint}; valid: {_valid_selectors(kind)}")
    name = f'{key}="{value}"' if isinstance(value, str) else f"{key}={value}"
    nodes, edges, hint = _SELECT[key](discretisation, value, f"{where}.{key}")
    if len(nodes) == 0:
        raise ConfigError(f"{where}: region {name} selects no node; {hint}")
    return Region(name=name, nodes=nodes, edges=edges, spec=dict(spec))


def _tolerance(d: Discretisation) -> float:
    return TOLERANCE * max(float(np.ptp(d.positions, axis=0).max()), 1e-300)


def _edges_within(d: Discretisation, nodes: np.ndarray) -> np.ndarray:
    """Rows of ``boundary_edges`` with both nodes in ``nodes``."""
    member = np.zeros(d.n_nodes, bool)
    member[nodes] = True
    return np.flatnonzero(member[d.boundary_edges].all(axis=1))


def _rectangle_sides(d: Discretisation) -> dict[str, np.ndarray]:
    if "size" in d.description and "origin" in d.description:
        lo = np.asarray(d.description["origin"], float)
        hi = lo + np.asarray(d.description["size"], float)
    else:
        lo, hi = d.bounds
    corners = np.array([lo, [hi[0], lo[1]], hi, [lo[0], hi[1]]])
    return {side: corners[[k, (k + 1) % 4]] for k, side in enumerate(RECTANGLE_SIDES)}


def _select_edge(d: Discretisation, value, where: str):
    if d.kind == "rectangle":
        sides = _rectangle_sides(d)
        if not isinstance(value, str) or value not in sides:
            near = difflib.get_close_matches(str(value), RECTANGLE_SIDES, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise ConfigError(f"{where} must be one of {', '.join(map(repr, RECTANGLE_SIDES))} "
                              f"for a rectangle, got {shown(value)}{hint}")
        segment = sides[value]
    else:
        if "vertices" not in d.description:
            raise ConfigError(f"{where}: this polygon discretisation records no vertices "
                              f"(description['vertices']); select with box or point instead")
        vertices = np.asarray(d.description["vertices"], float)
        m = len(vertices)
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < m:
            raise ConfigError(f"{where} must be a polygon edge number 0 to {m - 1} (edge K runs "
                              f"from vertex K to K + 1), got {shown(value)}")
        segment = vertices[[value, (value + 1) % m]]
    nodes = np.flatnonzero(segment_distance(d.nodes, segment[:1], segment[1:]) <= _tolerance(d))
    hint = f"no node lies on the edge from {segment[0].tolist()} to {segment[1].tolist()}"
    return nodes, _edges_within(d, nodes), hint


def _select_boundary(d: Discretisation, value, where: str):
    choices = ("inner", "outer", "all") if d.kind == "annulus" else ("all",)
    if not isinstance(value, str) or value not in choices:
        raise ConfigError(f"{where} must be one of {', '.join(map(repr, choices))} for "
                          f"{_article(d.kind)} geometry, got {shown(value)}")
    if value == "all":
        edges = np.arange(len(d.boundary_edges))
        return np.unique(d.boundary_edges), edges, "the mesh has no boundary"
    if f"{value}_radius" not in d.description or "center" not in d.description:
        raise ConfigError(f"{where}: this annulus discretisation records no radii and center "
                          f"(description); select with box or point instead")
    radius = d.description[f"{value}_radius"]
    r = np.linalg.norm(d.nodes - np.asarray(d.description["center"], float), axis=1)
    nodes = np.flatnonzero(np.abs(r - radius) <= _tolerance(d))
    return nodes, _edges_within(d, nodes), f"no node lies on the circle of radius {radius:g}"


def _as_points(value, count: int, where: str, form: str, dim: int = 2) -> np.ndarray:
    try:
        p = np.array(value, dtype=float)
    except (TypeError, ValueError):
        p = None
    if (p is None or p.shape != ((dim,) if count == 1 else (count, dim))
            or not np.isfinite(p).all()
            or any(isinstance(v, bool) for v in np.ravel(np.array(value, dtype=object)))):
        raise ConfigError(f"{where} must be {form}, got {shown(value)}")
    return p


def _select_point(d: Discretisation, value, where: str):
    # a curved reference (3-D mesh) selects by the nodes' positions in space
    X = d.positions
    form = "[x, y] with two numbers" if X.shape[1] == 2 else \
        "[x, y, z] with three numbers (a curved reference)"
    p = _as_points(value, 1, where, form, X.shape[1])
    distance = np.linalg.norm(X - p, axis=1)
    nearest = int(np.argmin(distance))
    if distance[nearest] <= _tolerance(d):
        return np.array([nearest]), np.empty(0, np.int64), ""
    return (np.empty(0, np.int64), np.empty(0, np.int64),
            f"no node at {p.tolist()}; the nearest node is {nearest} at "
            f"{X[nearest].tolist()} (distance {distance[nearest]:.6g})")


def _select_box(d: Discretisation, value, where: str):
    X = d.positions
    form = "[[x0, y0], [x1, y1]] (two corners)" if X.shape[1] == 2 else \
        "[[x0, y0, z0], [x1, y1, z1]] (two corners in space: a curved reference)"
    corners = _as_points(value, 2, where, form, X.shape[1])
    tol = _tolerance(d)
    lo, hi = corners.min(axis=0) - tol, corners.max(axis=0) + tol
    nodes = np.flatnonzero(np.all((X >= lo) & (X <= hi), axis=1))
    bounds = np.array([X.min(axis=0), X.max(axis=0)])
    return (nodes, _edges_within(d, nodes),
            f"the box holds no node; the nodes span {bounds[0].tolist()} to {bounds[1].tolist()}")


def _select_group(d: Discretisation, value, where: str):
    groups = sorted(d.node_groups)
    if not isinstance(value, str) or value not in d.node_groups:
        near = difflib.get_close_matches(str(value), groups, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ConfigError(f"{where}: the mesh has no physical group {shown(value, 60)}{hint}; "
                          f"groups: "
                          f"{', '.join(map(repr, groups)) or 'none (define physical groups)'}")
    nodes = np.asarray(d.node_groups[value], np.int64)
    edges = d.edge_groups.get(value, np.empty(0, np.int64))
    return nodes, edges, f"physical group {value!r} has no node of the triangles"


_SELECT = {"edge": _select_edge, "boundary": _select_boundary, "point": _select_point,
           "box": _select_box, "group": _select_group}


def _edge_vectors(discretisation: Discretisation, edges) -> np.ndarray:
    pairs = discretisation.boundary_edges[np.asarray(edges, dtype=np.int64).reshape(-1)]
    return discretisation.nodes[pairs[:, 1]] - discretisation.nodes[pairs[:, 0]]


def edge_lengths(discretisation: Discretisation, edges) -> np.ndarray:
    """``(n,)`` lengths of boundary edges (row indices into ``boundary_edges``)."""
    return np.linalg.norm(_edge_vectors(discretisation, edges), axis=1)


def outward_normals(discretisation: Discretisation, edges) -> np.ndarray:
    """``(n, 2)`` unit outward normals of boundary edges (row indices into ``boundary_edges``).

    Boundary edges run with the domain on their left, so the outward normal is the tangent turned
    clockwise: ``(t_y, -t_x) / |t|``.
    """
    t = _edge_vectors(discretisation, edges)
    return np.column_stack([t[:, 1], -t[:, 0]]) / np.linalg.norm(t, axis=1)[:, None]
