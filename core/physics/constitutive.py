"""The ConstitutiveModel interface and the linear-elastic plane-stress membrane.

A model maps batched displacement gradients ``H = ∇u = F − I`` of shape ``(n, 2, 2)`` to the
first Piola membrane force ``P`` (force per unit reference length: stress times thickness), the
consistent tangent ``A = dP/dF = dP/dH`` of shape ``(n, 2, 2, 2, 2)`` and named per-point output
fields.  Under ``small`` kinematics the strain is ``sym H`` and ``P`` is the Cauchy membrane
force; under ``finite`` kinematics the strain is Green's ``E = sym H + ½ HᵀH`` and ``P = F S``.

Why ``H`` and not ``F``: in floating point ``F = I + H`` keeps ``H`` only to ``ε/|H|`` relative
(``ε`` the machine epsilon), so a strain of 1e-9 computed from ``F`` carries a relative error of
2e-7, and Newton's residual cannot fall below it; from ``H`` the strain is exact to round-off at
every load size (:func:`strain_of_gradient`).  Stresses and tangents may use ``F = I + H``
freely: ``P = S + H S`` is accurate relative to ``S``.

A *membrane material* (the ``tensionfield_materials`` hook) is the pure part of such a model: at
Green strains it returns a :class:`MembraneStress`; :class:`MaterialModel` makes it a
ConstitutiveModel, and a wrinkle model (the ``tensionfield_wrinkle_models`` hook) relaxes it;
both interfaces are in :mod:`tensionfield.physics.material_protocol`.
:func:`build_constitutive_model` resolves ``[material]`` and ``[wrinkling]`` through the registry.
The membrane state codes (:data:`TAUT`, :data:`WRINKLED`, :data:`SLACK`) are shared by every
wrinkle model.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from typing import ClassVar

import attrs
import numpy as np

from ..errors import ConfigError, PluginError
from ..plugin_framework.registry import get_registry
from ..problem.schema import Param, Schema

IDENTITY = np.eye(2)

#: membrane states (Table 1), as written to results with ``flag_values``/``flag_meanings``
TAUT, WRINKLED, SLACK = 0, 1, 2
STATE_MEANINGS = "taut wrinkled slack"


def symmetric_eigen(E: np.ndarray):
    """Eigenvalues ``e1 <= e2`` and unit eigenvectors ``N1, N2`` of symmetric ``(n, 2, 2)``.

    Closed form; for (numerically) equal eigenvalues the x and y axes are returned.

    >>> e1, e2, N1, N2 = symmetric_eigen(np.array([[[1.0, 0.0], [0.0, 3.0]]]))
    >>> float(e1[0]), float(e2[0]), N2[0].round(12).tolist()
    (1.0, 3.0, [0.0, 1.0])
    """
    a, b, c = E[:, 0, 0], E[:, 0, 1], E[:, 1, 1]
    mean = 0.5 * (a + c)
    radius = np.hypot(0.5 * (a - c), b)
    e1, e2 = mean - radius, mean + radius
    # angle of the major direction: tan(2θ) = 2b / (a - c)
    theta = 0.5 * np.arctan2(2.0 * b, a - c)
    N2 = np.stack([np.cos(theta), np.sin(theta)], axis=-1)
    N1 = np.stack([-np.sin(theta), np.cos(theta)], axis=-1)
    return e1, e2, N1, N2


@attrs.frozen(eq=False)
class MembraneStress:
    """A membrane material's response at ``n`` points (what ``record.response(E)`` returns).

    Attributes
    ----------
    energy : (n,) stored energy per unit reference area
    second_piola : (n, 2, 2) second Piola membrane force ``S = ∂W/∂E`` (stress times the
        reference thickness)
    material_tangent : (n, 2, 2, 2, 2) ``∂S_IJ/∂E_KL`` (may be a read-only broadcast view)
    thickness : (n,) current thickness
    """

    energy: np.ndarray
    second_piola: np.ndarray
    material_tangent: np.ndarray
    thickness: np.ndarray


def constant_moduli_response(moduli: np.ndarray, green_strain: np.ndarray,
                             thickness) -> MembraneStress:
    """The St. Venant–Kirchhoff response of constant moduli ``𝒞 (2, 2, 2, 2)`` (thickness
    included): ``S = 𝒞 : E``, ``W = ½ S : E``, the tangent ``𝒞`` at every point (a broadcast
    view), and ``thickness`` (a number for every point, or ``(n,)``).

    >>> C = np.zeros((2, 2, 2, 2)); C[0, 0, 0, 0] = 100.0
    >>> r = constant_moduli_response(C, np.array([[[0.01, 0.0], [0.0, 0.0]]]), 2.0)
    >>> float(r.second_piola[0, 0, 0]), float(r.energy[0]), r.thickness.tolist()
    (1.0, 0.005, [2.0])
    """
    E = np.asarray(green_strain, dtype=float)
    S = np.einsum("IJKL,nKL->nIJ", moduli, E)
    if np.ndim(thickness) == 0:
        thickness = np.full(len(E), float(thickness))
    return MembraneStress(0.5 * np.einsum("nIJ,nIJ->n", S, E), S,
                          np.broadcast_to(moduli, (len(E), 2, 2, 2, 2)), thickness)


def green_strain(deformation_gradient: np.ndarray) -> np.ndarray:
    """``E = (FᵀF − I) / 2`` for ``F`` of shape ``(n, 2, 2)`` (for a given ``F``; a model is
    handed ``H`` and uses :func:`strain_of_gradient`, exact at small strain)."""
    F = np.asarray(deformation_gradient, dtype=float)
    return 0.5 * (np.einsum("nki,nkj->nij", F, F) - IDENTITY)


def small_strain(deformation_gradient: np.ndarray) -> np.ndarray:
    """``ε = sym(F − I)`` for ``F`` of shape ``(n, 2, 2)``."""
    H = np.asarray(deformation_gradient, dtype=float) - IDENTITY
    return 0.5 * (H + np.swapaxes(H, 1, 2))


def strain_of_gradient(displacement_gradient: np.ndarray, kinematics: str) -> np.ndarray:
    """The strain of displacement gradients ``H (n, 2, 2)``: ``sym H`` (``small``) or Green's
    ``sym H + ½ HᵀH`` (``finite``), both without forming ``I + H`` (exact to round-off relative
    to the strain, however small).

    >>> H = np.array([[[1e-12, 0.0], [0.0, 0.0]]])
    >>> small, green = strain_of_gradient(H, "small"), strain_of_gradient(H, "finite")
    >>> float(small[0, 0, 0]), float(green[0, 0, 0])
    (1e-12, 1.0000000000005e-12)
    >>> F = np.eye(2) + H                                  # from F, the strain is round-off
    >>> float(0.5 * (F[0, 0, 0]**2 - 1.0))
    1.000088900582341e-12
    """
    H = np.asarray(displacement_gradient, dtype=float)
    E = 0.5 * (H + np.swapaxes(H, 1, 2))
    if kinematics == "finite":
        E = E + 0.5 * np.einsum("nki,nkj->nij", H, H)
    return E


def gradient_of(deformation_gradient: np.ndarray) -> np.ndarray:
    """``H = F − I``: what a model is evaluated at, for a given ``F`` (tests, contract checks).
    The solver forms ``H`` from the displacements directly."""
    return np.asarray(deformation_gradient, dtype=float) - IDENTITY


def deformation_of_gradient(displacement_gradient: np.ndarray) -> np.ndarray:
    """``F = I + H`` (for stresses and tangents; not for the strain, see the module note)."""
    return IDENTITY + np.asarray(displacement_gradient, dtype=float)


def first_piola(deformation_gradient: np.ndarray, response: MembraneStress):
    """``(P, A)``: the first Piola membrane force ``P = F S`` and its tangent
    ``A_iJkL = ∂P_iJ/∂F_kL = δ_ik S_JL + F_iI C_IJKL F_kK``."""
    F = np.asarray(deformation_gradient, dtype=float)
    S, C = response.second_piola, response.material_tangent
    P = np.einsum("niK,nKJ->niJ", F, S)
    A = (np.einsum("ik,nJL->niJkL", IDENTITY, S)
         + np.einsum("niI,nIJKL,nkK->niJkL", F, C, F, optimize=True))
    return P, A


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

    For a model whose relaxation is uniform per cell, ``S_q = S(E_q) + ΔS_c(Ē_c)``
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


#: the values of :attr:`ConstitutiveModel.fold_rule`
FOLD_RULES = ("relaxed", "anywhere", "nowhere")


class ConstitutiveModel(abc.ABC):
    """Stress from deformation, vectorised over points.

    ``cells`` (the background cell of each point) and ``weights`` are passed for models whose
    state lives on cells or is projected over them; others ignore them.
    """

    name: ClassVar[str] = ""
    kinematics: str = "small"
    #: which points may fold over (det F <= 0) under finite kinematics, one of
    #: :data:`FOLD_RULES`; the solver treats a fold anywhere else as inadmissible (an infinite
    #: potential), so the iterates cannot cross det F = 0 there:
    #:
    #: * ``"relaxed"`` (the default): points whose state is not taut (wrinkled, slack): their
    #:   relaxed energy depends on C = FᵀF only and is finite at det F = 0, so a relaxed
    #:   membrane contracts across its wrinkles and a slack zone crumples at no cost; a taut
    #:   point may not (a law with a ln J barrier is infinite at det F = 0, and a
    #:   discrete step must not jump its barrier);
    #: * ``"anywhere"``: every point, for an energy of C alone that is finite at det F = 0 in
    #:   every state (the relaxed St. Venant–Kirchhoff membrane: a taut point that folded while
    #:   relaxed has the energy of its mirror image, and a wall there pinned the iterations);
    #: * ``"nowhere"``: no point (an energy with a ln J barrier at every point; or compression
    #:   allowed, where St. Venant–Kirchhoff has spurious equilibria past its limit load).
    fold_rule: str = "relaxed"

    @property
    def is_linear(self) -> bool:
        """True when the tangent does not depend on the deformation (one factorisation serves
        every Newton iteration and load step)."""
        return False

    @abc.abstractmethod
    def evaluate(self, displacement_gradient: np.ndarray, state: Mapping | None = None,
                 cells: np.ndarray | None = None, weights: np.ndarray | None = None
                 ) -> MaterialResponse:
        """Response at displacement gradients ``H = F − I`` of shape ``(n, 2, 2)``."""

    def strain(self, displacement_gradient: np.ndarray) -> np.ndarray:
        """The model's strain measure at ``H`` (:func:`strain_of_gradient` of its kinematics):
        the scale of the deformation the solver's continuation reads."""
        return strain_of_gradient(displacement_gradient, self.kinematics)

    def energy_density(self, displacement_gradient: np.ndarray, cells: np.ndarray | None = None,
                       weights: np.ndarray | None = None) -> np.ndarray:
        """Stored energy per unit reference area, ``(n,)`` (for energy norms and checks); a
        model whose state lives on cells spreads each cell's share evenly over its points."""
        raise NotImplementedError


class WrappedModel(ConstitutiveModel):
    """A model that changes another one's response (``inner``) and is otherwise that model:
    every member it does not define (smoothing, residual stiffness, the state's names, ...) is
    the inner model's, the smoothing also when set."""

    def __init__(self, inner: ConstitutiveModel):
        self.inner = inner
        self.name = inner.name
        self.kinematics = inner.kinematics

    def __getattr__(self, name):
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def smoothing(self) -> float:
        return self.inner.smoothing

    @smoothing.setter
    def smoothing(self, value: float) -> None:
        self.inner.smoothing = value

    @property
    def is_linear(self) -> bool:
        return False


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

    def evaluate(self, displacement_gradient, state=None, cells=None, weights=None):
        H = np.asarray(displacement_gradient, dtype=float)
        strain = self.strain(H)
        F = deformation_of_gradient(H)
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

    def energy_density(self, displacement_gradient, cells=None, weights=None):
        strain = self.strain(np.asarray(displacement_gradient, dtype=float))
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


@attrs.frozen
class LinearisedMaterial:
    """A material linearised at rest, ``S = 𝒞₀ : E`` with ``𝒞₀`` its tangent at ``E = 0``: what
    ``small`` kinematics uses (the same law for St. Venant–Kirchhoff materials)."""

    name: str
    thickness: float
    moduli: np.ndarray = attrs.field(eq=False, repr=False)

    @classmethod
    def of(cls, material) -> "LinearisedMaterial":
        rest = material.response(np.zeros((1, 2, 2)))
        return cls(f"{material.name} (linearised)", float(material.thickness),
                   np.array(rest.material_tangent[0]))

    def response(self, green_strain: np.ndarray) -> MembraneStress:
        return constant_moduli_response(self.moduli, green_strain, self.thickness)


class MaterialModel(ConstitutiveModel):
    """Any membrane material as a ConstitutiveModel, without wrinkling.

    ``finite``: ``E`` Green's strain, ``P = F S(E)`` (:func:`first_piola`); ``small``: the
    material linearised at rest (:class:`LinearisedMaterial`), ``P = S(ε)``, a linear model.
    """

    def __init__(self, material, kinematics: str = "finite"):
        self.material = material
        self.name = material.name
        self.kinematics = kinematics
        self.law = material if kinematics == "finite" else LinearisedMaterial.of(material)

    @property
    def is_linear(self) -> bool:
        return self.kinematics == "small"

    def evaluate(self, displacement_gradient, state=None, cells=None, weights=None):
        H = np.asarray(displacement_gradient, dtype=float)
        E = self.strain(H)
        F = deformation_of_gradient(H)
        r = self.law.response(E)
        if self.kinematics == "finite":
            force, tangent = first_piola(F, r)
            stress_name = "second Piola-Kirchhoff stress"
        else:
            force = r.second_piola
            tangent = np.broadcast_to(r.material_tangent, (len(F), 2, 2, 2, 2))
            stress_name = "Cauchy stress"
        fields = {
            "stress": OutputField(r.second_piola / self.law.thickness, "stress", stress_name),
            "strain": OutputField(E, "strain", "Green-Lagrange strain"
                                  if self.kinematics == "finite" else "infinitesimal strain"),
            "thickness": OutputField(np.asarray(r.thickness, float), "length",
                                     "membrane thickness"),
        }
        return MaterialResponse(force, tangent, fields, energy=r.energy)

    def energy_density(self, displacement_gradient, cells=None, weights=None):
        return self.law.response(self.strain(np.asarray(displacement_gradient, float))).energy


def build_constitutive_model(material: Mapping, wrinkling: Mapping | None = None,
                             kinematics: str = "finite",
                             regularization: float = 0.0) -> ConstitutiveModel:
    """The ConstitutiveModel of resolved ``[material]`` and ``[wrinkling]`` tables.

    ``[material] type`` names a registered material (``tensionfield_materials``): its record is
    built (which validates its parameters) and, with a ``[wrinkling] type``, relaxed by that
    registered wrinkle model; without one it is the material's own model or
    :class:`MaterialModel`.  Raises :class:`ConfigError` naming the key, the value and the
    registered names.
    """
    registry = get_registry()
    table = dict(material)
    name = table.pop("type")
    options = dict(wrinkling or {})
    wrinkle_name = options.pop("type", None)
    try:
        spec = registry.get("material", name)
    except PluginError as exc:
        raise ConfigError(f"[material] type: {exc}") from None
    try:
        record = spec.factory(**table)
    except ValueError as exc:
        raise ConfigError(f"[material] type = {name!r}: {exc}") from None
    if wrinkle_name is None:
        return (spec.model(record, kinematics) if spec.model is not None
                else MaterialModel(record, kinematics))
    wrinkle = registry.get("wrinkle_model", wrinkle_name)
    if options.get("residual_stiffness", 0.0) is None:
        # absent: the exact energy (the solver may regularise later, see stepping.solve_steps)
        options["residual_stiffness"] = 0.0
    return wrinkle.factory(record, kinematics=kinematics, regularization=regularization,
                           **options)
