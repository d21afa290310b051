"""The discretisation: nodes, background triangles and boundary, built once per problem.

Approximants are built from it; integrators place quadrature points on its triangles; boundary
regions select its nodes and boundary edges.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import attrs
import numpy as np
from scipy.spatial import Delaunay

from ..errors import ApproximationError


def _frozen_array(dtype):
    def convert(value):
        out = np.ascontiguousarray(value, dtype=dtype)
        out.setflags(write=False)
        return out
    return convert


def signed_triangle_areas(vertices: np.ndarray) -> np.ndarray:
    """Signed areas ``(...,)`` of triangles with vertices ``(..., 3, 2)``: positive for a
    counter-clockwise triangle, negative for a clockwise one, zero for a degenerate one.

    >>> signed_triangle_areas(np.array([[[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]],
    ...                                 [[0.0, 0.0], [0.0, 1.0], [2.0, 0.0]]]))
    array([ 1., -1.])
    """
    e1, e2 = vertices[..., 1, :] - vertices[..., 0, :], vertices[..., 2, :] - vertices[..., 0, :]
    return 0.5 * (e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0])


@attrs.frozen(eq=False)
class Discretisation:
    """Nodes and background mesh of a plane domain.

    Attributes
    ----------
    nodes : (N, 2) float
    triangles : (M, 3) int, counter-clockwise vertex indices into ``nodes``
    boundary_edges : (B, 2) int, node pairs oriented with the domain on their left
    kind : str, geometry kind ("rectangle", "polygon", "annulus", "mesh", "points")
    grid_shape : (nx, ny) or None; when set, ``nodes`` is a rectangular grid ordered x fastest
    node_groups : named node sets (mesh physical groups)
    edge_groups : named boundary-edge sets (indices into ``boundary_edges``)
    cell_groups : named triangle sets (indices into ``triangles``: mesh surface groups)
    contains : callable ``(n, 2) -> (n,) bool``, the exact domain (None: the triangles' union)
    surface : (N, 3) float or None; a curved reference (a 3-D triangle mesh): the nodes' positions
        in space, ``nodes`` then being a plane chart of the same triangles
        (:mod:`tensionfield.problem.surfaces`)
    midside : (M, 3, 3) float or None; with ``surface``, the positions in space of the midpoints
        of each triangle's local edges ``(0, 1), (1, 2), (2, 0)`` (a ``triangle6`` mesh's
        mid-edge nodes: the isoparametric P2 geometry); None: the chords' midpoints
    """

    nodes: np.ndarray = attrs.field(converter=_frozen_array(float))
    triangles: np.ndarray = attrs.field(converter=_frozen_array(np.int64))
    boundary_edges: np.ndarray = attrs.field(converter=_frozen_array(np.int64))
    kind: str = "points"
    grid_shape: tuple[int, int] | None = None
    node_groups: Mapping[str, np.ndarray] = attrs.field(factory=dict)
    edge_groups: Mapping[str, np.ndarray] = attrs.field(factory=dict)
    cell_groups: Mapping[str, np.ndarray] = attrs.field(factory=dict)
    contains: Callable[[np.ndarray], np.ndarray] | None = None
    description: Mapping = attrs.field(factory=dict)
    surface: np.ndarray | None = attrs.field(default=None, converter=attrs.converters.optional(
        _frozen_array(float)))
    midside: np.ndarray | None = attrs.field(default=None, converter=attrs.converters.optional(
        _frozen_array(float)))

    @property
    def curved_reference(self) -> bool:
        """True for a curved reference (a 3-D triangle mesh): :attr:`surface` is set."""
        return self.surface is not None

    @property
    def positions(self) -> np.ndarray:
        """The nodes' reference positions: ``surface (N, 3)`` on a curved reference, else
        ``nodes (N, 2)``."""
        return self.nodes if self.surface is None else self.surface

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def bounds(self) -> np.ndarray:
        """``[[xmin, ymin], [xmax, ymax]]`` of the nodes."""
        return np.array([self.nodes.min(axis=0), self.nodes.max(axis=0)])

    def cell_vertices(self) -> np.ndarray:
        """``(M, 3, 2)`` vertex coordinates of the background triangles."""
        return self.nodes[self.triangles]

    def cell_areas(self) -> np.ndarray:
        """``(M,)`` signed areas of the background triangles (positive: counter-clockwise)."""
        return signed_triangle_areas(self.cell_vertices())

    @property
    def curved(self) -> bool:
        """True where the exact domain has curved boundaries (its ``contains`` says so)."""
        return bool(getattr(self.contains, "curved", False))

    def boundary_edge_midpoints(self, edges: np.ndarray | None = None) -> np.ndarray:
        """``(B, 2)``: the midpoint of the exact boundary between the nodes of each boundary
        edge (rows of :attr:`boundary_edges`, all by default): on the arc for a curved
        boundary, the chord's midpoint otherwise."""
        pairs = self.boundary_edges if edges is None else self.boundary_edges[edges]
        a, b = self.nodes[pairs[:, 0]], self.nodes[pairs[:, 1]]
        if not self.curved or len(pairs) == 0:
            return 0.5 * (a + b)
        return np.asarray(self.contains.boundary_midpoint(a, b), dtype=float).reshape(-1, 2)

    def sample_points(self) -> np.ndarray:
        """Points that probe the whole domain: nodes, cell centroids, cell edge midpoints."""
        v = self.cell_vertices()
        mids = 0.5 * (v + np.roll(v, -1, axis=1)).reshape(-1, 2)
        return np.concatenate([self.nodes, v.mean(axis=1), mids])

    def mean_spacing(self) -> float:
        """A characteristic nodal spacing: the square root of the area per node."""
        return float(np.sqrt(self.cell_areas().sum() / self.n_nodes))

    @classmethod
    def from_nodes(cls, nodes: np.ndarray, triangles: np.ndarray | None = None,
                   contains: Callable[[np.ndarray], np.ndarray] | None = None, **kwargs
                   ) -> "Discretisation":
        """Build from nodes and optional triangles (default: Delaunay of the nodes, restricted to
        ``contains`` by the cell centroids)."""
        nodes = np.asarray(nodes, dtype=float)
        check_distinct_nodes(nodes)
        if triangles is None:
            triangles = delaunay_triangles(nodes, contains)
        triangles = orient_counter_clockwise(nodes, np.asarray(triangles, dtype=np.int64))
        return cls(nodes=nodes, triangles=triangles,
                   boundary_edges=boundary_edges_of(triangles), contains=contains, **kwargs)


def check_distinct_nodes(nodes: np.ndarray, tolerance: float = 1e-9) -> None:
    """Raise if two nodes coincide (within ``tolerance`` times the domain size)."""
    from scipy.spatial import cKDTree

    size = float(np.ptp(nodes, axis=0).max()) if len(nodes) else 1.0
    pairs = cKDTree(nodes).query_pairs(tolerance * max(size, 1e-300), output_type="ndarray")
    if len(pairs):
        i, j = pairs[0]
        raise ApproximationError(
            f"nodes {i} and {j} coincide at {nodes[i].tolist()} ({len(pairs)} coincident pair(s)); "
            f"remove duplicate nodes")


def delaunay_triangles(nodes: np.ndarray, contains=None) -> np.ndarray:
    """Delaunay triangles of the nodes, dropping those whose centroid lies outside the domain and
    those of (numerically) zero area.

    Where nodes are cocircular (a lattice: every square's four corners) the Delaunay
    triangulation is not unique, and Qhull's choice follows the coordinates' last bits: a
    problem translated from the origin or given in other units would get other diagonals,
    another mesh and another answer.  Qhull is therefore given the nodes relative to their
    bounding box, snapped to ``2⁻³²`` of its size (exactly: a power of two), so that round-off
    in the nodes' positions does not reach the connectivity; the nodes themselves are kept."""
    local = nodes
    if len(nodes):
        lo, size = nodes.min(axis=0), float(np.ptp(nodes, axis=0).max()) or 1.0
        local = np.round((nodes - lo) / size * 2.0**32) / 2.0**32
    tri = Delaunay(local)
    if len(getattr(tri, "coplanar", [])):
        tri = Delaunay(local, qhull_options="QJ")
    simplices = tri.simplices.astype(np.int64)
    v = nodes[simplices]
    area = np.abs(signed_triangle_areas(v))
    keep = area > 1e-10 * np.median(area)
    if contains is not None:
        keep &= contains(v.mean(axis=1))
    return simplices[keep]


def orient_counter_clockwise(nodes: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    flip = signed_triangle_areas(nodes[triangles]) < 0
    out = triangles.copy()
    out[flip, 1], out[flip, 2] = triangles[flip, 2], triangles[flip, 1]
    return out


def boundary_edges_of(triangles: np.ndarray) -> np.ndarray:
    """Edges used by exactly one triangle, oriented as in that (counter-clockwise) triangle."""
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    n = int(triangles.max()) + 1 if len(triangles) else 1
    key = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    return edges[counts[inverse] == 1]
