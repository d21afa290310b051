"""One-dimensional B-spline bases, vectorised over points: the building blocks of the R_i of ERKM.

Two families (paper §4.1):

* the *closed-knot* (uniform, cardinal) B-spline ``B_p(t)`` of degree ``p`` on the integer knots
  ``-(p+1)/2, ..., (p+1)/2``: a bell centred on 0 used as a kernel ``B((x - x_i)/h)`` around every
  node (§4.1.1, Eq. 33);
* the *open-knot* basis: ``n`` B-splines of degree ``p`` on the open uniform knot vector of an
  interval ``[x_1, x_n]`` (end knots repeated ``p + 1`` times), evaluated by a vectorised
  Cox–de Boor recursion at the knot span of every point, with derivatives from the lower-degree
  functions by the standard recurrence
  ``N'_{i,p} = p N_{i,p-1}/(t_{i+p} - t_i) - p N_{i+1,p-1}/(t_{i+p+1} - t_{i+1})``.

Loops run over the degree and the derivative order only, never over points.
"""

from __future__ import annotations

from math import comb, factorial

import numpy as np


def cardinal_bspline(t: np.ndarray, degree: int, orders: int = 0) -> np.ndarray:
    """The centred cardinal B-spline and its derivatives at ``t``, as ``(orders + 1, *t.shape)``.

    ``B_p`` has unit knot spacing and support ``|t| < (p + 1)/2``; derivatives are with respect to
    ``t``.  By symmetry it is evaluated from the nearer end of its support: with
    ``s = (p + 1)/2 - |t|``, ``B_p = (1/p!) sum_{k < (p+1)/2} (-1)^k C(p+1, k) (s - k)_+^p``, a sum
    of at most ``(p + 2) // 2`` truncated powers of size at most ``((p + 1)/2)^p`` (little
    cancellation), zero outside the support.  Odd derivatives change sign with ``t``.

    >>> cardinal_bspline(np.array([0.0, 1.0, -1.5, 2.5]), 3).round(6).tolist()
    [[0.666667, 0.166667, 0.020833, 0.0]]
    """
    p = degree
    t = np.asarray(t, dtype=float)
    distance = np.subtract(0.5 * (p + 1), np.abs(t))
    lowest = p - min(orders, p)                    # smallest exponent needed
    out = np.zeros((orders + 1,) + t.shape)
    reach, power, scaled = np.empty_like(distance), np.empty_like(distance), np.empty_like(distance)
    for k in range((p + 2) // 2):
        np.maximum(np.subtract(distance, k, out=reach), 0.0, out=reach)     # (s - k)_+
        term = (-1) ** k * comb(p + 1, k)
        if lowest == 0:
            np.greater(reach, 0.0, out=power)      # (s - k)_+^0 is a step
        else:
            np.copyto(power, reach)
            for _ in range(1, lowest):
                power *= reach
        for exponent in range(lowest, p + 1):      # order p - exponent: (s - k)_+^e / e!
            if exponent > lowest:
                power *= reach
            out[p - exponent] += np.multiply(power, term / factorial(exponent), out=scaled)
    if orders >= 1:
        out[1::2] *= np.negative(np.sign(t, out=scaled), out=scaled)
    return out


def cardinal_weights(degree: int) -> np.ndarray:
    """``(-1)^k C(p + 1, k) / (p - 1)!``, ``k < (p + 2) // 2``: the truncated-power weights of
    :func:`cardinal_bspline` for values and first derivatives (the compiled loops' form).

    >>> cardinal_weights(3).tolist()
    [0.5, -2.0]
    """
    return np.array([(-1) ** k * comb(degree + 1, k) / factorial(degree - 1)
                     for k in range((degree + 2) // 2)])


def open_uniform_knots(start: float, stop: float, n_basis: int, degree: int) -> np.ndarray:
    """The open uniform knot vector of ``n_basis`` functions of ``degree`` on ``[start, stop]``.

    >>> open_uniform_knots(0.0, 1.0, 5, 3).tolist()
    [0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0]
    """
    if n_basis < degree + 1:
        raise ValueError(f"{n_basis} basis functions cannot have degree {degree}")
    inner = np.linspace(start, stop, n_basis - degree + 1)
    return np.concatenate([np.full(degree, start), inner, np.full(degree, stop)])


def greville_abscissae(knots: np.ndarray, degree: int) -> np.ndarray:
    """``xi_j = (t_{j+1} + ... + t_{j+p}) / p``: the control points of the identity map.

    With them ``sum_j N_j(x) xi_j = x`` (linear precision of B-splines of degree >= 1).
    """
    n_basis = len(knots) - degree - 1
    window = np.lib.stride_tricks.sliding_window_view(knots[1:], degree)[:n_basis]
    return window.mean(axis=1)


def knot_spans(knots: np.ndarray, degree: int, x: np.ndarray) -> np.ndarray:
    """Index ``s`` with ``t_s <= x < t_{s+1}`` (the last span for ``x`` at the right end)."""
    n_basis = len(knots) - degree - 1
    span = np.searchsorted(knots, x, side="right") - 1
    return np.clip(span, degree, n_basis - 1)


def _nonzero_basis_by_degree(knots, degree, x, span):
    """Values of ``N_{s-q..s, q}`` at ``x`` for every ``q = 0..degree`` (Cox–de Boor, A2.2)."""
    n = x.shape[0]
    left = np.empty((degree + 1, n))
    right = np.empty((degree + 1, n))
    current = np.ones((n, 1))
    by_degree = [current]
    for j in range(1, degree + 1):
        left[j] = x - knots[span + 1 - j]
        right[j] = knots[span + j] - x
        nxt = np.empty((n, j + 1))
        saved = np.zeros(n)
        for r in range(j):
            denom = right[r + 1] + left[j - r]
            temp = current[:, r] / denom
            nxt[:, r] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        nxt[:, j] = saved
        current = nxt
        by_degree.append(current)
    return by_degree


def _differentiate(knots, span, lower: np.ndarray, degree: int) -> np.ndarray:
    """Derivative of the ``N_{s-p..s}`` of degree ``p`` from ``lower = D^(k-1) N_{.,p-1}``.

    ``lower[:, l]`` belongs to function ``s - p + 1 + l``; functions outside the span are zero.
    """
    n = lower.shape[0]
    padded = np.concatenate([np.zeros((n, 1)), lower, np.zeros((n, 1))], axis=1)
    first = span[:, None] - degree + np.arange(degree + 1)         # i = s - p .. s
    with np.errstate(divide="ignore", invalid="ignore"):
        left_width = knots[first + degree] - knots[first]
        right_width = knots[first + degree + 1] - knots[first + 1]
        a = np.where(left_width > 0, degree / left_width, 0.0)
        b = np.where(right_width > 0, degree / right_width, 0.0)
    return a * padded[:, :-1] - b * padded[:, 1:]


def open_basis(knots: np.ndarray, degree: int, x: np.ndarray, orders: int = 0
               ) -> tuple[np.ndarray, np.ndarray]:
    """Non-zero open-knot B-splines and derivatives at ``x`` ``(n,)``.

    Returns ``first`` ``(n,)``, the index of the first of the ``p + 1`` functions non-zero at each
    point, and ``values`` ``(orders + 1, n, p + 1)``: ``values[k, q, l]`` is the k-th derivative of
    ``N_{first[q] + l}`` at ``x[q]``.  Orders above the degree are zero.
    """
    x = np.asarray(x, dtype=float)
    span = knot_spans(knots, degree, x)
    by_degree = _nonzero_basis_by_degree(knots, degree, x, span)
    out = np.zeros((orders + 1, len(x), degree + 1))
    out[0] = by_degree[degree]
    for order in range(1, min(orders, degree) + 1):
        derivative = by_degree[degree - order]
        for q in range(degree - order + 1, degree + 1):
            derivative = _differentiate(knots, span, derivative, q)
        out[order] = derivative
    return span - degree, out
