"""The core's own components: the linear-elastic material, the Gauss and the nodal integrator."""

from __future__ import annotations

from .registry import hookimpl


@hookimpl
def tensionfield_constitutive_models():
    from ..physics.constitutive import LINEAR_ELASTIC_SPEC

    return [LINEAR_ELASTIC_SPEC]


@hookimpl
def tensionfield_integrators():
    from ..discretisation.integration import GAUSS_SPEC
    from ..discretisation.nodal_integration import NODAL_SPEC

    return [GAUSS_SPEC, NODAL_SPEC]
