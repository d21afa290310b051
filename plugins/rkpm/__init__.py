"""RKPM: the reproducing kernel particle method (Liu et al. 1995) as an approximant plugin.

Registers the approximant ``"rkpm"``: the corrected kernel ``Psi_i = H(0)^T M^{-1} H_i phi_i``
with direct or implicit (synchronised) gradients, see :mod:`.corrected_kernel`.
"""

from __future__ import annotations

from tensionfield.discretisation.meshfree import kernel_params
from tensionfield.discretisation.recipes import meshfree_companions
from tensionfield.plugin_framework.registry import ApproximantSpec, hookimpl
from tensionfield.problem.schema import Param, Schema

from .approximant import GRADIENT_MODES, RkpmApproximant

__all__ = ["RkpmApproximant", "SCHEMA", "tensionfield_approximants"]

#: config keys of ``[approximant]`` with ``name = "rkpm"``; a non-smooth window is accepted here
#: (implicit gradients need none) and rejected by the approximant when gradients = "direct"
SCHEMA = Schema(kernel_params("quartic-spline", smooth_window_required=False, default_degree=1)
                + (Param("gradients", str, "direct",
                         "first derivatives: 'direct' (differentiate the corrected kernel; smooth "
                         "window) or 'implicit' (synchronised derivative kernels; any window)",
                         choices=GRADIENT_MODES),))


@hookimpl
def tensionfield_approximants():
    return [ApproximantSpec(
        companions=meshfree_companions,
        name="rkpm", factory=RkpmApproximant, schema=SCHEMA,
        description="reproducing kernel particle method (Liu et al. 1995), direct or implicit "
                    "gradients")]
