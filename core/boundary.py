"""Essential boundary conditions behind one interface: Lagrange multipliers or penalty.

Every prescribed value is a *constraint row* ``Σ_J Ψ_J(x_c) d_(J,i) = ū_i(x_c)`` at a constrained
point ``x_c`` (the region's nodes, plus any dofs of the approximant on the region's edges, such
as P2 edge midpoints).  For an interpolating basis the row is a unit vector and the condition is
exact by construction; for a mesh-free basis it enforces the *field value* at the nodes, not the
nodal coefficient.  Both methods see the same rows ``G d = g``:

* ``lagrange``: the saddle-point system ``[[K, Gᵀ], [G, 0]]`` holds them to solver precision;
  the reactions are ``-λ``;
* ``penalty``: ``K + α GᵀG``, ``α`` the penalty factor times the mean diagonal of ``K``; the
  reactions are ``-α (G d - g)``.
"""

from __future__ import annotations

from collections.abc import Callable

import attrs
import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .approximant import Approximant
from .discretisation import Discretisation

COMPONENT_INDEX = {"x": 0, "y": 1}


@attrs.frozen(eq=False)
class Constraint:
    """One configured essential condition: its points, components and prescribed field.

    ``prescribed(points, load_factor) -> (n, 2)`` gives the displacement to impose.
    """

    name: str
    points: np.ndarray
    components: tuple[int, ...]
    prescribed: Callable[[np.ndarray, float], np.ndarray]


@attrs.frozen(eq=False)
class ConstraintSystem:
    """All constraint rows: ``matrix`` (rows x 2 n_dofs), and per row its constraint, point,
    component."""

    matrix: sp.csr_array
    constraint_of_row: np.ndarray
    point_of_row: np.ndarray
    component_of_row: np.ndarray
    constraints: tuple[Constraint, ...]

    @property
    def n_rows(self) -> int:
        return self.matrix.shape[0]

    def values(self, load_factor: float) -> np.ndarray:
        """Right-hand side ``g`` at the load factor."""
        out = np.empty(self.n_rows)
        for c, constraint in enumerate(self.constraints):
            rows = np.flatnonzero(self.constraint_of_row == c)
            u = constraint.prescribed(constraint.points, load_factor)
            out[rows] = u[self.point_of_row[rows], self.component_of_row[rows]]
        return out


def constrained_points(discretisation: Discretisation, approximant: Approximant,
                       nodes: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Positions of the region's nodes plus approximant dofs at the midpoints of its edges."""
    points = discretisation.nodes[nodes]
    if len(edges) and approximant.n_dofs > discretisation.n_nodes:
        e = discretisation.boundary_edges[edges]
        mids = 0.5 * (discretisation.nodes[e[:, 0]] + discretisation.nodes[e[:, 1]])
        scale = float(np.ptp(discretisation.nodes, axis=0).max())
        dist, _ = cKDTree(approximant.dof_positions).query(mids)
        points = np.concatenate([points, mids[dist < 1e-9 * scale]])
    return points


def affine_displacement(value, gradient) -> Callable[[np.ndarray, float], np.ndarray]:
    """``ū(X) = λ (value + gradient·X)``, or a user callable ``value(X) -> (n, 2)`` scaled by λ."""
    if callable(value):
        def prescribed(points, load_factor):
            return load_factor * np.broadcast_to(np.asarray(value(points), float),
                                                 points.shape)
        return prescribed
    v = np.asarray(value, dtype=float)
    g = np.zeros((2, 2)) if gradient is None else np.asarray(gradient, dtype=float)

    def prescribed(points, load_factor):
        return load_factor * (v + points @ g.T)
    return prescribed


def build_constraint_system(approximant: Approximant, constraints: list[Constraint]
                            ) -> ConstraintSystem:
    """Evaluate the shape functions at every constrained point once and form the rows."""
    blocks, c_of, p_of, i_of = [], [], [], []
    n_dofs = approximant.n_dofs
    for c, constraint in enumerate(constraints):
        shape = approximant.evaluate(constraint.points, derivatives=0)
        values = shape.matrix("values")                      # (n_points, n_dofs)
        for comp in constraint.components:
            # row for component comp acts on columns 2J + comp
            coo = values.tocoo()
            rows = coo.row
            cols = 2 * coo.col + comp
            blocks.append(sp.csr_array((coo.data, (rows, cols)),
                                       shape=(len(constraint.points), 2 * n_dofs)))
            c_of.append(np.full(len(constraint.points), c))
            p_of.append(np.arange(len(constraint.points)))
            i_of.append(np.full(len(constraint.points), comp))
    matrix = sp.vstack(blocks, format="csr") if blocks else sp.csr_array((0, 2 * n_dofs))
    cat = (lambda parts: np.concatenate(parts) if parts else np.zeros(0, np.int64))
    return ConstraintSystem(matrix, cat(c_of), cat(p_of), cat(i_of), tuple(constraints))


@attrs.frozen(eq=False)
class Reactions:
    """Reaction forces on the body at every constraint row, and their per-constraint sums."""

    row_forces: np.ndarray

    def per_constraint(self, system: ConstraintSystem, deformed_points: list[np.ndarray]):
        """``(n_constraints, 2)`` forces and ``(n_constraints,)`` moments about the origin."""
        n = len(system.constraints)
        force = np.zeros((n, 2))
        moment = np.zeros(n)
        np.add.at(force, (system.constraint_of_row, system.component_of_row), self.row_forces)
        for c in range(n):
            rows = np.flatnonzero(system.constraint_of_row == c)
            pts = deformed_points[c][system.point_of_row[rows]]
            comp = system.component_of_row[rows]
            r = self.row_forces[rows]
            # M_z = x F_y - y F_x
            moment[c] = np.sum(np.where(comp == 1, pts[:, 0] * r, -pts[:, 1] * r))
        return force, moment
