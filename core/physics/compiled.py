"""Compiled (numba) assembly of the pointwise tangent into a fixed block pattern.

:meth:`tensionfield.physics.assembly.Assembler.tangent` forms ``K = Bᵀ (W A B)`` with scipy's
sparse product (the reference).  That product runs two passes (size, then values) through a
sparse accumulator for every row, and it is what a Newton iteration with wide mesh-free
supports spends its time on: the error-reproducing kernels' cubic reproduction keeps some 140
nodes per point on a sheared rectangle of 936 dofs, and the product took 87 % of the solve there
(0.88 s per tangent; docs/decisions.md, 2026-12-22, "Tangent assembly: the upper-block fill").
No sparse library offers "add dense element blocks into a known pattern" for arbitrary per-point
supports, so the loop is written here: the node-pair pattern is built once
(:func:`tensionfield.physics.assembly.node_pattern`), and each point adds its ``2 x 2`` blocks
``Σ_JL ∂_J Ψ_a A_iJkL ∂_L Ψ_b`` at positions found by one merge walk per row (each point's
support visited in ascending node order); for a tangent with the major symmetry only the
blocks on and above the diagonal (the caller mirrors them: 1.7x less work for mesh-free
supports, the same log entry).  ``studies/benchmarks/assembly.py`` measures it
against the reference; ``tests/test_assembly.py`` checks they agree.

Functions here call no compiled function of another module (numba's on-disk cache is keyed on
the source file of the function it holds).
"""

from __future__ import annotations

import numba
import numpy as np

jit = numba.njit(cache=True, error_model="numpy", boundscheck=False)


@jit
def tangent_blocks(indices, order, gradients, weights, weighted, indptr, columns, upper_start,
                   upper, out):
    """``out[p, i, k] += Σ_q Σ_JL G[q,a,J] W_q A[q,i,J,k,L] G[q,b,L]`` for every point ``q``
    and support pair ``(a, b)``, ``p`` the block of nodes ``(indices[q,a], indices[q,b])`` in
    the CSR node pattern ``(indptr, columns)`` (sorted columns; it must hold every pair).

    ``order[q]`` sorts ``indices[q]`` ascending; ``weighted`` is ``W_q A_q`` ``(n, 2,2,2,2)``;
    ``out`` ``(nnz blocks, 2, 2)``, zeroed by the caller.  ``upper``: only the blocks on and
    above the diagonal (``col >= row``; the caller mirrors them, for a tangent with the major
    symmetry ``A_iJkL = A_kLiJ``), each row's walk starting at ``upper_start[row]``, its first
    pattern entry with ``col >= row``.  Points of zero weight, and entries
    whose gradient is zero (padding; a gradient that vanishes at the point) as rows and as
    columns, are skipped: they add nothing, and the pattern holds no pair for them.  Returns
    the number of pairs not found in the pattern (zero unless the pattern is wrong; those add
    nothing).
    """
    n, k = indices.shape
    missing = 0
    ga = np.empty((k, 2, 2, 2))            # ga[a, i, kk, L] = Σ_J G[q,a,J] W A[q,i,J,kk,L]
    for q in range(n):
        if weights[q] == 0.0:
            continue
        for a in range(k):
            g0 = gradients[q, a, 0]
            g1 = gradients[q, a, 1]
            for i in range(2):
                for kk in range(2):
                    for L in range(2):
                        ga[a, i, kk, L] = (g0 * weighted[q, i, 0, kk, L]
                                           + g1 * weighted[q, i, 1, kk, L])
        for a in range(k):
            if gradients[q, a, 0] == 0.0 and gradients[q, a, 1] == 0.0:
                continue                      # padding, or a node whose gradient vanishes here
            row = indices[q, a]
            p = indptr[row]
            first = 0
            if upper:                        # the support's nodes from ``row`` on
                p = upper_start[row]
                while first < k and indices[q, order[q, first]] < row:
                    first += 1
            end = indptr[row + 1]
            for t in range(first, k):
                b = order[q, t]
                h0 = gradients[q, b, 0]
                h1 = gradients[q, b, 1]
                if h0 == 0.0 and h1 == 0.0:
                    continue
                col = indices[q, b]
                while p < end and columns[p] < col:
                    p += 1
                if p == end or columns[p] != col:
                    missing += 1            # not in the pattern: the caller raises
                    continue
                out[p, 0, 0] += ga[a, 0, 0, 0] * h0 + ga[a, 0, 0, 1] * h1
                out[p, 0, 1] += ga[a, 0, 1, 0] * h0 + ga[a, 0, 1, 1] * h1
                out[p, 1, 0] += ga[a, 1, 0, 0] * h0 + ga[a, 1, 0, 1] * h1
                out[p, 1, 1] += ga[a, 1, 1, 0] * h0 + ga[a, 1, 1, 1] * h1
    return missing


@jit
def cell_tangent_blocks(cell_ptr, cell_points, union_ptr, union_nodes, slots, gradients,
                        share, deformation_gradient, weighted_moduli, indptr, columns,
                        upper_start, upper, out):
    """``out[p] += Σ_c Ḡ_cᵀ (W_c ΔC_c) Ḡ_c`` in ``2 x 2`` node blocks: the cell coupling of
    :meth:`tensionfield.physics.assembly.Assembler.cell_strain_operator`, cell by cell.

    Cell ``c`` holds the points ``cell_points[cell_ptr[c]:cell_ptr[c+1]]`` and couples the nodes
    ``union_nodes[union_ptr[c]:union_ptr[c+1]]`` (ascending); ``slots[q, a]`` is the place of
    point ``q``'s support entry ``a`` in its cell's nodes (-1: skipped, zero gradient).
    ``Ḡ_c[IJ, u, i] = Σ_q share_q ½ (F_q[i,I] ∂_J Ψ_u + F_q[i,J] ∂_I Ψ_u)``;
    ``weighted_moduli[c]`` is ``W_c ΔC_c`` ``(4, 4)``.  The pattern must hold every pair of a
    cell's nodes; returns the number of pairs it does not hold (those add nothing).
    ``upper``: only the blocks with ``col >= row`` (for symmetric ``ΔC_c``), as in
    :func:`tangent_blocks`.
    """
    m = cell_ptr.shape[0] - 1
    k = slots.shape[1]
    missing = 0
    for c in range(m):
        start = union_ptr[c]
        size = union_ptr[c + 1] - start
        if size == 0:
            continue
        moduli = weighted_moduli[c]
        nonzero = False
        for r in range(4):
            for t in range(4):
                if moduli[r, t] != 0.0:
                    nonzero = True
        if not nonzero:
            continue                         # a taut cell: no relaxation term
        gbar = np.zeros((4, size, 2))
        for j in range(cell_ptr[c], cell_ptr[c + 1]):
            q = cell_points[j]
            s = share[q]
            if s == 0.0:
                continue
            for a in range(k):
                u = slots[q, a]
                if u < 0:
                    continue
                g0 = gradients[q, a, 0]
                g1 = gradients[q, a, 1]
                for i in range(2):
                    f0 = deformation_gradient[q, i, 0]
                    f1 = deformation_gradient[q, i, 1]
                    gbar[0, u, i] += s * f0 * g0                       # IJ = 00
                    gbar[1, u, i] += s * 0.5 * (f0 * g1 + f1 * g0)     # IJ = 01
                    gbar[2, u, i] += s * 0.5 * (f1 * g0 + f0 * g1)     # IJ = 10
                    gbar[3, u, i] += s * f1 * g1                       # IJ = 11
        gm = np.zeros((4, size, 2))           # gm[IJ, u, k] = Σ_MN (W ΔC)[IJ, MN] Ḡ[MN, u, k]
        for r in range(4):
            for t in range(4):
                w = moduli[r, t]
                if w != 0.0:
                    for u in range(size):
                        gm[r, u, 0] += w * gbar[t, u, 0]
                        gm[r, u, 1] += w * gbar[t, u, 1]
        for ua in range(size):
            row = union_nodes[start + ua]
            p = upper_start[row] if upper else indptr[row]
            end = indptr[row + 1]
            # the cell's nodes ascend: from the diagonal on for the upper blocks
            for ub in range(ua if upper else 0, size):
                col = union_nodes[start + ub]
                while p < end and columns[p] < col:
                    p += 1
                if p == end or columns[p] != col:
                    missing += 1
                    continue
                for i in range(2):
                    for kk in range(2):
                        out[p, i, kk] += (gbar[0, ua, i] * gm[0, ub, kk]
                                          + gbar[1, ua, i] * gm[1, ub, kk]
                                          + gbar[2, ua, i] * gm[2, ub, kk]
                                          + gbar[3, ua, i] * gm[3, ub, kk])
    return missing
