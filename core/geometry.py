"""The membrane's plane domain: ``[geometry]`` and ``[nodes]`` tables, nodes and background mesh.

Kinds (``geometry.kind``):

``rectangle``  ``size = [W, H]``, optional ``origin = [x0, y0]``;
``polygon``    ``vertices = [[x, y], ...]`` in order around the boundary, either way round (edge K
               runs from vertex K to K + 1 *as listed*; the orientation found is recorded in
               ``description["orientation"]``; a closing vertex equal to the first is dropped);
``annulus``    ``inner_radius``, ``outer_radius``, optional ``center = [x, y]``;
``mesh``       ``file = "sheet.msh"`` (any meshio format, relative to the config's folder); the
               mesh gives the nodes, so ``[nodes]`` must be absent or empty.

``[nodes]`` gives ``spacing`` (distance between neighbouring nodes) or ``count`` (approximate number
of nodes) and ``layout = "grid" | "scattered"`` (scattered: scrambled Halton, ``seed``).  Boundary
nodes are placed along every edge at the spacing (vertices included); interior nodes keep
:data:`MARGIN` spacings from the boundary (and, scattered, from each other).  The background mesh
is a Delaunay triangulation restricted to the domain, with boundary segments split until it follows
the boundary (so non-convex polygons work).
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Mapping
from pathlib import Path
from typing import ClassVar

import attrs
import meshio
import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import qmc

from .discretisation import Discretisation, delaunay_triangles
from .errors import ApproximationError, ConfigError
from .schema import Param, Schema

__all__ = ["GEOMETRY_SCHEMAS", "NODES_SCHEMA", "KINDS", "LAYOUTS", "build_discretisation",
           "validate_geometry", "validate_geometry_tables", "read_mesh", "PolygonDomain",
           "AnnulusDomain", "polygon_vertices", "segment_distance"]

KINDS = ("rectangle", "polygon", "annulus", "mesh")
LAYOUTS = ("grid", "scattered")
#: interior nodes keep ``MARGIN * spacing`` from the boundary and (scattered) from each other
MARGIN = 0.5
#: geometric tolerance relative to the domain size
TOLERANCE = 1e-8
#: largest number of nodes a [nodes] table may ask for
MAX_NODES = 4_000_000
_MAX_SPLITS = 12


def _pair(label: str, positive: bool = False):
    def check(value):
        ok = (len(value) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                      for v in value) and bool(np.all(np.isfinite(value))))
        if ok and (not positive or min(value) > 0):
            return None
        return f"must be two {'positive ' if positive else ''}numbers [{label}]"
    return check


def _check_vertices(value):
    point = _pair("x, y")
    if not all(isinstance(v, (list, tuple)) and point(v) is None for v in value):
        return "must be a list of [x, y] pairs of numbers"
    if len(value) < 3:
        return "must list at least 3 vertices [[x, y], ...]"
    return None


_ARRAY = (list, tuple)
_KIND = Param("kind", str, doc=f"the domain's kind: one of {', '.join(KINDS)}", choices=KINDS)
GEOMETRY_SCHEMAS: dict[str, Schema] = {
    "rectangle": Schema((
        _KIND,
        Param("size", _ARRAY, doc="[width, height]", check=_pair("width, height", True)),
        Param("origin", _ARRAY, [0.0, 0.0], "lower-left corner [x0, y0]", check=_pair("x0, y0")))),
    "polygon": Schema((
        _KIND,
        Param("vertices", _ARRAY, doc="[[x, y], ...] in order around the boundary",
              check=_check_vertices),)),
    "annulus": Schema((
        _KIND,
        Param("inner_radius", float, doc="radius of the hole", minimum=0.0,
              exclusive_minimum=True),
        Param("outer_radius", float, doc="outer radius", minimum=0.0, exclusive_minimum=True),
        Param("center", _ARRAY, [0.0, 0.0], "centre [x, y]", check=_pair("x, y")))),
    "mesh": Schema((
        _KIND,
        Param("file", str, doc="mesh file in any meshio format (gmsh .msh, .vtu, ...)"),)),
}
NODES_SCHEMA = Schema((
    Param("spacing", float, None, "distance between neighbouring nodes", minimum=0.0,
          exclusive_minimum=True),
    Param("count", int, None, "approximate number of nodes (instead of spacing)", minimum=3),
    Param("layout", str, "grid", "node layout", choices=LAYOUTS),
    Param("seed", int, 0, "seed of the scattered layout", minimum=0),
))


def validate_geometry(geometry: Mapping) -> dict:
    """Validate a ``[geometry]`` table against the schema of its kind; return it with defaults."""
    if not isinstance(geometry, Mapping):
        raise ConfigError(f"[geometry] must be a table, got {geometry!r}")
    if "kind" not in geometry:
        raise ConfigError(f"geometry.kind is required (one of {', '.join(map(repr, KINDS))})")
    kind = _KIND.validate(geometry["kind"], "geometry")
    table = GEOMETRY_SCHEMAS[kind].validate(geometry, "geometry")
    if kind == "annulus" and not table["inner_radius"] < table["outer_radius"]:
        raise ConfigError(f"geometry.inner_radius ({table['inner_radius']:g}) must be smaller than "
                          f"geometry.outer_radius ({table['outer_radius']:g})")
    return table


def validate_geometry_tables(geometry: Mapping, nodes: Mapping | None = None
                             ) -> tuple[dict, dict]:
    """Validate the ``[geometry]`` and ``[nodes]`` tables without building anything.

    Checks everything but the mesh file itself: the schemas, the polygon (simple, non-degenerate),
    the radii, and the spacing or count against the domain.  Returns both tables with defaults
    filled in (``{}`` for the nodes of a mesh); :func:`build_discretisation` accepts them again.

    Raises
    ------
    ConfigError
        naming the key and what to change.
    """
    geo = validate_geometry(geometry)
    if geo["kind"] == "mesh":
        if nodes:
            raise ConfigError(f"[nodes] must be empty for geometry kind 'mesh' (the mesh file "
                              f"gives the nodes); remove {', '.join('nodes.' + k for k in nodes)}")
        return geo, {}
    if nodes is None:
        raise ConfigError(f"[nodes] is required for geometry kind {geo['kind']!r}: give "
                          f"nodes.spacing or nodes.count")
    if isinstance(nodes, Mapping):   # resolved tables hold None for an absent spacing/count
        nodes = {k: v for k, v in nodes.items() if v is not None}
    table = NODES_SCHEMA.validate(nodes, "nodes")
    domain, _ = _domain(geo)
    _resolve_spacing(table, domain, geo["kind"])
    return geo, table


def build_discretisation(geometry: Mapping, nodes: Mapping | None = None,
                         base_dir: Path | None = None) -> Discretisation:
    """Nodes and background mesh of the domain described by the two config tables.

    Parameters
    ----------
    geometry : the ``[geometry]`` table (see the module docstring)
    nodes : the ``[nodes]`` table; absent or empty for ``kind = "mesh"``
    base_dir : folder that relative mesh paths are resolved against (default: current folder)

    Raises
    ------
    ConfigError
        when either table is invalid; the message names the key and what to change.
    """
    geo, table = validate_geometry_tables(geometry, nodes)
    kind = geo["kind"]
    if kind == "mesh":
        path = Path(geo["file"]).expanduser()
        if not path.is_absolute():
            path = Path(base_dir if base_dir is not None else Path.cwd()) / path
        return read_mesh(path)
    domain, description = _domain(geo)
    spacing = _resolve_spacing(table, domain, kind)
    description.update(layout=table["layout"], spacing=spacing)
    if table["layout"] == "scattered":
        description["seed"] = table["seed"]
    if kind == "rectangle" and table["layout"] == "grid":
        return _rectangle_grid(geo, spacing, domain, description)
    loops = domain.boundary_loops(spacing)
    if table["layout"] == "grid":
        interior = domain.grid_interior(spacing, MARGIN)
    else:
        interior = scattered_interior(domain, spacing, table["seed"])
    nodes_xy, triangles = conforming_triangulation(loops, interior, domain)
    return Discretisation.from_nodes(nodes_xy, triangles, contains=domain, kind=kind,
                                     description=description)


def _domain(geo: dict):
    kind = geo["kind"]
    if kind == "rectangle":
        (w, h), (x0, y0) = geo["size"], geo["origin"]
        vertices = np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]], float)
        description = {"size": [float(w), float(h)], "origin": [float(x0), float(y0)]}
    elif kind == "polygon":
        vertices, orientation = polygon_vertices(geo["vertices"], "geometry.vertices")
        description = {"vertices": vertices.tolist(), "orientation": orientation}
    else:
        center = np.asarray(geo["center"], float)
        domain = AnnulusDomain(center, geo["inner_radius"], geo["outer_radius"],
                               TOLERANCE * 2 * geo["outer_radius"])
        return domain, {"kind": kind, "inner_radius": geo["inner_radius"],
                        "outer_radius": geo["outer_radius"], "center": center.tolist()}
    size = float(np.ptp(vertices, axis=0).max())
    return PolygonDomain(vertices, TOLERANCE * size), {"kind": kind, **description}


def _resolve_spacing(table: dict, domain, kind: str) -> float:
    spacing, count = table["spacing"], table["count"]
    if spacing is not None and count is not None:
        raise ConfigError("give nodes.spacing or nodes.count, not both")
    area, half_perimeter, width = domain.area, 0.5 * domain.perimeter, domain.width

    def estimate(s):  # nodes of a layout at spacing s: area/s^2 + perimeter/(2 s) + 1
        return area / s**2 + half_perimeter / s + 1.0

    if count is not None:
        root = np.sqrt(half_perimeter**2 + 4 * area * (count - 1))
        inverse = (root - half_perimeter) / (2 * area)
        spacing = float(1.0 / inverse)
        if spacing > width * (1 + 1e-12):
            raise ConfigError(f"nodes.count = {count} is too few for this {kind} (it gives a "
                              f"spacing of {spacing:g}, more than the {domain.width_name} "
                              f"{width:g}); use nodes.count >= {int(np.ceil(estimate(width)))}")
    elif spacing is None:
        raise ConfigError("[nodes] needs nodes.spacing (distance between neighbouring nodes) or "
                          "nodes.count (approximate number of nodes)")
    elif spacing > width:
        raise ConfigError(f"nodes.spacing = {spacing:g} is larger than the domain (the "
                          f"{domain.width_name} is {width:g}); use nodes.spacing <= {width:g}")
    if estimate(spacing) > MAX_NODES:
        raise ConfigError(f"nodes.{'count' if count else 'spacing'} would create about "
                          f"{estimate(spacing):.3g} nodes (at most {MAX_NODES} allowed); "
                          f"{'lower nodes.count' if count else 'increase nodes.spacing'}")
    return spacing


def _rectangle_grid(geo, spacing, domain, description) -> Discretisation:
    (w, h), (x0, y0) = geo["size"], geo["origin"]
    nx, ny = int(np.rint(w / spacing)) + 1, int(np.rint(h / spacing)) + 1
    xx, yy = np.meshgrid(x0 + np.linspace(0.0, w, nx), y0 + np.linspace(0.0, h, ny))
    nodes = np.column_stack([xx.ravel(), yy.ravel()])
    return Discretisation.from_nodes(nodes, grid_triangles(nx, ny), contains=domain,
                                     kind="rectangle", grid_shape=(nx, ny),
                                     description=description)


def grid_triangles(nx: int, ny: int) -> np.ndarray:
    """Counter-clockwise triangles of an ``nx`` by ``ny`` grid ordered x fastest (two per cell)."""
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    a = (j * nx + i).ravel()
    b, c, d = a + 1, a + nx + 1, a + nx
    return np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def scattered_interior(domain, spacing: float, seed: int) -> np.ndarray:
    """Seeded quasi-random interior nodes at the density of ``spacing``.

    Scrambled Halton points in the bounding box are kept when inside the domain, at least
    ``MARGIN * spacing`` from the boundary and from every earlier point; the sequence is extended
    until the count of a grid at that spacing (area/s^2 - perimeter/(2 s) + Euler number) is
    reached.
    """
    target = int(round(domain.area / spacing**2 - 0.5 * domain.perimeter / spacing + domain.euler))
    if target <= 0:
        return np.empty((0, 2))
    lo, hi = domain.bounds
    sampler = qmc.Halton(d=2, scramble=True, seed=seed)
    batch = int(np.ceil(2 * target * np.prod(hi - lo) / domain.area)) + 16
    candidates = np.empty((0, 2))
    for _ in range(16):
        new = lo + (hi - lo) * sampler.random(batch)
        new = new[domain(new) & (domain.boundary_distance(new) >= MARGIN * spacing)]
        candidates = np.concatenate([candidates, new])
        keep = np.ones(len(candidates), bool)
        pairs = cKDTree(candidates).query_pairs(MARGIN * spacing, output_type="ndarray")
        keep[pairs.max(axis=1) if len(pairs) else []] = False   # drop the later point of a pair
        kept = candidates[keep]
        if len(kept) >= target:
            break
    return kept[:target]


def conforming_triangulation(loops: list[np.ndarray], interior: np.ndarray, domain):
    """Delaunay triangles of boundary loops and interior nodes that follow every boundary segment.

    Segments (consecutive nodes of a loop) missing from the triangles restricted to ``domain`` are
    split at ``domain.boundary_midpoint`` and the triangulation is repeated.  Returns the nodes
    (loops first, then interior) and the triangles.
    """
    for _ in range(_MAX_SPLITS):
        nodes = np.concatenate(list(loops) + [interior.reshape(-1, 2)])
        triangles = delaunay_triangles(nodes, domain)
        n = len(nodes)
        edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]],
                                        triangles[:, [2, 0]]]), axis=1)
        present = np.unique(edges[:, 0] * n + edges[:, 1])
        start, refined, changed = 0, [], False
        for loop in loops:
            m = len(loop)
            a, b = start + np.arange(m), start + (np.arange(m) + 1) % m
            missing = ~np.isin(np.minimum(a, b) * n + np.maximum(a, b), present)
            if missing.any():
                changed = True
                where = np.flatnonzero(missing)
                mids = domain.boundary_midpoint(loop[where], loop[(where + 1) % m])
                loop = np.insert(loop, where + 1, mids, axis=0)
            refined.append(loop)
            start += m
        if not changed:
            return nodes, triangles
        loops = refined
    raise ConfigError("could not build a background mesh that follows the boundary (very sharp "
                      "corners?); use a smaller nodes.spacing or blunter corners")


# --------------------------------------------------------------------------------------------------
# Domains: exact point tests, distance to the boundary, boundary and grid nodes.

_CHUNK = 1 << 20   # array elements per vectorised batch (bounds memory for many points x edges)


def _readonly(value):
    out = np.array(value, dtype=float)
    out.setflags(write=False)
    return out


def segment_distance(points, a, b) -> np.ndarray:
    """Distance from each of ``(n, 2)`` points to the nearest of the segments ``a[k] -> b[k]``."""
    points = np.asarray(points, float).reshape(-1, 2)
    a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
    d = b - a
    length2 = np.maximum((d**2).sum(axis=1), 1e-300)
    out = np.empty(len(points))
    step = max(1, _CHUNK // len(a))
    for s in range(0, len(points), step):
        p = points[s:s + step, None, :] - a
        t = np.clip((p * d).sum(axis=-1) / length2, 0.0, 1.0)
        out[s:s + step] = np.sqrt(((p - t[..., None] * d) ** 2).sum(axis=-1).min(axis=1))
    return out


def _even_odd(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Even-odd ray test (ray towards +x) of ``(n, 2)`` points against a closed polygon."""
    a, b = vertices, np.roll(vertices, -1, axis=0)
    dy = b[:, 1] - a[:, 1]
    slope = np.where(dy == 0, 0.0, (b[:, 0] - a[:, 0]) / np.where(dy == 0, 1.0, dy))
    out = np.empty(len(points), bool)
    step = max(1, _CHUNK // len(a))
    for s in range(0, len(points), step):
        x, y = points[s:s + step, :1], points[s:s + step, 1:]
        crossing = ((a[:, 1] > y) != (b[:, 1] > y)) & (x < a[:, 0] + (y - a[:, 1]) * slope)
        out[s:s + step] = np.count_nonzero(crossing, axis=1) % 2 == 1
    return out


def polygon_vertices(vertices, where: str = "geometry.vertices") -> tuple[np.ndarray, str]:
    """Check a simple polygon; return its ``(m, 2)`` vertices and orientation.

    A closing vertex equal to the first is dropped.  Raises :class:`ConfigError` for fewer than 3
    vertices, repeated vertices, an edge turning back on the previous one, crossing or touching
    edges and zero area.  Both orientations are accepted (``"counter-clockwise"``/``"clockwise"``).
    """
    v = np.array(vertices, dtype=float)
    if len(v) > 3 and np.array_equal(v[0], v[-1]):
        v = v[:-1]
    m = len(v)
    if m < 3:
        raise ConfigError(f"{where} must list at least 3 distinct vertices [[x, y], ...], got {m}")
    scale = float(np.ptp(v, axis=0).max()) or 1.0
    d = np.roll(v, -1, axis=0) - v
    length = np.linalg.norm(d, axis=1)
    if (short := np.flatnonzero(length <= 1e-12 * scale)).size:
        k = int(short[0])
        raise ConfigError(f"{where}: vertices {k} and {(k + 1) % m} coincide at {v[k].tolist()}; "
                          f"remove the repeated vertex")
    d_in = np.roll(d, 1, axis=0)
    cross = d_in[:, 0] * d[:, 1] - d_in[:, 1] * d[:, 0]
    back = (np.abs(cross) <= 1e-12 * length * np.roll(length, 1)) & ((d_in * d).sum(axis=1) < 0)
    if back.any():
        k = int(np.flatnonzero(back)[0])
        raise ConfigError(f"{where}: the boundary turns back on itself at vertex {k} "
                          f"{v[k].tolist()}; list the vertices in order around the boundary")
    i, j = np.triu_indices(m, k=2)
    keep = ~((i == 0) & (j == m - 1))
    i, j = i[keep], j[keep]
    if len(i):
        p1, p2, q1, q2 = v[i], v[(i + 1) % m], v[j], v[(j + 1) % m]
        eps = 1e-12 * scale**2

        def side(o, p, q):
            (ux, uy), (vx, vy) = (p - o).T, (q - o).T
            value = ux * vy - uy * vx
            return np.where(np.abs(value) <= eps, 0.0, np.sign(value))

        overlap = np.all((np.minimum(p1, p2) <= np.maximum(q1, q2) + 1e-12 * scale)
                         & (np.minimum(q1, q2) <= np.maximum(p1, p2) + 1e-12 * scale), axis=1)
        hit = (overlap & (side(q1, q2, p1) * side(q1, q2, p2) <= 0)
               & (side(p1, p2, q1) * side(p1, p2, q2) <= 0))
        if hit.any():
            a, b = int(i[hit][0]), int(j[hit][0])
            raise ConfigError(f"{where}: polygon edges {a} and {b} (edge K runs from vertex K to "
                              f"K + 1) cross or touch; the polygon must be simple — list the "
                              f"vertices in order around the boundary")
    signed = 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
    if abs(signed) <= 1e-12 * scale**2:
        raise ConfigError(f"{where}: the polygon has zero area")
    return v, ("counter-clockwise" if signed > 0 else "clockwise")


@attrs.frozen(eq=False)
class PolygonDomain:
    """A closed polygon; ``domain(points)`` is the exact test (even-odd rule, points within
    ``tolerance`` of the boundary count as inside)."""

    vertices: np.ndarray = attrs.field(converter=_readonly)
    tolerance: float = 0.0
    euler: ClassVar[int] = 1
    width_name: ClassVar[str] = "smallest side of its bounding box"

    def __call__(self, points) -> np.ndarray:
        points = np.asarray(points, float).reshape(-1, 2)
        return _even_odd(points, self.vertices) | (self.boundary_distance(points) <= self.tolerance)

    def boundary_distance(self, points) -> np.ndarray:
        return segment_distance(points, self.vertices, np.roll(self.vertices, -1, axis=0))

    @property
    def area(self) -> float:
        x, y = self.vertices.T
        return 0.5 * abs(float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))

    @property
    def perimeter(self) -> float:
        sides = np.roll(self.vertices, -1, axis=0) - self.vertices
        return float(np.linalg.norm(sides, axis=1).sum())

    @property
    def bounds(self) -> np.ndarray:
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def width(self) -> float:
        return float(np.ptp(self.vertices, axis=0).min())

    def boundary_midpoint(self, a, b) -> np.ndarray:
        return 0.5 * (np.asarray(a) + np.asarray(b))

    def boundary_loops(self, spacing: float) -> list[np.ndarray]:
        """Nodes along every edge at ``spacing`` (``round(length / spacing)`` equal parts)."""
        a = self.vertices
        d = np.roll(a, -1, axis=0) - a
        parts = np.maximum(1, np.rint(np.linalg.norm(d, axis=1) / spacing)).astype(np.int64)
        edge = np.repeat(np.arange(len(a)), parts)
        k = np.arange(parts.sum()) - np.repeat(np.cumsum(parts) - parts, parts)
        return [a[edge] + (k / parts[edge])[:, None] * d[edge]]

    def grid_interior(self, spacing: float, margin: float) -> np.ndarray:
        """Points of a lattice fitted to the bounding box, inside and ``margin * spacing`` from the
        boundary."""
        lo, hi = self.bounds
        parts = np.maximum(1, np.rint((hi - lo) / spacing)).astype(int)
        xx, yy = np.meshgrid(np.linspace(lo[0], hi[0], parts[0] + 1),
                             np.linspace(lo[1], hi[1], parts[1] + 1))
        p = np.column_stack([xx.ravel(), yy.ravel()])
        return p[self(p) & (self.boundary_distance(p) >= margin * spacing)]


@attrs.frozen(eq=False)
class AnnulusDomain:
    """The ring ``inner_radius <= |x - center| <= outer_radius`` (exact test, ``tolerance``)."""

    center: np.ndarray = attrs.field(converter=_readonly)
    inner_radius: float
    outer_radius: float
    tolerance: float = 0.0
    euler: ClassVar[int] = 0
    width_name: ClassVar[str] = "ring width outer_radius - inner_radius"

    def radius(self, points) -> np.ndarray:
        return np.linalg.norm(np.asarray(points, float).reshape(-1, 2) - self.center, axis=1)

    def __call__(self, points) -> np.ndarray:
        r = self.radius(points)
        return (r >= self.inner_radius - self.tolerance) & (r <= self.outer_radius + self.tolerance)

    def boundary_distance(self, points) -> np.ndarray:
        r = self.radius(points)
        return np.minimum(np.abs(r - self.inner_radius), np.abs(r - self.outer_radius))

    @property
    def area(self) -> float:
        return float(np.pi * (self.outer_radius**2 - self.inner_radius**2))

    @property
    def perimeter(self) -> float:
        return float(2 * np.pi * (self.outer_radius + self.inner_radius))

    @property
    def bounds(self) -> np.ndarray:
        return np.array([self.center - self.outer_radius, self.center + self.outer_radius])

    @property
    def width(self) -> float:
        return float(self.outer_radius - self.inner_radius)

    def boundary_midpoint(self, a, b) -> np.ndarray:
        """Midpoint of the arc between two boundary nodes (on the circle of ``a``)."""
        mid = 0.5 * (np.asarray(a) + np.asarray(b)) - self.center
        scale = self.radius(a) / np.maximum(np.linalg.norm(mid, axis=1), 1e-300)
        return self.center + mid * scale[:, None]

    def rings(self, spacing: float) -> list[np.ndarray]:
        """Concentric rings ``round(width / spacing) + 1``, each with ``~2 pi r / spacing`` nodes
        (at least 3), odd rings rotated by half a step."""
        count = int(np.rint(self.width / spacing)) + 1
        radii = np.linspace(self.inner_radius, self.outer_radius, count)
        out = []
        for k, r in enumerate(radii):
            n = max(3, int(np.rint(2 * np.pi * r / spacing)))
            theta = 2 * np.pi * (np.arange(n) + 0.5 * (k % 2)) / n
            out.append(self.center + r * np.column_stack([np.cos(theta), np.sin(theta)]))
        return out

    def boundary_loops(self, spacing: float) -> list[np.ndarray]:
        rings = self.rings(spacing)
        return [rings[0], rings[-1]]

    def grid_interior(self, spacing: float, margin: float) -> np.ndarray:
        return np.concatenate([np.empty((0, 2))] + self.rings(spacing)[1:-1])


# --------------------------------------------------------------------------------------------------
# Meshes read with meshio.

_TRIANGLES = ("triangle", "triangle6", "triangle7")
_LINES = ("line", "line3")
_DIMENSION = {"vertex": 0, "line": 1, "line3": 1, "triangle": 2, "triangle6": 2, "triangle7": 2,
              "quad": 2, "quad8": 2, "quad9": 2}


def read_mesh(path: Path | str) -> Discretisation:
    """A discretisation from a triangle mesh file (any meshio format).

    Nodes are the corner points of the ``triangle`` (and ``triangle6``) cells, renumbered in file
    order; other points are dropped.  Physical groups (gmsh ``field_data`` with
    ``gmsh:physical`` cell data, or ``cell_sets``) give ``node_groups[name]`` (the nodes of the
    group's cells) and, for groups with line cells, ``edge_groups[name]`` (the boundary edges that
    are lines of the group).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"geometry.file: mesh file {str(path)!r} not found; check the path "
                          f"(relative paths are resolved against the config file's folder)")
    log = io.StringIO()
    try:   # meshio prints and raises many types (even SystemExit) for unreadable files
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            mesh = meshio.read(path)
    except (Exception, SystemExit) as exc:
        reason = " ".join(log.getvalue().split()) if isinstance(exc, SystemExit) else str(exc)
        raise ConfigError(f"geometry.file: cannot read mesh {str(path)!r}: {reason or exc!r}; "
                          f"give a mesh in a format meshio reads (gmsh .msh, .vtu, ...)") from exc
    points = np.asarray(mesh.points, float)
    scale = float(np.ptp(points[:, :2], axis=0).max()) if len(points) else 1.0
    if points.shape[1] > 2 and np.ptp(points[:, 2]) > 1e-9 * max(scale, 1e-300):
        raise ConfigError(f"geometry.file: mesh {path.name!r} is not plane (its z coordinates "
                          f"vary); export a mesh in the x-y plane")
    blocks = [np.asarray(b.data)[:, :3] for b in mesh.cells if b.type in _TRIANGLES]
    if not blocks or not sum(map(len, blocks)):
        found = ", ".join(sorted({b.type for b in mesh.cells})) or "none"
        raise ConfigError(f"geometry.file: mesh {path.name!r} has no triangle cells (cell types "
                          f"found: {found}); export a triangle mesh")
    corners = np.concatenate(blocks).astype(np.int64)
    used, inverse = np.unique(corners, return_inverse=True)
    nodes, triangles = points[used, :2], inverse.reshape(corners.shape)
    renumber = np.full(len(points), -1, np.int64)
    renumber[used] = np.arange(len(used))
    v = nodes[triangles]
    e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    if (flat := np.flatnonzero(area <= 1e-12 * scale**2)).size:
        raise ConfigError(f"geometry.file: mesh {path.name!r} has {flat.size} triangle(s) of zero "
                          f"area (first: cell {int(flat[0])}); repair the mesh")
    groups = _physical_groups(mesh)
    try:
        disc = Discretisation.from_nodes(nodes, triangles, kind="mesh", description={
            "kind": "mesh", "file": str(path), "groups": sorted(groups)})
    except ApproximationError as exc:
        raise ConfigError(f"geometry.file: mesh {path.name!r}: {exc}") from exc
    node_groups, edge_groups = {}, {}
    boundary = np.sort(disc.boundary_edges, axis=1)
    boundary_key = boundary[:, 0] * len(nodes) + boundary[:, 1]
    for name, cells in groups.items():
        ids = renumber[np.concatenate([c.ravel() for _, c in cells])]
        node_groups[name] = np.unique(ids[ids >= 0])
        lines = [renumber[c[:, :2]] for kind, c in cells if kind in _LINES]
        if lines:
            lines = np.sort(np.concatenate(lines), axis=1)
            lines = lines[(lines >= 0).all(axis=1)]
            key = lines[:, 0] * len(nodes) + lines[:, 1]
            edge_groups[name] = np.flatnonzero(np.isin(boundary_key, key))
    return attrs.evolve(disc, node_groups=node_groups, edge_groups=edge_groups)


def _physical_groups(mesh) -> dict[str, list[tuple[str, np.ndarray]]]:
    """``name -> [(cell type, connectivity), ...]`` from gmsh physical tags and ``cell_sets``."""
    groups: dict[str, list] = {}
    physical = mesh.cell_data.get("gmsh:physical")
    if physical is not None:
        for name, value in (mesh.field_data or {}).items():
            value = np.atleast_1d(value)
            if len(value) < 2:
                continue
            tag, dim = int(value[0]), int(value[1])
            for block, tags in zip(mesh.cells, physical):
                if _DIMENSION.get(block.type) == dim:
                    cells = np.asarray(block.data)[np.asarray(tags) == tag]
                    if len(cells):
                        groups.setdefault(name, []).append((block.type, cells))
    for name, per_block in (mesh.cell_sets or {}).items():
        if name.startswith("gmsh:"):
            continue
        for block, index in zip(mesh.cells, per_block):
            if index is not None and len(index):
                groups.setdefault(name, []).append((block.type, np.asarray(block.data)[index]))
    return groups
