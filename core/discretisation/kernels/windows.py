"""Compactly supported radial window (weight) functions ``phi(r)``, ``r = |x - x_i| / a``.

Each window returns its value and ``d phi / d r``.  ``quartic`` is the paper's Eq. 62,
``(1 - r)^4``: continuous but with a kink at ``r = 0`` in 2-D, so it suits a basis whose
derivatives never differentiate the window (the paper's Eq. 49) but not direct derivatives of a
window, which use the C² ``quartic-spline`` or ``cubic-spline`` by default.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def quartic(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Paper Eq. 62: ``(1 - r)^4`` for ``r <= 1``."""
    s = np.clip(1.0 - r, 0.0, None)
    return s**4, -4.0 * s**3


def quartic_spline(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``1 - 6r² + 8r³ - 3r⁴`` (C², zero slope at the centre)."""
    inside = r < 1.0
    w = np.where(inside, 1.0 - 6.0 * r**2 + 8.0 * r**3 - 3.0 * r**4, 0.0)
    dw = np.where(inside, -12.0 * r + 24.0 * r**2 - 12.0 * r**3, 0.0)
    return w, dw


def cubic_spline(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cubic B-spline window, C², zero slope at the centre."""
    inner = r <= 0.5
    outer = (r > 0.5) & (r < 1.0)
    w = np.where(inner, 2.0 / 3.0 - 4.0 * r**2 + 4.0 * r**3,
                 np.where(outer, 4.0 / 3.0 - 4.0 * r + 4.0 * r**2 - 4.0 / 3.0 * r**3, 0.0))
    dw = np.where(inner, -8.0 * r + 12.0 * r**2,
                  np.where(outer, -4.0 + 8.0 * r - 4.0 * r**2, 0.0))
    return w, dw


WINDOWS: dict[str, Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]] = {
    "quartic": quartic,
    "quartic-spline": quartic_spline,
    "cubic-spline": cubic_spline,
}

#: the windows' numbers in the compiled loops
#: (:func:`tensionfield.discretisation.kernels.compiled._window_values`)
WINDOW_CODES = {"quartic": 0, "quartic-spline": 1, "cubic-spline": 2}

#: windows whose gradient is continuous everywhere (needed where the window is differentiated)
SMOOTH_WINDOWS = ("quartic-spline", "cubic-spline")


def radial_window(name: str, offsets: np.ndarray, radius: float | np.ndarray,
                  gradient: bool = False):
    """Window values at ``offsets = x - x_i`` of shape ``(..., 2)``; optionally ``grad_x phi``.

    ``radius`` is a scalar or an array of the shape ``offsets.shape[:-1]`` (one radius per
    offset: the window radius ``a_i`` of each neighbour), so ``phi(|x - x_i| / a_i)`` and
    ``grad_x phi = phi'(r) (x - x_i) / (a_i |x - x_i|)``.  The gradient at ``r = 0`` is taken as
    zero (exact for the smooth windows).

    >>> radial_window("quartic", np.array([[0.5, 0.0], [0.5, 0.0]]), np.array([1.0, 2.0])).tolist()
    [0.0625, 0.31640625]
    """
    dist = np.sqrt(np.einsum("...i,...i->...", offsets, offsets))
    r = dist / radius
    w, dw = WINDOWS[name](r)
    if not gradient:
        return w
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(dist > 0.0, dw / (radius * dist), 0.0)
    return w, offsets * scale[..., None]
