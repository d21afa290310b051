"""The minimum support ``a_min``: the smallest window radius giving invertible moment matrices.

For a uniform radius ``a`` the moment matrix ``M(x) = sum_i H H^T phi`` at ``x`` is invertible iff
the nodes strictly inside the disc of radius ``a`` about ``x`` are unisolvent for the complete
polynomials of the degree.  So at each sample point the critical radius is the distance of the
``k``-th nearest node, ``k`` the smallest count whose nearest nodes are unisolvent; ``a_min`` is the
largest critical radius over the samples, times ``1 + MARGIN`` so that the farthest needed node
carries a usable window weight (``(MARGIN / (1 + MARGIN))^4 ≈ 1e-5`` for the quartic window).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import ApproximationError
from .monomials import basis_size, monomials

MARGIN = 0.05
#: relative singular-value threshold for unisolvence of the scaled Vandermonde matrix
UNISOLVENCE_TOL = 1e-6


def critical_radii(tree: cKDTree, samples: np.ndarray, degree: int) -> np.ndarray:
    """Per sample point, the radius beyond which its moment matrix of ``degree`` is invertible."""
    nodes = tree.data
    m = basis_size(degree)
    n_nodes = len(nodes)
    if n_nodes < m:
        raise ApproximationError(
            f"degree {degree} needs at least {m} nodes, the discretisation has {n_nodes}; "
            f"use more nodes or a lower degree")
    samples = np.asarray(samples, dtype=float)
    radii = np.full(len(samples), np.nan)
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
            todo, dist, idx = todo[~good], dist[~good], idx[~good]
        if kk == n_nodes and todo.size:
            raise ApproximationError(
                f"the nodes cannot reproduce polynomials of degree {degree} near "
                f"{samples[todo[0]].tolist()} (they are collinear or too few); "
                f"use a lower degree or more nodes")
        k = 2 * kk
    return radii


def minimum_support(tree: cKDTree, samples: np.ndarray, degree: int) -> float:
    """``a_min`` over the sample points (see module docstring)."""
    return float(np.max(critical_radii(tree, samples, degree)) * (1.0 + MARGIN))
