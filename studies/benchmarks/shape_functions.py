"""Throughput of ERKM shape functions (values + first derivatives) on one core, against MLS.

For scattered nodes on the unit square, ERKM (uniform window radii: ``support_sizing =
"uniform"``, so that MLS can be given the same radius) of degree 3 (closed-knot cubic B-splines, Eq. 46
correction, Eq. 49 derivatives) at the default support (2 a_min) and at a_min, and degree 2 at
2 a_min, prints points per second of ``evaluate(points, derivatives=1)`` for ERKM and for the
registered MLS approximant (full moment-matrix derivatives) of the same degree with ERKM's window
radius and, where it differs, with ERKM's shape-function support; each with the compiled
(numba) and the numpy backend, all cases run in turn (interleaved) so that a change of machine
load hits them alike.  The split per point: the neighbour search, the chunk loop (kernel data
and formula, into arrays already touched) and the rest (allocating the result and first touching
its pages, which this VM makes expensive).

Then window radii sized per node against uniform ones (``support_sizing``, at the default
support 2): for ERKM of degree 3 and MLS of degrees 1 and 2, the mean and largest number of
neighbours per point and points per second (numba backend, values + first derivatives).

Run: ``python studies/benchmarks/shape_functions.py [n_points] [n_nodes]`` (defaults 100000,
2000).  Timings are the smallest CPU time of the repeats; on a shared machine they still vary by
some ten per cent, so run it two or three times and quote the minimum.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from tensionfield.errors import PluginError  # noqa: E402
from tensionfield.plugin_framework.registry import get_registry  # noqa: E402
from tensionfield.testing.fixtures import rectangle_scattered  # noqa: E402

#: (degree, support) cases; the first is the acceptance case
CASES = ((3, 2.0), (3, 1.0), (2, 2.0))
#: repeats of the whole evaluation per backend (numpy is slow)
REPEATS = {"numba": 5, "numpy": 2}
#: points of the split measurement
SPLIT_POINTS = 20_000
#: (approximant, degree) cases of the per-node against uniform comparison
SIZING_CASES = (("erkm", 3), ("mls", 1), ("mls", 2))


def cpu_seconds(function):
    """CPU time of this (single-threaded) process for one call, and its result: other jobs
    on a shared machine perturb it less than wall time."""
    start = time.process_time()
    result = function()
    return time.process_time() - start, result


def build(name, disc, **params):
    spec = get_registry().get("approximant", name)
    return spec.factory(disc, **spec.schema.validate(params))


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def split(approximant, points) -> tuple[float, float]:
    """Per point: the neighbour search, and the chunk loop writing into touched arrays."""
    repeats = 5 if approximant.compiled else 1
    search, neighbours = min((cpu_seconds(lambda: approximant.neighbours(points))
                              for _ in range(repeats)), key=lambda r: r[0])
    n, k = neighbours.indices.shape
    values, gradients = np.ones((n, k)), np.ones((n, k, 2))      # touched
    values[:], gradients[:] = 0.0, 0.0
    loop = min(cpu_seconds(lambda: approximant._evaluate_into(points, neighbours, 1, values,
                                                              gradients, None))[0]
               for _ in range(repeats))
    return search / n, loop / n


def interleaved(cases, points) -> list[float]:
    """Smallest CPU time of ``evaluate`` per case, the cases run in turn."""
    best = [np.inf] * len(cases)
    for round_ in range(max(REPEATS.values())):
        for i, (_, approximant) in enumerate(cases):
            if round_ < REPEATS[approximant.backend]:
                seconds, shape = cpu_seconds(lambda: approximant.evaluate(points, derivatives=1))
                del shape
                best[i] = min(best[i], seconds)
    return best


def sizing_comparison(disc, points) -> None:
    """Neighbours per point and points/s with per-node and with uniform window radii."""
    print(f"\nwindow radii per node against uniform (support 2, numba; {load()}):")
    cases = []
    for name, degree in SIZING_CASES:
        for sizing in ("per-node", "uniform"):
            seconds, approximant = cpu_seconds(lambda: build(name, disc, degree=degree,
                                                             support_sizing=sizing,
                                                             backend="numba"))
            approximant.evaluate(points[:500], derivatives=1)             # compile / warm up
            cases.append((f"{name} degree {degree}, {sizing}", approximant, seconds))
    best = interleaved([(label, approximant) for label, approximant, _ in cases], points)
    for (label, approximant, setup), total in zip(cases, best):
        counts = approximant.neighbours(points[:SPLIT_POINTS]).counts
        radii = approximant.window_radii
        print(f"  {label:28s} neighbours per point mean {counts.mean():6.1f}, max "
              f"{counts.max():4d}; window radius mean {radii.mean():.4g}, max {radii.max():.4g} "
              f"(a_min {approximant.a_min:.4g}); {len(points) / total:9,.0f} points/s; "
              f"setup {setup:.2f} s")


def main(n_points: int = 100_000, n_nodes: int = 2000) -> None:
    side = int(np.sqrt(n_nodes) / 1.2)
    disc = rectangle_scattered(n=n_nodes - 4 * side, boundary_per_side=side, seed=0)
    points = np.random.default_rng(0).uniform(size=(n_points, 2))
    print(f"{disc.n_nodes} scattered nodes on the unit square (mean spacing "
          f"{disc.mean_spacing():.4g}); {n_points} random points; values + first derivatives; "
          f"one thread; {load()}")
    if "--sizing-only" in sys.argv:
        sizing_comparison(disc, points)
        return
    summary = []
    for degree, support in CASES:
        probe = build("erkm", disc, degree=degree, support=support, support_sizing="uniform")
        a = probe.window_radius
        neighbours = probe.neighbours(points[:SPLIT_POINTS])
        print(f"\ndegree {degree}: window radius a = {a:.4g} ({probe.support_factor:g} a_min = "
              f"{a / disc.mean_spacing():.3g} spacings), shape-function support "
              f"{probe.support_radius:.4g}; erkm neighbours per point mean "
              f"{neighbours.counts.mean():.1f}, max {neighbours.counts.max()}, of them in a "
              f"B-spline box at most {neighbours.leading.max()} (knot_spacing "
              f"{probe.knot_spacing:.4g})")
        cases = []
        for backend in ("numba", "numpy"):
            cases.append((f"erkm {backend}", build("erkm", disc, degree=degree,
                                                   support=support, backend=backend,
                                                   support_sizing="uniform")))
            try:
                for radius in sorted({a, probe.support_radius}):
                    mls = build("mls", disc, degree=degree, support_radius=radius,
                                backend=backend)
                    cases.append((f"mls {backend}, support_radius {radius:.4g}", mls))
            except PluginError as exc:
                print(f"  (no MLS to compare: {exc})")
        for _, approximant in cases:                      # compile / warm up
            approximant.evaluate(points[:500], derivatives=1)
        seconds = interleaved(cases, points)
        for (label, approximant), total in zip(cases, seconds):
            search, loop = split(approximant, points[:SPLIT_POINTS])
            rest = total / n_points - search - loop
            print(f"  {label:40s} {n_points / total:9,.0f} points/s;  per point: search "
                  f"{search * 1e6:5.2f} us, chunk loop {loop * 1e6:5.2f} us, rest (result "
                  f"allocation; by difference) {rest * 1e6:5.2f} us")
        rate = {label: n_points / s for (label, _), s in zip(cases, seconds)}
        mls_equal = rate.get(f"mls numba, support_radius {a:.4g}")
        summary.append((degree, support, rate["erkm numba"], mls_equal))
    print(f"\nsummary ({load()}):")
    for degree, support, erkm, mls in summary:
        versus = f", MLS at equal window radius {mls:,.0f} (ERKM/MLS {erkm / mls:.2f})" if mls \
            else ""
        print(f"  ERKM degree {degree} at {support:g} a_min: {erkm:,.0f} points/s{versus}")
    sizing_comparison(disc, points)


if __name__ == "__main__":
    main(*(int(arg) for arg in sys.argv[1:3] if arg.isdigit()))
