"""Essential boundary conditions as constraint rows: Lagrange multipliers or penalty.

(Nitsche's method, the default for mesh-free bases, adds terms to the weak form instead of rows:
:mod:`tensionfield.physics.nitsche`; regions without edges, points, are collocated with
multipliers.)

Every constraint contributes rows ``G d = g`` built from the prescribed field ``ū`` sampled at
points ``x_s`` of the region through a weight operator ``W`` (rows x samples):
``G = W Ψ(x_s)`` and ``g = W ū(x_s)``.

* ``lagrange`` (the default) and ``penalty`` *collocate* at the constrained points: the region's
  nodes, plus any dofs of the approximant on its edges (P2 edge midpoints); ``W`` is the identity.
  The field value (not the nodal coefficient) equals ``ū`` at those points, to solver precision
  with multipliers.  For an interpolating basis this is exact enforcement.  For a mesh-free basis
  whose supports reach past the first row of nodes it is not variationally consistent: the linear
  patch test fails by an amount that grows with the support.
* ``weak-lagrange`` uses a multiplier *field* on the region's edges, piecewise linear over its
  boundary nodes and discontinuous at its corners: ``W_ks = w_s μ_k(x_s)`` at Gauss points of the
  edges.  It holds ``∫ μ_k (u_h - ū) ds = 0`` and represents the edge traction, so a mesh-free
  basis passes the patch test up to quadrature error.  Regions without edges (points), and
  interpolating bases (whose collocation is exact and consistent), use collocation.

The multipliers are reaction intensities: a row's reaction on the body is ``-λ_r m_r``,
``m_r = Σ_s W_rs`` (``1`` for collocation, ``∫ μ_k ds`` for the multiplier field).  With penalty
``λ = α (G d - g)``, ``α`` the penalty factor times the mean diagonal of ``K``.
"""

from __future__ import annotations

from collections.abc import Callable

import attrs
import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..discretisation.approximant import Approximant
from ..discretisation.integration import segment_points
from ..discretisation.nodes import Discretisation
from ..errors import ConfigError

COMPONENT_INDEX = {"x": 0, "y": 1, "z": 2}
#: edges meeting at a larger angle (degrees) get separate multiplier values at their node
CORNER_ANGLE = 30.0


@attrs.frozen(eq=False)
class Constraint:
    """One configured essential condition.

    ``samples`` are where ``ū`` is evaluated, ``weights`` the ``(rows, samples)`` operator ``W``;
    ``prescribed(points, load_factor) -> (n, d)`` gives the displacement to impose.
    """

    name: str
    samples: np.ndarray
    weights: sp.csr_array
    components: tuple[int, ...]
    prescribed: Callable[[np.ndarray, float], np.ndarray]


@attrs.frozen(eq=False)
class ConstraintSystem:
    """All constraint rows ``G`` with, per row, its constraint, multiplier row and component."""

    matrix: sp.csr_array
    constraint_of_row: np.ndarray
    local_row: np.ndarray
    component_of_row: np.ndarray
    constraints: tuple[Constraint, ...]

    #: the dofs (nodes) of the approximant the rows act on
    n_dofs: int = 0

    @property
    def n_rows(self) -> int:
        return self.matrix.shape[0]

    def values(self, load_factor: float) -> np.ndarray:
        """Right-hand side ``g`` at the load factor."""
        out = np.empty(self.n_rows)
        for c, constraint in enumerate(self.constraints):
            rows = np.flatnonzero(self.constraint_of_row == c)
            projected = constraint.weights @ constraint.prescribed(constraint.samples,
                                                                   load_factor)
            out[rows] = projected[self.local_row[rows], self.component_of_row[rows]]
        return out

    def reactions(self, multipliers: np.ndarray, deformed_samples: list[np.ndarray]):
        """Per constraint: reaction force ``(n, d)`` on the body and its moment about the
        origin's z axis (positions in the deformed configuration)."""
        n = len(self.constraints)
        d = self.matrix.shape[1] // max(self.n_dofs, 1)
        force = np.zeros((n, d))
        moment = np.zeros(n)
        for c, constraint in enumerate(self.constraints):
            rows = np.flatnonzero(self.constraint_of_row == c)
            W = constraint.weights
            mass = np.asarray(W.sum(axis=1)).ravel()[self.local_row[rows]]
            first = (W @ deformed_samples[c])[self.local_row[rows]]   # ∫ μ y ds per row
            lam = multipliers[rows]
            comp = self.component_of_row[rows]
            for i in range(d):
                force[c, i] = -np.sum(lam * mass * (comp == i))
            # M_z = x F_y - y F_x, the row force distributed like its weights
            moment[c] = -np.sum(lam * np.where(comp == 1, first[:, 0], -first[:, 1]))
        return force, moment


def collocation_points(discretisation: Discretisation, approximant: Approximant,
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


def collocation_operator(points: np.ndarray) -> tuple[np.ndarray, sp.csr_array]:
    return points, sp.identity(len(points), format="csr")


def multiplier_field_operator(discretisation: Discretisation, edges: np.ndarray,
                              order: int = 5) -> tuple[np.ndarray, sp.csr_array]:
    """Gauss points on the region's edges and ``W_ks = w_s μ_k(x_s)`` for piecewise-linear
    multipliers ``μ_k`` over the edges' nodes, split at corners sharper than CORNER_ANGLE."""
    e = discretisation.boundary_edges[edges]
    start, end = discretisation.nodes[e[:, 0]], discretisation.nodes[e[:, 1]]
    samples, w, edge_of = segment_points(start, end, order)
    n_edges = len(e)
    # one candidate multiplier per edge end; merge the two ends at a node where the boundary is
    # smooth (interior nodes of a straight or gently curved chain)
    end_node = np.concatenate([e[:, 0], e[:, 1]])
    end_edge = np.concatenate([np.arange(n_edges), np.arange(n_edges)])
    direction = (end - start) / np.linalg.norm(end - start, axis=1)[:, None]
    order_ = np.argsort(end_node, kind="stable")
    dof = np.arange(2 * n_edges)
    same = end_node[order_][1:] == end_node[order_][:-1]
    first, second = order_[:-1][same], order_[1:][same]
    cos = np.einsum("ij,ij->i", direction[end_edge[first]], direction[end_edge[second]])
    smooth = cos > np.cos(np.radians(CORNER_ANGLE))
    dof[second[smooth]] = dof[first[smooth]]
    _, dof = np.unique(dof, return_inverse=True)
    t = np.tile(0.5 * (np.polynomial.legendre.leggauss(order)[0] + 1.0), n_edges)
    rows = np.concatenate([dof[edge_of], dof[n_edges + edge_of]])
    cols = np.concatenate([np.arange(len(samples))] * 2)
    vals = np.concatenate([w * (1.0 - t), w * t])
    W = sp.csr_array((vals, (rows, cols)), shape=(int(dof.max()) + 1, len(samples)))
    return samples, W


def affine_displacement(value, gradient) -> Callable[[np.ndarray, float], np.ndarray]:
    """``ū(X) = λ (value + gradient·X)`` (``value`` of the displacement's ``d`` components,
    ``gradient`` d × 2), or a user callable ``value(X) -> (n, d)`` scaled by λ."""
    if callable(value):
        def prescribed(points, load_factor):
            out = np.asarray(value(points), float)
            width = out.shape[-1] if out.ndim else points.shape[-1]
            return load_factor * np.broadcast_to(out, (len(points), width))
        return prescribed
    v = np.asarray(value, dtype=float)
    g = np.zeros((len(v), 2)) if gradient is None else np.asarray(gradient, dtype=float)

    def prescribed(points, load_factor):
        return load_factor * (v + points @ g.T)
    return prescribed


def rigid_rotation(angle_deg: float, center) -> Callable[[np.ndarray, float], np.ndarray]:
    """``ū(X) = (R(λθ) - I)(X - c)``: the exact rigid rotation by the load-scaled angle."""
    theta = np.radians(float(angle_deg))
    c = np.asarray(center, dtype=float)

    def prescribed(points, load_factor):
        a = load_factor * theta
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        return (points - c) @ (R - np.eye(2)).T
    return prescribed


def build_constraint_system(approximant: Approximant, constraints: list[Constraint],
                            components: int = 2) -> ConstraintSystem:
    """Evaluate the shape functions at every sample once and form the rows ``G = W Ψ``.

    A collocated point and component prescribed by several constraints (the corner shared by
    two edge regions) keeps the row of the first; prescriptions that disagree there are an error.
    """
    blocks, c_of, r_of, i_of = [], [], [], []
    n_dofs = approximant.n_dofs
    seen: dict[tuple, tuple[int, float]] = {}
    scale = max(float(np.ptp(approximant.dof_positions, axis=0).max()), 1e-300)
    for c, constraint in enumerate(constraints):
        shape = approximant.evaluate(constraint.samples, derivatives=0)
        rows_of_field = (constraint.weights @ shape.matrix("values")).tocoo()
        n_rows = constraint.weights.shape[0]
        collocated = _is_identity(constraint.weights)
        target = constraint.prescribed(constraint.samples, 1.0) if collocated else None
        for comp in constraint.components:
            keep = np.ones(n_rows, dtype=bool)
            if collocated:
                keys = np.rint(constraint.samples / (1e-9 * scale)).astype(np.int64)
                for r in range(n_rows):
                    key = (int(keys[r, 0]), int(keys[r, 1]), comp)
                    if key in seen:
                        first, value = seen[key]
                        if abs(value - target[r, comp]) > 1e-9 * max(1.0, abs(value)):
                            raise ConfigError(
                                f"the point {constraint.samples[r].tolist()} is prescribed by "
                                f"both {constraints[first].name!r} and {constraint.name!r} with "
                                f"different {'xyz'[comp]} displacements; make the regions "
                                f"agree or not overlap")
                        keep[r] = False
                    else:
                        seen[key] = (c, float(target[r, comp]))
            sel = keep[rows_of_field.row]
            local = np.cumsum(keep) - 1
            blocks.append(sp.csr_array((rows_of_field.data[sel],
                                        (local[rows_of_field.row[sel]],
                                         components * rows_of_field.col[sel] + comp)),
                                       shape=(int(keep.sum()), components * n_dofs)))
            c_of.append(np.full(int(keep.sum()), c))
            r_of.append(np.flatnonzero(keep))
            i_of.append(np.full(int(keep.sum()), comp))
    matrix = (sp.vstack(blocks, format="csr") if blocks
              else sp.csr_array((0, components * n_dofs)))
    cat = (lambda parts: np.concatenate(parts) if parts else np.zeros(0, np.int64))
    return ConstraintSystem(matrix, cat(c_of), cat(r_of), cat(i_of), tuple(constraints), n_dofs)


def _is_identity(weights: sp.csr_array) -> bool:
    n = weights.shape[0]
    return (weights.shape[1] == n and weights.nnz == n
            and np.array_equal(weights.indices, np.arange(n)) and np.all(weights.data == 1.0))


def rigid_body_modes(dof_positions: np.ndarray, components: int = 2
                     ) -> tuple[np.ndarray, list[str]]:
    """The rigid-body modes of a plane reference ``(n, d, m)`` and their names: in-plane
    translations and rotation (``d = 2``, ``m = 3``); in space also the translation in z and
    the rotations about the x and y axes (``d = 3``, ``m = 6``), positions relative to the
    centre over the size."""
    centre = dof_positions.mean(axis=0)
    size = max(float(np.ptp(dof_positions, axis=0).max()), 1e-300)
    rel = (dof_positions - centre) / size
    names = ["translation in x", "translation in y", "rotation"]
    m = 3 if components == 2 else 6
    modes = np.zeros((len(dof_positions), components, m))
    modes[:, 0, 0] = 1.0
    modes[:, 1, 1] = 1.0
    modes[:, 0, 2], modes[:, 1, 2] = -rel[:, 1], rel[:, 0]
    if components == 3:
        names = names[:2] + ["rotation about z", "translation in z", "rotation about x",
                             "rotation about y"]
        modes[:, 2, 3] = 1.0
        modes[:, 2, 4] = rel[:, 1]                  # about x: w = y
        modes[:, 2, 5] = -rel[:, 0]                 # about y: w = -x
        if rel.shape[1] == 3:                       # a curved reference: v = -z, u = z
            modes[:, 1, 4] = -rel[:, 2]
            modes[:, 0, 5] = rel[:, 2]
    return modes, names


def _held_at_second_order(rows, dof_positions: np.ndarray, mode: np.ndarray,
                          threshold: float) -> bool:
    """Whether the in-plane conditions hold a spatial mode's rotation about an in-plane axis
    at finite angles: ``R ≈ I + [ω]ₓ + ½[ω]ₓ²`` moves the membrane in its plane at second
    order, ``½[ω]ₓ²(X − c)`` towards the axis through ``c`` (``c = ω × t / |ω|²`` from the
    mode's translation ``t``).  A quarter model held out of its plane along one edge only
    turns about that edge at first order, and its symmetry planes stop it at the second."""
    omega = np.array([mode[4], mode[5], 0.0])              # about x, about y (rel. units)
    size2 = float(omega @ omega)
    if size2 < 1e-12 or dof_positions.shape[1] == 3:       # (a curved reference: not used)
        return False
    centre = dof_positions.mean(axis=0)
    size = max(float(np.ptp(dof_positions, axis=0).max()), 1e-300)
    X = np.zeros((len(dof_positions), 3))
    X[:, :2] = (dof_positions - centre) / size
    c = np.cross(omega, np.array([0.0, 0.0, mode[3]])) / size2
    twice = np.cross(omega, np.cross(omega, X - c))
    field = 0.5 * twice
    field[:, 2] = 0.0
    return float(np.abs(rows @ field.reshape(-1)).max(initial=0.0)) > threshold


def free_rigid_body_modes(system: ConstraintSystem, dof_positions: np.ndarray,
                          extra_rows: sp.sparray | None = None, components: int = 2
                          ) -> list[str]:
    """Names of the rigid-body modes (:func:`rigid_body_modes`) the constraints leave free.

    Every basis here reproduces linear fields, so the coefficients ``d_I = r(x_I)`` of a rigid
    mode ``r`` give exactly that mode, and ``G d = 0`` means the constraints do not see it.
    """
    modes, labels = rigid_body_modes(dof_positions, components)
    m = modes.shape[-1]
    rows = system.matrix if extra_rows is None else sp.vstack([system.matrix, extra_rows])
    if rows.shape[0] == 0:
        return labels
    seen = rows @ modes.reshape(-1, m)                       # (rows, m)
    _, sv, vt = np.linalg.svd(seen, full_matrices=True)
    sv = np.concatenate([sv, np.zeros(m - len(sv))])
    # a mode is free when the constraints see it ~1e8 times less than the best-seen mode
    free = vt[sv <= 1e-8 * max(sv.max(), 1e-300)] if sv.max() > 0 else vt
    if components == 3 and sv.max() > 0:
        free = [mode for mode in free
                if not _held_at_second_order(rows, dof_positions, mode, 1e-8 * sv.max())]
    names = []
    for mode in free:
        k = int(np.argmax(np.abs(mode)))
        names.append(labels[k])
    return names
