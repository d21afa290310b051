"""Contract checks for membrane materials and tension-field relaxations.

Each ``check_*`` raises ``AssertionError`` with a message that says what failed; the test
suite runs them over every material here, and a third-party material can run them on its own
(they belong in ``tensionfield.testing`` once materials are plugins).  Finite differences are
judged by their order, not by a fixed tolerance: central differences converge at second order,
so halving the step must divide the error by about 4 until round-off (``~ eps |value| / h``)
is reached, while a wrong derivative stalls at its error.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .law import MembraneMaterial, green_strain
from .relaxation import TAUT

EPS = np.finfo(float).eps


def symmetric_unit(K: int, L: int) -> np.ndarray:
    """``sym(e_K ⊗ e_L)``: the perturbation of E along the component ``KL``."""
    D = np.zeros((2, 2))
    D[K, L] += 0.5
    D[L, K] += 0.5
    return D


def finite_difference_tangent(response: Callable, E: np.ndarray, h: float) -> np.ndarray:
    """``(S(E + h D) − S(E − h D)) / 2h`` for ``D = sym(e_K ⊗ e_L)``: ``C_IJKL`` of a tangent
    with the minor symmetries; ``response(E)`` returns anything with ``second_piola``."""
    out = np.empty(E.shape + (2, 2))
    for K in range(2):
        for L in range(2):
            D = h * symmetric_unit(K, L)
            out[..., K, L] = (response(E + D).second_piola
                              - response(E - D).second_piola) / (2 * h)
    return out


def finite_difference_stress(response: Callable, E: np.ndarray, h: float) -> np.ndarray:
    """``(W(E + h D) − W(E − h D)) / 2h``: ``S_KL`` for a symmetric ``S = ∂W/∂E``."""
    out = np.empty(E.shape)
    for K in range(2):
        for L in range(2):
            D = h * symmetric_unit(K, L)
            out[:, K, L] = (response(E + D).energy - response(E - D).energy) / (2 * h)
    return out


def check_second_order(exact: np.ndarray, differences: Callable[[float], np.ndarray], h: float,
                       what: str) -> tuple[float, float]:
    """Central differences at ``h`` and ``h/2`` approach ``exact`` at second order (the finer
    error at most a third of the coarser) or lie within a hundred times round-off.  Returns the
    two errors."""
    coarse = float(np.abs(exact - differences(h)).max())
    fine = float(np.abs(exact - differences(h / 2)).max())
    roundoff = 100 * EPS / (h / 2) * float(np.abs(exact).max())
    assert fine <= max(coarse / 3, roundoff), (
        f"{what}: central differences do not converge to it (error {coarse:.3e} at h = {h:g}, "
        f"{fine:.3e} at h/2; round-off {roundoff:.1e})")
    return coarse, fine


def check_material(material: MembraneMaterial, F: np.ndarray, h: float = 1e-3) -> None:
    """The material contract at deformation gradients ``F (n, 2, 2)``: ``∂S/∂E`` and
    ``S = ∂W/∂E`` against central differences, the minor and major symmetries of the tangent,
    frame indifference (``F → QF`` leaves ``W`` and ``S`` alone) and zero stress at rest."""
    E = green_strain(F)
    here = material.response(E)
    check_second_order(here.material_tangent,
                       lambda step: finite_difference_tangent(material.response, E, step), h,
                       f"{material.name} tangent dS/dE")
    check_second_order(here.second_piola,
                       lambda step: finite_difference_stress(material.response, E, step), h,
                       f"{material.name} stress dW/dE")
    C = here.material_tangent
    for axes, kind in (((0, 2, 1, 3, 4), "minor (IJ)"), ((0, 1, 2, 4, 3), "minor (KL)"),
                       ((0, 3, 4, 1, 2), "major")):
        gap = np.abs(C - C.transpose(axes)).max()
        assert gap <= 10 * EPS * np.abs(C).max(), f"{material.name} tangent lacks {kind} symmetry"
    angles = np.linspace(0.1, 6.0, len(F))
    Q = np.stack([[np.cos(angles), -np.sin(angles)], [np.sin(angles), np.cos(angles)]])
    turned = material.response(green_strain(np.einsum("ijn,njk->nik", Q, F)))
    for field in ("energy", "second_piola"):
        a, b = getattr(here, field), getattr(turned, field)
        assert np.abs(a - b).max() <= 100 * EPS * np.abs(a).max(), (
            f"{material.name} {field} changes under a rigid rotation of the deformed membrane")
    rest = material.response(np.zeros((1, 2, 2)))
    assert np.all(rest.second_piola == 0.0) and np.all(rest.energy == 0.0), (
        f"{material.name} is stressed at rest")


def check_relaxed(result, F: np.ndarray, scale: float, slack: bool = True) -> None:
    """A relaxed state at ``F``: nothing is carried across the wrinkles, ``σ n1 = 0`` in the
    current configuration (``n1 ⊥ F M``, ``M`` the reference tension ray), and with the slack
    extension no principal stress is compressive.  ``scale`` is the stress scale (a modulus
    times the thickness times a strain) against which 1e-12 counts as zero."""
    S = result.second_piola
    relaxed = result.state != TAUT
    current_ray = np.einsum("nij,nj->ni", F, result.major_direction)
    normal = np.stack([-current_ray[:, 1], current_ray[:, 0]], -1)
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    cauchy_force = np.einsum("niI,nIJ,njJ->nij", F, S, F) / np.linalg.det(F)[:, None, None]
    across = np.linalg.norm(np.einsum("nij,nj->ni", cauchy_force, normal), axis=1)[relaxed]
    assert across.size == 0 or across.max() <= 1e-12 * scale, (
        f"a relaxed state carries {across.max():.3e} across its wrinkles")
    if slack:
        minor = np.linalg.eigvalsh(cauchy_force)[:, 0]
        assert minor.min() >= -1e-12 * scale, (
            f"a relaxed state keeps a compressive principal stress {minor.min():.3e}")
