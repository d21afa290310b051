"""Cases and checks shared by the tests of the moving-least-squares and corrected-kernel
approximants (``test_mls.py``, ``test_rkpm.py``): the node layouts, the scaled monomials they
must reproduce, and dense exact and finite-difference shape-function gradients."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from tensionfield.testing.fixtures import rectangle_grid, rectangle_scattered

#: the comparisons of the compiled (numba) backend with the numpy reference need numba
needs_numba = pytest.mark.skipif(importlib.util.find_spec("numba") is None,
                                 reason="numba is not installed")

#: absolute tolerance of the reproduction checks (values and size-scaled gradients are O(1))
TOL = 1e-10
#: (layout, degree) of the reproduction tests
CASES = [("grid", 1), ("grid", 2), ("scattered", 1), ("scattered", 2), ("scattered", 3)]


def domain(kind: str, size: float = 1.0):
    """The square of side ``size``: a 9 x 9 grid (``"grid"``) or 120 scattered nodes."""
    if kind == "grid":
        return rectangle_grid(width=size, height=size, nx=9, ny=9)
    return rectangle_scattered(width=size, height=size, n=120)


def scaled_monomial(x: np.ndarray, alpha, size: float):
    """``q = ((x - c)/L)^alpha`` about the centre ``c`` and ``L * grad q`` (both O(1))."""
    z = (x - 0.5 * size) / size
    ax, ay = alpha
    value = z[:, 0] ** ax * z[:, 1] ** ay
    gx = ax * z[:, 0] ** max(ax - 1, 0) * z[:, 1] ** ay
    gy = ay * z[:, 0] ** ax * z[:, 1] ** max(ay - 1, 0)
    return value, np.column_stack([gx, gy])


def dense_gradients(shapes) -> np.ndarray:
    """The shape functions' exact gradients, ``(n, n_dofs, 2)`` dense."""
    return np.stack([shapes.matrix("dx").toarray(), shapes.matrix("dy").toarray()], axis=-1)


def fd_gradients(approximant, points: np.ndarray, h: float) -> np.ndarray:
    """Central differences of the shape functions: ``(n, n_dofs, 2)`` dense."""
    out = []
    for step in (np.array([h, 0.0]), np.array([0.0, h])):
        plus = approximant.evaluate(points + step, derivatives=0).matrix().toarray()
        minus = approximant.evaluate(points - step, derivatives=0).matrix().toarray()
        out.append((plus - minus) / (2 * h))
    return np.stack(out, axis=-1)
