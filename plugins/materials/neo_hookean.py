"""Incompressible neo-Hookean membrane (balloons, rubber sheets).

With the in-plane ``C = I + 2E`` (2×2) and the thickness stretch from incompressibility,
``λ3² = C33 = 1 / det C`` (plane stress: the pressure eliminated by ``σ33 = 0``),

    W = μ H0 / 2 (tr C + C33 − 3),
    S = 2 ∂W/∂C = μ H0 (I − C33 C⁻¹),
    ∂S/∂E = 2 μ H0 C33 [C⁻¹ ⊗ C⁻¹ + ½ (C⁻¹_IK C⁻¹_JL + C⁻¹_IL C⁻¹_JK)],

using ``∂C33/∂C = −C33 C⁻¹`` and ``∂C⁻¹_IJ/∂C_KL = −½ (C⁻¹_IK C⁻¹_LJ + C⁻¹_IL C⁻¹_KJ)``.  The
current thickness is ``H = H0 λ3 = H0 / sqrt(det C)``.  Uniaxial tension ``λ`` has the natural
width stretch ``λ^(−1/2)`` and ``S11 = μ H0 (1 − λ⁻³)``.  Requires ``det C > 0``.
"""

from __future__ import annotations

from typing import ClassVar

import attrs
import numpy as np

from .law import IDENTITY, MembraneStress, positive


def validate_neo_hookean(shear_modulus: float, thickness: float) -> None:
    """Raise ``ValueError`` unless ``μ > 0`` and ``H0 > 0``."""
    positive("shear_modulus", shear_modulus)
    positive("thickness", thickness)


def neo_hookean(green_strain: np.ndarray, shear_modulus: float,
                thickness: float) -> MembraneStress:
    """Energy, second Piola membrane force, tangent and current thickness.

    Examples
    --------
    >>> lam = 2.0                                   # uniaxial stretch, natural width
    >>> F = np.diag([lam, lam**-0.5])[None]
    >>> E = 0.5 * (F.transpose(0, 2, 1) @ F - np.eye(2))
    >>> r = neo_hookean(E, shear_modulus=1.0, thickness=1.0)
    >>> np.round(r.second_piola[0], 12).tolist(), round(float(r.thickness[0]), 12)
    ([[0.875, 0.0], [0.0, 0.0]], 0.707106781187)
    """
    E = np.asarray(green_strain, dtype=float)
    mu_h = float(shear_modulus) * float(thickness)
    C = IDENTITY + 2.0 * E
    det = C[:, 0, 0] * C[:, 1, 1] - C[:, 0, 1] * C[:, 1, 0]
    inverse = np.stack([np.stack([C[:, 1, 1], -C[:, 0, 1]], -1),
                        np.stack([-C[:, 1, 0], C[:, 0, 0]], -1)], -2) / det[:, None, None]
    c33 = 1.0 / det
    W = 0.5 * mu_h * (C[:, 0, 0] + C[:, 1, 1] + c33 - 3.0)
    S = mu_h * (IDENTITY - c33[:, None, None] * inverse)
    tangent = (2.0 * mu_h * c33)[:, None, None, None, None] * (
        np.einsum("nIJ,nKL->nIJKL", inverse, inverse)
        + 0.5 * (np.einsum("nIK,nJL->nIJKL", inverse, inverse)
                 + np.einsum("nIL,nJK->nIJKL", inverse, inverse)))
    return MembraneStress(W, S, tangent, float(thickness) * np.sqrt(c33))


@attrs.frozen
class NeoHookean:
    """The incompressible neo-Hookean membrane (config ``neo-hookean``)."""

    name: ClassVar[str] = "neo-hookean"
    shear_modulus: float = attrs.field(converter=float)
    thickness: float = attrs.field(default=1.0, converter=float)

    def __attrs_post_init__(self):
        validate_neo_hookean(self.shear_modulus, self.thickness)

    def response(self, green_strain: np.ndarray) -> MembraneStress:
        return neo_hookean(green_strain, self.shear_modulus, self.thickness)
