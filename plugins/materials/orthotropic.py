"""Orthotropic St. Venant–Kirchhoff membrane in plane stress (films, coated fabrics, sails).

In the material axes ``a1 = (cos α, sin α)``, ``a2 = (−sin α, cos α)`` of the reference
configuration (``α = angle_deg``), plane-stress Hooke's law with ``ν21 = ν12 E2 / E1``:

    S11 = H0 (Q11 E11 + Q12 E22),  S22 = H0 (Q12 E11 + Q22 E22),  S12 = 2 H0 G12 E12,
    Q11 = E1 / (1 − ν12 ν21),  Q22 = E2 / (1 − ν12 ν21),  Q12 = ν12 E2 / (1 − ν12 ν21),

components taken in the material axes, i.e. ``𝒞_ijkl = R_ia R_jb R_kc R_ld 𝒞'_abcd`` with
``R = [a1 a2]``.  ``W = ½ S : E``, the tangent is the constant ``H0 𝒞``.  The stiffness is
positive definite iff ``E1, E2, G12 > 0`` and ``1 − ν12 ν21 > 0``, i.e. ``ν12² < E1 / E2``
(:func:`validate_orthotropic`).  The out-of-plane Poisson ratios are not parameters, so the
thickness is reported unchanged (``H0``).
"""

from __future__ import annotations

from typing import ClassVar

import attrs
import numpy as np

from tensionfield.physics.constitutive import constant_moduli_response

from .law import MembraneStress, positive, require


def validate_orthotropic(youngs_modulus_1: float, youngs_modulus_2: float,
                         shear_modulus_12: float, poisson_ratio_12: float, angle_deg: float,
                         thickness: float) -> None:
    """Raise ``ValueError`` naming the parameter, its value and the allowed range unless the
    plane-stress stiffness is positive definite and the thickness positive."""
    E1 = positive("youngs_modulus_1", youngs_modulus_1)
    E2 = positive("youngs_modulus_2", youngs_modulus_2)
    positive("shear_modulus_12", shear_modulus_12)
    positive("thickness", thickness)
    require("angle_deg", angle_deg, bool(np.isfinite(float(angle_deg))), "be finite")
    nu12 = float(poisson_ratio_12)
    bound = float(np.sqrt(E1 / E2))
    require("poisson_ratio_12", nu12, bool(np.isfinite(nu12) and nu12**2 < E1 / E2),
            f"lie in (-{bound:.6g}, {bound:.6g}): poisson_ratio_12² < youngs_modulus_1 / "
            f"youngs_modulus_2 = {E1 / E2:.6g} (1 − ν12 ν21 > 0, a positive definite "
            "stiffness)")


def material_axes(angle_deg: float) -> np.ndarray:
    """``R = [a1 a2]``: the columns are the material axes in the reference configuration."""
    a = np.deg2rad(float(angle_deg))
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def orthotropic_elasticity(youngs_modulus_1: float, youngs_modulus_2: float,
                           shear_modulus_12: float, poisson_ratio_12: float,
                           angle_deg: float = 0.0) -> np.ndarray:
    """The plane-stress elasticity tensor ``𝒞_IJKL`` (2, 2, 2, 2) per unit volume, in x-y."""
    validate_orthotropic(youngs_modulus_1, youngs_modulus_2, shear_modulus_12,
                         poisson_ratio_12, angle_deg, 1.0)
    E1, E2, G12 = float(youngs_modulus_1), float(youngs_modulus_2), float(shear_modulus_12)
    nu12 = float(poisson_ratio_12)
    nu21 = nu12 * E2 / E1
    d = 1.0 - nu12 * nu21
    local = np.zeros((2, 2, 2, 2))
    local[0, 0, 0, 0], local[1, 1, 1, 1] = E1 / d, E2 / d
    local[0, 0, 1, 1] = local[1, 1, 0, 0] = nu12 * E2 / d
    local[0, 1, 0, 1] = local[0, 1, 1, 0] = local[1, 0, 0, 1] = local[1, 0, 1, 0] = G12
    R = material_axes(angle_deg)
    return np.einsum("ia,jb,kc,ld,abcd->ijkl", R, R, R, R, local)


def orthotropic_svk(green_strain: np.ndarray, youngs_modulus_1: float, youngs_modulus_2: float,
                    shear_modulus_12: float, poisson_ratio_12: float, angle_deg: float,
                    thickness: float) -> MembraneStress:
    """Energy, second Piola membrane force and tangent of the orthotropic SVK membrane.

    Examples
    --------
    >>> E = np.array([[[0.0, 0.0], [0.0, 0.01]]])
    >>> r = orthotropic_svk(E, 100.0, 10.0, 5.0, 0.0, angle_deg=90.0, thickness=1.0)
    >>> round(float(r.second_piola[0, 1, 1]), 12)      # axis 1 (stiff) along y
    1.0
    """
    positive("thickness", thickness)
    moduli = float(thickness) * orthotropic_elasticity(
        youngs_modulus_1, youngs_modulus_2, shear_modulus_12, poisson_ratio_12, angle_deg)
    return constant_moduli_response(moduli, green_strain, thickness)


@attrs.frozen
class Orthotropic:
    """The orthotropic SVK membrane (config ``orthotropic``); parameters validated on creation,
    the elasticity tensor built once."""

    name: ClassVar[str] = "orthotropic"
    youngs_modulus_1: float = attrs.field(converter=float)
    youngs_modulus_2: float = attrs.field(converter=float)
    shear_modulus_12: float = attrs.field(converter=float)
    poisson_ratio_12: float = attrs.field(converter=float)
    angle_deg: float = attrs.field(default=0.0, converter=float)
    thickness: float = attrs.field(default=1.0, converter=float)
    moduli: np.ndarray = attrs.field(init=False, eq=False, repr=False)

    @moduli.default
    def _moduli(self):
        validate_orthotropic(self.youngs_modulus_1, self.youngs_modulus_2,
                             self.shear_modulus_12, self.poisson_ratio_12, self.angle_deg,
                             self.thickness)
        return self.thickness * orthotropic_elasticity(
            self.youngs_modulus_1, self.youngs_modulus_2, self.shear_modulus_12,
            self.poisson_ratio_12, self.angle_deg)

    def response(self, green_strain: np.ndarray) -> MembraneStress:
        return constant_moduli_response(self.moduli, green_strain, self.thickness)
