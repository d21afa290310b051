"""What a membrane material and a wrinkle model are to the core: the two plugin interfaces.

A *membrane material* (``[material] type``, the ``tensionfield_materials`` hook) is pure data plus
one vectorised method, :class:`MembraneMaterial`; a *wrinkle model* (``[wrinkling] type``, the
``tensionfield_wrinkle_models`` hook) relaxes any material record into a
:class:`~tensionfield.physics.constitutive.ConstitutiveModel` with the members of
:class:`WrinkleModel`, which the solver reads.  Both are :class:`typing.Protocol` classes: a plugin
satisfies them by having the members, not by inheriting.

A material may declare *capabilities*: named closed forms it is an instance of, which a wrinkle
model may use instead of the numerical relaxation.  The core defines them (:data:`CAPABILITIES`),
so that a wrinkle model asks the record, never its class:

>>> import attrs
>>> @attrs.frozen
... class Film:
...     name = "film"
...     capabilities = frozenset({ISOTROPIC_SVK})
...     youngs_modulus: float
...     poisson_ratio: float
...     thickness: float = 1.0
>>> has_capability(Film(100.0, 0.3), ISOTROPIC_SVK), has_capability(object(), ISOTROPIC_SVK)
(True, False)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from .constitutive import MaterialResponse, MembraneStress

__all__ = ["CAPABILITIES", "ISOTROPIC_SVK", "MembraneMaterial", "SmoothedWrinkleModel",
           "WrinkleModel", "has_capability"]

#: the capability of a record that is the isotropic St. Venant–Kirchhoff membrane in plane
#: stress, ``S = H0 [λ̄ tr(E) I + 2 μ E]`` with ``λ̄ = Yν/(1−ν²)``, ``μ = Y/(2(1+ν))``: the record
#: has the attributes ``youngs_modulus`` (Y), ``poisson_ratio`` (ν) and ``thickness`` (H0), and
#: ``response`` is that law (the material contract checks it); a wrinkle model may then relax it
#: in closed form
ISOTROPIC_SVK = "isotropic-svk"

#: every capability the core defines, with what a record declaring it promises
CAPABILITIES: Mapping[str, str] = {
    ISOTROPIC_SVK: "isotropic St. Venant-Kirchhoff in plane stress, with attributes "
                   "youngs_modulus, poisson_ratio and thickness",
}


@runtime_checkable
class MembraneMaterial(Protocol):
    """A membrane material: hyperelastic, written in the reference configuration.

    At Green strains ``E = (FᵀF − I)/2`` of shape ``(n, 2, 2)``, :meth:`response` returns a
    :class:`~tensionfield.physics.constitutive.MembraneStress`:

    * the stored energy per unit reference area ``W (n,)``,
    * the second Piola membrane force ``S = ∂W/∂E (n, 2, 2)`` (stress times reference thickness),
    * the material tangent ``∂S/∂E (n, 2, 2, 2, 2)`` with the minor symmetries
      ``C_IJKL = C_JIKL = C_IJLK`` (and the major one, being a second derivative),
    * the current thickness ``(n,)``,

    vectorised over the leading axis (no loop over points), with ``S = 0`` at ``E = 0`` (a
    natural reference state).  Frame indifference is built in: everything depends on ``F`` only
    through ``C = FᵀF``.  The record's constructor validates its parameters and raises
    ``ValueError`` naming the parameter, its value and the allowed range.

    Attributes
    ----------
    name : the registered name (``[material] type``)
    thickness : the reference thickness (stresses are reported per unit reference volume,
        ``S / thickness``)
    capabilities : optional, a frozenset of :data:`CAPABILITIES` keys the record is an instance
        of (absent: none); a subclass that changes the law must not inherit a capability
        it no longer has
    """

    name: ClassVar[str]
    thickness: float

    def response(self, green_strain: np.ndarray) -> MembraneStress: ...


def has_capability(material, capability: str) -> bool:
    """True when the record ``material`` declares ``capability`` (one of :data:`CAPABILITIES`)."""
    if capability not in CAPABILITIES:
        raise ValueError(f"capability {capability!r} is not one the core defines "
                         f"({', '.join(CAPABILITIES)})")
    return capability in frozenset(getattr(material, "capabilities", ()) or ())


@runtime_checkable
class WrinkleModel(Protocol):
    """What a wrinkle model's factory returns: a
    :class:`~tensionfield.physics.constitutive.ConstitutiveModel` (subclass it) with the members
    the solver reads.

    ``evaluate(gradient, state, cells, weights) -> MaterialResponse`` gives the first Piola
    membrane force, the consistent tangent, the ``energy`` (the Newton merit, never None for a
    wrinkle model), the ``reference_force`` of the unrelaxed law (the scale of the residual where
    relaxation removes the stress) and the output fields: ``state`` with the codes
    :data:`~tensionfield.physics.constitutive.TAUT`, ``WRINKLED``, ``SLACK`` and, where defined,
    ``beta1``, ``beta2``, ``tension_ray_angle``; a relaxation uniform per cell adds a
    :class:`~tensionfield.physics.constitutive.CellTangent`.  ``cells`` and ``weights`` are the
    background cell and weight of each point.

    Attributes
    ----------
    name : the model's name, in messages
    kinematics : ``"small"`` or ``"finite"``, as the factory was given
    fold_rule : which points may fold over (det F <= 0) under finite kinematics, one of
        :data:`~tensionfield.physics.constitutive.FOLD_RULES` (``"relaxed"``, ``"anywhere"``,
        ``"nowhere"``; see :attr:`ConstitutiveModel.fold_rule`); the solver treats a fold where
        the rule allows none as inadmissible
    residual_energy : the energy a ``residual_stiffness`` share keeps under the model's
        kinematics, one word as the model names it (results write it as a CF flag meaning):
        ``"taut"`` (a share of the material's own law, the default when absent); a wrinkle
        model may offer others through a ``[wrinkling]`` key of its own schema
    """

    name: str
    kinematics: str
    fold_rule: str

    @property
    def is_linear(self) -> bool:
        """True when the tangent does not depend on the deformation."""

    def evaluate(self, gradient: np.ndarray, state: Mapping | None = None,
                 cells: np.ndarray | None = None,
                 weights: np.ndarray | None = None) -> MaterialResponse:
        """The response at the points, vectorised (see the class docstring)."""

    def energy_density(self, gradient: np.ndarray, cells: np.ndarray | None = None,
                       weights: np.ndarray | None = None) -> np.ndarray:
        """The stored energy per unit reference area ``(n,)``, as ``evaluate(...).energy``;
        a model whose state lives on cells spreads each cell's share evenly over its points."""

    def strain(self, gradient: np.ndarray) -> np.ndarray:
        """The strain measure of the kinematics ``(n, 2, 2)`` (Green's under ``finite``,
        ``sym ∇u`` under ``small``) at the argument ``evaluate`` takes; the solver sizes its
        first smoothing band from its RMS principal values."""


@runtime_checkable
class SmoothedWrinkleModel(WrinkleModel, Protocol):
    """A wrinkle model with a smoothed relaxed energy, which the solver's continuation drives.

    A model has both attributes or neither: without ``configured_smoothing`` the continuation
    passes it by (the numerical relaxation of a general material has no smoothed energy).

    Attributes
    ----------
    configured_smoothing : the smoothing width the config asked for (``[wrinkling] smoothing``,
        0: the exact relaxed energy); the answer the solver reports is at this width
    smoothing : the width the model evaluates with now; the continuation sets it to a
        sequence of decreasing widths and finally back to ``configured_smoothing``
    """

    smoothing: float
    configured_smoothing: float
