"""Compiled (numba) assembly of the pointwise tangent into a fixed block pattern, on every core.

:meth:`tensionfield.physics.assembly.Assembler.tangent` forms ``K = Bᵀ (W A B)`` with scipy's
sparse product (the reference).  That product runs two passes (size, then values) through a
sparse accumulator for every row, and it is what a Newton iteration with wide mesh-free
supports spends its time on: the error-reproducing kernels' cubic reproduction keeps some 140
nodes per point on a sheared rectangle of 936 dofs, and the product took 87 % of the solve there
(0.88 s per tangent; docs/decisions.md, 2026-12-22, "Tangent assembly: the upper-block fill").
No sparse library offers "add dense element blocks into a known pattern" for arbitrary per-point
supports, so the loop is written here: the node-pair pattern is built once
(:func:`tensionfield.physics.assembly.node_pattern`), and each point adds its ``d x d`` blocks
``Σ_JL ∂_J Ψ_a A_iJkL ∂_L Ψ_b`` (``d`` = 2 or 3 displacement components over a surface of two
coordinates) at positions found by one merge walk per row (each point's support visited in
ascending node order); for a tangent with the major symmetry only the blocks on and above the
diagonal (the caller mirrors them: 1.7x less work for mesh-free supports, the same log entry).

The loops run on every core (``numba.prange``; ``numba.set_num_threads`` or
``NUMBA_NUM_THREADS`` sets how many).  Each thread takes a slab of the domain, points (or
cells) ordered by a coordinate and cut at equal work (:class:`tensionfield.physics.parallel.
ThreadPlan`), and adds their blocks point by point, as the one-thread loop does: the entries of
node rows that only its slab touches straight into the matrix, those of rows on the slabs'
interfaces (``shared[p] >= 0``) into a private copy, which :func:`add_shared` then sums into
the matrix in parallel.  This is the private-accumulator scheme of parallel finite-element
assembly; assembly by rows of the pattern (each thread owning its node rows, walking the points
of each: no copies) was measured too and ran twice as slowly on one thread as the point loop,
which reads each point's data once (docs/decisions.md, "Assembly on every core").  On one
thread the loop writes into the matrix directly, in the points' own order; on ``T`` threads
the interface rows' sums are associated differently (round-off).  :func:`csr_values` writes
the blocks, mirrored where only the upper ones were filled, into the CSR structure of
:func:`csr_indices`, built once per pattern.
``studies/benchmarks/threads.py`` measures it at one and two threads; ``tests/test_assembly.py``
checks it against the sparse product.

Functions here call no compiled function of another module (numba's on-disk cache is keyed on
the source file of the function it holds).
"""

from __future__ import annotations

import numba
import numpy as np

jit = numba.njit(cache=True, error_model="numpy", boundscheck=False)
pjit = numba.njit(cache=True, error_model="numpy", boundscheck=False, parallel=True)


@jit
def point_blocks(points, begin, stop, thread, shared, indices, order, gradients, weights,
                 weighted, indptr, columns, upper_start, upper, out, partial):
    """``K[p, i, k] += Σ_q Σ_JL G[q,a,J] W_q A[q,i,J,k,L] G[q,b,L]`` for the points
    ``q = points[j]``, ``j`` in ``begin:stop``, and their support pairs ``(a, b)``, ``p`` the
    block of nodes ``(indices[q,a], indices[q,b])`` in the CSR node pattern ``(indptr,
    columns)`` (sorted columns; it must hold every pair).  ``K[p]`` is ``out[p]``
    ``(entries, d, d)`` where ``shared[p] < 0`` (an entry of a row that no other thread adds
    to) and ``partial[thread, shared[p]]`` for the others.

    ``order[q]`` sorts ``indices[q]`` ascending; ``weighted`` is ``W_q A_q`` ``(n, d,2,d,2)``
    (``d`` = 2 or 3 displacement components).  ``upper``: only the blocks
    on and above the diagonal (``col >= row``; the caller mirrors them, for a tangent with the
    major symmetry ``A_iJkL = A_kLiJ``), each row's walk starting at ``upper_start[row]``, its
    first pattern entry with ``col >= row``.  Points of zero weight, and entries whose gradient
    is zero (padding; a gradient that vanishes at the point) as rows and as columns, are
    skipped: they add nothing, and the pattern holds no pair for them.  Returns the number of
    pairs not found in the pattern (zero unless the pattern is wrong; those add nothing).
    """
    if weighted.shape[1] == 2:
        return _point_loop(2, points, begin, stop, thread, shared, indices, order, gradients,
                           weights, weighted, indptr, columns, upper_start, upper, out, partial)
    return _point_loop(3, points, begin, stop, thread, shared, indices, order, gradients,
                       weights, weighted, indptr, columns, upper_start, upper, out, partial)


@jit
def _point_loop(d, points, begin, stop, thread, shared, indices, order, gradients, weights,
                weighted, indptr, columns, upper_start, upper, out, partial):
    """:func:`point_blocks` compiled for ``d`` = 2 and 3 components (a literal: the
    component loops unroll, which halves the time of a loop over a run-time ``d``)."""
    numba.literally(d)
    k = indices.shape[1]
    missing = 0
    ga = np.empty((k, d, d, 2))            # ga[a, i, kk, L] = Σ_J G[q,a,J] W A[q,i,J,kk,L]
    for j in range(begin, stop):
        q = points[j]
        if weights[q] == 0.0:
            continue
        for a in range(k):
            g0 = gradients[q, a, 0]
            g1 = gradients[q, a, 1]
            for i in range(d):
                for kk in range(d):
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
                slot = shared[p]
                target = out[p] if slot < 0 else partial[thread, slot]
                for i in range(d):
                    for kk in range(d):
                        target[i, kk] += ga[a, i, kk, 0] * h0 + ga[a, i, kk, 1] * h1
    return missing


@pjit
def tangent_blocks(points, ranges, shared, shared_entries, indices, order, gradients, weights,
                   weighted, indptr, columns, upper_start, upper, out, partial):
    """:func:`point_blocks` on every core: thread ``t`` takes the points
    ``points[ranges[t]:ranges[t+1]]`` and adds into ``out`` the entries of the node rows that
    only its points touch, and the others (``shared[p] >= 0``) into its private copy
    ``partial[t]`` ``(threads, shared entries, d, d)``, zeroed by the caller;
    :func:`add_shared` then adds the copies into ``out``.  Returns the pairs missing from the
    pattern."""
    chunks = ranges.shape[0] - 1
    missing = np.zeros(chunks, dtype=np.int64)
    for t in numba.prange(chunks):
        missing[t] = point_blocks(points, ranges[t], ranges[t + 1], t, shared, indices, order,
                                  gradients, weights, weighted, indptr, columns, upper_start,
                                  upper, out, partial)
    add_shared(partial, shared_entries, out)
    return missing.sum()


@pjit
def add_shared(partial, shared_entries, out):
    """``out[shared_entries[s]] += Σ_t partial[t, s]``, in parallel over the shared entries."""
    for s in numba.prange(shared_entries.shape[0]):
        p = shared_entries[s]
        for t in range(partial.shape[0]):
            out[p] += partial[t, s]


@jit
def cell_blocks(cells, begin, stop, thread, shared, cell_ptr, cell_points, union_ptr,
                union_nodes, slots, gradients, share, deformation_gradient, weighted_moduli,
                indptr, columns, upper_start, upper, out, partial):
    """``K[p] += Σ_c Ḡ_cᵀ (W_c ΔC_c) Ḡ_c`` in ``d x d`` node blocks for the cells
    ``c = cells[j]``, ``j`` in ``begin:stop`` (``K[p]`` is ``out[p]`` or
    ``partial[thread, shared[p]]`` as in :func:`point_blocks`): the cell coupling of
    :meth:`tensionfield.physics.assembly.Assembler.cell_strain_operator`, cell by cell.

    Cell ``c`` holds the points ``cell_points[cell_ptr[c]:cell_ptr[c+1]]`` and couples the nodes
    ``union_nodes[union_ptr[c]:union_ptr[c+1]]`` (ascending); ``slots[q, a]`` is the place of
    point ``q``'s support entry ``a`` in its cell's nodes (-1: skipped, zero gradient).
    ``Ḡ_c[IJ, u, i] = Σ_q share_q ½ (F_q[i,I] ∂_J Ψ_u + F_q[i,J] ∂_I Ψ_u)`` (``F`` ``(n, d,
    2)``); ``weighted_moduli[c]`` is ``W_c ΔC_c`` ``(4, 4)``.  The pattern must hold every pair
    of a cell's nodes; returns the number of pairs it does not hold (those add nothing).
    ``upper``: only the blocks with ``col >= row`` (for symmetric ``ΔC_c``), as in
    :func:`point_blocks`.
    """
    if deformation_gradient.shape[1] == 2:
        return _cell_loop(2, cells, begin, stop, thread, shared, cell_ptr, cell_points,
                          union_ptr, union_nodes, slots, gradients, share, deformation_gradient,
                          weighted_moduli, indptr, columns, upper_start, upper, out, partial)
    return _cell_loop(3, cells, begin, stop, thread, shared, cell_ptr, cell_points, union_ptr,
                      union_nodes, slots, gradients, share, deformation_gradient,
                      weighted_moduli, indptr, columns, upper_start, upper, out, partial)


@jit
def _cell_loop(d, cells, begin, stop, thread, shared, cell_ptr, cell_points, union_ptr,
               union_nodes, slots, gradients, share, deformation_gradient, weighted_moduli,
               indptr, columns, upper_start, upper, out, partial):
    """:func:`cell_blocks` compiled for each number of components ``d`` (a literal)."""
    numba.literally(d)
    k = slots.shape[1]
    missing = 0
    for j in range(begin, stop):
        c = cells[j]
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
        gbar = np.zeros((4, size, d))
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
                for i in range(d):
                    f0 = deformation_gradient[q, i, 0]
                    f1 = deformation_gradient[q, i, 1]
                    gbar[0, u, i] += s * f0 * g0                       # IJ = 00
                    gbar[1, u, i] += s * 0.5 * (f0 * g1 + f1 * g0)     # IJ = 01
                    gbar[2, u, i] += s * 0.5 * (f1 * g0 + f0 * g1)     # IJ = 10
                    gbar[3, u, i] += s * f1 * g1                       # IJ = 11
        gm = np.zeros((4, size, d))           # gm[IJ, u, k] = Σ_MN (W ΔC)[IJ, MN] Ḡ[MN, u, k]
        for r in range(4):
            for t in range(4):
                w = moduli[r, t]
                if w != 0.0:
                    for u in range(size):
                        for i in range(d):
                            gm[r, u, i] += w * gbar[t, u, i]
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
                slot = shared[p]
                target = out[p] if slot < 0 else partial[thread, slot]
                for i in range(d):
                    for kk in range(d):
                        target[i, kk] += (gbar[0, ua, i] * gm[0, ub, kk]
                                                 + gbar[1, ua, i] * gm[1, ub, kk]
                                                 + gbar[2, ua, i] * gm[2, ub, kk]
                                                 + gbar[3, ua, i] * gm[3, ub, kk])
    return missing


@pjit
def cell_tangent_blocks(cells, ranges, shared, shared_entries, cell_ptr, cell_points, union_ptr,
                        union_nodes, slots, gradients, share, deformation_gradient,
                        weighted_moduli, indptr, columns, upper_start, upper, out, partial):
    """:func:`cell_blocks` on every core, the cells ``cells[ranges[t]:ranges[t+1]]`` by thread
    ``t``, as in :func:`tangent_blocks`.  Returns the pairs missing from the pattern."""
    chunks = ranges.shape[0] - 1
    missing = np.zeros(chunks, dtype=np.int64)
    for t in numba.prange(chunks):
        missing[t] = cell_blocks(cells, ranges[t], ranges[t + 1], t, shared, cell_ptr,
                                 cell_points, union_ptr, union_nodes, slots, gradients, share,
                                 deformation_gradient, weighted_moduli, indptr, columns,
                                 upper_start, upper, out, partial)
    add_shared(partial, shared_entries, out)
    return missing.sum()


@pjit
def csr_values(blocks, indptr, columns, mirror_of, upper, data):
    """The values of the CSR matrix ``(d N, d N)`` of the node blocks ``(entries, d, d)`` of the
    pattern ``(indptr, columns)``, in the CSR layout of :func:`tensionfield.physics.assembly.
    csr_structure` (row ``d r + i`` holds, block by block, the ``d`` columns ``d c + k`` of
    each block ``(r, c)``), in parallel over node rows.  ``upper``: only the blocks on and above
    the diagonal were filled; a block below it is the transpose of its mirror
    (``mirror_of[p]``), and a diagonal block is made symmetric (its two off-diagonal entries
    are sums of the same terms in another order: equal to round-off), so that the matrix is
    exactly symmetric."""
    d = blocks.shape[1]
    for row in numba.prange(indptr.shape[0] - 1):
        start = indptr[row]
        length = indptr[row + 1] - start
        for j in range(length):
            p = start + j
            col = columns[p]
            for i in range(d):
                target = d * d * start + i * d * length + j * d
                for kk in range(d):
                    if not upper or col > row:
                        value = blocks[p, i, kk]
                    elif col < row:
                        value = blocks[mirror_of[p], kk, i]
                    else:
                        value = 0.5 * (blocks[p, i, kk] + blocks[p, kk, i])
                    data[target + kk] = value


@pjit
def csr_indices(indptr, columns, d, csr_indptr, indices):
    """The CSR structure of :func:`csr_values`: ``csr_indptr`` ``(d N + 1)`` and the column
    indices, in parallel over node rows."""
    rows = indptr.shape[0] - 1
    for row in range(rows):
        length = indptr[row + 1] - indptr[row]
        for i in range(d):
            csr_indptr[d * row + i + 1] = d * d * indptr[row] + (i + 1) * d * length
    for row in numba.prange(rows):
        start = indptr[row]
        length = indptr[row + 1] - start
        for i in range(d):
            target = d * d * start + i * d * length
            for j in range(length):
                for kk in range(d):
                    indices[target + j * d + kk] = d * columns[start + j] + kk
