"""What a membrane material is: a pure map from Green strains to energy, stress and tangent.

A material here is hyperelastic and written in the reference configuration: at Green strains
``E = (FᵀF − I)/2`` of shape ``(n, 2, 2)`` it returns

* the stored energy per unit reference area ``W (n,)``,
* the second Piola membrane force ``S = ∂W/∂E (n, 2, 2)`` (stress times reference thickness),
* the material tangent ``∂S/∂E (n, 2, 2, 2, 2)`` with the minor symmetries
  ``C_IJKL = C_JIKL = C_IJLK`` (and the major one, being a second derivative),
* the current thickness ``(n,)``.

Frame indifference is built in: everything depends on ``F`` only through ``C = FᵀF``.  A
constitutive model turns this into the first Piola force ``P = F S`` and the tangent
``A_iJkL = δ_ik S_JL + F_iI C_IJKL F_kK`` (as :mod:`tensionfield_wrinkle_models.models` does).
"""

from __future__ import annotations

from typing import ClassVar, Protocol

import attrs
import numpy as np

IDENTITY = np.eye(2)


@attrs.frozen(eq=False)
class MembraneStress:
    """A material's response at ``n`` points.

    Attributes
    ----------
    energy : (n,) stored energy per unit reference area
    second_piola : (n, 2, 2) second Piola membrane force ``S = ∂W/∂E``
    material_tangent : (n, 2, 2, 2, 2) ``∂S_IJ/∂E_KL`` (may be a read-only broadcast view)
    thickness : (n,) current thickness
    """

    energy: np.ndarray
    second_piola: np.ndarray
    material_tangent: np.ndarray
    thickness: np.ndarray


class MembraneMaterial(Protocol):
    """The interface the tension-field relaxation needs from a material.

    ``thickness`` is the reference thickness (the relaxation reports stresses per unit reference
    volume, ``S / thickness``); ``response`` must be vectorised over the leading axis and give
    ``S = 0`` at ``E = 0`` (a natural reference state).
    """

    name: ClassVar[str]
    thickness: float

    def response(self, green_strain: np.ndarray) -> MembraneStress: ...


def green_strain(deformation_gradient: np.ndarray) -> np.ndarray:
    """``E = (FᵀF − I) / 2`` for ``F`` of shape ``(n, 2, 2)``."""
    F = np.asarray(deformation_gradient, dtype=float)
    return 0.5 * (np.einsum("nki,nkj->nij", F, F) - IDENTITY)


def first_piola(deformation_gradient: np.ndarray, response: MembraneStress):
    """``(P, A)``: the first Piola membrane force ``P = F S`` and its tangent
    ``A_iJkL = ∂P_iJ/∂F_kL = δ_ik S_JL + F_iI C_IJKL F_kK`` (what a ConstitutiveModel returns)."""
    F = np.asarray(deformation_gradient, dtype=float)
    S, C = response.second_piola, response.material_tangent
    P = np.einsum("niK,nKJ->niJ", F, S)
    A = (np.einsum("ik,nJL->niJkL", IDENTITY, S)
         + np.einsum("niI,nIJKL,nkK->niJkL", F, C, F, optimize=True))
    return P, A


def require(name: str, value: float, condition: bool, allowed: str) -> None:
    """Raise ``ValueError("<name> must <allowed>, got <value>")`` unless ``condition``."""
    if not condition:
        raise ValueError(f"{name} must {allowed}, got {value!r}")


def positive(name: str, value: float) -> float:
    """``float(value)``, checked finite and ``> 0``."""
    value = float(value)
    require(name, value, bool(np.isfinite(value) and value > 0.0), "be > 0")
    return value
