"""Throughput of ERKM shape functions (values + first derivatives) on one core, against MLS.

For scattered nodes on the unit square, degrees 2 and 3 at the default support (2 a_min) and
degree 3 at a_min, prints points per second of ``evaluate(points, derivatives=1)`` for ERKM and
for the registered MLS approximant (full moment-matrix derivatives) with ERKM's window radius
and, where it differs, with ERKM's shape-function support; and splits the time per chunk into
the kernel data (neighbours, monomials, window, moment matrix, Cholesky) and the plugin's
formula.

Run: ``python studies/benchmarks/shape_functions.py [n_points] [n_nodes]``.  Timings are the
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
from tensionfield.errors import PluginError  # noqa: E402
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


@contextlib.contextmanager
def core_monomials(function):
    """Temporarily evaluate the core's kernel data with another monomial function (what-if)."""
    original = meshfree.monomials
    meshfree.monomials = function
    try:
        yield
    finally:
        meshfree.monomials = original


def split(approximant, chunk):
    """Best times of the kernel data and of the plugin formula on one chunk."""
    gradient = approximant.needs_window_gradient
    shared, data = best_of(9, lambda: approximant.kernel_data(chunk, window_gradient=gradient))
    formula, _ = best_of(9, lambda: approximant._shape_chunk(data, 1))
    return shared, formula


def interleaved(cases, points, repeats=7):
    """Best CPU time of ``evaluate`` per case, the cases run in turn ``repeats`` times."""
    best = [np.inf] * len(cases)
    for _ in range(repeats):
        for i, (_, approximant, monomial_function) in enumerate(cases):
            with core_monomials(monomial_function):
                seconds, _ = best_of(1, lambda: approximant.evaluate(points, derivatives=1))
            best[i] = min(best[i], seconds)
    return best


def main(n_points: int = 20_000, n_nodes: int = 2000) -> None:
    side = int(np.sqrt(n_nodes) / 1.2)
    disc = rectangle_scattered(n=n_nodes - 4 * side, boundary_per_side=side, seed=0)
    points = np.random.default_rng(0).uniform(size=(n_points, 2))
    print(f"{disc.n_nodes} scattered nodes on the unit square (mean spacing "
          f"{disc.mean_spacing():.4g}); {n_points} random points; values + first derivatives; "
          f"one thread; chunk_size {CHUNK}")
    core = meshfree.monomials
    for degree, support in ((2, 2.0), (3, 2.0), (3, 1.0)):
        erkm = build("erkm", disc, degree=degree, support=support, chunk_size=CHUNK)
        a = erkm.window_radius
        data = erkm.kernel_data(points[:CHUNK])
        neighbours = data.mask.sum(axis=1)
        kb = erkm.rational_part(data, 1).shape[-1]
        print(f"\ndegree {degree}: window radius a = {a:.4g} ({erkm.support_factor:g} a_min = "
              f"{a / disc.mean_spacing():.3g} spacings), shape-function support "
              f"{erkm.support_radius:.4g}\n  erkm: neighbours per point mean "
              f"{neighbours.mean():.1f}, max {neighbours.max()}; knot_spacing "
              f"{erkm.knot_spacing:.4g}; B-spline part on the first {kb} of "
              f"{data.indices.shape[1]} neighbour columns")
        cases = [("erkm (quartic window)", erkm, core)]
        try:
            for radius in sorted({a, erkm.support_radius}):
                mls = build("mls", disc, degree=degree, support_radius=radius, chunk_size=CHUNK)
                cases.append((f"mls, support_radius {radius:.4g}", mls, core))
        except PluginError as exc:
            print(f"  (no MLS to compare: {exc})")
        for (label, approximant, function), seconds in zip(cases, interleaved(cases, points)):
            with core_monomials(function):
                shared, formula = split(approximant, points[:CHUNK])
            print(f"  {label:30s} {len(points) / seconds:9,.0f} points/s;  per {CHUNK} points: "
                  f"kernel data {shared * 1e3:5.1f} ms, formula {formula * 1e3:5.1f} ms")


if __name__ == "__main__":
    main(*(int(arg) for arg in sys.argv[1:3]))
