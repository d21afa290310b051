"""How many threads the compiled loops run on, and whether chunks may run side by side.

numba's parallel loops (``prange``) take their thread count from ``numba.set_num_threads``
(per calling thread) or the environment variable ``NUMBA_NUM_THREADS`` (default: every core).
Work that numpy does chunk by chunk (the mesh-free formulas) is spread over a thread pool
instead, numpy releasing the GIL inside its loops; each pool thread then runs the compiled
loops on one thread.  That is only safe on a thread-safe threading layer (OpenMP or TBB):
numba's fallback "workqueue" layer aborts the process when two threads launch parallel loops
at once, so on it the chunks run one after another.
"""

from __future__ import annotations

import functools
import importlib.util


@functools.cache
def _numba_installed() -> bool:
    return importlib.util.find_spec("numba") is not None


def compiled_threads() -> int:
    """The threads a compiled loop called from this thread runs on (1 without numba)."""
    if not _numba_installed():
        return 1
    import numba

    return int(numba.get_num_threads())


def set_compiled_threads(count: int) -> None:
    """Run the compiled loops called from this thread on ``count`` threads."""
    if _numba_installed():
        import numba

        numba.set_num_threads(int(count))


@functools.cache
def _threadsafe_layer() -> bool:
    import numba

    @numba.njit(parallel=True)
    def touch(x):                              # starts numba's threading layer
        for i in numba.prange(x.shape[0]):
            x[i] = i

    import numpy as np

    touch(np.zeros(2))
    return numba.threading_layer() in ("omp", "tbb")


def chunk_threads(compiled: bool) -> int:
    """Threads for chunks run side by side: the compiled loops' count, where the backend is
    compiled and numba's threading layer is thread-safe; else 1."""
    if not compiled or not _numba_installed():
        return 1
    count = compiled_threads()
    return count if count > 1 and _threadsafe_layer() else 1
