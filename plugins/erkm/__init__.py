"""ERKM: the error-reproducing kernel approximant of Shaw & Roy (2007, §4) as a plugin.

Registers the approximant ``"erkm"``: B-spline (NURBS with unit weights) shape functions, closed
knots on any domain or open knots on rectangle grids, corrected so that they reproduce complete
polynomials of ``degree`` together with their first and second derivatives (Eqs. 46, 49).
"""

from __future__ import annotations

from tensionfield.discretisation.meshfree import kernel_params
from tensionfield.plugin_framework.registry import ApproximantSpec, hookimpl
from tensionfield.problem.schema import Param, Schema

from .approximant import ErkmApproximant
from .companions import erkm_companions

__all__ = ["ErkmApproximant", "ERKM_SPEC", "erkm_companions"]

ERKM_SPEC = ApproximantSpec(
    name="erkm",
    companions=erkm_companions,
    factory=ErkmApproximant,
    schema=Schema(kernel_params(None, default_degree=3) + (
        Param("knots", str, "auto", "B-spline knots: 'open' (rectangle grids), 'closed' (any "
              "domain) or 'auto' (open on rectangle grids, else closed)",
              choices=("auto", "closed", "open")),
        Param("bspline_degree", int, 3, "degree of the B-spline part", minimum=1, maximum=7),
        Param("gradients", (str, type(None)), None, "direct: the exact derivative (needs a "
              "smooth window; the default); eq49: the paper's derivatives (no moment-matrix "
              "derivative; they reproduce polynomial derivatives but are not the derivative of "
              "the shape function; the default of recipe = 'shaw-roy-2007').  Nodal integration "
              "uses values only", choices=("eq49", "direct", None)),
        Param("knot_spacing", (float, type(None)), None,
              "closed knots: absolute knot spacing of the node kernels (default from the node "
              "spacing)", minimum=0.0, exclusive_minimum=True),
    )),
    description="error-reproducing kernel method: B-splines plus a polynomial error correction "
                "(Shaw & Roy 2007)",
)


@hookimpl
def tensionfield_approximants():
    return [ERKM_SPEC]
