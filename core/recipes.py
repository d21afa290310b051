"""Named recipes: which integrator and boundary method go with a mesh-free basis.

The default (``"consistent"``) is nodal integration (SCNI, :mod:`tensionfield.nodal_integration`)
with Nitsche's method (:mod:`tensionfield.nitsche`): it passes the linear patch test to round-off
for every basis that reproduces linear fields.  ``"shaw-roy-2007"`` is the paper's own recipe
(Gauss cells of 3 points, collocated multipliers, Eq. 49 derivatives for ERKM, one support for
all nodes); it does not pass the patch test (README, "Defaults", gives the measured error) and is
kept so that the paper can be reproduced.
"""

from __future__ import annotations

RECIPES = ("consistent", "shaw-roy-2007")

_COMPANIONS = {
    "consistent": {"integration": {"type": "nodal"}, "boundary": {"method": "nitsche"}},
    "shaw-roy-2007": {"integration": {"type": "gauss", "points": 3},
                      "boundary": {"method": "lagrange"}},
}


def meshfree_companions(table: dict) -> dict:
    """The integrator and boundary method of a kernel approximant's resolved config table."""
    recipe = table.get("recipe", "consistent") or "consistent"
    return {section: dict(values) for section, values in _COMPANIONS[recipe].items()}
