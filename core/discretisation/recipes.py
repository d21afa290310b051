"""Named recipes: which integrator and boundary method go with a mesh-free basis.

The default (``"consistent"``) is nodal integration (SCNI,
:mod:`tensionfield.discretisation.nodal_integration`) with Nitsche's method
(:mod:`tensionfield.physics.nitsche`): it passes the linear patch test to round-off for every basis
that reproduces linear fields.  ``"shaw-roy-2007"`` is the paper's own recipe (Gauss cells of 3
points, collocated multipliers, Eq. 49 derivatives for ERKM, one support for all nodes); it does not
pass the patch test (README, "Defaults", gives the measured error) and is kept so that the paper can
be reproduced.
"""

from __future__ import annotations

RECIPES = ("consistent", "shaw-roy-2007")

_COMPANIONS = {
    "consistent": {"integration": {"type": "nodal"}, "boundary": {"method": "nitsche"}},
    "shaw-roy-2007": {"integration": {"type": "gauss", "points": 3},
                      "boundary": {"method": "lagrange"}},
}


#: the approximant keys a recipe sets where the config leaves them unset
_APPROXIMANT = {"consistent": {"support_sizing": "per-node"},
                "shaw-roy-2007": {"support_sizing": "uniform"}}
#: ERKM's derivative formula and window in addition: the true derivative (which needs the
#: smooth quartic spline window), or the paper's Eq. 49 with its quartic window (Eq. 62)
_ERKM = {"consistent": {"gradients": "direct", "window": "quartic-spline"},
         "shaw-roy-2007": {"gradients": "eq49", "window": "quartic"}}


def meshfree_companions(table: dict) -> dict:
    """The integrator, boundary method and unset approximant keys of a kernel approximant's
    resolved config table, by its ``recipe``."""
    recipe = table.get("recipe", "consistent") or "consistent"
    out = {section: dict(values) for section, values in _COMPANIONS[recipe].items()}
    out["approximant"] = dict(_APPROXIMANT[recipe])
    return out


def erkm_companions(table: dict) -> dict:
    """:func:`meshfree_companions` plus ERKM's derivative formula and window.

    A window given without a continuous gradient (the paper's quartic) keeps Eq. 49, the only
    derivative it allows (nodal integration needs none).
    """
    from .kernels.windows import SMOOTH_WINDOWS

    out = meshfree_companions(table)
    out["approximant"].update(_ERKM[table.get("recipe", "consistent") or "consistent"])
    if table.get("window") is not None and table["window"] not in SMOOTH_WINDOWS:
        out["approximant"]["gradients"] = "eq49"
    return out
