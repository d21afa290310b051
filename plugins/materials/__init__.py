"""Membrane materials as pure kernels, and a tension-field relaxation that works over any of them.

=================  ================================================  ==========================
material           parameters                                        kernel / record
=================  ================================================  ==========================
linear-elastic     youngs_modulus, poisson_ratio, thickness          isotropic_svk / IsotropicSVK
orthotropic        youngs_modulus_1, youngs_modulus_2,               orthotropic_svk / Orthotropic
                   shear_modulus_12, poisson_ratio_12, angle_deg,
                   thickness
neo-hookean        shear_modulus, thickness                          neo_hookean / NeoHookean
=================  ================================================  ==========================

Each kernel maps Green strains ``E (n, 2, 2)`` to a :class:`MembraneStress` (energy, second Piola
membrane force, material tangent, thickness); each record validates its parameters once and
offers ``response(E)``.  :func:`numerical_relaxation` (the core's,
:mod:`tensionfield.physics.relaxation`, re-exported) relaxes any such material by Roddeman's
fictive deformation (taut / wrinkled / slack, β1, β2, the tension ray, the consistent tangent),
and reproduces the isotropic closed form of :mod:`tensionfield_wrinkle_models.relaxed`.

The three are registered through the ``tensionfield_materials`` hook (:data:`MATERIAL_SPECS`):
``[material] type`` selects one, and every registered wrinkle model relaxes it.
"""

from __future__ import annotations

from .isotropic import IsotropicSVK, isotropic_svk, validate_isotropic
from .law import MembraneMaterial, MembraneStress, first_piola, green_strain
from .neo_hookean import NeoHookean, neo_hookean, validate_neo_hookean
from .orthotropic import (Orthotropic, material_axes, orthotropic_elasticity, orthotropic_svk,
                          validate_orthotropic)
# the numerical relaxation needs only the material protocol: it is the core's, re-exported here
from tensionfield.physics.relaxation import (SLACK, TAUT, WRINKLED, RelaxationError,
                                             RelaxationResult, classify_states,
                                             numerical_relaxation, unrelaxed_response)
from .specs import MATERIAL_SPECS

__all__ = [
    "SLACK", "TAUT", "WRINKLED", "IsotropicSVK", "MembraneMaterial", "MembraneStress",
    "NeoHookean", "Orthotropic", "RelaxationError", "RelaxationResult", "classify_states",
    "first_piola", "green_strain", "isotropic_svk", "material_axes", "neo_hookean",
    "numerical_relaxation", "orthotropic_elasticity", "orthotropic_svk", "validate_isotropic",
    "validate_neo_hookean", "validate_orthotropic", "unrelaxed_response", "MATERIAL_SPECS",
]


from tensionfield.plugin_framework.registry import hookimpl  # noqa: E402


@hookimpl
def tensionfield_materials():
    return list(MATERIAL_SPECS)
