"""Throughput of ERKM shape functions (values + first derivatives) on one core, against MLS.

For scattered nodes on the unit square and degrees 2 and 3 at the default support (2 a_min),
prints points per second of ``evaluate(points, derivatives=1)`` for ERKM and, at the same support
radius, for the registered MLS approximant (full moment-matrix derivatives), and splits the time
per chunk into the core's kernel data (neighbours, monomials, window, moment matrix, Cholesky)
and the plugin's formula.  A last block measures the kernel data with the monomial evaluation
proposed for the core (:func:`proposed_monomials`), which is where most of the time goes.

Run: ``python studies/benchmarks/shape_functions_erkm.py [n_points] [n_nodes]``.  Timings are the
best CPU time of several repeats; on a loaded machine they still vary by some ten per cent.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import contextlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import tensionfield.meshfree as meshfree  # noqa: E402
import tensionfield_erkm.approximant as erkm_approximant  # noqa: E402
from tensionfield.errors import PluginError  # noqa: E402
from tensionfield.kernels.monomials import basis_size  # noqa: E402
from tensionfield.registry import get_registry  # noqa: E402
from tensionfield.testing.fixtures import rectangle_scattered  # noqa: E402

CHUNK = 1024


def best_of(repeats, function):
    """Smallest CPU time of ``repeats`` calls and the last result.

    CPU time of this (single-threaded) process, so that other jobs on a shared machine perturb
    the figures less than they would wall time.
    """
    times, result = [], None
    for _ in range(repeats):
        start = time.process_time()
        result = function()
        times.append(time.process_time() - start)
    return min(times), result


def build(name, disc, **params):
    spec = get_registry().get("approximant", name)
    return spec.factory(disc, **spec.schema.validate(params))


def proposed_monomials(z, degree, derivative=(0, 0)):
    """Values of the complete monomial basis, stored monomial-major and returned as a ``(..., m)``
    view: each column is one contiguous multiplication (no fancy indexing).  Values only."""
    assert derivative == (0, 0)
    out = np.empty((basis_size(degree),) + z.shape[:-1])
    x, y = np.ascontiguousarray(z[..., 0]), np.ascontiguousarray(z[..., 1])
    out[0] = 1.0
    start = 0
    for total in range(1, degree + 1):
        column = start + total
        np.multiply(out[start:column], x, out=out[column:column + total])
        np.multiply(out[column - 1], y, out=out[column + total])
        start = column
    return np.moveaxis(out, 0, -1)


@contextlib.contextmanager
def core_monomials(function):
    """Temporarily evaluate the kernel data with another monomial function (what-if)."""
    modules = (meshfree, erkm_approximant)
    originals = [module.monomials for module in modules]
    for module in modules:
        module.monomials = function
    try:
        yield
    finally:
        for module, original in zip(modules, originals):
            module.monomials = original


def split(approximant, chunk):
    """Best times of the kernel data and of the plugin formula on one chunk."""
    gradient = approximant.needs_window_gradient
    shared, data = best_of(9, lambda: approximant.kernel_data(chunk, window_gradient=gradient))
    formula, _ = best_of(9, lambda: approximant._shape_chunk(data, 1))
    return shared, formula, data


def report(label, approximant, points):
    seconds, _ = best_of(5, lambda: approximant.evaluate(points, derivatives=1))
    shared, formula, data = split(approximant, points[:CHUNK])
    print(f"  {label:28s} {len(points) / seconds:9,.0f} points/s;  per {CHUNK} points: kernel "
          f"data {shared * 1e3:6.1f} ms, formula {formula * 1e3:6.1f} ms "
          f"({CHUNK / formula:9,.0f} points/s)")
    return data


def main(n_points: int = 50_000, n_nodes: int = 2000) -> None:
    side = int(np.sqrt(n_nodes) / 1.2)
    disc = rectangle_scattered(n=n_nodes - 4 * side, boundary_per_side=side, seed=0)
    points = np.random.default_rng(0).uniform(size=(n_points, 2))
    print(f"{disc.n_nodes} scattered nodes on the unit square (mean spacing "
          f"{disc.mean_spacing():.4g}); {n_points} random points; values + first derivatives; "
          f"one thread; chunk_size {CHUNK}")
    for degree in (2, 3):
        erkm = build("erkm", disc, degree=degree, chunk_size=CHUNK)
        neighbours = erkm.kernel_data(points[:CHUNK]).mask.sum(axis=1)
        a = erkm.window_radius
        print(f"\ndegree {degree}: window radius a = {a:.4g} ({erkm.support_factor:g} a_min = "
              f"{a / disc.mean_spacing():.3g} spacings); neighbours per point: mean "
              f"{neighbours.mean():.1f}, max {neighbours.max()}; erkm knot_spacing "
              f"{erkm.knot_spacing:.4g}")
        data = report("erkm (quartic window)", erkm, points)
        kb = erkm.rational_part(data, 1).shape[-1]
        print(f"  {'':28s} (B-spline part on the first {kb} of {data.indices.shape[1]} "
              f"neighbour columns)")
        try:
            mls = build("mls", disc, degree=degree, support_radius=a,
                        chunk_size=CHUNK)
        except PluginError as exc:
            print(f"  (no MLS to compare: {exc})")
        else:
            report(f"mls ({mls.window_name} window)", mls, points)
        with core_monomials(proposed_monomials):
            report("erkm, proposed monomials", erkm, points)


if __name__ == "__main__":
    main(*(int(arg) for arg in sys.argv[1:3]))
