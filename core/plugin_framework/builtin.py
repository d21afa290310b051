"""The core's own components: the Gauss and the nodal integrator.

Registered through the entry-point group like every plugin (``core`` in pyproject.toml).
"""

from __future__ import annotations

from .registry import hookimpl


@hookimpl
def tensionfield_integrators():
    from ..discretisation.integration import GAUSS_SPEC
    from ..discretisation.nodal_integration import NODAL_SPEC

    return [GAUSS_SPEC, NODAL_SPEC]
