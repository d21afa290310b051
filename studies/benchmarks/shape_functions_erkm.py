"""Throughput of ERKM shape functions (values + first derivatives) on one core.

Prints points per second for ERKM at degree 3 on scattered nodes, the time split between the
shared kernel data (neighbours, monomials, window, moment matrix and its factor) and the ERKM
formula, and, at the same support radius, the registered MLS approximant (full moment-matrix
derivatives) when it is available.

Run: ``python studies/benchmarks/shape_functions_erkm.py [n_points] [n_nodes]``
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from tensionfield.errors import PluginError  # noqa: E402
from tensionfield.registry import get_registry  # noqa: E402
from tensionfield.testing.fixtures import rectangle_scattered  # noqa: E402


def best_of(repeats, function):
    """Smallest wall time of ``repeats`` calls and the last result."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return min(times), result


def build(name, disc, **params):
    spec = get_registry().get("approximant", name)
    return spec.factory(disc, **spec.schema.validate(params))


def main(n_points: int = 100_000, n_nodes: int = 2000) -> None:
    side = int(np.sqrt(n_nodes) / 1.2)
    disc = rectangle_scattered(n=n_nodes - 4 * side, boundary_per_side=side, seed=0)
    points = np.random.default_rng(0).uniform(size=(n_points, 2))
    print(f"{disc.n_nodes} scattered nodes on the unit square, mean spacing "
          f"{disc.mean_spacing():.4g}; {n_points} random points; derivatives = 1; one thread")
    for degree in (2, 3):
        erkm = build("erkm", disc, degree=degree)
        data = erkm.kernel_data(points[:erkm.chunk_size])
        neighbours = data.mask.sum(axis=1)
        seconds, _ = best_of(3, lambda: erkm.evaluate(points, derivatives=1))
        shared, data = best_of(3, lambda: erkm.kernel_data(points[:erkm.chunk_size]))
        formula, _ = best_of(3, lambda: erkm._shape_chunk(data, 1))
        chunk = erkm.chunk_size
        print(f"\nerkm degree {degree}: support a = {erkm.support_radius:.4g} "
              f"({erkm.support_factor:g} a_min, {erkm.support_radius / disc.mean_spacing():.3g} "
              f"spacings), knot_spacing {erkm.knot_spacing:.4g}, neighbours mean "
              f"{neighbours.mean():.1f} max {neighbours.max()}")
        print(f"  {n_points / seconds:12,.0f} points/s  ({seconds:.3f} s); per chunk of {chunk}: "
              f"kernel data {shared * 1e3:.1f} ms, ERKM formula {formula * 1e3:.1f} ms")
        for size in (1024, 2048, 4096):
            small = build("erkm", disc, degree=degree, chunk_size=size)
            t, _ = best_of(3, lambda: small.evaluate(points, derivatives=1))
            print(f"  chunk_size {size:5d}: {n_points / t:12,.0f} points/s")
        try:
            mls = build("mls", disc, degree=degree, support_radius=erkm.support_radius)
        except PluginError as exc:
            print(f"  (no MLS to compare: {exc})")
            continue
        t, _ = best_of(3, lambda: mls.evaluate(points, derivatives=1))
        print(f"  mls at the same support ({mls.window_name} window): "
              f"{n_points / t:12,.0f} points/s  ({t:.3f} s)")
        for size in (1024, 2048):
            mls_small = build("mls", disc, degree=degree, support_radius=erkm.support_radius,
                              chunk_size=size)
            t, _ = best_of(3, lambda: mls_small.evaluate(points, derivatives=1))
            print(f"  mls chunk_size {size:5d}: {n_points / t:12,.0f} points/s")


if __name__ == "__main__":
    main(*(int(arg) for arg in sys.argv[1:3]))
