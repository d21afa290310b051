"""Reading a sweep's case files: what resume (``case_attributes``, every finished case's status
and fingerprint) and combine (``case_record``, the recorded quantities of its last step) cost
per case file, and the whole ``combine`` of the sweep.

Run: ``python studies/benchmarks/combine_read.py SWEEP.toml OUT.nc [--limit 200]`` on a sweep
that has run (its case folder ``OUT_cases/``), e.g. the sensitivity study's
``studies/sensitivity/film_sobol.toml studies/sensitivity/results/film_sobol.nc`` (320 case
files).  Prints the milliseconds per file (CPU time of the calls, the best of ``--repeats``
passes over the files, so that a change of machine load hits every pass) and of the combine
divided by the cases; the files are read once before timing so that they are in the page
cache.  ``--module FILE`` times another version of ``core/sweeps/combine.py`` (loaded as a
module of the package), e.g. the one before case files were read selectively::

    git show 737377f:core/sweeps/combine.py > /tmp/combine_before.py
    python studies/benchmarks/combine_read.py ... --module /tmp/combine_before.py
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import importlib.util

import tensionfield.sweeps.combine  # noqa: F401  (the module: the package exports its function)
from tensionfield.sweeps.spec import load_sweep

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from provenance import provenance, summary_line  # noqa: E402  (studies/provenance.py)


def per_file(function, paths, repeats: int) -> float:
    """Best CPU milliseconds per file of ``function`` over ``repeats`` passes."""
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        for path in paths:
            function(path)
        best = min(best, (time.process_time() - start) / len(paths))
    return 1e3 * best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path)
    parser.add_argument("output", type=Path)
    parser.add_argument("--limit", type=int, default=200, help="case files to read")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--module", type=Path, default=None,
                        help="another version of core/sweeps/combine.py to time")
    args = parser.parse_args(argv)
    module = sys.modules["tensionfield.sweeps.combine"]
    if args.module is not None:
        spec = importlib.util.spec_from_file_location("tensionfield.sweeps._timed", args.module)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    folder = module.case_folder(args.output)
    paths = list(module.index_case_files(folder).values())[: args.limit]
    for path in paths:
        path.read_bytes()
    attributes = per_file(module.case_attributes, paths, args.repeats)
    record = per_file(module.case_record, paths, args.repeats)
    sweep = load_sweep(args.sweep)
    start = time.process_time()
    module.combine(sweep, folder)
    whole = time.process_time() - start
    cases = len(sweep.cases())
    print(summary_line(provenance()))
    print(f"combine.py: {args.module or module.__file__}")
    print(f"{len(paths)} case files of {folder} ({sum(p.stat().st_size for p in paths) / len(paths) / 1e3:.0f} kB each)")
    print(f"case_attributes (resume): {attributes:.2f} ms per file")
    print(f"case_record (combine):    {record:.2f} ms per file")
    print(f"combine of the sweep:     {whole:.2f} s CPU for {cases} cases, "
          f"{1e3 * whole / cases:.2f} ms per case")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
