"""Complete monomial bases in two variables and their derivatives, vectorised over points.

The basis of degree ``p`` holds ``(p + 1)(p + 2) / 2`` monomials ``z_x**a * z_y**b``, ``a + b <= p``,
ordered by total degree then by decreasing power of ``z_x``: 1, x, y, x², xy, y², ...
Approximants evaluate them at *scaled* offsets ``z = (x - x_i) / a`` for conditioning.
"""

from __future__ import annotations

from functools import lru_cache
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
    exps = monomial_exponents(degree)
    bx, by = derivative
    ex = exps[:, 0] - bx
    ey = exps[:, 1] - by
    coef = np.array([(factorial(a) // factorial(a - bx) if a >= bx else 0)
                     * (factorial(b) // factorial(b - by) if b >= by else 0)
                     for a, b in exps], dtype=float)
    z = np.asarray(z, dtype=float)
    powers_x = _powers(z[..., 0], degree)
    powers_y = _powers(z[..., 1], degree)
    out = np.zeros(z.shape[:-1] + (len(exps),))
    # one column per monomial: a loop over the few monomials, vectorised over points
    # (fancy indexing on the last axis was ~6x slower)
    for j in np.flatnonzero(coef):
        np.multiply(powers_x[ex[j]], powers_y[ey[j]], out=out[..., j])
        if coef[j] != 1.0:
            out[..., j] *= coef[j]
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
