"""An isotropic prestress: a membrane force ``n₀`` added to the second Piola membrane force.

``S = S(E) + n₀ I`` is the stationary point of ``W(E) + n₀ tr E``, so the prestressed model has
an energy; under finite kinematics ``P = F S`` gains ``n₀ F`` and the tangent the geometric
stiffness ``n₀ δ_ik δ_JL``, which a flat membrane lacks out of its plane at rest.  It wraps a
plane model (``H (n, 2, 2)``); a spatial membrane wraps the prestressed plane model in
:class:`~tensionfield.physics.spatial.SpatialModel`, which turns both parts alike.
"""

from __future__ import annotations

import attrs
import numpy as np

from .constitutive import ConstitutiveModel, WrappedModel, deformation_of_gradient


class Prestressed(WrappedModel):
    """``model`` with the isotropic membrane force ``n0`` (force per length) added to ``S``
    (finite kinematics).  The "stress" field reports the total ``S / t`` where the model has a
    thickness; every other member is the model's."""

    def __init__(self, model: ConstitutiveModel, force: float):
        if model.kinematics != "finite":
            raise ValueError("a prestress needs finite kinematics")
        super().__init__(model)
        self.force = float(force)
        self.fold_rule = model.fold_rule

    def evaluate(self, displacement_gradient, state=None, cells=None, weights=None):
        H = np.asarray(displacement_gradient, dtype=float)
        r = self.inner.evaluate(H, state, cells, weights)
        n0 = self.force
        F = deformation_of_gradient(H)
        eye = np.eye(2)
        tangent = r.tangent + n0 * np.einsum("ik,JL->iJkL", eye, eye)
        fields = dict(r.fields)
        thickness = fields.get("thickness")
        if "stress" in fields and thickness is not None:
            stress, t = fields["stress"], np.asarray(thickness.values, dtype=float)
            share = np.divide(n0, t, out=np.zeros_like(t), where=t > 0.0)
            fields["stress"] = attrs.evolve(stress, values=stress.values
                                            + share[:, None, None] * eye)
        energy = None if r.energy is None else r.energy + n0 * np.trace(self.strain(H), 0, 1, 2)
        return attrs.evolve(r, membrane_force=r.membrane_force + n0 * F, tangent=tangent,
                            fields=fields, energy=energy)

    def energy_density(self, displacement_gradient, cells=None, weights=None):
        H = np.asarray(displacement_gradient, dtype=float)
        return (self.inner.energy_density(H, cells, weights)
                + self.force * np.trace(self.strain(H), 0, 1, 2))


def prestressed(model: ConstitutiveModel, force: float | None) -> ConstitutiveModel:
    """``model`` with a prestress ``force`` (None or 0: the model itself)."""
    return model if not force else Prestressed(model, force)



