"""MLS: Lancaster–Salkauskas moving least squares as an approximant plugin.

Registers the approximant ``"mls"``; the formulation is in :mod:`.moving_least_squares`.
"""

from __future__ import annotations

from tensionfield.discretisation.meshfree import kernel_params
from tensionfield.discretisation.recipes import meshfree_companions
from tensionfield.plugin_framework.registry import ApproximantSpec, hookimpl
from tensionfield.problem.schema import Schema

from .approximant import MlsApproximant

__all__ = ["MlsApproximant", "SCHEMA", "tensionfield_approximants"]

#: config keys of ``[approximant]`` with ``name = "mls"`` (smooth windows only)
SCHEMA = Schema(kernel_params("quartic-spline", smooth_window_required=True, default_degree=1))


@hookimpl
def tensionfield_approximants():
    return [ApproximantSpec(
        companions=meshfree_companions,
        name="mls", factory=MlsApproximant, schema=SCHEMA,
        description="moving least squares (Lancaster-Salkauskas) with full derivatives")]
