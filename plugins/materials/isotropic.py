"""Isotropic St. Venant–Kirchhoff membrane in plane stress (PAPER_NOTES §1).

``S = H0 [λ̄ tr(E) I + 2 μ E]`` with the plane-stress pair ``λ̄ = Yν/(1−ν²)``,
``μ = Y/(2(1+ν))``; ``W = ½ S : E``; the tangent is the constant ``H0 𝒞``.  The thickness follows
from plane stress with the 3-D Lamé constant (Eq. 90): ``E33 = −ν/(1−ν) tr E``,
``H = H0 sqrt(1 + 2 E33)``.  This is the law that
:func:`tensionfield_wrinkle_models.relaxed.relaxed_response` relaxes in closed form, and the
reference for :func:`tensionfield_materials.numerical_relaxation`.
"""

from __future__ import annotations

from typing import ClassVar

import attrs
import numpy as np

from tensionfield.physics.constitutive import (constant_moduli_response, isotropic_tensor,
                                               plane_stress_moduli)
from tensionfield.physics.material_protocol import ISOTROPIC_SVK

from .law import MembraneStress, positive, require


def validate_isotropic(youngs_modulus: float, poisson_ratio: float, thickness: float) -> None:
    """Raise ``ValueError`` unless ``Y > 0``, ``−1 < ν < 0.5`` and ``H0 > 0``."""
    positive("youngs_modulus", youngs_modulus)
    positive("thickness", thickness)
    require("poisson_ratio", poisson_ratio, -1.0 < float(poisson_ratio) < 0.5,
            "lie in (-1, 0.5) for an isotropic material")


def isotropic_svk(green_strain: np.ndarray, youngs_modulus: float, poisson_ratio: float,
                  thickness: float) -> MembraneStress:
    """Energy, second Piola membrane force, tangent and thickness of the isotropic SVK membrane.

    Examples
    --------
    >>> E = np.array([[[0.01, 0.0], [0.0, 0.0]]])
    >>> r = isotropic_svk(E, youngs_modulus=100.0, poisson_ratio=0.0, thickness=2.0)
    >>> float(r.second_piola[0, 0, 0]), float(r.energy[0])
    (2.0, 0.01)
    """
    E = np.asarray(green_strain, dtype=float)
    Y, nu, H0 = float(youngs_modulus), float(poisson_ratio), float(thickness)
    moduli = H0 * isotropic_tensor(*plane_stress_moduli(Y, nu))
    e33 = -nu / (1.0 - nu) * (E[:, 0, 0] + E[:, 1, 1])
    return constant_moduli_response(moduli, E, H0 * np.sqrt(np.maximum(1.0 + 2.0 * e33, 0.0)))


@attrs.frozen
class IsotropicSVK:
    """The isotropic St. Venant–Kirchhoff membrane (config ``linear-elastic``, finite); it
    declares the capability ``isotropic-svk``, so wrinkle models relax it in closed form."""

    name: ClassVar[str] = "linear-elastic"
    capabilities: ClassVar[frozenset[str]] = frozenset({ISOTROPIC_SVK})
    youngs_modulus: float = attrs.field(converter=float)
    poisson_ratio: float = attrs.field(converter=float)
    thickness: float = attrs.field(default=1.0, converter=float)

    def __attrs_post_init__(self):
        validate_isotropic(self.youngs_modulus, self.poisson_ratio, self.thickness)

    def response(self, green_strain: np.ndarray) -> MembraneStress:
        return isotropic_svk(green_strain, self.youngs_modulus, self.poisson_ratio,
                             self.thickness)
