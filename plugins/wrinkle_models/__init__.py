"""Wrinkle models (Roddeman, β-continuous, slack-extended) as ConstitutiveModel plugins.

Selected by ``[wrinkling] type``; they take the ``[material]`` parameters of the isotropic
linear-elastic (St. Venant–Kirchhoff) membrane.  ``[wrinkling] type = "none"`` selects
``unrelaxed``: the plain law with the states classified, compression allowed.
"""

from __future__ import annotations

from tensionfield.constitutive import LINEAR_ELASTIC_SCHEMA
from tensionfield.registry import ConstitutiveModelSpec, hookimpl

from .models import BetaContinuous, Roddeman, SlackExtended, Unrelaxed
from .relaxed import SLACK, TAUT, WRINKLED, relaxed_response

__all__ = ["Roddeman", "BetaContinuous", "SlackExtended", "Unrelaxed", "relaxed_response",
           "TAUT", "WRINKLED", "SLACK"]

_DESCRIPTIONS = {
    Roddeman: "tension-field relaxation uniform per integration cell (Roddeman et al. 1987)",
    BetaContinuous: "pointwise, spatially continuous beta1 (Shaw & Roy 2007 §3); no slack",
    SlackExtended: "pointwise beta1 and beta2: wrinkled and slack zones (Shaw & Roy Eq. 23)",
    Unrelaxed: "plain St. Venant-Kirchhoff with states classified, compression allowed",
}

#: [wrinkling] type -> registered constitutive model
WRINKLING_TYPES = {"none": "unrelaxed", "roddeman": "roddeman",
                   "beta-continuous": "beta-continuous", "slack-extended": "slack-extended"}


@hookimpl
def tensionfield_constitutive_models():
    return [ConstitutiveModelSpec(name=cls.name if cls is not Unrelaxed else "unrelaxed",
                                  factory=cls, schema=LINEAR_ELASTIC_SCHEMA,
                                  description=text)
            for cls, text in _DESCRIPTIONS.items()]
