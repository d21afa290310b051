"""Finite-element approximant: P1 and P2 Lagrange triangles on the background mesh.

>>> from tensionfield.testing.fixtures import rectangle_grid
>>> fem = FemApproximant(rectangle_grid(nx=3, ny=3), order=2)
>>> fem.n_dofs  # 9 vertices + 16 edges
25
"""

from __future__ import annotations

from tensionfield.errors import ConfigError
from tensionfield.plugin_framework.registry import ApproximantSpec, hookimpl
from tensionfield.problem.schema import Param, Schema

from .approximant import FemApproximant
from .location import CellLocator

__all__ = ["FemApproximant", "CellLocator", "FEM_SPEC", "tensionfield_approximants"]

def _fem_factory(discretisation, order=None, degree=None):
    """``degree`` is accepted as a synonym of ``order`` so that a config can swap approximant
    types (``--set approximant.type=fem``) without renaming its degree."""
    if order is not None and degree is not None and order != degree:
        raise ConfigError(f"[approximant] fem: order = {order} and degree = {degree} disagree; "
                          f"give one of them")
    return FemApproximant(discretisation, order=order or degree or 1)


FEM_SPEC = ApproximantSpec(
    name="fem",
    factory=_fem_factory,
    schema=Schema((Param("order", (int, type(None)), None,
                         "1: linear (P1), 2: quadratic (P2) triangles (default 1)",
                         choices=(1, 2, None)),
                   Param("degree", (int, type(None)), None, "synonym of order",
                         choices=(1, 2, None)))),
    description="continuous Lagrange finite elements (P1 or P2) on the background triangles; "
                "interpolating, support fixed by the mesh; on a 3-D mesh (curved reference) P1 "
                "flat facets, P2 isoparametric",
    curved_reference=True,
)


@hookimpl
def tensionfield_approximants():
    """The finite-element approximant."""
    return [FEM_SPEC]
