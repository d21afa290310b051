"""Finite-element approximant: P1 and P2 Lagrange triangles on the background mesh.

>>> from tensionfield.testing.fixtures import rectangle_grid
>>> fem = FemApproximant(rectangle_grid(nx=3, ny=3), order=2)
>>> fem.n_dofs  # 9 vertices + 16 edges
25
"""

from __future__ import annotations

from tensionfield.registry import ApproximantSpec, hookimpl
from tensionfield.schema import Param, Schema

from .approximant import FemApproximant
from .location import CellLocator

__all__ = ["FemApproximant", "CellLocator", "FEM_SPEC", "tensionfield_approximants"]

FEM_SPEC = ApproximantSpec(
    name="fem",
    factory=FemApproximant,
    schema=Schema((Param("order", int, 1, "1: linear (P1), 2: quadratic (P2) triangles",
                         choices=(1, 2)),)),
    description="continuous Lagrange finite elements (P1 or P2) on the background triangles; "
                "interpolating, support fixed by the mesh",
)


@hookimpl
def tensionfield_approximants():
    """The finite-element approximant."""
    return [FEM_SPEC]
