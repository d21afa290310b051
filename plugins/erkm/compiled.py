"""Compiled (numba) loops of ERKM: the closed-knot B-spline part and the corrected combination.

They compute, point by point and without chunk-sized temporaries, what
:meth:`ErkmApproximant.rational_part` and :meth:`ErkmApproximant.shape_chunk` (the numpy
reference) compute with whole arrays, for values and first derivatives with the paper's Eq. 49
derivatives: the B-spline part ``R`` on the leading (box-member) columns, then
``Psi^(beta) = R^(beta) + [c_beta - sum_j R_j^(beta) H_j]^T M^-1 H phi`` with the window and the
Cholesky factor of the core's kernel data.  Imported only with the numba backend; no compiled
function here calls one of another module (numba's disk cache would not see a change there).
"""

from __future__ import annotations

import numba
import numpy as np

#: reassociation (vectorised sums) and fused multiply-adds; no assumptions about NaN or infinity
FASTMATH = {"nsz", "arcp", "contract", "reassoc"}

jit = numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy", boundscheck=False)
#: the loops over points, on every core (``numba.prange``; ``numba.set_num_threads`` sets how
#: many): each point writes only its own rows, in blocks of :data:`BLOCK` points that own
#: their scratch arrays, so the results do not depend on the number of threads
pjit = numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy", boundscheck=False,
                  parallel=True)
BLOCK = 256


@jit
def _cardinal(t, count, degree, weights, value, slope):
    """``B_p(t_j)`` and ``B_p'(t_j)`` for ``j < count``, branch-free, from the nearer end of the
    support, ``s = (p + 1)/2 - |t|``: ``B = sum_k w_k (s - k)_+^p / p``,
    ``dB/ds = sum_k w_k (s - k)_+^(p-1)`` (``w`` carries ``1/(p - 1)!``; the step
    ``(s - k)_+^0`` for ``p = 1``); ``dB/dt = -sign(t) dB/ds``.  ``weights`` from
    :func:`tensionfield_erkm.bsplines.cardinal_weights`."""
    half = 0.5 * (degree + 1)
    for j in range(count):
        value[j] = 0.0
        slope[j] = 0.0
    for k in range(weights.shape[0]):
        for j in range(count):
            r = max(half - abs(t[j]) - k, 0.0)
            power = 1.0 if r > 0.0 else 0.0
            for _ in range(degree - 1):
                power *= r
            value[j] += weights[k] * power * r
            slope[j] += weights[k] * power
    for j in range(count):
        value[j] /= degree
        slope[j] *= -np.sign(t[j])


@jit
def _combine_point(q, rational, kb, basis, window, lower, origin, rhs, acc, values, gradients):
    """Eqs. 46 and 49 at point ``q`` from its B-spline part ``rational (c, >= kb)`` and its
    monomials ``basis (m, k)``."""
    c = origin.shape[0]
    m, width = basis.shape
    for a in range(m):
        row = basis[a]
        for d in range(c):
            part = rational[d]
            s = 0.0
            for j in range(kb):
                s += part[j] * row[j]
            rhs[a, d] = origin[d, a] - s
    # M^-1 rhs by forward and back substitution with the Cholesky factor
    factor = lower[q]
    for a in range(m):
        for d in range(c):
            s = rhs[a, d]
            for b in range(a):
                s -= factor[a, b] * rhs[b, d]
            rhs[a, d] = s / factor[a, a]
    for a in range(m - 1, -1, -1):
        for d in range(c):
            s = rhs[a, d]
            for b in range(a + 1, m):
                s -= factor[b, a] * rhs[b, d]
            rhs[a, d] = s / factor[a, a]
    for d in range(c):
        total = acc[d]
        coefficient = rhs[0, d]
        for j in range(width):
            total[j] = coefficient                   # H_0 = 1
        for a in range(1, m):
            row = basis[a]
            coefficient = rhs[a, d]
            for j in range(width):
                total[j] += coefficient * row[j]
    phi = window[q]
    out = values[q]
    first = acc[0]
    for j in range(width):
        out[j] = first[j] * phi[j]
    part = rational[0]
    for j in range(kb):
        out[j] += part[j]
    if c == 3:
        grad = gradients[q]
        along_x, along_y = acc[1], acc[2]
        part_x, part_y = rational[1], rational[2]
        for j in range(width):
            grad[j, 0] = along_x[j] * phi[j]
            grad[j, 1] = along_y[j] * phi[j]
        for j in range(kb):
            grad[j, 0] += part_x[j]
            grad[j, 1] += part_y[j]


@jit
def _monomials(zx, zy, degree, basis):
    """``basis[a, j] = H_a(z_j)`` by the recurrence of the core's kernel data (each monomial
    of degree ``d`` from one of degree ``d - 1``)."""
    width = basis.shape[1]
    for j in range(width):
        basis[0, j] = 1.0
    done = 0
    for total in range(1, degree + 1):
        new = done + total
        for c in range(total):
            source, target = basis[done + c], basis[new + c]
            for j in range(width):
                target[j] = source[j] * zx[j]
        source, target = basis[new - 1], basis[new + total]
        for j in range(width):
            target[j] = source[j] * zy[j]
        done = new


@pjit
def closed_knot_shape(px, py, node_x, node_y, indices, counts, leading, inv_scale, degree,
                      inv_spacing, bspline_degree, weights, window, lower, origin, values,
                      gradients, total):
    """Closed-knot ERKM values (``c = 1``) or values and gradients (``c = 3`` rows of
    ``origin``) of a chunk, written into ``values (n, k)`` and ``gradients (n, k, 2)``.

    The monomials ``H((x - x_i)/s)`` (``inv_scale = 1 / s``, the monomial scale; the window
    with each node's radius comes from the core's kernel data) of each point are formed here, in a table the size of one
    point that stays in cache (the core's kernel data skip theirs).  The B-spline part:
    kernels ``N_i = B(t_x) B(t_y)``, ``t = (x - x_i)/h``, on the first ``leading[q]`` columns,
    rationally normalised (``R = N / S``, quotient-rule derivatives); ``total[q] = S`` (zero:
    no kernel covers the point, the caller raises).
    """
    n = indices.shape[0]
    kb = max(leading.max(), 1) if n else 1
    for block in numba.prange((n + BLOCK - 1) // BLOCK):
        _closed_knot_block(block * BLOCK, min(n, (block + 1) * BLOCK), kb, px, py, node_x,
                           node_y, indices, counts, leading, inv_scale, degree, inv_spacing,
                           bspline_degree, weights, window, lower, origin, values, gradients,
                           total)


@jit
def _closed_knot_block(begin, stop, kb, px, py, node_x, node_y, indices, counts, leading,
                       inv_scale, degree, inv_spacing, bspline_degree, weights, window, lower,
                       origin, values, gradients, total):
    """The points ``begin:stop`` of :func:`closed_knot_shape`, with scratch arrays of their
    own."""
    width = indices.shape[1]
    c = origin.shape[0]
    m = lower.shape[1]
    tx, ty = np.empty(kb), np.empty(kb)
    bx, dbx, by, dby = np.empty(kb), np.empty(kb), np.empty(kb), np.empty(kb)
    zx, zy = np.zeros(width), np.zeros(width)
    basis = np.empty((m, width))
    rational = np.empty((c, kb))
    rhs = np.empty((m, c))
    acc = np.empty((c, width))
    for q in range(begin, stop):
        lead = leading[q]
        count = counts[q]
        row = indices[q]
        for j in range(count):
            i = row[j]
            zx[j] = px[q] - node_x[i]
            zy[j] = py[q] - node_y[i]
        for j in range(count, width):
            zx[j] = 0.0
            zy[j] = 0.0
        for j in range(lead):
            tx[j] = zx[j] * inv_spacing
            ty[j] = zy[j] * inv_spacing
        for j in range(count):
            zx[j] *= inv_scale
            zy[j] *= inv_scale
        _monomials(zx, zy, degree, basis)
        _cardinal(tx, lead, bspline_degree, weights, bx, dbx)
        _cardinal(ty, lead, bspline_degree, weights, by, dby)
        s0 = 0.0
        for j in range(lead):
            kernel = bx[j] * by[j]
            rational[0, j] = kernel
            s0 += kernel
        inverse = 1.0 / s0 if s0 > 0.0 else 0.0
        total[q] = s0
        if c == 3:
            sx = 0.0
            sy = 0.0
            for j in range(lead):
                kx = dbx[j] * by[j] * inv_spacing
                ky = bx[j] * dby[j] * inv_spacing
                rational[1, j] = kx
                rational[2, j] = ky
                sx += kx
                sy += ky
            for j in range(lead):
                r = rational[0, j] * inverse
                rational[1, j] = (rational[1, j] - r * sx) * inverse
                rational[2, j] = (rational[2, j] - r * sy) * inverse
        for j in range(lead):
            rational[0, j] *= inverse
        _combine_point(q, rational, lead, basis, window, lower, origin, rhs, acc, values,
                       gradients)


@pjit
def combine(stack, table, window, lower, origin, values, gradients):
    """Eqs. 46 and 49 from a B-spline stack ``(n, c, kb)`` computed elsewhere (open knots)."""
    n, c, kb = stack.shape
    m = table.shape[1]
    for block in numba.prange((n + BLOCK - 1) // BLOCK):
        rhs = np.empty((m, c))
        acc = np.empty((c, table.shape[2]))
        for q in range(block * BLOCK, min(n, (block + 1) * BLOCK)):
            _combine_point(q, stack[q], kb, table[q], window, lower, origin, rhs, acc, values,
                           gradients)
