"""Triangle meshes read with meshio (any format it reads), with their physical groups."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import attrs
import meshio
import numpy as np

from ..discretisation.nodes import Discretisation, signed_triangle_areas
from ..errors import ApproximationError, ConfigError
from .schema import shown

_TRIANGLES = ("triangle", "triangle6", "triangle7")
_LINES = ("line", "line3")
_DIMENSION = {"vertex": 0, "line": 1, "line3": 1, "triangle": 2, "triangle6": 2, "triangle7": 2,
              "quad": 2, "quad8": 2, "quad9": 2}


def read_mesh(path: Path | str, frame_axis=(1.0, 0.0, 0.0)) -> Discretisation:
    """A discretisation from a triangle mesh file (any meshio format).

    Nodes are the corner points of the ``triangle`` (and ``triangle6``) cells, renumbered in file
    order; other points are dropped.  Physical groups (gmsh ``field_data`` with
    ``gmsh:physical`` cell data, or ``cell_sets``) give ``node_groups[name]`` (the nodes of the
    group's cells) and, for groups with line cells, ``edge_groups[name]`` (the boundary edges that
    are lines of the group).

    A mesh whose points leave the x-y plane is a curved reference
    (:mod:`tensionfield.problem.surfaces`): ``surface`` holds the nodes' positions in space,
    ``nodes`` a plane chart of the triangles, ``midside`` the mid-edge nodes of ``triangle6``
    cells (chord midpoints for ``triangle`` cells), and ``frame_axis`` (recorded in the
    description) is the global axis the tangent frames are aligned with.
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"geometry.file: mesh file {shown(str(path))} not found; check the "
                          f"path (relative paths are resolved against the config file's folder)")
    if not path.is_file():
        kind = "a directory" if path.is_dir() else "not a regular file (a FIFO, device, ...)"
        raise ConfigError(f"geometry.file: {shown(str(path))} is {kind}; give the path of a "
                          f"mesh file")
    log = io.StringIO()
    try:   # meshio prints and raises many types (even SystemExit) for unreadable files
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            mesh = meshio.read(path)
    except (Exception, SystemExit):
        # the reason is not shown: meshio's messages quote the file's content (a mesh path that
        # is a link to another file would print that file's lines)
        raise ConfigError(f"geometry.file: cannot read mesh {shown(str(path))}: not a "
                          f"triangle mesh in a format meshio reads; give a gmsh .msh, "
                          f".vtu, ... file") from None
    points = np.asarray(mesh.points, float)
    if points.ndim != 2 or points.shape[1] < 2:
        raise ConfigError(f"geometry.file: mesh {path.name!r} has no 2-D points (point array of "
                          f"shape {points.shape}); export a plane mesh")
    if (bad := np.flatnonzero(~np.isfinite(points).all(axis=1))).size:
        raise ConfigError(f"geometry.file: mesh {path.name!r} has {bad.size} point(s) with a "
                          f"non-finite coordinate (first: point {int(bad[0])}, "
                          f"{points[bad[0]].tolist()}); repair the mesh")
    scale = float(np.ptp(points, axis=0).max()) if len(points) else 1.0
    curved = points.shape[1] > 2 and np.ptp(points[:, 2]) > 1e-9 * max(scale, 1e-300)
    blocks = [np.asarray(b.data)[:, :3] for b in mesh.cells if b.type in _TRIANGLES]
    if not blocks or not sum(map(len, blocks)):
        found = ", ".join(sorted({b.type for b in mesh.cells})) or "none"
        raise ConfigError(f"geometry.file: mesh {path.name!r} has no triangle cells (cell types "
                          f"found: {found}); export a triangle mesh")
    corners = np.concatenate(blocks).astype(np.int64)
    if (bad := np.flatnonzero(((corners < 0) | (corners >= len(points))).any(axis=1))).size:
        raise ConfigError(f"geometry.file: mesh {path.name!r}: triangle {int(bad[0])} refers to "
                          f"points {corners[bad[0]].tolist()} but the mesh has {len(points)} "
                          f"points (indices 0 to {len(points) - 1}); repair the mesh")
    from .geometry import memory_estimate, node_limit

    limit = node_limit()
    if len(points) > limit:
        raise ConfigError(f"geometry.file: mesh {path.name!r} has {len(points)} points, needing "
                          f"at least {memory_estimate(len(points))} of memory; this machine has "
                          f"room for {limit} nodes: use a coarser mesh")
    used, inverse = np.unique(corners, return_inverse=True)
    nodes, triangles = points[used, :2], inverse.reshape(corners.shape)
    renumber = np.full(len(points), -1, np.int64)
    renumber[used] = np.arange(len(used))
    groups = _physical_groups(mesh)
    if curved:
        return _curved_mesh(path, mesh, points[used, :3], triangles, renumber, groups,
                            frame_axis)
    twice_area = 2.0 * np.abs(signed_triangle_areas(nodes[triangles]))
    if (flat := np.flatnonzero(twice_area <= 1e-12 * scale**2)).size:
        raise ConfigError(f"geometry.file: mesh {path.name!r} has {flat.size} triangle(s) of zero "
                          f"area (first: cell {int(flat[0])}); repair the mesh")
    if (pair := overlapping_triangles(nodes, triangles)) is not None:
        raise ConfigError(f"geometry.file: mesh {path.name!r} has overlapping triangles (the "
                          f"centre of cell {pair[0]} lies inside cell {pair[1]}): pieces laid "
                          f"over one another are not one membrane; repair the mesh")
    try:
        disc = Discretisation.from_nodes(nodes, triangles, kind="mesh", description={
            "kind": "mesh", "file": str(path), "groups": sorted(groups)})
    except ApproximationError as exc:
        raise ConfigError(f"geometry.file: mesh {path.name!r}: {exc}") from exc
    return _with_groups(disc, groups, renumber)


def _with_groups(disc: Discretisation, groups: dict, renumber: np.ndarray) -> Discretisation:
    """``disc`` with the node, boundary-edge and triangle sets of the mesh's physical groups."""
    nodes = disc.nodes
    node_groups, edge_groups, cell_groups = {}, {}, {}
    cell_key = _triple_key(disc.triangles, len(nodes))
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
        faces = [renumber[c[:, :3]] for kind, c in cells if kind in _TRIANGLES]
        if faces:
            faces = np.concatenate(faces)
            faces = faces[(faces >= 0).all(axis=1)]
            cell_groups[name] = np.flatnonzero(np.isin(cell_key, _triple_key(faces, len(nodes))))
    return attrs.evolve(disc, node_groups=node_groups, edge_groups=edge_groups,
                        cell_groups=cell_groups)


def _triple_key(triangles: np.ndarray, n: int) -> np.ndarray:
    """One integer per triangle, the same for any order of its corners (``n`` nodes)."""
    t = np.sort(np.asarray(triangles, dtype=np.int64), axis=1)
    return (t[:, 0] * n + t[:, 1]) * n + t[:, 2]


def _curved_mesh(path: Path, mesh, surface: np.ndarray, triangles: np.ndarray,
                 renumber: np.ndarray, groups: dict, frame_axis) -> Discretisation:
    """The discretisation of a 3-D triangle mesh: chart, surface and mid-edge positions."""
    from ..discretisation.nodes import boundary_edges_of, check_distinct_nodes
    from .surfaces import check_orientation, surface_chart

    name = path.name
    e1, e2 = surface[triangles[:, 1]] - surface[triangles[:, 0]], \
        surface[triangles[:, 2]] - surface[triangles[:, 0]]
    twice_area = np.linalg.norm(np.cross(e1, e2), axis=1)
    scale = float(np.ptp(surface, axis=0).max())
    if (flat := np.flatnonzero(twice_area <= 1e-12 * scale**2)).size:
        raise ConfigError(f"geometry.file: mesh {name!r} has {flat.size} triangle(s) of zero "
                          f"area (first: cell {int(flat[0])}); repair the mesh")
    try:
        check_distinct_nodes(surface)
    except ApproximationError as exc:
        raise ConfigError(f"geometry.file: mesh {name!r}: {exc}") from exc
    check_orientation(triangles, name)
    boundary = boundary_edges_of(triangles)
    chart = surface_chart(surface, triangles, boundary, name)
    midside = 0.5 * (surface[triangles] + surface[np.roll(triangles, -1, axis=1)])
    points = np.asarray(mesh.points, float)
    at = 0
    for block in (b for b in mesh.cells if b.type in _TRIANGLES):
        data = np.asarray(block.data)
        if block.type != "triangle":           # triangle6/7: nodes 3-5 on edges 01, 12, 20
            midside[at:at + len(data)] = points[data[:, 3:6], :3]
        at += len(data)
    disc = Discretisation(nodes=chart, triangles=triangles, boundary_edges=boundary, kind="mesh",
                          description={"kind": "mesh", "file": str(path),
                                       "groups": sorted(groups), "curved": True,
                                       "frame_axis": [float(v) for v in frame_axis]},
                          surface=surface, midside=midside)
    if (disc.cell_areas() <= 0.0).any():
        raise ConfigError(f"geometry.file: mesh {name!r}: its plane chart folds over (the mesh "
                          f"is not a simple surface); repair the mesh")
    return _with_groups(disc, groups, renumber)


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


def overlapping_triangles(nodes: np.ndarray, triangles: np.ndarray) -> tuple[int, int] | None:
    """A pair ``(i, j)`` of triangles of which the centroid of ``i`` lies strictly inside ``j``,
    or None.  In a conforming mesh a centroid lies inside its own triangle only, so such a pair
    means pieces laid over one another (a duplicated or folded region).  Candidates come from a
    k-d tree of the centroids (``scipy.spatial.cKDTree``: for each triangle the centroids within
    its own largest centroid-to-vertex distance), tested by barycentric signs with a margin of a
    millionth of the triangle's size, so that a centroid on a shared edge is not an overlap.
    (Two overlapping triangles neither of whose centroids lies in the other, slivers crossing,
    are not found: a complete test would intersect every pair of edges.)"""
    from scipy.spatial import cKDTree

    if not len(triangles):
        return None
    corners = nodes[triangles]                                   # (m, 3, 2)
    centroids = corners.mean(axis=1)
    # each triangle's own reach (a graded mesh's fine triangles are not paired with everything
    # within a coarse one's size): the centroids within it are the candidates inside it
    reach = np.linalg.norm(corners - centroids[:, None, :], axis=2).max(axis=1)
    found = cKDTree(centroids).query_ball_point(centroids, reach)
    counts = np.fromiter(map(len, found), dtype=np.int64, count=len(found))
    j = np.repeat(np.arange(len(found)), counts)
    i = np.concatenate(found).astype(np.int64) if counts.sum() else np.zeros(0, np.int64)
    keep = i != j
    i, j = i[keep], j[keep]
    if not len(i):
        return None
    a, b, c = corners[j, 0], corners[j, 1], corners[j, 2]
    p = centroids[i]

    def cross(u, v):
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]

    area = cross(b - a, c - a)
    sign = np.sign(area)
    margin = 1e-6 * np.abs(area)
    inside = ((sign * cross(b - a, p - a) > margin) & (sign * cross(c - b, p - b) > margin)
              & (sign * cross(a - c, p - c) > margin))
    if not inside.any():
        return None
    k = int(np.flatnonzero(inside)[0])
    return int(i[k]), int(j[k])


def pieces(n_nodes: int, triangles: np.ndarray) -> np.ndarray:
    """The connected piece of each node (triangles sharing a node are connected;
    ``scipy.sparse.csgraph.connected_components``), ``(n_nodes,)`` labels from 0."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    t = np.asarray(triangles, dtype=np.int64)
    rows = np.concatenate([t[:, 0], t[:, 1], t[:, 2]])
    cols = np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    graph = sp.coo_array((np.ones(len(rows)), (rows, cols)), shape=(n_nodes, n_nodes))
    return connected_components(graph, directed=False)[1]

