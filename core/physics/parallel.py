"""How the compiled assembly shares its work among threads, and the CSR structure it fills.

The tangent's loops (:mod:`tensionfield.physics.compiled`) run on every core: each thread
takes a slab of the domain (:class:`ThreadPlan`) and adds the blocks of the node rows that only
its points touch into the matrix itself, those of the rows along the slabs' interfaces into a
private copy that is summed afterwards (the private-accumulator scheme of parallel
finite-element assembly; docs/decisions.md, "Assembly on every core").  The node blocks are
then written into a CSR structure built once per pattern (:func:`csr_structure`).
"""

from __future__ import annotations

import attrs
import numpy as np

from ..discretisation.kernels.threads import compiled_threads


def threads() -> int:
    """The threads the compiled loops run on (numba's setting: ``numba.set_num_threads``,
    ``NUMBA_NUM_THREADS``)."""
    return compiled_threads()


def csr_structure(pattern, d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(indptr, indices, mirror_of)``: the CSR structure of the ``d x d`` node blocks of
    ``pattern`` (a :class:`tensionfield.physics.assembly.BlockPattern`; row ``d r + i`` holds,
    block by block in the pattern's order, the columns ``d c + k``: sorted), read-only, and
    each entry's mirror ``(c, r)`` (-1 on and above the diagonal)."""
    from .compiled import csr_indices

    n = len(pattern.indptr) - 1
    dtype = np.int32 if d * d * len(pattern.columns) < 2**31 - 1 else np.int64
    indptr = np.zeros(d * n + 1, dtype=dtype)
    indices = np.empty(d * d * len(pattern.columns), dtype=dtype)
    csr_indices(pattern.indptr, pattern.columns, d, indptr, indices)
    mirror_of = np.full(len(pattern.columns), -1, dtype=np.int64)
    if pattern.source is not None:
        mirror_of[pattern.lower] = pattern.source
    for array in (indptr, indices):
        array.flags.writeable = False
    return indptr, indices, mirror_of


@attrs.frozen(eq=False)
class ThreadPlan:
    """How the compiled assembly splits its items (points, or cells) among threads: thread
    ``t`` takes the items ``items[ranges[t]:ranges[t+1]]``, a slab of the domain (the items in
    the order of a coordinate) of about equal work.  It adds the blocks of the node rows that
    only its items touch into the matrix itself, and those of the rows that items of two
    threads touch (the rows along the slabs' interfaces) into a private copy, at
    ``shared[p] >= 0`` of each pattern entry ``p`` (``shared_entries`` lists them), which are
    then summed into the matrix (:func:`tensionfield.physics.compiled.tangent_blocks`)."""

    items: np.ndarray
    ranges: np.ndarray
    shared: np.ndarray
    shared_entries: np.ndarray

    @classmethod
    def of(cls, key: np.ndarray, work: np.ndarray, incidence: tuple[np.ndarray, np.ndarray],
           indptr: np.ndarray, threads: int) -> "ThreadPlan":
        """From each item's sort ``key`` and ``work``, and the ``(item, node)`` pairs of the
        node rows each touches."""
        # one thread: the items in their own order (the same sums as the serial loop)
        items = np.argsort(key, kind="stable") if threads > 1 else np.arange(len(work))
        n = len(items)
        cumulative = np.cumsum(np.asarray(work, dtype=float)[items])
        total = cumulative[-1] if n else 0.0
        cuts = np.searchsorted(cumulative, total * np.arange(1, threads) / threads, "right")
        ranges = np.unique(np.concatenate([[0], np.minimum(cuts, n), [n]])).astype(np.int64)
        if n == 0:
            ranges = np.zeros(2, np.int64)
        thread = np.empty(n, dtype=np.int64)
        thread[items] = np.repeat(np.arange(len(ranges) - 1), np.diff(ranges))
        item, node = incidence
        rows = len(indptr) - 1
        pairs = np.unique(np.asarray(node, np.int64) * threads + thread[item])
        touched_by = np.bincount(pairs // threads, minlength=rows)
        entry_rows = np.repeat(np.arange(rows), np.diff(indptr))
        mask = touched_by[entry_rows] > 1
        shared = np.full(len(entry_rows), -1, dtype=np.int64)
        shared[mask] = np.arange(int(mask.sum()))
        return cls(items.astype(np.int64), ranges, shared, np.flatnonzero(mask).astype(np.int64))

    @staticmethod
    def slab_key(positions: np.ndarray | None, fallback: np.ndarray) -> np.ndarray:
        """The coordinate of the longer extent of ``positions`` ``(n, 2)`` (slabs across the
        domain's length: the fewest rows on their interfaces), or ``fallback`` without them."""
        if positions is None or len(positions) == 0:
            return fallback
        positions = np.asarray(positions, dtype=float)
        return positions[:, int(np.argmax(np.ptp(positions, axis=0)))]
