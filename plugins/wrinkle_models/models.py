"""The wrinkle models as ConstitutiveModel plugins around the isotropic SVK membrane.

They differ in *where* the relaxation lives (PAPER_NOTES §3):

* ``roddeman`` (Roddeman et al. 1987): state, wrinkle direction, β and stress uniform over each
  integration cell, from the cell's mean deformation gradient (``cell_averaged = True``: the
  solver integrates it with cell-averaged gradients, so the tangent stays consistent); taut,
  wrinkled and slack;
* ``beta-continuous`` (Shaw & Roy §3): β1(X) at every integration point, a continuous field;
  slack points keep the wrinkled (uniaxial, β2 = 0) response;
* ``slack-extended`` (Eq. 23, 92): β1(X) and β2(X) at every point, slack zones carry no stress.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from tensionfield.constitutive import (IDENTITY, ConstitutiveModel, MaterialResponse,
                                       OutputField)

from .relaxed import STATE_MEANINGS, relaxed_response


class RelaxedMembrane(ConstitutiveModel):
    """Isotropic St. Venant–Kirchhoff membrane with tension-field relaxation."""

    name: ClassVar[str] = ""
    slack_extended: ClassVar[bool] = True
    relax: ClassVar[bool] = True
    cell_averaged: ClassVar[bool] = False

    def __init__(self, youngs_modulus: float, poisson_ratio: float, thickness: float = 1.0,
                 kinematics: str = "finite", regularization: float = 1e-6):
        self.youngs_modulus = float(youngs_modulus)
        self.poisson_ratio = float(poisson_ratio)
        self.thickness = float(thickness)
        self.kinematics = kinematics
        self.regularization = float(regularization)

    def strain(self, F: np.ndarray) -> np.ndarray:
        if self.kinematics == "small":
            H = F - IDENTITY
            return 0.5 * (H + np.swapaxes(H, 1, 2))
        return 0.5 * (np.einsum("nki,nkj->nij", F, F) - IDENTITY)

    def relaxed(self, F: np.ndarray, regularization: float | None = None):
        return relaxed_response(self.strain(F), self.youngs_modulus, self.poisson_ratio,
                                self.thickness, slack=self.slack_extended, relax=self.relax,
                                regularization=self.regularization if regularization is None
                                else regularization)

    def evaluate(self, deformation_gradient, state=None, cells=None, weights=None):
        F = np.asarray(deformation_gradient, dtype=float)
        r = self.relaxed(F)
        S, C = r.second_piola, r.material_tangent
        if self.kinematics == "small":
            force, tangent, reference = S, C, r.unrelaxed_second_piola
        else:
            force = np.einsum("niK,nKJ->niJ", F, S)
            reference = np.einsum("niK,nKJ->niJ", F, r.unrelaxed_second_piola)
            tangent = (np.einsum("ik,nJL->niJkL", IDENTITY, S)
                       + np.einsum("niI,nIJKL,nkK->niJkL", F, C, F))
        ray = r.major_direction
        angle = np.arctan2(ray[:, 1], ray[:, 0])
        angle = np.where(angle > np.pi / 2, angle - np.pi, angle)
        angle = np.where(angle <= -np.pi / 2, angle + np.pi, angle)
        fields = {
            "stress": OutputField(S / self.thickness, "stress",
                                  "second Piola-Kirchhoff stress (relaxed)"
                                  if self.kinematics == "finite" else "stress (relaxed)"),
            "strain": OutputField(self.strain(F), "strain", "Green-Lagrange strain"
                                  if self.kinematics == "finite" else "infinitesimal strain"),
            "state": OutputField(r.state, "flag", "membrane state (Table 1 criteria)",
                                 {"flag_values": np.array([0, 1, 2], dtype=np.int8),
                                  "flag_meanings": STATE_MEANINGS}),
            "beta1": OutputField(r.beta1, "dimensionless",
                                 "fictive stretching across the wrinkles (beta1)"),
            "beta2": OutputField(r.beta2, "dimensionless",
                                 "fictive stretching along the tension ray where slack (beta2)"),
            "tension_ray_angle": OutputField(angle, "angle", "tension-ray direction from the x "
                                             "axis, reference configuration"),
            "principal_stress": OutputField(r.principal_stress, "stress",
                                            "principal stresses (minor, major)",
                                            {"dims": ("principal",)}),
            "principal_strain": OutputField(r.principal_strain, "strain",
                                            "principal Green strains (minor, major)",
                                            {"dims": ("principal",)}),
            "thickness": OutputField(r.thickness, "length", "membrane thickness"),
        }
        return MaterialResponse(force, tangent, fields, reference_force=reference)

    def energy_density(self, deformation_gradient):
        return self.relaxed(np.asarray(deformation_gradient, float), 0.0).energy


class Roddeman(RelaxedMembrane):
    name = "roddeman"
    cell_averaged = True


class BetaContinuous(RelaxedMembrane):
    name = "beta-continuous"
    slack_extended = False


class SlackExtended(RelaxedMembrane):
    name = "slack-extended"


class Unrelaxed(RelaxedMembrane):
    """The plain SVK law with the states classified (compression allowed), for contrast."""

    name = "unrelaxed"
    relax = False
