"""The memory a solve needs, counted from its stencils and quadrature points (issue 31).

The node bound of :mod:`tensionfield.problem.geometry` (:data:`BYTES_PER_NODE` per node, before
anything is built) misses what grows with the support and the quadrature: a 20,000-node
error-reproducing basis of ``support = 20`` asked for 14 GiB at once.  Once the problem's parts are built (cheap:
nodes, regions, the approximant's traits), :func:`memory_need` counts

* the integration points ``q`` (the integrator's own points, without shape functions);
* the stencil width ``k``: the non-zeros per point of the shape functions, evaluated at a few
  points (the stored arrays are padded to the widest);
* the shape functions: values and two derivatives plus an index per non-zero, 32 q k bytes;
* the assembler's operators built from them (:class:`~tensionfield.physics.assembly.Assembler`):
  ``Bᵀ`` in CSR with 4 q k non-zeros and its absolute values (12 bytes an entry each), the
  coordinate triplets they are built from (24 bytes an entry, transient) and its own copies of
  the indices and gradients (24 q k bytes): 216 q k bytes;
* the tangent: a dof couples with about 4 k others (supports of twice the radius overlap it),
  two components each, so 16 n_dofs k entries, kept in four sparse matrices (the tangent, the
  undeformed one of the globalisation, their sum and its factor: 12 bytes an entry); or, where
  that is more than the dense matrix, the dense matrix and its LU factor,

on top of the per-node floor.  :func:`check_memory` refuses, before any work, a problem whose
need exceeds the machine's physical memory.
"""

from __future__ import annotations

import attrs
import numpy as np

from ..errors import ConfigError
from . import geometry

#: points at which the stencil width is measured
STENCIL_SAMPLE = 64


@attrs.frozen
class MemoryNeed:
    """The bytes a solve needs and what they are made of."""

    nodes: int
    points: int
    stencil: int
    matrix_entries: int
    dense: bool
    bytes: int

    def describe(self) -> str:
        matrix = (f"a dense {2 * self.nodes}-row tangent" if self.dense else
                  f"about {self.matrix_entries:.3g} tangent entries")
        return (f"about {self.bytes / 1e9:.3g} GB ({self.nodes} nodes, {self.points} "
                f"integration points, {self.stencil} shape functions non-zero at each, "
                f"{matrix})")


def _stencil_width(components, points: np.ndarray) -> int:
    # the points are located by the approximant itself: an integrator's ``cells`` are not
    # always background triangles (nodal integration numbers its smoothing cells by node)
    pick = np.linspace(0, len(points) - 1, min(STENCIL_SAMPLE, len(points))).astype(int)
    shape = components.approximant.evaluate(points[pick], derivatives=1)
    return int(np.asarray(shape.indices).shape[1])


def memory_need(components) -> MemoryNeed:
    """The memory a solve of built ``components`` (:func:`tensionfield.solution.solver
    .build_problem`) needs, estimated (``studies/benchmarks/memory_estimate.py`` measured 0.7 to
    3 times it)."""
    disc, approximant = components.discretisation, components.approximant
    points = np.asarray(components.integrator.points(disc)[0], dtype=float)
    q = len(points)
    k = _stencil_width(components, points)
    n_dofs = int(approximant.n_dofs)
    rows = 2 * n_dofs
    entries = min(rows * rows, 16 * n_dofs * k)
    sparse, dense = 4 * 12 * entries, 2 * 8 * rows * rows
    total = disc.n_nodes * geometry.BYTES_PER_NODE + (32 + 216) * q * k + min(sparse, dense)
    return MemoryNeed(disc.n_nodes, q, k, entries, dense < sparse, int(total))


def check_memory(components) -> MemoryNeed:
    """:func:`memory_need`, refused with :class:`ConfigError` where it exceeds the machine's
    physical memory."""
    need = memory_need(components)
    available = geometry.physical_memory()
    if need.bytes > available:
        raise ConfigError(f"this problem needs {need.describe()} of memory; this machine has "
                          f"{available / 1e9:.3g} GB: use fewer nodes (a larger nodes.spacing or a "
                          f"coarser mesh), "
                          f"a smaller approximant support, or fewer integration points")
    return need
