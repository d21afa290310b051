"""The membrane's plane domain: ``[geometry]`` and ``[nodes]`` tables, nodes and background mesh.

Kinds (``geometry.kind``):

``rectangle``  ``size = [W, H]``, optional ``origin = [x0, y0]``;
``polygon``    ``vertices = [[x, y], ...]`` in order around the boundary, either way round (edge K
               runs from vertex K to K + 1 *as listed*; the orientation found is recorded in
               ``description["orientation"]``; a closing vertex equal to the first is dropped);
``annulus``    ``inner_radius``, ``outer_radius``, optional ``center = [x, y]``;
``disk``       ``radius``, optional ``center = [x, y]`` (its boundary: ``{boundary = "all"}``);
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

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import qmc

from ..discretisation.nodes import Discretisation, delaunay_triangles, signed_triangle_areas
from ..errors import ConfigError
from .domains import (AnnulusDomain, DiskDomain, PolygonDomain, polygon_vertices,  # noqa: F401
                      segment_distance)
from .meshes import read_mesh  # noqa: F401
from .bounds import check_geometry_scale, check_magnitude
from .schema import Param, Schema

__all__ = ["GEOMETRY_SCHEMAS", "NODES_SCHEMA", "KINDS", "LAYOUTS", "build_discretisation",
           "validate_geometry", "validate_geometry_tables", "read_mesh", "PolygonDomain",
           "AnnulusDomain", "DiskDomain", "polygon_vertices", "segment_distance",
           "check_positions", "estimated_nodes", "node_limit"]

KINDS = ("rectangle", "polygon", "annulus", "disk", "mesh")
LAYOUTS = ("grid", "scattered")
#: interior nodes keep ``MARGIN * spacing`` from the boundary and (scattered) from each other
MARGIN = 0.5
#: geometric tolerance relative to the domain size
TOLERANCE = 1e-8
#: largest number of nodes a [nodes] table may ask for, whatever the memory
MAX_NODES = 4_000_000
#: peak memory of a solve per node, for the node bound and the estimate of large jobs: the
#: 10^5-node moving-least-squares plate of studies/README peaked at 5.6 GB (56 kB per node); P2 and large
#: supports need more, so this is the least a job needs
BYTES_PER_NODE = 64 * 2**10
#: nodes from which check and run print their estimate
LARGE_JOB_NODES = 20_000
_MAX_SPLITS = 12
#: most vertices of a polygon (its simplicity test is quadratic in them)
MAX_POLYGON_VERTICES = 2000


def _pair(label: str, positive: bool = False):
    def check(value):
        ok = (len(value) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                      for v in value) and bool(np.all(np.isfinite(value))))
        if ok and (not positive or min(value) > 0):
            return None
        return f"must be two {'positive ' if positive else ''}numbers [{label}]"
    return check


def _axis(value):
    ok = (len(value) == 3 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                  for v in value) and bool(np.all(np.isfinite(value)))
          and float(np.linalg.norm(value)) > 0.0)
    return None if ok else "must be three numbers [ax, ay, az], not all zero"


def _check_vertices(value):
    point = _pair("x, y")
    if not all(isinstance(v, (list, tuple)) and point(v) is None for v in value):
        return "must be a list of [x, y] pairs of numbers"
    if len(value) < 3:
        return "must list at least 3 vertices [[x, y], ...]"
    if len(value) > MAX_POLYGON_VERTICES:
        return (f"must list at most {MAX_POLYGON_VERTICES} vertices ({len(value)} given; the "
                f"simplicity test compares every pair of edges): simplify the outline, or mesh "
                f"it and give geometry.kind = \"mesh\"")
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
    "disk": Schema((
        _KIND,
        Param("radius", float, doc="radius", minimum=0.0, exclusive_minimum=True),
        Param("center", _ARRAY, [0.0, 0.0], "centre [x, y]", check=_pair("x, y")))),
    "mesh": Schema((
        _KIND,
        Param("file", str, doc="mesh file in any meshio format (gmsh .msh, .vtu, ...)"),
        Param("frame_axis", _ARRAY, [1.0, 0.0, 0.0], "a 3-D mesh (curved reference): the "
              "global axis whose projection on the surface is the local direction 1 of "
              "stresses, strains and ray angles", check=_axis))),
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
    check_geometry_scale(table)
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
    if table["spacing"] is not None:
        check_magnitude("nodes.spacing", table["spacing"])
    domain, _ = _domain(geo)
    _resolve_spacing(table, domain, geo["kind"])
    return geo, table


def mesh_path(geometry: Mapping, base_dir: Path | None = None) -> Path | None:
    """The mesh file a ``[geometry]`` table of kind ``mesh`` reads (relative to ``base_dir``,
    default the current folder), or ``None`` for another kind."""
    if geometry.get("kind") != "mesh" or not isinstance(geometry.get("file"), str):
        return None
    path = Path(geometry["file"]).expanduser()
    if not path.is_absolute():
        path = Path(base_dir if base_dir is not None else Path.cwd()) / path
    return path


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
        return read_mesh(mesh_path(geo, base_dir), geo["frame_axis"])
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


def check_positions(geometry: Mapping, positions: Mapping[str, object],
                    discretisation: Discretisation | None = None) -> None:
    """Refuse any position outside the domain: ``positions`` maps a config key (``"load.point[0]
    .at"``) to ``[x, y]``.

    Every basis is defined on the domain only (a moving least-squares fit outside it
    extrapolates silently), so a point load or probe must lie in it, on the boundary included
    (to :data:`TOLERANCE` of the domain's size).  The exact domain of a ``rectangle``,
    ``polygon``, ``annulus`` or ``disk`` is tested from the validated ``[geometry]`` table alone; a mesh is
    tested against its triangles, so needs the ``discretisation`` (without it a mesh's positions
    are not tested).

    >>> check_positions({"kind": "rectangle", "size": [2.0, 1.0], "origin": [0.0, 0.0]},
    ...                 {"output.probes[0].at": [3.0, 0.5]})
    Traceback (most recent call last):
    ...
    tensionfield.errors.ConfigError: output.probes[0].at = [3.0, 0.5] lies outside the rectangle, 1 from its boundary; give a position in the domain (its bounding box is [0, 2] x [0, 1])
    """
    keys = [k for k, v in positions.items() if not callable(v)]
    if not keys:
        return
    if geometry["kind"] == "mesh" and discretisation is None:
        return   # a mesh's positions are tested against its triangles (plane or curved)
    curved = discretisation is not None and discretisation.curved_reference
    for key in keys:
        if (len(positions[key]) == 3) != curved:
            raise ConfigError(f"{key} = {list(positions[key])}: give "
                              + ("a point of the curved reference surface, [x, y, z]" if curved
                                 else "a position in the plane of the reference, [x, y]"))
    if curved:
        from .surfaces import chart_positions

        chart_positions(discretisation.surface, discretisation.triangles, discretisation.nodes,
                        [positions[k] for k in keys], keys)
        return
    points = np.array([positions[k] for k in keys], dtype=float).reshape(-1, 2)
    if geometry["kind"] == "mesh":
        if discretisation is None:
            return
        inside, distance = _in_triangles(discretisation, points)
        lo, hi = discretisation.bounds
    else:
        domain, _ = _domain(geometry)
        inside, distance = domain(points), domain.boundary_distance(points)
        lo, hi = domain.bounds
    if inside.all():
        return
    k = int(np.flatnonzero(~inside)[0])
    raise ConfigError(f"{keys[k]} = {points[k].tolist()} lies outside the {geometry['kind']}, "
                      f"{distance[k]:.4g} from its boundary; give a position in the domain (its "
                      f"bounding box is [{lo[0]:g}, {hi[0]:g}] x [{lo[1]:g}, {hi[1]:g}])")


def _in_triangles(disc: Discretisation, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whether each point lies in a triangle of the mesh (to :data:`TOLERANCE` of its size), and
    its distance to the mesh's boundary edges."""
    size = float(np.ptp(disc.nodes, axis=0).max())
    v = disc.cell_vertices()
    e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    det = 2.0 * signed_triangle_areas(v)
    boundary = disc.nodes[disc.boundary_edges]
    distance = segment_distance(points, boundary[:, 0], boundary[:, 1])
    inside = distance <= TOLERANCE * size
    for k in np.flatnonzero(~inside):
        r = points[k] - v[:, 0]
        a = (r[:, 0] * e2[:, 1] - r[:, 1] * e2[:, 0]) / det
        b = (e1[:, 0] * r[:, 1] - e1[:, 1] * r[:, 0]) / det
        inside[k] = bool(np.any((a >= 0) & (b >= 0) & (a + b <= 1)))
    return inside, distance


def _domain(geo: dict):
    kind = geo["kind"]
    if kind == "rectangle":
        (w, h), (x0, y0) = geo["size"], geo["origin"]
        vertices = np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]], float)
        description = {"size": [float(w), float(h)], "origin": [float(x0), float(y0)]}
    elif kind == "polygon":
        vertices, orientation = polygon_vertices(geo["vertices"], "geometry.vertices")
        description = {"vertices": vertices.tolist(), "orientation": orientation}
    elif kind == "disk":
        center = np.asarray(geo["center"], float)
        domain = DiskDomain(center, geo["radius"], TOLERANCE * 2 * geo["radius"])
        return domain, {"kind": kind, "radius": geo["radius"], "center": center.tolist()}
    else:
        center = np.asarray(geo["center"], float)
        domain = AnnulusDomain(center, geo["inner_radius"], geo["outer_radius"],
                               TOLERANCE * 2 * geo["outer_radius"])
        return domain, {"kind": kind, "inner_radius": geo["inner_radius"],
                        "outer_radius": geo["outer_radius"], "center": center.tolist()}
    size = float(np.ptp(vertices, axis=0).max())
    return PolygonDomain(vertices, TOLERANCE * size), {"kind": kind, **description}


def physical_memory() -> int:
    """Bytes of physical memory (``MemTotal`` of ``/proc/meminfo``, else ``sysconf``).

    The node bound uses the machine's memory, not what happens to be free at the moment: a
    job that fits must not be refused because another one runs beside it.
    """
    import os

    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (OSError, ValueError, AttributeError):
        return 8 * 2**30


def node_limit() -> int:
    """Most nodes a job may have here: :data:`MAX_NODES`, or fewer where the machine's memory
    holds fewer at :data:`BYTES_PER_NODE`."""
    return int(min(MAX_NODES, physical_memory() // BYTES_PER_NODE))


def memory_estimate(n_nodes: float) -> str:
    """The least peak memory of a job with ``n_nodes`` nodes, as text (``"1.3 GB"``).

    >>> memory_estimate(100_000)
    '6.6 GB'
    """
    return f"{n_nodes * BYTES_PER_NODE / 1e9:.2g} GB"


def estimated_nodes(geometry: Mapping, nodes: Mapping) -> float | None:
    """Number of nodes the validated ``[geometry]`` and ``[nodes]`` tables give (None for a
    mesh), from the domain's area and perimeter, before anything is built."""
    if geometry["kind"] == "mesh":
        return None
    domain, _ = _domain(geometry)
    spacing = _resolve_spacing(nodes, domain, geometry["kind"])
    return _node_estimate(domain, spacing)


def _node_estimate(domain, spacing: float) -> float:
    """Nodes of a layout at ``spacing``: area / s^2 + perimeter / (2 s) + 1."""
    return domain.area / spacing / spacing + 0.5 * domain.perimeter / spacing + 1.0


def _resolve_spacing(table: dict, domain, kind: str) -> float:
    spacing, count = table["spacing"], table["count"]
    if spacing is not None and count is not None:
        raise ConfigError("give nodes.spacing or nodes.count, not both")
    area, half_perimeter, width = domain.area, 0.5 * domain.perimeter, domain.width

    def estimate(s):
        return _node_estimate(domain, s)

    def spacing_for(n):  # the spacing whose estimate is n nodes
        return float(2 * area / (np.sqrt(half_perimeter**2 + 4 * area * (n - 1))
                                 - half_perimeter))

    if count is not None:
        spacing = spacing_for(count)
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
    limit = node_limit()
    with np.errstate(all="ignore"):
        n_estimate, least = estimate(spacing), spacing_for(limit)
    if not n_estimate <= limit:
        change = (f"use nodes.count <= {limit}" if count is not None else
                  f"use nodes.spacing >= {least:.4g}" if np.isfinite(least) and least > 0 else
                  "use a larger nodes.spacing")
        about = (f"about {n_estimate:.3g} nodes, needing at least {memory_estimate(n_estimate)}"
                 f" of memory" if np.isfinite(n_estimate) else "more than 1e308 nodes")
        raise ConfigError(
            f"nodes.{'count' if count is not None else 'spacing'} = "
            f"{count if count is not None else format(spacing, 'g')} would create {about}"
            f" ({BYTES_PER_NODE // 2**10} kB per node); this machine has "
            f"{physical_memory() / 1e9:.3g} GB of memory, enough for {limit} nodes: {change}")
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
