"""Minimum supports: the smallest window radii giving invertible moment matrices.

The moment matrix ``M(x) = sum_i H H^T phi_i`` at ``x`` is invertible iff the nodes whose window
covers ``x`` (``|x - x_i| < a_i``) are unisolvent for the complete polynomials of the degree.  At
each sample point ``x`` the *critical radius* ``r(x)`` is the distance of the ``k``-th nearest node,
``k`` the smallest count whose nearest nodes (the *critical set* of ``x``) are unisolvent.

* Uniform radius (:func:`minimum_support`): ``a > r(x)`` covers the critical set of every sample,
  so ``a_min = (1 + MARGIN) max_x r(x)``.
* Radius per node (:func:`minimum_support_per_node`): if every node ``I`` of the critical set of
  ``x`` has ``a_I > |x - x_I|`` (in particular if ``a_I > r(x)``), those nodes all cover ``x``
  and ``M(x)`` is invertible.  Hence ``a_min_I = (1 + MARGIN) max |s - x_I|`` over the samples
  ``s`` whose critical set contains ``I`` makes every moment matrix *at the samples*
  invertible.  (The distance of ``I`` itself, not ``r(s)``, the farthest member's: a sharper
  form of the same bound, some 8 % fewer neighbours.)

Between samples.  The uniform bound has slack away from its worst sample; the per-node one has
none: at ``support = 1`` some 1 % of random points had singular moment matrices (degree 1,
scattered nodes).  So each sample ``s`` also carries a *cover distance* ``d_s`` such that every
point of the triangles lies within ``d_s`` of some sample, and

    ``a_min_I = (1 + MARGIN) max { |s - x_I| + d_s : I in the critical set of s }``:

a point ``x`` with ``|x - s| <= d_s`` has ``|x - x_I| <= |s - x_I| + d_s < a_I`` for every
``I`` of that set, so ``M(x)`` is invertible everywhere in the triangles.  The samples of
:func:`sample_cover` are a lattice on each triangle (nodes, points on the edges, interior points)
with ``d = L / (level sqrt 3)``, ``L`` the triangle's longest edge.

Ceiling.  Where that bound exceeds the uniform ``a_min`` (at the nodes needed by the worst
samples, by up to ``d / r``, 10–30 %), :func:`minimum_supports` keeps ``a_min``: per-node windows
are then never wider than uniform ones, and ``max a_min_I = a_min``.  The proof then holds at the
other nodes only; at those capped, the radius is the uniform one, whose slack (it is wider than
needed almost everywhere) has left no singular matrix at any of tens of thousands of random
points in the tests, while the bound without cover distances (``|s - x_I|`` alone, or ``r(s)``)
left 0.1–5 % of them singular at ``support = 1``, degree 1.

A node in the critical set of no sample, or of its own position only (degree 0, where a node's
position needs itself alone, at radius zero), keeps a window reaching its nearest other node.

``1 + MARGIN`` makes the farthest needed node carry a usable window weight
(``(MARGIN / (1 + MARGIN))^4 ≈ 1e-5`` for the quartic window).
"""

from __future__ import annotations

import attrs
import numpy as np
from scipy.spatial import cKDTree

from ...errors import ApproximationError
from .monomials import basis_size, monomials

MARGIN = 0.05
#: subdivision level of the triangles' sample lattice (cover ``L / (level sqrt 3)``): 3 takes
#: a third off the cover distance of level 2 (nodes and midpoints) for some 1.5x the samples of
#: ``Discretisation.sample_points``; each further level adds fewer neighbours' worth
COVER_LEVEL = 3
#: relative singular-value threshold for unisolvence of the scaled Vandermonde matrix
UNISOLVENCE_TOL = 1e-6


@attrs.frozen(eq=False)
class CriticalSets:
    """The critical radii of ``n`` samples and their critical sets, as membership pairs.

    ``radii[q]`` is the critical radius of sample ``q``; the critical set of sample ``q`` is
    ``members[sample == q]`` (node indices, nearest first).  ``sample`` and ``members`` have one
    entry per (sample, member) pair, grouped by the order in which the samples were resolved.
    """

    radii: np.ndarray
    sample: np.ndarray
    members: np.ndarray

    def of(self, q: int) -> np.ndarray:
        """The critical set of sample ``q`` (node indices)."""
        return self.members[self.sample == q]


def critical_sets(tree: cKDTree, samples: np.ndarray, degree: int) -> CriticalSets:
    """Per sample point, the critical radius and the critical nearest set (see module docstring).

    Parameters
    ----------
    tree : cKDTree
        of the nodes
    samples : (n, 2) array
        points probing the domain
    degree : int
        complete polynomial degree

    Raises
    ------
    ApproximationError
        where no number of nearest nodes is unisolvent (too few or collinear nodes)
    """
    nodes = tree.data
    m = basis_size(degree)
    n_nodes = len(nodes)
    if n_nodes < m:
        raise ApproximationError(
            f"degree {degree} needs at least {m} nodes, the discretisation has {n_nodes}; "
            f"use more nodes or a lower degree")
    samples = np.asarray(samples, dtype=float).reshape(-1, 2)
    radii = np.full(len(samples), np.nan)
    pair_samples, pair_members = [], []
    todo = np.arange(len(samples))
    k = m
    while todo.size:
        kk = min(max(k, m), n_nodes)
        dist, idx = tree.query(samples[todo], k=kk)
        dist = dist.reshape(len(todo), kk)
        idx = idx.reshape(len(todo), kk)
        # test the smallest unisolvent prefix: prefixes of length m..kk, vectorised over points
        for length in range(m if k == m else k // 2 + 1, kk + 1):
            if not todo.size:
                break
            scale = np.maximum(dist[:, length - 1], 1e-300)[:, None, None]
            z = (nodes[idx[:, :length]] - samples[todo][:, None, :]) / scale
            vander = monomials(z, degree)                      # (n, length, m)
            sv = np.linalg.svd(vander, compute_uv=False)       # (n, m)
            good = sv[:, -1] > UNISOLVENCE_TOL * sv[:, 0]
            radii[todo[good]] = dist[good, length - 1]
            pair_samples.append(np.repeat(todo[good], length))
            pair_members.append(idx[good, :length].ravel())
            todo, dist, idx = todo[~good], dist[~good], idx[~good]
        if kk == n_nodes and todo.size:
            raise ApproximationError(
                f"the nodes cannot reproduce polynomials of degree {degree} near "
                f"{samples[todo[0]].tolist()} (they are collinear or too few); "
                f"use a lower degree or more nodes")
        k = 2 * kk
    empty = np.zeros(0, dtype=np.int64)
    return CriticalSets(radii, np.concatenate(pair_samples or [empty]).astype(np.int64),
                        np.concatenate(pair_members or [empty]).astype(np.int64))


def critical_radii(tree: cKDTree, samples: np.ndarray, degree: int) -> np.ndarray:
    """Per sample point, the radius beyond which its moment matrix of ``degree`` is invertible
    (for a uniform radius; :func:`critical_sets` also gives the nodes that need it)."""
    return critical_sets(tree, samples, degree).radii


def minimum_support(tree: cKDTree, samples: np.ndarray, degree: int) -> float:
    """``a_min`` over the sample points, for a radius uniform over the nodes."""
    return float(np.max(critical_radii(tree, samples, degree)) * (1.0 + MARGIN))


def minimum_supports(tree: cKDTree, nodes: np.ndarray, triangles: np.ndarray, degree: int
                     ) -> tuple[float, np.ndarray]:
    """``(a_min, a_min_I)``: the uniform minimum support over the sample points and the
    per-node ones over the :func:`sample_cover` of the triangles, capped at ``a_min`` (see
    module docstring); one search of critical sets for both.

    Parameters
    ----------
    tree : cKDTree
        of ``nodes``
    nodes : (N, 2) array
    triangles : (T, 3) int array
        the background triangles
    degree : int
        complete polynomial degree
    """
    samples = sample_cover(nodes, triangles)
    sets = critical_sets(tree, samples.points, degree)
    a_min = float(np.max(sets.radii[samples.probes]) * (1.0 + MARGIN))
    per_node = minimum_support_per_node(tree, samples.points, degree, samples.cover, sets)
    return a_min, np.minimum(per_node, a_min)


def minimum_support_per_node(tree: cKDTree, samples: np.ndarray, degree: int,
                             cover: np.ndarray | None = None,
                             sets: CriticalSets | None = None) -> np.ndarray:
    """``a_min_I`` ``(N,)``: the window radius node ``I`` needs (see module docstring).

    Parameters
    ----------
    tree : cKDTree
        of the nodes
    samples : (n, 2) array
        points probing the domain; they should include the nodes
    degree : int
        complete polynomial degree
    cover : (n,) array, optional
        the cover distance ``d_s`` of each sample (:attr:`SampleCover.cover`); default zero:
        the moment matrices are invertible at the samples themselves
    sets : CriticalSets, optional
        :func:`critical_sets` of the samples, if already computed

    >>> x, y = np.meshgrid(np.arange(4.0), np.arange(4.0))
    >>> nodes = np.column_stack([x.ravel(), y.ravel()])
    >>> a = minimum_support_per_node(cKDTree(nodes), nodes, 1)
    >>> bool(np.all(a <= 1.05 + 1e-12) and np.all(a > 0.0))
    True
    """
    samples = np.asarray(samples, dtype=float).reshape(-1, 2)
    if sets is None:
        sets = critical_sets(tree, samples, degree)
    offsets = samples[sets.sample] - tree.data[sets.members]
    needed = np.sqrt(np.einsum("ij,ij->i", offsets, offsets))        # |s - x_I| <= r(s)
    if cover is not None:
        needed += np.asarray(cover, dtype=float)[sets.sample]
    out = np.zeros(tree.n)
    np.maximum.at(out, sets.members, needed)
    unused = ~(out > 0.0)
    if unused.any():
        # in no critical set, or only at its own position (degree 0): reach the nearest other
        # node, so that the window is not empty
        widest = np.max(needed, initial=0.0)
        nearest = tree.query(tree.data[unused], k=2)[0][:, 1]
        out[unused] = np.where(nearest > 0.0, np.minimum(nearest, widest), widest)
    return out * (1.0 + MARGIN)


@attrs.frozen(eq=False)
class SampleCover:
    """Sample points covering the background triangles.

    ``points`` ``(n, 2)``; ``cover[s]``: every point of the triangles lies within ``cover[s]`` of
    some sample ``s``; ``probes`` marks the points of
    :meth:`~tensionfield.discretisation.nodes.Discretisation.sample_points` (nodes, centroids, edge
    midpoints, each once), over which the uniform ``a_min`` is taken.
    """

    points: np.ndarray
    cover: np.ndarray
    probes: np.ndarray


def sample_cover(nodes: np.ndarray, triangles: np.ndarray, level: int = COVER_LEVEL
                 ) -> SampleCover:
    """The nodes, centroids and edge midpoints, plus the lattice of ``level`` on every triangle.

    Each triangle of longest edge ``L`` is divided into ``level**2`` similar triangles of edges
    ``L / level``; their vertices (the nodes, ``level - 1`` points on each edge, the interior
    lattice points; each once) cover it within ``L / (level sqrt 3)``, since every point of a
    triangle lies within ``longest edge / sqrt 3`` of one of its vertices.  A lattice point on
    several triangles carries the largest of their distances; the edge midpoints of odd levels
    are probes only (cover zero).

    >>> cover = sample_cover(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), np.array([[0, 1, 2]]))
    >>> len(cover.points), int(cover.probes.sum())
    (14, 7)
    """
    nodes = np.asarray(nodes, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    vertices = nodes[triangles]                                         # (T, 3, 2)
    sides = np.roll(vertices, -1, axis=1) - vertices
    reach = (np.sqrt(np.einsum("tei,tei->te", sides, sides)).max(axis=1, initial=0.0)
             / (level * np.sqrt(3.0)))                                  # (T,)
    node_cover = np.zeros(len(nodes))
    np.maximum.at(node_cover, triangles.ravel(), np.repeat(reach, 3))
    # unique edges (sorted node pairs), each with the larger reach of its triangles
    pairs = np.sort(np.stack([triangles, np.roll(triangles, -1, axis=1)], axis=-1), axis=-1)
    edges, edge_of = np.unique(pairs.reshape(-1, 2), axis=0, return_inverse=True)
    edge_cover = np.zeros(len(edges))
    np.maximum.at(edge_cover, edge_of.ravel(), np.repeat(reach, 3))
    first, second = nodes[edges[:, 0]], nodes[edges[:, 1]]
    midpoints = 0.5 * (first + second)
    t = np.arange(1, level) / level
    on_edges = (first[:, None] + t[None, :, None] * (second - first)[:, None]).reshape(-1, 2)
    # interior lattice points: barycentric (i, j, k) / level, all >= 1
    inner = np.array([(i, j, level - i - j) for i in range(1, level)
                      for j in range(1, level - i)], dtype=float).reshape(-1, 3) / level
    interior = np.einsum("lk,tkd->tld", inner, vertices).reshape(-1, 2)
    points = np.concatenate([nodes, vertices.mean(axis=1), midpoints, on_edges, interior])
    cover = np.concatenate([node_cover, np.zeros(len(triangles)),
                            edge_cover if level % 2 == 0 else np.zeros(len(edges)),
                            np.repeat(edge_cover, level - 1), np.repeat(reach, len(inner))])
    probes = np.zeros(len(points), dtype=bool)
    probes[:len(nodes) + len(triangles) + len(edges)] = True
    return SampleCover(points, cover, probes)
