"""CHOLMOD's sparse Cholesky through whichever Python binding is installed.

:func:`factor` returns a :class:`CholmodFactor` of a symmetric matrix: its ``solve``, the
binding that made it and ``nnz(L)`` where the binding exposes it.  Two bindings:

``scikit-sparse``
    The optional extra ``tensionfield[cholmod]`` (built against the system's SuiteSparse): it
    keeps a given order (``natural``), exposes the factor, and is used where it is installed.
``cholespy``
    A core dependency (manylinux wheels bundling CHOLMOD, METIS and a reference BLAS), used
    otherwise.  Its ``CholeskySolverD`` (n, indptr, indices, data, ``MatrixType.CSC``) reads the
    lower triangle (``stype = -1``), analyses in CHOLMOD's default order (AMD, then METIS where
    AMD fills much; no order of the caller's is kept: a pre-permuted matrix is reordered),
    chooses a simplicial or a supernodal factor by itself, hides the factor (so ``nnz`` is
    None), and raises ``ValueError("Matrix is not positive definite!")`` where CHOLMOD's
    status is ``CHOLMOD_NOT_POSDEF`` (a zero or negative pivot, simplicial or supernodal),
    after CHOLMOD printed a warning on the C library's standard output, which is silenced here.

A failed pivot is raised as :class:`PivotNotPositive`; the caller
(:class:`tensionfield.solution.linear_solvers.CholeskyFactorisation`) reports it as its own
error.  This module imports nothing of the package, so the solver module imports it without a
cycle.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import sys
from collections.abc import Callable

import attrs
import numpy as np
import scipy.sparse as sp

#: the bindings :func:`factor` uses, in the order it prefers them
BINDINGS = ("scikit-sparse", "cholespy")


class PivotNotPositive(ArithmeticError):
    """CHOLMOD met a pivot that is not positive: the matrix is not positive definite."""


@attrs.frozen(eq=False)
class CholmodFactor:
    """A CHOLMOD factor ``P A Pᵀ = L Lᵀ``: ``solve(b) = A⁻¹ b`` (``b`` (n,) or (n, k)), the
    ``binding`` that made it, ``nnz`` = nnz(L) (None: the binding hides its factor)."""

    solve: Callable[[np.ndarray], np.ndarray]
    binding: str = attrs.field(validator=attrs.validators.in_(BINDINGS))
    nnz: int | None = None


@functools.cache
def binding() -> str | None:
    """The binding :func:`factor` uses: scikit-sparse where its CHOLMOD imports, else cholespy
    where it imports, else None."""
    try:
        from sksparse import cholmod  # noqa: F401
        return "scikit-sparse"
    except ImportError:
        pass
    try:
        import cholespy  # noqa: F401
        return "cholespy"
    except ImportError:
        return None


def factor(matrix: sp.sparray, natural: bool = False) -> CholmodFactor:
    """The Cholesky factor of the symmetric ``matrix`` (its lower triangle is read), in its own
    order where ``natural`` (scikit-sparse only; cholespy always orders it by itself), else in
    CHOLMOD's.  Raises :class:`PivotNotPositive` where a pivot is not positive."""
    which = binding()
    if which is None:
        raise ImportError("neither scikit-sparse nor cholespy is installed")
    A = sp.csc_array(matrix, dtype=float)
    A.sum_duplicates()                      # (also sorts the row indices)
    if which == "scikit-sparse":
        return _scikit_sparse(A, natural)
    return _cholespy(A)


def _scikit_sparse(A: sp.csc_array, natural: bool) -> CholmodFactor:
    from sksparse import cholmod

    method = "natural" if natural else "default"
    try:
        if hasattr(cholmod, "cho_factor"):              # scikit-sparse >= 0.5
            f = cholmod.cho_factor(sp.csc_matrix(A), lower=True, order=method)
            return CholmodFactor(f.solve, "scikit-sparse", int(f.nnz))
        f = cholmod.cholesky(sp.csc_matrix(A), ordering_method=method)
        # a simplicial L D Lᵀ passes a negative pivot: read D (a view, no conversion)
        pivots = f.D()
        if not np.all(pivots > 0.0):
            raise PivotNotPositive(f"pivot {int(np.argmin(pivots))} is {pivots.min():.3e}")
        return CholmodFactor(f.solve_A, "scikit-sparse", int(f.L().nnz))
    except cholmod.CholmodNotPositiveDefiniteError as exc:
        raise PivotNotPositive(str(exc)) from None


def _cholespy(A: sp.csc_array) -> CholmodFactor:
    from cholespy import CholeskySolverD, MatrixType

    n = A.shape[0]
    try:
        with _quiet_c_stdout():
            solver = CholeskySolverD(n, A.indptr.astype(np.int32), A.indices.astype(np.int32),
                                     np.ascontiguousarray(A.data), MatrixType.CSC)
    except ValueError as exc:
        if "positive definite" not in str(exc):
            raise
        raise PivotNotPositive("CHOLMOD reports a pivot that is not positive") from None

    def solve(rhs: np.ndarray) -> np.ndarray:
        b = np.ascontiguousarray(rhs, dtype=float)
        x = np.empty_like(b)
        solver.solve(b, x)
        return x

    return CholmodFactor(solve, "cholespy", None)


@contextlib.contextmanager
def _quiet_c_stdout():
    """File descriptor 1 pointed at the null device while CHOLMOD runs: a failed pivot makes
    it print a warning (with its source file's path) through the C library's ``printf``, which
    a user reads as an error and which would interleave with the run's summary.  Python's and
    C's buffers are flushed on either side, so nothing else written is lost or reordered."""
    try:
        fd = sys.__stdout__.fileno() if sys.__stdout__ is not None else 1
    except (AttributeError, OSError, ValueError):
        fd = 1
    libc = ctypes.CDLL(None)
    for stream in (sys.stdout, sys.__stdout__):
        with contextlib.suppress(AttributeError, OSError, ValueError):
            stream.flush()
    try:
        saved = os.dup(fd)
    except OSError:                     # no standard output to silence
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        libc.fflush(None)
        os.dup2(null, fd)
        yield
    finally:
        libc.fflush(None)
        os.dup2(saved, fd)
        os.close(saved)
        os.close(null)
