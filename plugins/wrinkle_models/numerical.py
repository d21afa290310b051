"""The wrinkle models over any membrane material, by the numerical relaxation.

The closed-form classes of :mod:`.models` relax the isotropic St. Venant–Kirchhoff membrane;
these subclasses keep everything else of them (where the relaxation lives: per point or per
cell, the output fields, the Roddeman cell tangent) and replace the two kernels,
:meth:`relax_strain` by :func:`tensionfield_materials.numerical_relaxation` of the material and
:meth:`plain_strain` by its plain response with the states classified.  Under ``small``
kinematics the material is linearised at rest.

Besides the exact relaxed energy they honour ``residual_stiffness`` (``W = (1 − ε) W_rel +
ε W``, in stress and tangent alike) and ``regularization`` (``ε`` times the plain tangent added
where relaxed, stresses unchanged); there is no smoothed relaxed energy for a general material,
so they have no ``configured_smoothing`` and the solver's continuation passes them by.  A point
where the relaxation finds no admissible tension field gets NaN stresses, which the solver's
line search treats as an inadmissible state.
"""

from __future__ import annotations

import attrs
import numpy as np

from tensionfield.physics.constitutive import TAUT, LinearisedMaterial
from tensionfield.physics.relaxation import numerical_relaxation, unrelaxed_response

from .models import BetaContinuous, Roddeman, SlackExtended, Unrelaxed


class NumericalRelaxation:
    """The two kernels of a wrinkle model for any material (a mixin before the model class)."""

    def __init__(self, material, kinematics: str = "finite", regularization: float = 0.0,
                 residual_stiffness: float = 0.0, relaxation_options: dict | None = None):
        self.material = material
        #: keyword arguments of :func:`~tensionfield_materials.numerical_relaxation`
        #: (``tolerance``, ``direction_tolerance``, ``max_iterations``)
        self.relaxation_options = dict(relaxation_options or {})
        self.law = material if kinematics == "finite" else LinearisedMaterial.of(material)
        self.thickness = float(material.thickness)
        self.kinematics = kinematics
        self.regularization = float(regularization)
        self.residual_stiffness = float(residual_stiffness)

    def plain_strain(self, E: np.ndarray):
        return unrelaxed_response(self.law, E)

    def relax_strain(self, E: np.ndarray, regularization: float | None = None):
        if not self.relax:
            return self.plain_strain(E)
        regularization = self.regularization if regularization is None else regularization
        eps = self.residual_stiffness
        r = numerical_relaxation(self.law, E, slack=self.slack_extended, on_failure="flag",
                                 **self.relaxation_options)
        S, C, W = r.second_piola, np.array(r.material_tangent), r.energy
        if regularization > 0.0 or eps > 0.0:
            plain = self.law.response(E)
            if regularization > 0.0:
                soft = (r.state != TAUT)[:, None, None, None, None]
                C = C + regularization * np.where(soft, plain.material_tangent, 0.0)
            if eps > 0.0:
                W = (1.0 - eps) * W + eps * plain.energy
                S = (1.0 - eps) * S + eps * plain.second_piola
                C = (1.0 - eps) * C + eps * plain.material_tangent
        failed = ~r.converged
        if failed.any():
            W = np.where(failed, np.nan, W)
            S = np.where(failed[:, None, None], np.nan, S)
            C = np.where(failed[:, None, None, None, None], np.nan, C)
        return attrs.evolve(r, second_piola=S, material_tangent=C, energy=W)


class NumericalRoddeman(NumericalRelaxation, Roddeman):
    """Roddeman's cell-uniform relaxation of any material."""


class NumericalBetaContinuous(NumericalRelaxation, BetaContinuous):
    """Pointwise β1 over any material; slack points keep the uniaxial response."""


class NumericalSlackExtended(NumericalRelaxation, SlackExtended):
    """Pointwise β1 and β2 over any material; slack points carry nothing."""


class NumericalUnrelaxed(NumericalRelaxation, Unrelaxed):
    """Any material's plain law with the states classified (compression allowed)."""
