"""Symmetric fill-reducing orderings of the Newton systems for their sparse factorisations.

:func:`fill_reducing_ordering` chooses between a banded order (reverse Cuthill–McKee) and the
factorisation's own minimum-degree one by the envelope the banded order predicts;
:func:`envelope_fill` is that prediction for a Cholesky factor, the estimate of its fill where
a library hides the factor.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

#: a banded (reverse Cuthill–McKee) ordering is taken when its envelope predicts a factor of at
#: most this many times nnz(A); on the saddle-point systems measured COLAMD's factors held
#: 12–17 nnz(A) (linear and quadratic triangles, cubic error-reproducing kernels), RCM's 4–9
#: nnz(A) for the wide mesh-free stencils (the cubic kernels: 3.7x faster at 11 000 unknowns)
#: but 33–36 nnz(A) for the sparse finite-element ones
BANDED_FILL_RATIO = 10.0


def _rcm_envelope(matrix: sp.sparray) -> tuple[np.ndarray, int]:
    """The reverse Cuthill–McKee order of ``matrix``'s graph and the envelope
    ``Σ_i (i - min_j{a_ij ≠ 0})`` of the matrix in it (George & Liu, *Computer Solution of Large
    Sparse Positive Definite Systems*, 1981, ch. 4: a Cholesky factor without pivoting lies
    inside it)."""
    pattern = sp.csr_array(matrix)
    order = reverse_cuthill_mckee(pattern, symmetric_mode=True)
    permuted = pattern[order][:, order].tocsr()
    rows = np.arange(permuted.shape[0])
    first = rows.copy()                             # leftmost column of each row
    filled = permuted.indptr[:-1] < permuted.indptr[1:]
    first[filled] = np.minimum.reduceat(permuted.indices, permuted.indptr[:-1][filled])
    return order, int(np.sum(rows - np.minimum(first, rows)))


def envelope_fill(matrix: sp.sparray) -> int:
    """``envelope + n``: the entries of a Cholesky factor of ``matrix`` in the reverse
    Cuthill–McKee order at most (its envelope and diagonal), the estimate of nnz(L) where a
    binding hides its factor.

    >>> import scipy.sparse as sp
    >>> envelope_fill(sp.diags_array([1.0, 2.0, 1.0], offsets=[-1, 0, 1], shape=(5, 5)))
    9
    """
    return _rcm_envelope(matrix)[1] + matrix.shape[0]


def fill_reducing_ordering(matrix: sp.sparray) -> np.ndarray | None:
    """A symmetric permutation for the LU of ``matrix``, or ``None`` for SuperLU's COLAMD.

    Wide stencils (mesh-free supports couple each unknown with a few hundred others) make the
    graph thick: minimum-degree orderings then fill far more than a band of the width of the
    reverse Cuthill–McKee ordering, whose factor (without pivoting) lies inside the envelope
    ``Σ_i (i - min_j{a_ij ≠ 0})``; sparse finite-element graphs are the other way round.
    """
    order, envelope = _rcm_envelope(matrix)
    predicted = 2 * envelope + matrix.shape[0]
    return order if predicted <= BANDED_FILL_RATIO * max(matrix.nnz, 1) else None
