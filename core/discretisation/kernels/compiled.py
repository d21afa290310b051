"""Compiled (numba) loops of the kernel approximants: the neighbour search and the kernel data.

Each function does, point by point, what a numpy reference does with whole arrays, and writes
into arrays the caller allocates; :mod:`tensionfield.discretisation.kernels.neighbours` and
:mod:`tensionfield.discretisation.meshfree` hold the references and choose between the two (the
``backend`` of an approximant).  Imported only when a compiled backend is used (importing numba
costs some tenths of a second); compiled code is cached on disk (``cache=True``) after the first
use.

Functions here call no compiled function of another module: numba's on-disk cache is keyed on
the source file of the function it holds and would not notice a change in a callee elsewhere.
"""

from __future__ import annotations

import numba
import numpy as np

#: reassociation (vectorised sums) and fused multiply-adds; no assumptions about NaN or infinity
FASTMATH = {"nsz", "arcp", "contract", "reassoc"}

jit = numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy", boundscheck=False)
#: the loops over points, on every core (``numba.prange``: ``numba.set_num_threads`` or
#: ``NUMBA_NUM_THREADS`` sets how many); each point's outputs are its own, so threads share no
#: written memory, and the results do not depend on the number of threads
pjit = numba.njit(cache=True, fastmath=FASTMATH, error_model="numpy", boundscheck=False,
                  parallel=True)
#: points per block of a parallel loop whose scratch arrays are allocated once per block
BLOCK = 256


# -- neighbour search over a cell list (see NodeGrid) ------------------------------------------
@jit
def _cell_of(p, origin, cell, n):
    t = (p - origin) / cell
    t = min(max(t, 0.0), n - 1.0)          # NaN-free inputs are checked by the caller
    return int(t)


@pjit
def count_neighbours(px, py, x, y, boxes, has_boxes, start, nx, ny, ox, oy, cell, walk, r2,
                     counts, leading):
    """``counts[q]``: nodes ``i`` within ``sqrt(r2[i])`` (their squared window radii, in the
    grid's sorted order) of point ``q`` or inside their box;
    ``leading[q]``: those inside their box."""
    for q in numba.prange(px.shape[0]):
        cx = _cell_of(px[q], ox, cell, nx)
        cy = _cell_of(py[q], oy, cell, ny)
        c0 = max(cx - walk, 0)
        c1 = min(cx + walk, nx - 1) + 1
        total = 0
        boxed = 0
        for row in range(max(cy - walk, 0), min(cy + walk, ny - 1) + 1):
            for i in range(start[row * nx + c0], start[row * nx + c1]):
                dx = px[q] - x[i]
                dy = py[q] - y[i]
                near = dx * dx + dy * dy < r2[i]
                if has_boxes:
                    inside = ((boxes[0, i] < px[q]) & (px[q] < boxes[1, i])
                              & (boxes[2, i] < py[q]) & (py[q] < boxes[3, i]))
                    boxed += inside
                    near = near | inside
                total += near
        counts[q] = total
        leading[q] = boxed


@pjit
def fill_neighbours(px, py, x, y, boxes, has_boxes, start, nx, ny, ox, oy, cell, walk, r2,
                    order, leading, indices):
    """Write the neighbours counted by :func:`count_neighbours`: box members from column 0,
    the others from column ``leading[q]``, each group in the grid's node order.

    Branch-free: every candidate is written to its slot in a row buffer (a dummy slot past the
    end for a non-neighbour) and the slot counters advance by the classification (1.2 µs a
    point at 2 a_min, degree 3, against 2.5 µs with branches; the same loop with the box test
    hoisted, or with a scalar square test, compiled slower).
    """
    width = indices.shape[1]
    n = px.shape[0]
    for block in numba.prange((n + BLOCK - 1) // BLOCK):
        buffer = np.empty(width + 1, dtype=indices.dtype)
        for q in range(block * BLOCK, min(n, (block + 1) * BLOCK)):
            _fill_point(q, px, py, x, y, boxes, has_boxes, start, nx, ny, ox, oy, cell, walk,
                        r2, order, leading, indices, buffer)


@jit
def _fill_point(q, px, py, x, y, boxes, has_boxes, start, nx, ny, ox, oy, cell, walk, r2,
                order, leading, indices, buffer):
    """One point of :func:`fill_neighbours`."""
    width = indices.shape[1]
    cx = _cell_of(px[q], ox, cell, nx)
    cy = _cell_of(py[q], oy, cell, ny)
    c0 = max(cx - walk, 0)
    c1 = min(cx + walk, nx - 1) + 1
    first = 0
    rest = leading[q]
    for row in range(max(cy - walk, 0), min(cy + walk, ny - 1) + 1):
        for i in range(start[row * nx + c0], start[row * nx + c1]):
            dx = px[q] - x[i]
            dy = py[q] - y[i]
            near = dx * dx + dy * dy < r2[i]
            inside = False
            if has_boxes:
                inside = ((boxes[0, i] < px[q]) & (px[q] < boxes[1, i])
                          & (boxes[2, i] < py[q]) & (py[q] < boxes[3, i]))
            other = near & ~inside
            slot = first if inside else (rest if other else width)
            buffer[slot] = order[i]
            first += inside
            rest += other
    target = indices[q]
    for j in range(rest):
        target[j] = buffer[j]


# -- kernel data ------------------------------------------------------------------------------
@jit
def _window_values(r, count, code, w, dw, gradient):
    """``phi(r)`` (and ``dphi/dr`` if ``gradient``) of the windows of
    :mod:`tensionfield.discretisation.kernels.windows` by code (0 quartic, 1 quartic-spline, 2
    cubic-spline) for ``r[:count]``; one branch-free loop per window."""
    if code == 0:
        for j in range(count):
            s = max(1.0 - r[j], 0.0)
            s2 = s * s
            w[j] = s2 * s2
            dw[j] = -4.0 * s2 * s
    elif code == 1:
        for j in range(count):
            t = min(r[j], 1.0)
            w[j] = 1.0 - t * t * (6.0 - t * (8.0 - 3.0 * t))
            dw[j] = -t * (12.0 - t * (24.0 - 12.0 * t))
    else:
        for j in range(count):
            t = min(r[j], 1.0)
            s = 1.0 - t
            inner = t <= 0.5
            w[j] = (2.0 / 3.0 - t * t * (4.0 - 4.0 * t)) if inner else 4.0 / 3.0 * s * s * s
            dw[j] = -t * (8.0 - 12.0 * t) if inner else -4.0 * s * s


@pjit
def kernel_data(px, py, node_x, node_y, indices, counts, inv_radii, inv_scale, degree,
                window_code, gradient, with_basis, moment_index, basis, window, window_gradient,
                moment, lower, factored):
    """Per point ``q`` of a chunk: scaled monomials, window, moment matrix and its Cholesky factor.

    Two lengths: the window radius ``a_i`` of each node (``inv_radii[i] = 1 / a_i``) and the one
    monomial scale ``s`` (``inv_scale = 1 / s``).  If ``with_basis``,
    ``basis[q, a, j] = H_a(z_qj)``, ``z = (x_q - x_i) / s`` (padding columns: ``H(0)``; a formula
    that forms the monomials itself skips the table); ``window[q, j] = phi(|x_q - x_i| / a_i)``
    (zero on padding) and, if ``gradient``, ``window_gradient[q, j] = grad_x phi``.
    ``M = sum_j H_j H_j^T phi_j`` is assembled from the ``(2p + 1)(2p + 2)/2`` power sums
    ``sum_j z^gamma phi_j``, ``|gamma| <= 2p``: ``M[a, b]`` is the sum of exponent
    ``alpha_a + alpha_b`` (``moment_index[a, b]``), not the ``m^2`` products.  ``lower[q]`` is its
    Cholesky factor; ``factored[q]`` is False where a pivot is not positive.
    """
    n, width = indices.shape
    for block in numba.prange((n + BLOCK - 1) // BLOCK):
        _kernel_block(block * BLOCK, min(n, (block + 1) * BLOCK), px, py, node_x, node_y,
                      indices, counts, inv_radii, inv_scale, degree, window_code, gradient,
                      with_basis, moment_index, basis, window, window_gradient, moment, lower,
                      factored)


@jit
def _kernel_block(begin, stop, px, py, node_x, node_y, indices, counts, inv_radii, inv_scale,
                  degree, window_code, gradient, with_basis, moment_index, basis, window,
                  window_gradient, moment, lower, factored):
    """The points ``begin:stop`` of :func:`kernel_data`, with scratch arrays of their own."""
    width = indices.shape[1]
    m = basis.shape[1]
    n_powers = (2 * degree + 1) * (2 * degree + 2) // 2
    dx = np.zeros(width)
    dy = np.zeros(width)
    zx = np.zeros(width)
    zy = np.zeros(width)
    inv_a = np.empty(width)
    r = np.empty(width)
    dw = np.empty(width)
    powers = np.empty((n_powers, width))
    sums = np.empty(n_powers)
    for q in range(begin, stop):
        count = counts[q]
        row = indices[q]
        for j in range(count):
            i = row[j]
            dx[j] = px[q] - node_x[i]
            dy[j] = py[q] - node_y[i]
            inv_a[j] = inv_radii[i]
        for j in range(count, width):
            dx[j] = 0.0
            dy[j] = 0.0
        for j in range(width):
            zx[j] = dx[j] * inv_scale
            zy[j] = dy[j] * inv_scale
        for j in range(count):
            r[j] = np.sqrt(dx[j] * dx[j] + dy[j] * dy[j]) * inv_a[j]
        w = window[q]
        _window_values(r, count, window_code, w, dw, gradient)
        for j in range(count, width):
            w[j] = 0.0
        if gradient:
            g = window_gradient[q]
            for j in range(count):
                # phi'(r) (x - x_i) / (a_i |x - x_i|), |x - x_i| = a_i r
                scale = dw[j] * inv_a[j] * inv_a[j] / r[j] if r[j] > 0.0 else 0.0
                g[j, 0] = scale * dx[j]
                g[j, 1] = scale * dy[j]
            for j in range(count, width):
                g[j, 0] = 0.0
                g[j, 1] = 0.0
        # weighted powers z^gamma phi up to degree 2p, each from one of lower degree and summed
        # as it is formed; those of degree 2p are sources of none and are not stored
        first = powers[0]
        s = 0.0
        for j in range(count):
            first[j] = w[j]
            s += w[j]
        sums[0] = s
        done = 0
        top = 2 * degree
        for total in range(1, top + 1):
            new = done + total
            for c in range(total + 1):
                source = powers[done + c] if c < total else powers[new - 1]
                factor = zx if c < total else zy
                s = 0.0
                if total < top:
                    target = powers[new + c]
                    for j in range(count):
                        t = source[j] * factor[j]
                        target[j] = t
                        s += t
                else:
                    for j in range(count):
                        s += source[j] * factor[j]
                sums[new + c] = s
            done = new
        for a in range(m):
            for b in range(m):
                moment[q, a, b] = sums[moment_index[a, b]]
        factored[q] = _cholesky(moment[q], lower[q])
        if not with_basis:
            continue
        # the monomials themselves, same recurrence
        table = basis[q]
        for j in range(width):
            table[0, j] = 1.0
        done = 0
        for total in range(1, degree + 1):
            new = done + total
            for c in range(total):
                source, target = table[done + c], table[new + c]
                for j in range(width):
                    target[j] = source[j] * zx[j]
            source, target = table[new - 1], table[new + total]
            for j in range(width):
                target[j] = source[j] * zy[j]
            done = new


@jit
def _cholesky(a, lower):
    """Lower Cholesky factor of the symmetric ``a`` into ``lower`` (zeros above the diagonal);
    False if a pivot is not positive."""
    m = a.shape[0]
    for j in range(m):
        s = a[j, j]
        for k in range(j):
            s -= lower[j, k] * lower[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        lower[j, j] = d
        for i in range(j + 1, m):
            t = a[i, j]
            for k in range(j):
                t -= lower[i, k] * lower[j, k]
            lower[i, j] = t / d
            lower[j, i] = 0.0
    return True
