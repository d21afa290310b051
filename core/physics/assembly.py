"""Vectorised assembly of the weak form ``∫ P : ∇η dA`` over a quadrature rule.

Degrees of freedom are interleaved: dof ``I`` carries coefficients ``dI + i`` for its ``d``
components ``i`` (``d = 2``: x, y; ``d = 3`` for a spatial membrane: x, y, z; the gradient is
always taken in the two reference coordinates, ``H`` is ``(n, d, 2)``).
The :class:`Assembler` is built once per quadrature rule (shape functions do not change between
Newton iterations).  With ``B`` the sparse gradient operator (rows: point ``q`` and gradient
component ``iJ``; ``(B c)_(q,iJ) = ∂u_i/∂X_J(x_q)``) the tangent is ``K = Bᵀ (W A B)``:
``W A B`` has the fixed pattern of ``B`` widened to both displacement components and is filled
by one einsum; the product and the summation of duplicates run in scipy's compiled sparse
matmul.  (Scattering per-point dense blocks through COO was an order of magnitude slower for
mesh-free supports of 20–60 nodes.)  With numba installed (the default ``backend = "auto"``) the
tangent is instead filled by a compiled loop into the node-pair pattern built once
(:mod:`tensionfield.physics.compiled`; 6-19x faster per tangent, ``studies/benchmarks/
assembly.py``), from its upper node blocks where the tangent has the major symmetry (every
built-in model's does: an energy's second derivative); the sparse product stays as the
reference (``backend = "numpy"``).
"""

from __future__ import annotations

import importlib.util

import attrs
import numpy as np
import scipy.sparse as sp

from ..discretisation.approximant import ShapeFunctions
from .constitutive import CellTangent
from .parallel import ThreadPlan, csr_structure, threads
from .spatial import global_force, global_tangent, local_gradient


def displacement_gradient(shape: ShapeFunctions, coefficients: np.ndarray) -> np.ndarray:
    """``H_iJ = ∂u_i/∂X_J`` at the points, ``(n, d, 2)``, from coefficients ``(n_dofs, d)``."""
    return np.einsum("qaJ,qai->qiJ", shape.gradients, coefficients[shape.indices])


def gradient_operator(indices: np.ndarray, gradients: np.ndarray, n_dofs: int,
                      components: int = 2) -> sp.csr_array:
    """``B`` ``(2dn, d n_dofs)``: row ``2dq + 2i + J`` gives ``∂u_i/∂X_J`` at point ``q`` from
    interleaved coefficients of ``d = components`` (padded shape-function gradients
    ``(n, k, 2)``)."""
    n, k = indices.shape
    d = components
    comp, ref = np.arange(d), np.arange(2)
    rows = np.broadcast_to(2 * d * np.arange(n)[:, None, None, None]
                           + 2 * comp[None, None, :, None] + ref[None, None, None, :],
                           (n, k, d, 2))
    cols = np.broadcast_to(d * indices[:, :, None, None] + comp[None, None, :, None],
                           (n, k, d, 2))
    vals = np.broadcast_to(gradients[:, :, None, :], (n, k, d, 2))
    return sp.csr_array((vals.ravel(), (rows.ravel(), cols.ravel())),
                        shape=(2 * d * n, d * n_dofs))


def load_vector(shape: ShapeFunctions, forces: np.ndarray) -> np.ndarray:
    """Consistent vector ``f_(I,i) = Σ_q Ψ_I(x_q) F_i(q)`` of point forces ``(n, d)`` (already
    multiplied by their quadrature weights), flat, length ``d n_dofs``."""
    d = forces.shape[1]
    local = shape.values[..., None] * forces[:, None, :]
    rows = (d * shape.indices[..., None] + np.arange(d)).ravel()
    return np.bincount(rows, weights=local.ravel(), minlength=d * shape.n_dofs)


def node_pattern(indices: np.ndarray, gradients: np.ndarray, weights: np.ndarray,
                 n_nodes: int) -> sp.csr_array:
    """The node pairs that share a point's support: ``Sᵀ S`` of the point-node incidence ``S``
    (ones where a shape function's gradient is non-zero at a point of non-zero weight: padding,
    a gradient that vanishes there and a point of no weight couple nothing), CSR with sorted
    columns."""
    n, k = indices.shape
    live = (gradients != 0.0).any(axis=-1) & (weights != 0.0)[:, None]
    incidence = sp.csr_array((live.reshape(-1).astype(float),
                              indices.reshape(-1).astype(np.int64),
                              np.arange(0, n * k + 1, k)), shape=(n, n_nodes))
    incidence.eliminate_zeros()
    pattern = (incidence.T @ incidence).tocsr()
    pattern.sum_duplicates()
    pattern.sort_indices()
    return pattern


@attrs.frozen(eq=False)
class BlockPattern:
    """A node-pair pattern (CSR, sorted columns) and what a fill of its upper blocks only
    needs: each row's first entry on or right of the diagonal (``upper_start``), and, where the
    pattern is structurally symmetric, the entries below the diagonal (``lower``) and the
    place of each one's mirror above it (``source``; None for a pattern that is not
    symmetric, which is then always filled whole), and the diagonal entries (``diagonal``)."""

    indptr: np.ndarray
    columns: np.ndarray
    upper_start: np.ndarray
    lower: np.ndarray
    source: np.ndarray | None
    diagonal: np.ndarray

    @classmethod
    def of(cls, indptr, columns) -> "BlockPattern":
        indptr = np.asarray(indptr, dtype=np.int64)
        columns = np.asarray(columns, dtype=np.int64)
        n = len(indptr) - 1
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
        below = columns < rows
        upper_start = indptr[:-1] + np.bincount(rows[below], minlength=n)
        # the transpose of the entries' places: at (r, c) it holds the place of (c, r)
        places = sp.csr_array((np.arange(len(columns)), columns, indptr), shape=(n, n))
        transposed = places.T.tocsr()
        transposed.sort_indices()
        symmetric = (np.array_equal(transposed.indptr, indptr)
                     and np.array_equal(transposed.indices, columns))
        lower = np.flatnonzero(below)
        return cls(indptr, columns, upper_start, lower,
                   transposed.data[lower].astype(np.int64) if symmetric else None,
                   np.flatnonzero(columns == rows))


#: a pointwise tangent (or cell moduli) whose major asymmetry ``|A_iJkL − A_kLiJ|`` is at most
#: this fraction of its largest entry is symmetric (round-off of a potential's second
#: derivative): only the upper blocks are computed and mirrored, which halves the work
SYMMETRY_TOLERANCE = 1e-12


def major_symmetric(moduli: np.ndarray) -> bool:
    """``A_iJkL = A_kLiJ`` to :data:`SYMMETRY_TOLERANCE` of ``max |A|`` (``(n, d, 2, d, 2)``)."""
    moduli = np.asarray(moduli)
    scale = float(np.abs(moduli).max(initial=0.0))
    asymmetry = float(np.abs(moduli - moduli.transpose(0, 3, 4, 1, 2)).max(initial=0.0))
    return asymmetry <= SYMMETRY_TOLERANCE * scale


@attrs.frozen(eq=False)
class CellLayout:
    """What the compiled cell tangent needs of a fixed assignment of points to cells: the
    points of each cell (``cell_points[cell_ptr[c]:cell_ptr[c+1]]``), the nodes whose gradient
    is non-zero at one of them (``union_nodes[union_ptr[c]:union_ptr[c+1]]``, ascending), the
    place of each support entry among its cell's nodes (``slots``, -1 where the gradient is
    zero or the point takes no part) and the node-pair pattern of the cells (``pattern``),
    which holds the pointwise pattern."""

    cells: np.ndarray
    cell_ptr: np.ndarray
    cell_points: np.ndarray
    union_ptr: np.ndarray
    union_nodes: np.ndarray
    slots: np.ndarray
    pattern: BlockPattern
    _plans: dict = attrs.field(factory=dict)

    @classmethod
    def build(cls, cells, indices, gradients, coupled, n_nodes: int) -> "CellLayout":
        """``coupled``: the points that take part (of non-zero weight, or with a share of the
        mean of a cell of non-zero area); the others add nothing, pointwise or by their cell."""
        cells = np.asarray(cells, dtype=np.int64).copy()
        m = int(cells.max(initial=-1)) + 1
        n, k = indices.shape
        cell_points = np.argsort(cells, kind="stable")
        cell_ptr = np.concatenate([[0], np.cumsum(np.bincount(cells, minlength=m))])
        live = (gradients != 0.0).any(axis=-1) & np.asarray(coupled, dtype=bool)[:, None]
        keys = (cells[:, None] * n_nodes + indices)[live]
        pairs, inverse = np.unique(keys, return_inverse=True)
        pair_cell, union_nodes = np.divmod(pairs, n_nodes)
        union_ptr = np.concatenate([[0], np.cumsum(np.bincount(pair_cell, minlength=m))])
        slots = np.full((n, k), -1, dtype=np.int64)
        slots[live] = inverse.reshape(-1) - union_ptr[cells[:, None].repeat(k, 1)[live]]
        incidence = sp.csr_array((np.ones(len(pairs)), union_nodes, union_ptr),
                                 shape=(m, n_nodes))
        pattern = (incidence.T @ incidence).tocsr()
        pattern.sort_indices()
        return cls(cells, cell_ptr.astype(np.int64), cell_points.astype(np.int64),
                   union_ptr.astype(np.int64), union_nodes.astype(np.int64), slots,
                   BlockPattern.of(pattern.indptr, pattern.indices))

    def plan(self, threads: int, positions: np.ndarray | None) -> ThreadPlan:
        """:class:`ThreadPlan` of the cells (work: the square of the nodes each couples; the
        slabs by the cells' mean point positions), kept per thread count."""
        plans = self._plans
        if threads not in plans:
            size = np.diff(self.union_ptr)
            m = len(size)
            fallback = np.concatenate([self.union_nodes, [0]])[self.union_ptr[:-1]]
            centres = None
            if positions is not None:
                count = np.maximum(np.bincount(self.cells, minlength=m), 1)
                centres = np.stack([np.bincount(self.cells, positions[:, i], m) / count
                                    for i in range(2)], axis=1)
            incidence = (np.repeat(np.arange(m), size), self.union_nodes)
            plans[threads] = ThreadPlan.of(ThreadPlan.slab_key(centres, fallback),
                                           size.astype(float) ** 2, incidence,
                                           self.pattern.indptr, threads)
        return plans[threads]


def strain_map(F: np.ndarray) -> np.ndarray:
    """``L_q`` ``(n, 2, 2, d, 2)``: ``(L_q δH)_IJ = sym(F_qᵀ δH)_IJ``, the variation of the Green
    strain, ``L[q, I, J, k, L] = ½ (F[q, k, I] δ_JL + F[q, k, J] δ_IL)``."""
    eye = np.eye(2)
    return 0.5 * (np.einsum("qkI,JL->qIJkL", F, eye) + np.einsum("qkJ,IL->qIJkL", F, eye))


def _check_pattern(missing: int) -> None:
    """The compiled loops found every node pair they add to in the pattern built for them."""
    if missing:
        raise RuntimeError(f"tangent assembly: {missing} node pairs are missing from the "
                           f"pattern built for them (a defect of tensionfield, please report "
                           f"it); backend = 'numpy' assembles without one")


#: tangent assembly: ``numba`` (the compiled loop), ``numpy`` (the sparse product, the
#: reference), ``auto`` (numba if installed)
ASSEMBLY_BACKENDS = ("auto", "numba", "numpy")


class Assembler:
    """Internal force and tangent over one quadrature rule, with the sparse structure cached."""

    def __init__(self, shape: ShapeFunctions, weights: np.ndarray, backend: str = "auto",
                 positions: np.ndarray | None = None, components: int = 2):
        if shape.gradients is None:
            raise ValueError("assembly needs shape-function gradients")
        if backend not in ASSEMBLY_BACKENDS:
            raise ValueError(f"assembly backend must be one of {', '.join(ASSEMBLY_BACKENDS)}, "
                             f"got {backend!r}")
        if backend == "auto":
            backend = "numba" if importlib.util.find_spec("numba") is not None else "numpy"
        self.backend = backend
        #: components of the displacement, ``d`` (2 plane, 3 spatial)
        self.components = d = int(components)
        self.shape = shape
        #: on a curved reference the local bases ``[T₁, T₂, n]`` ``(n, 3, 3)`` of the points:
        #: the gradient handed to the model is ``H̃ = BᵀH`` and its forces and tangents are
        #: turned back here (:mod:`tensionfield.physics.spatial`); None on a plane
        self.frames = shape.frames
        #: the points' coordinates ``(n, 2)``, if given: the compiled loops split the points
        #: among threads by slabs of the domain (:class:`ThreadPlan`)
        self.positions = None if positions is None else np.asarray(positions, dtype=float)
        self.weights = np.asarray(weights, dtype=float)
        n, k = shape.indices.shape
        self.size = d * shape.n_dofs
        comp = np.arange(d)
        operator = gradient_operator(shape.indices, shape.gradients, shape.n_dofs, d)
        self.gradient_operator_t = operator.T.tocsr()   # Bᵀ
        del operator
        # |Bᵀ| shares the index arrays of Bᵀ (only the values are new)
        g = self.gradient_operator_t
        self._abs_gradient_operator_t = sp.csr_array((np.abs(g.data), g.indices, g.indptr),
                                                     shape=g.shape)
        self._n = n
        if backend == "numpy":
            # pattern of W A B: row 2dq + m (m = iJ), columns d I_a + k for every a, k
            index = np.int32 if max(2 * d * n * d * k, self.size) < 2**31 - 1 else np.int64
            self._wab_indices = np.broadcast_to(
                (d * shape.indices[:, None, :, None] + comp[None, None, None, :]),
                (n, 2 * d, k, d)).reshape(-1).astype(index)
            self._wab_indptr = np.arange(0, 2 * d * n * d * k + 1, d * k, dtype=index)
        else:
            pattern = node_pattern(shape.indices, shape.gradients, self.weights, shape.n_dofs)
            self._pattern = BlockPattern.of(pattern.indptr, pattern.indices)
            self._support_order = np.argsort(shape.indices, axis=1, kind="stable")
            self._plans = {}
            self._kept_blocks = None
            self._csr = {}
            self._indices = np.ascontiguousarray(shape.indices, dtype=np.int64)
            self._gradients = np.ascontiguousarray(shape.gradients, dtype=float)

    def displacement_gradient(self, coefficients: np.ndarray) -> np.ndarray:
        """:func:`displacement_gradient` as ``B c`` (``(n, 2, 2)`` from flat interleaved
        coefficients): one sparse product with the operator kept for the internal force, 20x
        faster than the gather of the supports' coefficients for 140-node mesh-free supports."""
        flat = np.asarray(coefficients, dtype=float).reshape(-1)
        H = (self.gradient_operator_t.T @ flat).reshape(self._n, self.components, 2)
        return H if self.frames is None else local_gradient(self.frames, H)

    def _global(self, membrane_force: np.ndarray) -> np.ndarray:
        """A membrane force of the model's components in global ones (curved reference)."""
        return membrane_force if self.frames is None else global_force(self.frames,
                                                                       membrane_force)

    def internal_force(self, membrane_force: np.ndarray) -> np.ndarray:
        """``f_(I,i) = Σ_q w_q P_iJ(q) ∂_J Ψ_I(x_q)``, flat, length ``d n_dofs``."""
        weighted = (self._global(membrane_force) * self.weights[:, None, None]).reshape(-1)
        return self.gradient_operator_t @ weighted

    def internal_force_magnitude(self, membrane_force: np.ndarray) -> float:
        """``‖ |Bᵀ| |w P| ‖``: the size of the terms summed into the internal force, which sets
        its round-off level (interior contributions cancel, the sum can be far smaller)."""
        weighted = np.abs(self._global(membrane_force) * self.weights[:, None, None]).reshape(-1)
        return float(np.linalg.norm(self._abs_gradient_operator_t @ weighted))

    @property
    def summands(self) -> int:
        """The most terms summed into one entry of the internal force (the points and
        components of the widest row of ``Bᵀ``) plus the most summed into one entry of
        ``H = B c`` at a point (the widest stencil): the ``m`` of the round-off bound
        ``γ_m`` of :meth:`force_round_off`."""
        rows = np.diff(self.gradient_operator_t.indptr)
        return int(rows.max(initial=0)) + int(self.shape.indices.shape[1])

    def spread(self, coefficients: np.ndarray) -> np.ndarray:
        """``|B| |c|`` ``(n, 2, 2)``: the sizes of the terms summed into ``H = B c`` at each
        point, which bound its round-off (:meth:`force_round_off`, :meth:`energy_round_off`)."""
        flat = np.abs(np.asarray(coefficients, dtype=float).reshape(-1))
        spread = (self._abs_gradient_operator_t.T @ flat).reshape(self._n, self.components, 2)
        return spread if self.frames is None else local_gradient(np.abs(self.frames), spread)

    def force_round_off(self, membrane_force: np.ndarray, tangent: np.ndarray,
                        spread: np.ndarray) -> float:
        """``‖ |Bᵀ| w (|P| + |A| : |B| |c|) ‖`` (``spread`` = :meth:`spread` of the
        coefficients ``c``): with ``γ_m`` (:attr:`summands`) the bound on the round-off of the
        computed internal force at ``c`` (Higham, *Accuracy and Stability of Numerical
        Algorithms*, 2nd ed. 2002: Lemma 3.1 for the sums, and §7.1's
        ``|r̂ − r| ≤ γ_(n+1) (|A||x̂| + |b|)`` for a residual, here with ``|A||x̂|`` replaced by
        ``|Bᵀ| w |A| |B| |c|``).  The first term is the round-off of summing the points' terms;
        the second carries that of ``H = B c`` through the tangent ``A = ∂P/∂F``: under a large
        rigid motion ``|B||c|`` is far larger than ``|H|``, and so is the round-off of the
        stress."""
        carried = np.einsum("nijkl,nkl->nij", np.abs(tangent), spread)
        weighted = (np.abs(membrane_force) + carried) * np.abs(self.weights)[:, None, None]
        if self.frames is not None:
            weighted = global_force(np.abs(self.frames), weighted)
        return float(np.linalg.norm(self._abs_gradient_operator_t @ weighted.reshape(-1)))

    def energy_round_off(self, membrane_force: np.ndarray, spread: np.ndarray) -> float:
        """``Σ_q w_q |P_q| : (|B| |c|)_q`` (``spread`` = :meth:`spread`): the round-off of
        ``H = B c`` carried into the stored energy ``Σ w W(H)`` (``∂W/∂H = P``), to be multiplied
        by ``γ_m`` (:meth:`force_round_off` for the force)."""
        return float(np.abs(self.weights) @ np.einsum("nij,nij->n", np.abs(membrane_force),
                                                      spread))

    def tangent(self, tangent: np.ndarray, cell_tangent: CellTangent | None = None
                ) -> sp.csr_array:
        """``K_(I,i)(K,k) = Σ_q w_q ∂_J Ψ_I A_iJkL ∂_L Ψ_K``, CSR ``(d n_dofs)²``, plus the
        coupling of the points of each cell if the model returns one (:class:`CellTangent`)."""
        if self.frames is not None:
            tangent = global_tangent(self.frames, np.asarray(tangent, dtype=float))
            cell_tangent = self._global_cell(cell_tangent)
        if cell_tangent is not None and self.backend == "numba":
            return self._compiled_tangent(tangent, cell_tangent)
        out = self._pointwise_tangent(tangent)
        if cell_tangent is not None:
            out = (out + self._cell_tangent(cell_tangent)).tocsr()
            out.sum_duplicates()
        return out

    def _global_cell(self, cell: CellTangent | None) -> CellTangent | None:
        """A cell coupling whose deformation gradient ``I₃₂ + H̃`` is of local components as
        one of global components ``B (I₃₂ + H̃) = T + H`` (its strain map ``sym(Fᵀ δH)``
        then takes the global ``δH``)."""
        if cell is None or self.frames is None:
            return cell
        return attrs.evolve(cell, deformation_gradient=global_force(
            self.frames, np.asarray(cell.deformation_gradient, dtype=float)))

    def _compiled_tangent(self, tangent, cell: CellTangent) -> sp.csr_array:
        """Pointwise and cell parts filled into the cell pattern (which holds the pointwise
        one: every point lies in a cell) by the compiled loops."""
        from .compiled import cell_tangent_blocks
        cells = np.asarray(cell.cells)
        m = len(cell.moduli)
        area, share = self._cell_shares(cells, m)
        layout = self._cell_layout(cells, (self.weights != 0.0)
                                   | ((share != 0.0) & (area[cells] != 0.0)))
        moduli = np.asarray(cell.moduli, dtype=float).reshape(m, 2, 2, 2, 2)
        F = np.asarray(cell.deformation_gradient, dtype=float)
        # a cell of one point (mesh-free rules: every point its own cell) has Ḡ_c = L_q B_q and
        # W_c = w_q: its term is pointwise, w_q Bᵀ (Lᵀ ΔC L) B, and joins the pointwise tangent
        single = np.bincount(cells, minlength=m)[cells] == 1
        tangent = np.asarray(tangent, dtype=float)
        if single.any():
            L = strain_map(F[single])
            tangent = tangent.copy()
            tangent[single] += np.einsum("qIJkL,qIJMN,qMNpR->qkLpR", L, moduli[cells[single]],
                                         L, optimize=True)
            moduli = moduli.copy()
            moduli[cells[single]] = 0.0
        pattern = layout.pattern
        blocks, upper, missing = self._fill(pattern, tangent, major_symmetric(moduli))
        moduli = np.ascontiguousarray(area[:, None, None] * moduli.reshape(m, 4, 4))
        args = (layout.cell_ptr, layout.cell_points, layout.union_ptr, layout.union_nodes,
                layout.slots, self._gradients, share, np.ascontiguousarray(F), moduli,
                pattern.indptr, pattern.columns, pattern.upper_start, upper)
        plan = layout.plan(threads(), self.positions)
        partial = np.zeros((len(plan.ranges) - 1, len(plan.shared_entries)) + blocks.shape[1:])
        missing += cell_tangent_blocks(plan.items, plan.ranges, plan.shared, plan.shared_entries,
                                       *args, blocks, partial)
        _check_pattern(missing)
        return self._from_blocks(pattern, blocks, upper)

    def _fill(self, pattern: BlockPattern, tangent, symmetric_rest: bool = True
              ) -> tuple[np.ndarray, bool, int]:
        """The pointwise tangent's blocks in ``pattern`` by the compiled loop: ``(blocks,
        upper, missing)``, ``upper`` whether only those on and above the diagonal were filled
        (a symmetric tangent in a symmetric pattern, and ``symmetric_rest``: what the caller
        adds to the blocks is symmetric too), ``missing`` the pairs not found."""
        from .compiled import tangent_blocks
        upper = symmetric_rest and pattern.source is not None and major_symmetric(tangent)
        weighted = self._weighted(tangent)
        d = weighted.shape[1]
        blocks = self._blocks(pattern, d)
        args = (self._indices, self._support_order, self._gradients, self.weights, weighted,
                pattern.indptr, pattern.columns, pattern.upper_start, upper)
        plan = self._point_plan(pattern, threads())
        partial = np.zeros((len(plan.ranges) - 1, len(plan.shared_entries), d, d))
        missing = tangent_blocks(plan.items, plan.ranges, plan.shared, plan.shared_entries,
                                 *args, blocks, partial)
        return blocks, upper, missing

    def _blocks(self, pattern: BlockPattern, d: int) -> np.ndarray:
        """A zeroed ``(entries, d, d)`` array for the blocks of ``pattern``, the same memory
        at every call (the tangent is copied out of it into its CSR matrix).  A new array of
        the tangent's size is zeroed by the kernel at its first touch, page by page, and on
        this machine that took a third of an error-reproducing tangent's assembly at 2·10⁴
        nodes, serialised across threads (docs/decisions.md, "Assembly on every core")."""
        key = (id(pattern), d)
        kept = self._kept_blocks
        if kept is None or kept[0] != key:
            self._kept_blocks = kept = (key, pattern, np.zeros((len(pattern.columns), d, d)))
        else:
            kept[2].fill(0.0)
        return kept[2]

    def _point_plan(self, pattern: BlockPattern, threads: int) -> ThreadPlan:
        """:class:`ThreadPlan` of the points in ``pattern`` (work: the square of the live
        entries of each support), kept per pattern and thread count."""
        key = (id(pattern), threads)
        if key not in self._plans:
            live = (self._gradients != 0.0).any(axis=-1) & (self.weights != 0.0)[:, None]
            q, a = np.nonzero(live)
            fallback = np.where(live, self._indices, self.shape.n_dofs).min(
                axis=1, initial=self.shape.n_dofs)
            self._plans[key] = (pattern, ThreadPlan.of(
                ThreadPlan.slab_key(self.positions, fallback), live.sum(axis=1) ** 2,
                (q, self._indices[q, a]), pattern.indptr, threads))
        return self._plans[key][1]

    def _from_blocks(self, pattern: BlockPattern, blocks: np.ndarray,
                     upper: bool) -> sp.csr_array:
        """CSR from the node blocks, those below the diagonal mirrored if only the upper ones
        were filled: the values by a compiled loop over node rows on every core, into the
        structure built once per pattern (read-only: shared by every tangent)."""
        from .compiled import csr_values

        if upper and pattern.source is None:
            raise ValueError("only a structurally symmetric pattern is filled from its upper "
                             "blocks")
        d = blocks.shape[1]
        key = (id(pattern), d)
        if key not in self._csr:
            self._csr[key] = (pattern,) + csr_structure(pattern, d)
        _, indptr, indices, mirror_of = self._csr[key]
        data = np.empty(len(indices))
        csr_values(blocks, pattern.indptr, pattern.columns, mirror_of, upper, data)
        matrix = sp.csr_array((data, indices, indptr), shape=(self.size, self.size))
        matrix.has_sorted_indices = True
        return matrix

    def _weighted(self, tangent) -> np.ndarray:
        tangent = np.asarray(tangent, dtype=float)
        return np.ascontiguousarray((tangent * self.weights[:, None, None, None, None])
                                    .reshape(self._n, *tangent.shape[1:]))

    def _cell_layout(self, cells: np.ndarray, coupled: np.ndarray) -> CellLayout:
        """The points of each cell, the nodes each cell couples and the node-pair pattern
        they make, built at the first cell tangent and kept while the cells are the same."""
        layout = getattr(self, "_layout", None)
        if layout is not None and np.array_equal(layout.cells, cells):
            return layout
        self._layout = layout = CellLayout.build(cells, self._indices, self._gradients, coupled,
                                                 self.shape.n_dofs)
        return layout

    def _cell_shares(self, local: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
        """The cell areas ``W_c`` and each point's share ``w_q / W_c`` of its cell's mean (the
        plain mean in a cell of no area)."""
        area = np.bincount(local, weights=self.weights, minlength=m)
        count = np.bincount(local, minlength=m)
        empty = area[local] <= 0            # zero-weight cells: the plain mean of their points
        share = np.where(empty, 1.0 / np.maximum(count[local], 1),
                         self.weights / np.where(empty, 1.0, area[local]))
        return area, share

    def _cell_tangent(self, cell: CellTangent) -> sp.csr_array:
        """``Σ_c W_c Ḡ_cᵀ ΔC_c Ḡ_c`` (see :meth:`cell_strain_operator`): sparse products only."""
        strain, area = self._strain_operator(cell)
        m = len(cell.moduli)
        four = np.arange(4)
        block = (area[:, None, None] * np.asarray(cell.moduli).reshape(m, 4, 4))
        block_rows = np.broadcast_to(4 * np.arange(m)[:, None, None] + four[None, :, None],
                                     (m, 4, 4))
        block_cols = np.broadcast_to(4 * np.arange(m)[:, None, None] + four[None, None, :],
                                     (m, 4, 4))
        moduli = sp.csr_array((block.ravel(), (block_rows.ravel(), block_cols.ravel())),
                              shape=(4 * m, 4 * m))
        return strain.T @ (moduli @ strain)

    def cell_strain_operator(self, cell: CellTangent, only: np.ndarray | None = None
                             ) -> tuple[sp.csr_array, np.ndarray]:
        """``Ḡ`` ``(4m, d n_dofs)``, rows ``4c + 2I + J``: the variation of the cell-mean Green
        strain ``Ḡ_c = Σ_(q∈c) (w_q/W_c) L_q B_q``, ``(L_q δH)_IJ = sym(F_qᵀ δH_q)_IJ``, and
        the cell areas ``W_c``.  ``only`` (distinct cell numbers): the rows of those cells
        alone, ``4j + 2I + J`` for ``only[j]``, from their points' gradients alone (Nitsche's
        boundary hosts need a few cells of many)."""
        return self._strain_operator(self._global_cell(cell), only)

    def _strain_operator(self, cell: CellTangent, only: np.ndarray | None = None
                         ) -> tuple[sp.csr_array, np.ndarray]:
        """:meth:`cell_strain_operator` of a cell coupling of global components."""
        n, m = self._n, len(cell.moduli)
        local = np.asarray(cell.cells)
        area, share = self._cell_shares(local, m)
        F = np.asarray(cell.deformation_gradient)
        if only is None:
            points, blocks, rows_of = np.arange(n), m, local
            gradient = self.gradient_operator_t.T                   # B: a transposed view
        else:
            position = np.full(m, -1)
            position[np.asarray(only)] = np.arange(len(only))
            points = np.flatnonzero(position[local] >= 0)
            blocks, rows_of = len(only), position[local[points]]
            gradient = gradient_operator(self.shape.indices[points],
                                         self.shape.gradients[points], self.shape.n_dofs,
                                         self.components)
        w = 2 * self.components                     # the entries iJ of a point's gradient
        values = share[points, None, None] * strain_map(F[points]).reshape(-1, 4, w)
        four, wide = np.arange(4), np.arange(w)
        k = len(points)
        rows = np.broadcast_to(4 * rows_of[:, None, None] + four[None, :, None], (k, 4, w))
        cols = np.broadcast_to(w * np.arange(k)[:, None, None] + wide[None, None, :], (k, 4, w))
        mean = sp.csr_array((values.ravel(), (rows.ravel(), cols.ravel())),
                            shape=(4 * blocks, w * k))
        return (mean @ gradient).tocsr(), area

    def _pointwise_tangent(self, tangent: np.ndarray) -> sp.csr_array:
        n = self._n
        if self.backend == "numba":
            blocks, upper, missing = self._fill(self._pattern, tangent)
            _check_pattern(missing)
            return self._from_blocks(self._pattern, blocks, upper)
        d = self.components
        wa = (np.asarray(tangent) * self.weights[:, None, None, None, None]).reshape(n, 2 * d,
                                                                                     d, 2)
        data = np.einsum("qmkL,qaL->qmak", wa, self.shape.gradients)
        wab = sp.csr_array((data.reshape(-1), self._wab_indices, self._wab_indptr),
                           shape=(2 * d * n, self.size))
        out = self.gradient_operator_t @ wab
        out.sum_duplicates()
        return out
