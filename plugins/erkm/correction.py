"""The error-reproducing correction of ERKM (Eqs. 45–49, 59–60): its right-hand sides and solve.

The correction coefficients at ``x`` solve ``M(x) b_beta = c_beta - sum_j R_j^(beta)(x) H_j`` for
every derivative ``beta`` at once; these helpers build ``c_beta`` and solve with the Cholesky
factor the core has already computed.
"""

from __future__ import annotations

import numpy as np

from tensionfield.kernels.monomials import monomials_at_origin
from tensionfield.kernels.windows import WINDOWS
from tensionfield.meshfree import KernelData

from .rational import DERIVATIVE_ORDERS


def origin_terms(degree: int, window_radius: float) -> np.ndarray:
    """Rows ``c_beta = (-1)^|beta| a^-|beta| H^(beta)(0)`` for :data:`DERIVATIVE_ORDERS` ``(6, m)``.

    ``a`` is the window radius that scales the monomials ``H((x - x_i)/a)``.

    >>> origin_terms(1, 2.0).tolist()[:3]
    [[1.0, 0.0, 0.0], [0.0, -0.5, 0.0], [0.0, 0.0, -0.5]]
    """
    rows = [(-1.0 / window_radius) ** (bx + by) * monomials_at_origin(degree, (bx, by))
            for bx, by in DERIVATIVE_ORDERS]
    return np.stack(rows) + 0.0                       # no signed zeros


def moment_solve(data: KernelData, rhs: np.ndarray) -> np.ndarray:
    """``M^-1 rhs`` for ``rhs`` ``(n, m, r)`` by substitution with the Cholesky factor of ``data``.

    Vectorised over points; the loops run over the ``m`` monomials.  Falls back to a batched LU
    solve when no factor is available.
    """
    lower = data.cholesky
    if lower is None:
        return data.solve(rhs)
    m = lower.shape[1]
    forward = np.empty_like(rhs)
    for i in range(m):
        partial = np.einsum("nj,njr->nr", lower[:, i, :i], forward[:, :i])
        forward[:, i] = (rhs[:, i] - partial) / lower[:, i, i, None]
    out = np.empty_like(rhs)
    for i in range(m - 1, -1, -1):
        partial = np.einsum("nj,njr->nr", lower[:, i + 1:, i], out[:, i + 1:])
        out[:, i] = (forward[:, i] - partial) / lower[:, i, i, None]
    return out


def reach_window(window: str, reach: float) -> float | None:
    """``phi(reach)`` just beyond ``reach`` (a fraction of the window radius).

    A node closer than ``reach`` has a larger window value, since the windows decrease strictly
    on ``[0, 1)``.  None if ``reach >= 1`` or the window is not strictly decreasing.
    """
    if reach >= 1.0:
        return None
    phi = WINDOWS[window]
    samples = phi(np.linspace(0.0, 1.0, 1001)[:-1])[0]
    if not np.all(np.diff(samples) < 0.0):
        return None
    return float(phi(np.array(min(reach * (1.0 + 1e-9), 1.0)))[0])
