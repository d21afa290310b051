"""What a membrane material is: a pure map from Green strains to energy, stress and tangent.

A material here is hyperelastic and written in the reference configuration: at Green strains
``E = (FᵀF − I)/2`` of shape ``(n, 2, 2)`` it returns

* the stored energy per unit reference area ``W (n,)``,
* the second Piola membrane force ``S = ∂W/∂E (n, 2, 2)`` (stress times reference thickness),
* the material tangent ``∂S/∂E (n, 2, 2, 2, 2)`` with the minor symmetries
  ``C_IJKL = C_JIKL = C_IJLK`` (and the major one, being a second derivative),
* the current thickness ``(n,)``.

The protocol a record satisfies is the core's
:class:`tensionfield.physics.material_protocol.MembraneMaterial`.  Frame indifference is built in: everything depends on ``F`` only through ``C = FᵀF``.  A
constitutive model turns this into the first Piola force ``P = F S`` and the tangent
``A_iJkL = δ_ik S_JL + F_iI C_IJKL F_kK`` (:func:`tensionfield.physics.constitutive.first_piola`).
"""

from __future__ import annotations

import numpy as np

# the record, the two maps and the material protocol live in the core, which every plugin shares
from tensionfield.physics.constitutive import IDENTITY, MembraneStress, first_piola, green_strain
from tensionfield.physics.material_protocol import MembraneMaterial

__all__ = ["IDENTITY", "MembraneMaterial", "MembraneStress", "first_piola", "green_strain",
           "positive", "require"]


def require(name: str, value: float, condition: bool, allowed: str) -> None:
    """Raise ``ValueError("<name> must <allowed>, got <value>")`` unless ``condition``."""
    if not condition:
        raise ValueError(f"{name} must {allowed}, got {value!r}")


def positive(name: str, value: float) -> float:
    """``float(value)``, checked finite and ``> 0``."""
    value = float(value)
    require(name, value, bool(np.isfinite(value) and value > 0.0), "be > 0")
    return value
