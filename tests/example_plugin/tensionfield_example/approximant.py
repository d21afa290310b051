"""A kernel approximant of the example plugin, written against the public hooks only.

``LinearMls`` is moving least squares of degree 1 (Lancaster–Salkauskas, full derivatives):
with ``H_i = H((x - x_i)/s)`` (``data.basis``), the window ``phi_i`` and the moment matrix
``M = sum_i H_i H_i^T phi_i`` that the core forms and factorises,

    Psi_i = (H_i . c) phi_i,    c = M^{-1} H(0),
    grad Psi_i = (H_i . grad c) phi_i + (H_i . c) grad phi_i,
    grad c = -M^{-1} (H'(0) / s + sum_i H_i (H_i . c) grad phi_i),

``H'(0) / s`` the derivatives of the basis ``(1, x, y)`` scaled by ``s``.  The core does the
rest: supports, neighbours, kernel data, chunks, the numpy or numba backend.
"""

from __future__ import annotations

import numpy as np

from tensionfield.plugin import KernelApproximant, KernelData


class LinearMls(KernelApproximant):
    """Degree-1 moving least squares; every ``[approximant]`` key of the kernel approximants
    but ``degree`` (the window must have a continuous gradient)."""

    name = "example-mls"
    interpolating = False
    max_derivative_order = 1
    needs_window_gradient = True

    def __init__(self, discretisation, window: str = "quartic-spline", **params):
        super().__init__(discretisation, degree=1, window=window, **params)

    def shape_chunk(self, data: KernelData, derivatives: int) -> tuple:
        basis, window = data.basis, data.window                         # (n, k, 3), (n, k)
        n, _, m = basis.shape
        c = data.solve(np.broadcast_to(np.eye(m)[0], (n, m)))            # M^-1 H(0)
        fitted = np.einsum("nkm,nm->nk", basis, c)                       # H_i . c
        values = fitted * window
        if derivatives < 1:
            return values, None, None
        slope = np.eye(m)[:, 1:3] / data.monomial_scale                  # H'(0) / s: (m, 2)
        moment_slope_c = np.einsum("nkm,nk,nkd->nmd", basis, fitted, data.window_gradient)
        dc = -data.solve(slope + moment_slope_c)                         # grad c: (n, m, 2)
        gradients = (np.einsum("nkm,nmd->nkd", basis, dc) * window[..., None]
                     + fitted[..., None] * data.window_gradient)
        return values, gradients, None
