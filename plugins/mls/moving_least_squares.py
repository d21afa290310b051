"""Lancaster–Salkauskas moving least squares in the classic ``A(x)``, ``B(x)`` formulation.

The local fit at ``x`` uses a *fixed* polynomial basis ``p(y) = H((xr - y) / s)`` about a
reference point ``xr`` (``s`` the monomial scale, one length for all nodes; the windows
``phi_i`` have a radius ``a_i`` per node).  With ``p_i = p(x_i)``,

    A(x) = sum_i p_i p_i^T phi_i(x),    B(x) = [p_i phi_i(x)],
    Psi_i(x) = p(x)^T A^{-1}(x) p_i phi_i(x) = c^T p_i phi_i,    c = A^{-1} p(x).

Since ``p_i`` does not move with ``x``, only the window and ``p(x)`` carry ``x``:

    dA = sum_i p_i p_i^T dphi_i,    dp(x) = -H^(e_d)(0) / s  (at xr = x),
    dc = A^{-1} (dp - dA c),        dPsi_i = (p_i . dc) phi_i + (p_i . c) dphi_i,

the full derivative (inverse of ``A`` differentiated), not the diffuse one.  The complete
polynomial space does not depend on ``xr``, so neither does ``Psi_i``; the formulas are taken at
``xr = x`` after differentiating, which makes ``p_i = H((x - x_i)/s)``, ``A`` the core's moment
matrix and ``p(x) = H(0)`` (well conditioned: the offsets scaled to about the unit disc).  ``s``
must not vary with ``x`` (it would add ``ds/dx`` terms to ``dp``), hence one scale for all.
"""

from __future__ import annotations

import numpy as np

from tensionfield.discretisation.kernels.monomials import monomials_at_origin


def mls_shape_functions(data, degree: int, radius: float, derivatives: int
                        ) -> tuple[np.ndarray, np.ndarray | None]:
    """MLS values and full first derivatives on one chunk of points.

    Parameters
    ----------
    data : tensionfield.discretisation.meshfree.KernelData
        neighbours, basis ``p_i`` (``data.basis``), window and, for derivatives, its gradient
    degree : int
        degree of the basis
    radius : float
        the monomial scale ``s`` (``data.monomial_scale``)
    derivatives : int
        0 for values only, 1 for values and gradients

    Returns
    -------
    values : (n, k) array
    gradients : (n, k, 2) array or None
    """
    basis, window = data.basis, data.window
    n, _, m = basis.shape
    coefficients = data.solve(np.broadcast_to(monomials_at_origin(degree), (n, m)))  # c
    fitted = np.matmul(basis, coefficients[..., None])[..., 0]                         # p_i . c
    values = fitted * window
    if derivatives < 1:
        return values, None
    window_gradient = data.window_gradient                                            # (n, k, 2)
    basis_slope = np.stack([monomials_at_origin(degree, beta) for beta in ((1, 0), (0, 1))],
                           axis=-1) / radius                                          # -dp
    window_term = fitted[..., None] * window_gradient                   # (p_i . c) dphi_i
    # dA c = sum_i p_i (p_i . c) dphi_i, both directions at once: (n, m, 2)
    moment_slope_c = np.matmul(basis.transpose(0, 2, 1), window_term)
    dcoefficients = -data.solve(basis_slope + moment_slope_c)                         # dc
    gradients = np.matmul(basis, dcoefficients)
    gradients *= window[..., None]
    gradients += window_term
    return values, gradients
