"""The reproducing-kernel correction of Liu et al. (1995) and its two kinds of gradient.

With scaled monomials ``H_i = H(z_i)``, ``z_i = (x - x_i) / a`` (``a`` the monomial scale, one
constant length for all nodes: the derivations below differentiate ``z`` with ``a`` fixed),
window ``phi_i`` (of radius ``a_i`` per node; only ``dphi_i`` sees it) and moment matrix
``M(x) = sum_i H_i H_i^T phi_i`` (built by :mod:`tensionfield.discretisation.meshfree`), the
corrected kernel is

    Psi_i(x) = H(0)^T M^{-1}(x) H_i phi_i = b^T H_i phi_i,    b = M^{-1} H(0).

*Direct* gradients differentiate this product.  Both ``M`` and ``H_i`` move with ``x``:
``d H_i / d x_d = H_i D_d`` with the constant differentiation matrix ``D_d`` of
:func:`differentiation_matrix` (which carries the ``1/a`` of ``dz/dx``), so

    dM b = D_d^T sum_i H_i (H_i.b) phi_i + sum_i H_i [(H_i D_d b) phi_i + (H_i.b) dphi_i],
    db   = -M^{-1} dM b,
    dPsi_i = (H_i.db + H_i D_d b) phi_i + (H_i.b) dphi_i.

*Implicit* (synchronised) gradients replace ``H(0)`` by the vector that makes the kernel
reproduce derivatives.  Taylor-expanding a polynomial ``q`` about ``x``,
``q(x_i) = sum_alpha D^alpha q(x) / alpha! (x_i - x)^alpha`` and ``x_i - x = -a z_i``, so
``sum_i g^T M^{-1} H_i phi_i q(x_i) = sum_alpha g_alpha (-a)^|alpha| D^alpha q(x) / alpha!``
(because ``sum_i M^{-1} H_i phi_i z_i^alpha = e_alpha``).  Choosing
``g = (-1)^|beta| a^{-|beta|} H^(beta)(0)`` (``H^(beta)(0) = beta! e_beta``) leaves exactly
``D^beta q(x)``:

    Psi_i^(beta)(x) = (-1)^|beta| a^{-|beta|} H^(beta)(0)^T M^{-1}(x) H_i phi_i.

No derivative of the window or of ``M`` appears, so any continuous window will do.

Every function works on one chunk of ``n`` points with ``k`` padded neighbours and ``m`` basis
functions; padding carries ``phi = 0`` and so yields zero shape functions.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from tensionfield.discretisation.kernels.monomials import monomial_exponents, monomials_at_origin


@lru_cache(maxsize=None)
def _unit_differentiation_matrix(degree: int, direction: int) -> np.ndarray:
    exps = monomial_exponents(degree)
    position = {tuple(e): j for j, e in enumerate(exps.tolist())}
    out = np.zeros((len(exps), len(exps)))
    for j, e in enumerate(exps.tolist()):
        if e[direction] > 0:
            lower = list(e)
            lower[direction] -= 1
            out[position[tuple(lower)], j] = e[direction]
    out.setflags(write=False)
    return out


def differentiation_matrix(degree: int, direction: int, radius: float) -> np.ndarray:
    """``D`` with ``d/dx_direction H((x - x_i)/radius) = H((x - x_i)/radius) @ D``.

    Column ``j`` of ``D`` holds ``alpha_d / radius`` in the row of ``z^(alpha - e_d)``, where
    ``z^alpha`` is monomial ``j``; so differentiating the basis is one small matrix product.

    >>> differentiation_matrix(1, 0, 2.0).tolist()
    [[0.0, 0.5, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    """
    return _unit_differentiation_matrix(degree, direction) / radius


def _rows_dot(basis: np.ndarray, coefficients: np.ndarray) -> np.ndarray:
    """``basis[q, j] . coefficients[q, :, r]`` for every neighbour: ``(n, k, r)``."""
    return np.matmul(basis, coefficients)


def _weighted_sum(basis: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``sum_j basis[q, j] * weights[q, j, r]``: ``(n, m, r)``."""
    return np.matmul(basis.transpose(0, 2, 1), weights)


def corrected_kernel(data, degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Corrected-kernel values ``Psi_i``.

    Parameters
    ----------
    data : tensionfield.discretisation.meshfree.KernelData
    degree : int
        degree of the basis in ``data``

    Returns
    -------
    values : (n, k) array
    coefficients : (n, m) array, ``b = M^{-1} H(0)``
    fitted : (n, k) array, ``H_i . b`` (the correction function at each neighbour)
    """
    origin = monomials_at_origin(degree)
    coefficients = data.solve(np.broadcast_to(origin, data.basis.shape[::2]))
    fitted = _rows_dot(data.basis, coefficients[..., None])[..., 0]
    return fitted * data.window, coefficients, fitted


def direct_gradients(data, degree: int, radius: float, coefficients: np.ndarray,
                     fitted: np.ndarray) -> np.ndarray:
    """``grad_x Psi_i`` by differentiating ``M^{-1}``, ``H_i`` and ``phi_i``: ``(n, k, 2)``.

    ``data.window_gradient`` must hold ``grad_x phi_i`` (a differentiable window); ``radius``
    is the monomial scale ``a`` (``data.monomial_scale``).
    ``coefficients`` and ``fitted`` come from :func:`corrected_kernel`.  Both directions go
    through each batched product together (last axis ``d``).
    """
    basis, window, window_gradient = data.basis, data.window, data.window_gradient
    diff = np.stack([differentiation_matrix(degree, d, radius) for d in range(2)])  # (2, m, m)
    shifted = np.einsum("dms,ns->nmd", diff, coefficients)            # D_d b: (n, m, 2)
    moving = _rows_dot(basis, shifted)                                 # dH_i . b: (n, k, 2)
    window_term = fitted[..., None] * window_gradient                  # (H_i.b) dphi_i
    weights = np.concatenate([(fitted * window)[..., None],
                              moving * window[..., None] + window_term], axis=-1)
    sums = _weighted_sum(basis, weights)                               # (n, m, 3); [..., 0] = M b
    dmoment_b = np.einsum("ns,dsm->nmd", sums[..., 0], diff) + sums[..., 1:]
    dcoefficients = -data.solve(dmoment_b)                             # db = -M^{-1} dM b
    gradients = _rows_dot(basis, dcoefficients + shifted)
    gradients *= window[..., None]
    gradients += window_term
    return gradients


def implicit_shape_functions(data, degree: int, radius: float, derivatives: int
                             ) -> tuple[np.ndarray, np.ndarray | None]:
    """Values and implicit (synchronised) gradients ``Psi_i^(beta)``, ``|beta| = 1``.

    One solve with the right-hand sides ``H(0)`` and ``-H^(e_d)(0) / a`` gives all of them
    (``a = radius``, the monomial scale).

    Returns
    -------
    values : (n, k) array
    gradients : (n, k, 2) array, or None when ``derivatives == 0``
    """
    targets = [monomials_at_origin(degree)]
    if derivatives >= 1:
        targets += [-monomials_at_origin(degree, beta) / radius for beta in ((1, 0), (0, 1))]
    rhs = np.broadcast_to(np.stack(targets, axis=-1),
                          (len(data.basis), data.basis.shape[2], len(targets)))
    kernel = _rows_dot(data.basis, data.solve(rhs)) * data.window[..., None]      # (n, k, r)
    return kernel[..., 0], (kernel[..., 1:] if derivatives >= 1 else None)
