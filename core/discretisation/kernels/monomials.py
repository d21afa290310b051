"""Complete monomial bases in two variables and their derivatives, vectorised over points.

The basis of degree ``p`` holds ``(p + 1)(p + 2) / 2`` monomials ``z_x**a * z_y**b``, ``a + b <= p``,
ordered by total degree then by decreasing power of ``z_x``: 1, x, y, x², xy, y², ...
Approximants evaluate them at *scaled* offsets ``z = (x - x_i) / a`` for conditioning.
"""

from __future__ import annotations

from functools import cache, lru_cache
from math import factorial

import numpy as np


@lru_cache(maxsize=None)
def monomial_exponents(degree: int) -> np.ndarray:
    """Exponents ``(m, 2)`` of the complete basis of the given degree.

    >>> monomial_exponents(1).tolist()
    [[0, 0], [1, 0], [0, 1]]
    """
    if degree < 0:
        raise ValueError(f"degree must be >= 0, got {degree}")
    rows = [(total - k, k) for total in range(degree + 1) for k in range(total + 1)]
    out = np.array(rows, dtype=np.int64)
    out.setflags(write=False)
    return out


def basis_size(degree: int) -> int:
    """Number of monomials of total degree <= ``degree`` in 2-D."""
    return (degree + 1) * (degree + 2) // 2


def monomials(z: np.ndarray, degree: int, derivative: tuple[int, int] = (0, 0)) -> np.ndarray:
    """``D^derivative`` of every monomial at points ``z`` of shape ``(..., 2)``; returns ``(..., m)``.

    >>> monomials(np.array([2.0, 3.0]), 1).tolist()
    [1.0, 2.0, 3.0]
    >>> monomials(np.array([2.0, 3.0]), 2, (1, 0)).tolist()
    [0.0, 1.0, 0.0, 4.0, 3.0, 0.0]
    """
    z = np.asarray(z, dtype=float)
    if derivative == (0, 0):
        return _values(z, degree)
    exps = monomial_exponents(degree)
    bx, by = derivative
    ex = exps[:, 0] - bx
    ey = exps[:, 1] - by
    coef = np.array([(factorial(a) // factorial(a - bx) if a >= bx else 0)
                     * (factorial(b) // factorial(b - by) if b >= by else 0)
                     for a, b in exps], dtype=float)
    powers_x = _powers(z[..., 0], degree)
    powers_y = _powers(z[..., 1], degree)
    out = np.zeros((len(exps),) + z.shape[:-1])
    for j in np.flatnonzero(coef):
        np.multiply(powers_x[ex[j]], powers_y[ey[j]], out=out[j, ...])
        out[j, ...] *= coef[j]
    return np.moveaxis(out, 0, -1)


def _values(z: np.ndarray, degree: int) -> np.ndarray:
    """The monomials themselves, each stored contiguously and returned as a ``(..., m)`` view:
    those of total degree ``d`` are the ones of degree ``d - 1`` times ``x``, plus the last one
    times ``y`` (one multiplication per monomial; fancy indexing was 3–6x slower)."""
    out = np.empty((basis_size(degree),) + z.shape[:-1])
    x, y = z[..., 0].copy(), z[..., 1].copy()
    out[0] = 1.0
    start = 0
    for total in range(1, degree + 1):
        first = start + total
        np.multiply(out[start:first], x, out=out[first:first + total])
        np.multiply(out[first - 1], y, out=out[first + total, ...])
        start = first
    return np.moveaxis(out, 0, -1)


def monomial_table(z: np.ndarray, degree: int) -> np.ndarray:
    """The monomials at ``z`` ``(n, k, 2)`` with the monomial axis first: ``(n, m, k)``.

    ``out[q, a, j] = H_a(z_qj)``: each point's block is a contiguous ``(m, k)`` matrix, the
    operand of the batched products ``coefficients (n, r, m) @ table`` over neighbours.

    >>> monomial_table(np.array([[[2.0, 3.0]]]), 1).tolist()
    [[[1.0], [2.0], [3.0]]]
    """
    z = np.asarray(z, dtype=float)
    n, k = z.shape[:2]
    out = np.empty((n, basis_size(degree), k))
    x, y = z[..., 0], z[..., 1]
    out[:, 0] = 1.0
    start = 0
    for total in range(1, degree + 1):
        first = start + total
        np.multiply(out[:, start:first], x[:, None, :], out=out[:, first:first + total])
        np.multiply(out[:, first - 1], y, out=out[:, first + total])
        start = first
    return out


@cache
def moment_index(degree: int) -> np.ndarray:
    """``(m, m)`` positions of ``alpha_a + alpha_b`` in the basis of degree ``2 degree``.

    ``H_a H_b = z^(alpha_a + alpha_b)``, so ``M = sum_j H_j H_j^T phi_j`` is read off the
    ``(2p + 1)(2p + 2)/2`` sums ``sum_j z_j^gamma phi_j``.

    >>> moment_index(1).tolist()
    [[0, 1, 2], [1, 3, 4], [2, 4, 5]]
    """
    position = {tuple(e): i for i, e in enumerate(monomial_exponents(2 * degree).tolist())}
    exps = monomial_exponents(degree)
    out = np.array([[position[tuple(a + b)] for b in exps] for a in exps], dtype=np.int64)
    out.setflags(write=False)
    return out


def monomials_at_origin(degree: int, derivative: tuple[int, int] = (0, 0)) -> np.ndarray:
    """``D^derivative H(0)``: one non-zero entry, ``beta!``, at the monomial ``z^beta``."""
    exps = monomial_exponents(degree)
    out = np.zeros(len(exps))
    hit = np.flatnonzero((exps[:, 0] == derivative[0]) & (exps[:, 1] == derivative[1]))
    if hit.size:
        out[hit[0]] = factorial(derivative[0]) * factorial(derivative[1])
    return out


def _powers(values: np.ndarray, degree: int) -> list[np.ndarray]:
    """``[values**0, values**1, ..., values**degree]`` by repeated multiplication."""
    out = [np.ones_like(values)]
    for _ in range(degree):
        out.append(out[-1] * values)
    return out
