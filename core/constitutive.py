"""The ConstitutiveModel interface and the linear-elastic plane-stress membrane.

A model maps batched deformation gradients ``F`` of shape ``(n, 2, 2)`` to the first Piola
membrane force ``P`` (force per unit reference length: stress times thickness), the consistent
tangent ``A = dP/dF`` of shape ``(n, 2, 2, 2, 2)`` and named per-point output fields.  Under
``small`` kinematics the strain is ``sym(F - I)`` and ``P`` is the Cauchy membrane force; under
``finite`` kinematics the strain is Green's ``E = (FᵀF - I)/2`` and ``P = F S``.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import ClassVar

import attrs
import numpy as np

from .registry import ConstitutiveModelSpec
from .schema import Param, Schema

IDENTITY = np.eye(2)


@attrs.frozen(eq=False)
class OutputField:
    """A per-point output: values, the physical quantity (selects units) and a long name.

    ``quantity`` is one of ``"stress"``, ``"membrane_force"``, ``"strain"``, ``"length"``,
    ``"angle"``, ``"dimensionless"``, ``"flag"``.
    """

    values: np.ndarray
    quantity: str
    long_name: str
    attributes: Mapping = attrs.field(factory=dict)


@attrs.frozen(eq=False)
class CellTangent:
    """The part of a tangent that couples the points of a cell through its mean Green strain.

    For a model whose relaxation is uniform per cell (Roddeman), ``S_q = S(E_q) + ΔS_c(Ē_c)``
    with ``Ē_c = Σ_(q∈c) w_q E_q / W_c``; linearising gives, besides the pointwise tangent, the
    cell term ``W_c δĒ_c : ΔC_c : δĒ_c``, ``δE_q = sym(F_qᵀ δH_q)``, which the assembler adds.

    Attributes
    ----------
    cells : (n,) index of each point's cell in ``0 .. m-1``
    moduli : (m, 2, 2, 2, 2) ``ΔC_c = dΔS_c/dĒ_c``
    deformation_gradient : (n, 2, 2) ``F_q`` (the identity under small kinematics)
    """

    cells: np.ndarray
    moduli: np.ndarray
    deformation_gradient: np.ndarray


@attrs.frozen(eq=False)
class MaterialResponse:
    """What a constitutive model returns for ``n`` points.

    Attributes
    ----------
    membrane_force : (n, 2, 2) first Piola membrane force ``P`` (what the weak form integrates)
    tangent : (n, 2, 2, 2, 2) ``dP_iJ / dF_kL``
    fields : named per-point outputs (stress, strain, thickness, state, ...)
    state : per-point state carried to the next load step (empty for elastic laws)
    reference_force : (n, 2, 2) or None; the membrane force of the unrelaxed law, the scale
        against which residuals are measured where relaxation removes the stress (a slack
        membrane is in equilibrium with zero force)
    cell_tangent : :class:`CellTangent` or None; the tangent's coupling between the points of a
        cell, for models whose state lives on cells (then ``tangent`` is the pointwise part)
    energy : (n,) or None; stored energy per unit reference area, whose weighted sum over the
        points is the potential that ``membrane_force`` derives from (the Newton merit); None
        for a model that has no potential (the solver then calls
        :meth:`ConstitutiveModel.energy_density`)
    """

    membrane_force: np.ndarray
    tangent: np.ndarray
    fields: Mapping[str, OutputField] = attrs.field(factory=dict)
    state: Mapping[str, np.ndarray] = attrs.field(factory=dict)
    reference_force: np.ndarray | None = None
    cell_tangent: CellTangent | None = None
    energy: np.ndarray | None = None


class ConstitutiveModel(abc.ABC):
    """Stress from deformation, vectorised over points.

    ``cells`` (the background cell of each point) and ``weights`` are passed for models whose
    state lives on cells (Roddeman) or is projected (beta-continuous); others ignore them.
    """

    name: ClassVar[str] = ""
    kinematics: str = "small"

    @property
    def is_linear(self) -> bool:
        """True when the tangent does not depend on the deformation (one factorisation serves
        every Newton iteration and load step)."""
        return False

    @abc.abstractmethod
    def evaluate(self, deformation_gradient: np.ndarray, state: Mapping | None = None,
                 cells: np.ndarray | None = None, weights: np.ndarray | None = None
                 ) -> MaterialResponse:
        """Response at deformation gradients ``(n, 2, 2)``."""

    def energy_density(self, deformation_gradient: np.ndarray, cells: np.ndarray | None = None,
                       weights: np.ndarray | None = None) -> np.ndarray:
        """Stored energy per unit reference area, ``(n,)`` (for energy norms and checks); a
        model whose state lives on cells spreads each cell's share evenly over its points."""
        raise NotImplementedError


def plane_stress_moduli(youngs_modulus: float, poisson_ratio: float) -> tuple[float, float]:
    """``(lambda_bar, mu)``: the plane-stress Lamé pair, ``Eν/(1-ν²)`` and ``E/(2(1+ν))``."""
    return (youngs_modulus * poisson_ratio / (1.0 - poisson_ratio**2),
            youngs_modulus / (2.0 * (1.0 + poisson_ratio)))


def isotropic_tensor(lam: float, mu: float) -> np.ndarray:
    """``C_IJKL = lam δ_IJ δ_KL + mu (δ_IK δ_JL + δ_IL δ_JK)`` as a (2, 2, 2, 2) array."""
    d = IDENTITY
    return (lam * np.einsum("ij,kl->ijkl", d, d)
            + mu * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d)))


class LinearElastic(ConstitutiveModel):
    """Isotropic plane stress, linear in the strain measure of the kinematics.

    ``small``: Hooke's law in ``ε = sym(∇u)``; ``finite``: St. Venant–Kirchhoff,
    ``S = D0 [λ̄ tr(E) I + 2 μ E]`` (PAPER_NOTES §1).
    """

    name = "linear-elastic"

    def __init__(self, youngs_modulus: float, poisson_ratio: float, thickness: float = 1.0,
                 kinematics: str = "small"):
        self.youngs_modulus = float(youngs_modulus)
        self.poisson_ratio = float(poisson_ratio)
        self.thickness = float(thickness)
        self.kinematics = kinematics
        lam, mu = plane_stress_moduli(self.youngs_modulus, self.poisson_ratio)
        self.elasticity = isotropic_tensor(lam, mu)          # per unit volume
        self.membrane_elasticity = self.thickness * self.elasticity

    @property
    def is_linear(self) -> bool:
        return self.kinematics == "small"

    def strain(self, F: np.ndarray) -> np.ndarray:
        if self.kinematics == "small":
            H = F - IDENTITY
            return 0.5 * (H + np.swapaxes(H, 1, 2))
        return 0.5 * (np.einsum("nki,nkj->nij", F, F) - IDENTITY)

    def evaluate(self, deformation_gradient, state=None, cells=None, weights=None):
        F = np.asarray(deformation_gradient, dtype=float)
        strain = self.strain(F)
        stress = np.einsum("ijkl,nkl->nij", self.elasticity, strain)
        C = self.membrane_elasticity
        n = len(F)
        if self.kinematics == "small":
            force = self.thickness * stress
            tangent = np.broadcast_to(C, (n, 2, 2, 2, 2))
            stress_name = "Cauchy stress"
        else:
            S = self.thickness * stress
            force = np.einsum("niK,nKJ->niJ", F, S)
            tangent = (np.einsum("ik,nJL->niJkL", IDENTITY, S)
                       + np.einsum("niI,IJKL,nkK->niJkL", F, C, F))
            stress_name = "second Piola-Kirchhoff stress"
        fields = {
            "stress": OutputField(stress, "stress", stress_name),
            "strain": OutputField(strain, "strain",
                                  "infinitesimal strain" if self.kinematics == "small"
                                  else "Green-Lagrange strain"),
        }
        energy = 0.5 * self.thickness * np.einsum("nij,nij->n", stress, strain)
        return MaterialResponse(force, tangent, fields, energy=energy)

    def energy_density(self, deformation_gradient, cells=None, weights=None):
        strain = self.strain(np.asarray(deformation_gradient, dtype=float))
        return 0.5 * np.einsum("nij,ijkl,nkl->n", strain, self.membrane_elasticity, strain)


def _poisson_check(value: float) -> str | None:
    if not -1.0 < value < 0.5:
        return "must lie in (-1, 0.5) for an isotropic material"
    return None


LINEAR_ELASTIC_SCHEMA = Schema((
    Param("youngs_modulus", float, doc="Young's modulus E (stress units)", minimum=0.0,
          exclusive_minimum=True),
    Param("poisson_ratio", float, doc="Poisson's ratio ν", check=_poisson_check),
    Param("thickness", float, 1.0, "reference thickness D0 (length units)", minimum=0.0,
          exclusive_minimum=True),
))

LINEAR_ELASTIC_SPEC = ConstitutiveModelSpec(
    name="linear-elastic", factory=LinearElastic, schema=LINEAR_ELASTIC_SCHEMA,
    description="isotropic plane stress: Hooke (small) or St. Venant-Kirchhoff (finite)")
