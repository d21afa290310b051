"""The scales of a problem: the units its solver's numbers are pure in.

When a problem is built (:func:`tensionfield.solution.solver.build_problem`) it derives

* a length ``L``: the largest extent of the reference nodes (the domain's size);
* a stiffness ``k``: the largest entry of the membrane tangent at rest, ``max |∂P/∂F|`` at
  ``F = I`` (for an isotropic sheet ``E t / (1 − ν²)``, modulus times thickness);

and from them a force ``k L`` and an energy ``k L²``.  The Newton systems are solved in the
dimensionless unknowns ``d̂ = d / L`` and ``λ̂ = λ / (k L)``, where the stiffness block is
``K / k`` and the constraint rows are the (dimensionless) ``G``: the two blocks of a saddle
point are then of one size whatever the units, so the pivots a factorisation chooses, and the
round-off it leaves, do not depend on them.  Each scale is rounded to a power of two, so that
scaling is exact in floating point: a problem restated in other units by a power of two gives
the same iterates to the last bit, and in any other units the same ones to round-off.

Answers must not depend on the size of the load either: the tolerances are relative to the
force actually carried (:mod:`tensionfield.solution.equilibrium`), and the strain is formed from the
displacement gradient, never from ``F = I + H`` (:func:`~tensionfield.physics.constitutive.
strain_of_gradient`).
"""

from __future__ import annotations

import math

import attrs
import numpy as np


def power_of_two(value: float) -> float:
    """The power of two nearest ``value`` in the logarithm (1 for a value that is not positive
    and finite): a scale by which multiplying is exact.

    >>> power_of_two(1000.0), power_of_two(0.3), power_of_two(0.0)
    (1024.0, 0.25, 1.0)
    """
    if not (value > 0.0 and math.isfinite(value)):
        return 1.0
    return math.ldexp(1.0, round(math.log2(value)))


@attrs.frozen
class ProblemScales:
    """The length and stiffness a problem's unknowns are measured in (powers of two)."""

    #: the largest extent of the reference nodes
    length: float
    #: the largest entry of the membrane tangent at rest (force per unit length)
    stiffness: float

    @property
    def force(self) -> float:
        """``k L``: the force of a unit strain over the domain."""
        return self.stiffness * self.length

    @property
    def energy(self) -> float:
        """``k L²``: the energy of a unit strain over the domain."""
        return self.stiffness * self.length**2

    @classmethod
    def of(cls, nodes: np.ndarray, rest_tangent: np.ndarray) -> "ProblemScales":
        """The scales of a discretisation's reference ``nodes (n, 2)`` and the model's tangent
        at rest ``(m, 2, 2, 2, 2)``.

        >>> s = ProblemScales.of(np.array([[0.0, 0.0], [3.0, 1.0]]),
        ...                      np.full((1, 2, 2, 2, 2), 7.0e6))
        >>> s.length, s.stiffness
        (4.0, 8388608.0)
        """
        extent = float(np.ptp(np.asarray(nodes, dtype=float), axis=0).max(initial=0.0))
        tangent = np.asarray(rest_tangent, dtype=float)
        stiffness = float(np.abs(tangent).max(initial=0.0)) if tangent.size else 0.0
        return cls(power_of_two(extent), power_of_two(stiffness))
