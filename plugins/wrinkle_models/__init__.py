"""Wrinkle models (Roddeman, β-continuous, slack-extended) over any membrane material.

Registered through the ``tensionfield_wrinkle_models`` hook and selected by ``[wrinkling]
type``; each relaxes the record of whichever registered material ``[material]`` names.  A
record declaring the capability ``isotropic-svk``
(:data:`tensionfield.physics.material_protocol.ISOTROPIC_SVK`, the built-in ``linear-elastic``)
is relaxed in closed form (:mod:`.models`, the fast path); every other material by the numerical
relaxation
(:mod:`.numerical`).  ``none`` is the plain law with the states classified, compression
allowed.
"""

from __future__ import annotations

from tensionfield.physics.constitutive import SLACK, TAUT, WRINKLED
from tensionfield.errors import ConfigError
from tensionfield.physics.material_protocol import ISOTROPIC_SVK, has_capability
from tensionfield.plugin_framework.registry import WrinkleModelSpec, hookimpl
from tensionfield.plugin import Param, Schema

from .models import RESIDUAL_ENERGIES, BetaContinuous, Roddeman, SlackExtended, Unrelaxed
from .numerical import (NumericalBetaContinuous, NumericalRelaxation, NumericalRoddeman,
                        NumericalSlackExtended, NumericalUnrelaxed)
from .relaxed import relaxed_response

__all__ = ["Roddeman", "BetaContinuous", "SlackExtended", "Unrelaxed", "relaxed_response",
           "NumericalRelaxation", "NumericalRoddeman", "NumericalBetaContinuous",
           "NumericalSlackExtended", "NumericalUnrelaxed", "relaxation_factory",
           "WRINKLE_MODEL_SPECS", "TAUT", "WRINKLED", "SLACK"]

def relaxation_factory(closed_form, numerical):
    """A :class:`~tensionfield.plugin_framework.registry.WrinkleModelSpec` factory: ``closed_form``
    (a class of :mod:`.models`) for a record with the capability ``isotropic-svk``,
    ``numerical`` (its :mod:`.numerical` counterpart) for any other material.
    ``relaxation_options`` (not a config key: for a plugin building on this model) go to
    :func:`tensionfield.physics.relaxation.numerical_relaxation`; the closed form needs none."""

    def build(material, *, kinematics: str = "finite", regularization: float = 0.0,
              residual_stiffness: float = 0.0, smoothing: float = 0.0,
              residual_energy: str = "taut", relaxation_options: dict | None = None):
        if has_capability(material, ISOTROPIC_SVK):
            return closed_form(material.youngs_modulus, material.poisson_ratio,
                               material.thickness, kinematics=kinematics,
                               regularization=regularization,
                               residual_stiffness=residual_stiffness, smoothing=smoothing,
                               residual_energy=residual_energy)
        if residual_energy != "taut":
            raise ConfigError(
                f"[wrinkling] residual_energy = {residual_energy!r} exists for [material] type "
                f"= \"linear-elastic\" only; {material.name!r} keeps a share of its own law: "
                f"remove residual_energy")
        if smoothing > 0.0 and numerical.relax:
            raise ConfigError(
                f"[wrinkling] smoothing = {smoothing!r}: the smoothed relaxed energy exists in "
                f"closed form for [material] type = \"linear-elastic\" only, and "
                f"{material.name!r} is relaxed numerically; remove smoothing "
                f"(residual_stiffness works with every material)")
        return numerical(material, kinematics=kinematics, regularization=regularization,
                         residual_stiffness=residual_stiffness,
                         relaxation_options=relaxation_options)

    return build


#: the [wrinkling] key the relaxing models add to the common ones
RELAXING_SCHEMA = Schema((
    Param("residual_energy", str, "taut", "the energy a residual stiffness keeps: taut, "
          "eps of the taut law (St. Venant-Kirchhoff; a small change of the answer); "
          "neo-hookean, eps of a neo-Hookean energy with the same small-strain moduli, infinite "
          "at det F = 0 under finite kinematics (no point may then fold: robust where point "
          "loads fold the taut share's iterates, but it changes the answer by far more than eps "
          "where the exact solution crushes a zone); linear-elastic material only; the "
          "solver's own regularisation keeps the one configured here",
          choices=RESIDUAL_ENERGIES),
))

WRINKLE_MODEL_SPECS = (
    WrinkleModelSpec(name="none", factory=relaxation_factory(Unrelaxed, NumericalUnrelaxed),
                     description="the plain law with the states classified (compression "
                                 "allowed)", relaxes=False),
    WrinkleModelSpec(name="roddeman", factory=relaxation_factory(Roddeman, NumericalRoddeman),
                     description="tension field uniform per integration cell, from the cell's "
                                 "mean strain (Roddeman et al. 1987); taut, wrinkled, slack",
                     uniform_per_cell=True, schema=RELAXING_SCHEMA),
    WrinkleModelSpec(name="beta-continuous",
                     factory=relaxation_factory(BetaContinuous, NumericalBetaContinuous),
                     description="pointwise, continuous beta1 (Shaw & Roy 2007 §3); slack "
                                 "points keep the uniaxial response",
                     slack_carries_nothing=False, schema=RELAXING_SCHEMA),
    WrinkleModelSpec(name="slack-extended",
                     factory=relaxation_factory(SlackExtended, NumericalSlackExtended),
                     description="pointwise beta1 and beta2: wrinkled and slack zones, slack "
                                 "carries nothing (Shaw & Roy Eq. 23)",
                     schema=RELAXING_SCHEMA),
)


@hookimpl
def tensionfield_wrinkle_models():
    return list(WRINKLE_MODEL_SPECS)
