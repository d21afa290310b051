"""ERKM's companions: the integrator, boundary method and unset keys that go with each recipe.

The shared kernel-approximant recipes (:func:`tensionfield.discretisation.recipes.meshfree_companions`)
plus ERKM's derivative formula and window: under ``"consistent"`` the true derivative, which needs
the smooth quartic spline window; under ``"shaw-roy-2007"`` the paper's Eq. 49 with its quartic
window (Eq. 62).  The registered record carries :func:`erkm_companions` (``ERKM_SPEC.companions``),
from which the core reads them.

>>> erkm_companions({"recipe": "shaw-roy-2007"})["approximant"]["gradients"]
'eq49'
"""

from __future__ import annotations

from tensionfield.discretisation.kernels.windows import SMOOTH_WINDOWS
from tensionfield.discretisation.recipes import meshfree_companions

__all__ = ["erkm_companions"]

#: ERKM's derivative formula and window by recipe, besides the shared recipe's keys
_ERKM = {"consistent": {"gradients": "direct", "window": "quartic-spline"},
         "shaw-roy-2007": {"gradients": "eq49", "window": "quartic"}}


def erkm_companions(table: dict) -> dict:
    """:func:`~tensionfield.discretisation.recipes.meshfree_companions` plus ERKM's derivative
    formula and window.

    A window given without a continuous gradient (the paper's quartic) keeps Eq. 49, the only
    derivative it allows (nodal integration needs none).
    """
    out = meshfree_companions(table)
    out["approximant"].update(_ERKM[table.get("recipe", "consistent") or "consistent"])
    if table.get("window") is not None and table["window"] not in SMOOTH_WINDOWS:
        out["approximant"]["gradients"] = "eq49"
    return out
