"""The wrinkle models as ConstitutiveModel plugins around the isotropic SVK membrane.

They differ in *where* the relaxation lives (PAPER_NOTES §3):

* ``roddeman`` (Roddeman et al. 1987): state, wrinkle direction and β uniform over each
  integration cell, from the cell's mean Green strain; each point keeps its elastic stress plus
  the cell's relaxation (see :class:`Roddeman`); taut, wrinkled and slack;
* ``beta-continuous`` (Shaw & Roy §3): β1(X) at every integration point, a continuous field;
  slack points keep the wrinkled (uniaxial, β2 = 0) response;
* ``slack-extended`` (Eq. 23, 92): β1(X) and β2(X) at every point, slack zones carry no stress.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from tensionfield.physics.constitutive import (IDENTITY, CellTangent, ConstitutiveModel,
                                               MaterialResponse, OutputField,
                                               deformation_of_gradient)

from .relaxed import STATE_MEANINGS, relaxed_response

#: the energies a residual stiffness may keep (``[wrinkling] residual_energy``)
RESIDUAL_ENERGIES = ("taut", "neo-hookean")


def cell_shares(local: np.ndarray, weights: np.ndarray, area: np.ndarray) -> np.ndarray:
    """Each point's share ``w_q / W_c`` of its cell's mean, ``1 / n_c`` in a cell of zero area."""
    count = np.bincount(local)
    empty = area[local] <= 0
    return np.where(empty, 1.0 / count[local], weights / np.where(empty, 1.0, area[local]))


def ray_angle(direction: np.ndarray) -> np.ndarray:
    """Angle of a line direction from the x axis, in (-π/2, π/2]."""
    angle = np.arctan2(direction[:, 1], direction[:, 0])
    angle = np.where(angle > np.pi / 2, angle - np.pi, angle)
    return np.where(angle <= -np.pi / 2, angle + np.pi, angle)


class RelaxedMembrane(ConstitutiveModel):
    """Isotropic St. Venant–Kirchhoff membrane with tension-field relaxation."""

    name: ClassVar[str] = ""
    slack_extended: ClassVar[bool] = True
    relax: ClassVar[bool] = True
    #: the relaxed energy is a function of each point's own strain (Roddeman: of its cell's mean)
    pointwise_relaxation: ClassVar[bool] = True

    def __init__(self, youngs_modulus: float, poisson_ratio: float, thickness: float = 1.0,
                 kinematics: str = "finite", regularization: float = 0.0,
                 residual_stiffness: float = 0.0, smoothing: float = 0.0,
                 residual_energy: str = "taut"):
        if residual_energy not in RESIDUAL_ENERGIES:
            raise ValueError(f"residual_energy = {residual_energy!r}: one of "
                             f"{', '.join(RESIDUAL_ENERGIES)}")
        self.youngs_modulus = float(youngs_modulus)
        self.poisson_ratio = float(poisson_ratio)
        self.thickness = float(thickness)
        self.kinematics = kinematics
        self.regularization = float(regularization)
        #: fraction of an elastic energy kept in every state (0: the exact relaxed energy)
        self.residual_stiffness = float(residual_stiffness)
        #: which it keeps (read by the solver's records): "taut" (the SVK law) or, under finite
        #: kinematics, "neo-hookean" (:func:`~tensionfield_wrinkle_models.relaxed
        #: .neo_hookean_energy`); under small kinematics the share is the linear taut law
        #: whatever was asked
        self.residual_energy = residual_energy if kinematics == "finite" else "taut"
        # which points may fold (ConstitutiveModel.fold_rule): the relaxed St. Venant–Kirchhoff
        # energy is a function of C = FᵀF, finite at det F = 0, in every state, so any point
        # may; the neo-Hookean share is infinite at det F = 0 at every point where it is kept
        # pointwise, so none may (Roddeman keeps it on each cell's mean strain only, and its
        # points keep the St. Venant–Kirchhoff law); without the relaxation (compression
        # allowed) none may either: St. Venant–Kirchhoff has spurious equilibria past its limit
        # load in compression.  Measured: a taut point that folded while wrinkled (corpus 01
        # with ERKM and Roddeman at full spacing, next to the loaded corner) pinned every
        # correction when only relaxed points could fold; allowed to, 01, 02 and 03 with ERKM
        # and Roddeman converge (studies/robustness/README.md, "Taut points may fold")
        barrier = (self.residual_stiffness > 0.0 and residual_energy == "neo-hookean"
                   and kinematics == "finite" and self.pointwise_relaxation)
        self.fold_rule = "nowhere" if barrier or not self.relax else "anywhere"
        #: width (a strain) of the smoothed relaxed energy; 0 is the exact one (the solver's
        #: continuation lowers it to this configured value, see tensionfield.solution.strategies)
        self.smoothing = self.configured_smoothing = float(smoothing)

    def relaxed(self, H: np.ndarray, regularization: float | None = None):
        """The relaxed response at displacement gradients ``H`` (the model's strain of them)."""
        return self.relax_strain(self.strain(H), regularization)

    def relax_strain(self, E: np.ndarray, regularization: float | None = None):
        """The relaxed response at strains ``E (n, 2, 2)``: a record with the fields of
        :class:`~tensionfield_wrinkle_models.relaxed.RelaxedResponse` (the closed form here;
        the numerical relaxation for other materials, :mod:`.numerical`)."""
        return relaxed_response(E, self.youngs_modulus, self.poisson_ratio,
                                self.thickness, slack=self.slack_extended, relax=self.relax,
                                regularization=self.regularization if regularization is None
                                else regularization, smoothing=self.smoothing,
                                residual_stiffness=self.residual_stiffness,
                                kinematics=self.kinematics,
                                residual_energy=self.residual_energy)

    def plain_strain(self, E: np.ndarray):
        """The unrelaxed response at strains ``E`` with the states classified."""
        return relaxed_response(E, self.youngs_modulus, self.poisson_ratio, self.thickness,
                                relax=False)

    def evaluate(self, displacement_gradient, state=None, cells=None, weights=None):
        H = np.asarray(displacement_gradient, dtype=float)
        r = self.relaxed(H)
        F = deformation_of_gradient(H)
        S, C = r.second_piola, r.material_tangent
        if self.kinematics == "small":
            force, tangent, reference = S, C, r.unrelaxed_second_piola
        else:
            force = np.einsum("niK,nKJ->niJ", F, S)
            reference = np.einsum("niK,nKJ->niJ", F, r.unrelaxed_second_piola)
            tangent = (np.einsum("ik,nJL->niJkL", IDENTITY, S)
                       + np.einsum("niI,nIJKL,nkK->niJkL", F, C, F, optimize=True))
        fields = self.output_fields(self.strain(H), S, r.state, r.beta1, r.beta2,
                                    ray_angle(r.major_direction), r.principal_stress,
                                    r.principal_strain, r.thickness)
        return MaterialResponse(force, tangent, fields, reference_force=reference,
                                energy=r.energy)

    def output_fields(self, E, S, state, beta1, beta2, angle, principal_stress,
                      principal_strain, thickness) -> dict:
        return {
            "stress": OutputField(S / self.thickness, "stress",
                                  "second Piola-Kirchhoff stress (relaxed)"
                                  if self.kinematics == "finite" else "stress (relaxed)"),
            "strain": OutputField(E, "strain", "Green-Lagrange strain"
                                  if self.kinematics == "finite" else "infinitesimal strain"),
            "state": OutputField(state, "flag", "membrane state (Table 1 criteria)",
                                 {"flag_values": np.array([0, 1, 2], dtype=np.int8),
                                  "flag_meanings": STATE_MEANINGS}),
            "beta1": OutputField(beta1, "dimensionless",
                                 "fictive stretching across the wrinkles (beta1)"),
            "beta2": OutputField(beta2, "dimensionless",
                                 "fictive stretching along the tension ray where slack (beta2)"),
            "tension_ray_angle": OutputField(angle, "angle", "tension-ray direction from the x "
                                             "axis, reference configuration"),
            "principal_stress": OutputField(principal_stress, "stress",
                                            "principal stresses (minor, major)",
                                            {"dims": ("principal",)}),
            "principal_strain": OutputField(principal_strain, "strain",
                                            "principal Green strains (minor, major)",
                                            {"dims": ("principal",)}),
            "thickness": OutputField(thickness, "length", "membrane thickness"),
        }

    def energy_density(self, displacement_gradient, cells=None, weights=None):
        return self.relaxed(np.asarray(displacement_gradient, float), 0.0).energy


class Roddeman(RelaxedMembrane):
    """State, wrinkle direction and β uniform over each integration cell (Roddeman et al.).

    The cell's relaxation is that of its mean Green strain ``Ē_c = Σ_q w_q E_q / W_c``:

        S_q = S(E_q) + [S_rel(Ē_c) − S(Ē_c)],

    the plain SVK stress at every point plus a correction uniform over the cell.  Because the
    SVK energy is quadratic in E, this is the stationary point of
    ``Σ_c [Σ_(q∈c) w_q W(E_q) + W_c (W_rel(Ē_c) − W(Ē_c))]``, i.e. of relaxing (over the wrinkle
    direction and β, Pipkin) each cell's energy as a whole; for P1 elements (F constant per
    cell) it is the pointwise relaxed law.  Unlike evaluating one cell-mean stress (a one-point
    rule), every point keeps its own elastic stress, so the higher-order bases keep their
    stiffness: only the mean strain of a cell loses the stiffness across its wrinkles.  The
    tangent is the pointwise elastic one plus the cell coupling ``W_c δĒ_c : (C_rel − C) : δĒ_c``
    (:class:`~tensionfield.physics.constitutive.CellTangent`).  States, β, ray angles and thickness
    are reported per cell; stresses per point.  Without ``cells`` each point is its own cell.
    """

    name = "roddeman"
    pointwise_relaxation = False

    def _cell_strains(self, H, cells, weights):
        local = np.unique(cells, return_inverse=True)[1].ravel()
        area = np.bincount(local, weights=weights)
        E = self.strain(H)
        # a cell of zero weight (points that only report, like nodal integration's nodes at
        # the default stabilisation) takes the plain mean of its points
        share = cell_shares(local, weights, area)
        mean = np.stack([np.bincount(local, weights=share * E[:, i, j])
                         for i in range(2) for j in range(2)], axis=-1).reshape(-1, 2, 2)
        return local, area, E, mean

    def evaluate(self, displacement_gradient, state=None, cells=None, weights=None):
        if cells is None or weights is None:
            return super().evaluate(displacement_gradient)
        H = np.asarray(displacement_gradient, dtype=float)
        F = deformation_of_gradient(H)
        local, _, E, mean = self._cell_strains(H, np.asarray(cells), np.asarray(weights, float))
        cell = self.relax_strain(mean)
        cell_plain, plain = self.plain_strain(mean), self.plain_strain(E)
        S = plain.second_piola + (cell.second_piola - cell_plain.second_piola)[local]
        moduli = cell.material_tangent - cell_plain.material_tangent
        C = plain.material_tangent
        if self.kinematics == "small":
            force, tangent, reference = S, C, plain.second_piola
            strain_map = np.broadcast_to(IDENTITY, F.shape)
        else:
            force = np.einsum("niK,nKJ->niJ", F, S)
            reference = np.einsum("niK,nKJ->niJ", F, plain.second_piola)
            tangent = (np.einsum("ik,nJL->niJkL", IDENTITY, S)
                       + np.einsum("niI,nIJKL,nkK->niJkL", F, C, F, optimize=True))
            strain_map = F
        fields = self.output_fields(
            E, S, cell.state[local], cell.beta1[local], cell.beta2[local],
            ray_angle(cell.major_direction)[local], np.linalg.eigvalsh(S / self.thickness),
            plain.principal_strain, cell.thickness[local])
        energy = plain.energy + (cell.energy - cell_plain.energy)[local]
        return MaterialResponse(force, tangent, fields, reference_force=reference,
                                cell_tangent=CellTangent(local, moduli, strain_map),
                                energy=energy)

    def energy_density(self, displacement_gradient, cells=None, weights=None):
        H = np.asarray(displacement_gradient, float)
        if cells is None or weights is None:
            return super().energy_density(H)
        local, _, E, mean = self._cell_strains(H, np.asarray(cells), np.asarray(weights, float))
        relaxed = self.relax_strain(mean, 0.0).energy
        return self.plain_strain(E).energy + (relaxed - self.plain_strain(mean).energy)[local]


class BetaContinuous(RelaxedMembrane):
    name = "beta-continuous"
    slack_extended = False


class SlackExtended(RelaxedMembrane):
    name = "slack-extended"


class Unrelaxed(RelaxedMembrane):
    """The plain SVK law with the states classified (compression allowed), for contrast."""

    name = "unrelaxed"
    relax = False
    #: compression allowed: St. Venant–Kirchhoff's equilibria past its limit load fold over,
    #: so no point may (over any material, :class:`.numerical.NumericalUnrelaxed`, as well)
    fold_rule = "nowhere"
