"""The error-reproducing correction of ERKM (Eqs. 45–49, 59–60): its right-hand sides.

The correction coefficients at ``x`` solve ``M(x) b_beta = c_beta - sum_j R_j^(beta)(x) H_j`` for
every derivative ``beta`` at once (with the Cholesky factor the core's kernel data hold,
:meth:`tensionfield.discretisation.meshfree.KernelData.solve`); :func:`origin_terms` builds
``c_beta``.
"""

from __future__ import annotations

import numpy as np

from tensionfield.discretisation.kernels.monomials import monomials_at_origin

from .rational import DERIVATIVE_ORDERS


def origin_terms(degree: int, monomial_scale: float) -> np.ndarray:
    """Rows ``c_beta = (-1)^|beta| a^-|beta| H^(beta)(0)`` for :data:`DERIVATIVE_ORDERS` ``(6, m)``.

    ``a`` is the monomial scale, the one length scaling the monomials ``H((x - x_i)/a)`` (it
    must be the same for all nodes and points: ``c_beta`` differentiates ``H`` with ``a`` fixed).

    >>> origin_terms(1, 2.0).tolist()[:3]
    [[1.0, 0.0, 0.0], [0.0, -0.5, 0.0], [0.0, 0.0, -0.5]]
    """
    rows = [(-1.0 / monomial_scale) ** (bx + by) * monomials_at_origin(degree, (bx, by))
            for bx, by in DERIVATIVE_ORDERS]
    return np.stack(rows) + 0.0                       # no signed zeros
