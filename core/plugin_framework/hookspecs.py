"""Hook specifications: how plugins contribute components.

Each hook returns an iterable of typed records (:mod:`tensionfield.plugin_framework.registry`).
Arguments may only ever be added, never removed or renamed.
"""

from __future__ import annotations

from collections.abc import Iterable

import pluggy

hookspec = pluggy.HookspecMarker("tensionfield")


@hookspec
def tensionfield_approximants() -> Iterable["ApproximantSpec"]:  # noqa: F821
    """Approximants (bases of shape functions) this plugin provides."""


@hookspec
def tensionfield_integrators() -> Iterable["IntegratorSpec"]:  # noqa: F821
    """Integrators (quadrature of the weak form) this plugin provides."""


@hookspec
def tensionfield_materials() -> Iterable["MaterialSpec"]:  # noqa: F821
    """Membrane materials (energy, second Piola force and material tangent from Green strains,
    vectorised over points) this plugin provides; ``[material] type`` selects one by name and
    every registered wrinkle model relaxes it."""


@hookspec
def tensionfield_wrinkle_models() -> Iterable["WrinkleModelSpec"]:  # noqa: F821
    """Wrinkle models (a tension-field relaxation built over any registered material) this
    plugin provides; ``[wrinkling] type`` selects one by name."""
