"""Benchmark (issue 29): the inflated airbag at about 10⁴ nodes for each basis, its time and
memory.

The bundled airbag example (``core/examples/airbag.toml``) at ``nodes.count`` nodes (10⁴ by
default: the same node layout for every basis, so P2 has about four times the unknowns), each
basis in a process of its own (``studies/airbag/run_study.py``), one after the other; prints
the study's table: nodes, unknowns, centre deflection, area fractions, Newton solves, whether
the default fell back to the regularised energy, build and solve seconds and the peak resident
memory of the process less the interpreter's.

    python studies/benchmarks/airbag_scale.py [--count 10000] [--bases P1,P2,MLS,ERKM]
        [--timeout 1800] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "airbag"))
from run_study import main as study  # noqa: E402  (studies/airbag/run_study.py)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=10_000)
    parser.add_argument("--bases", default="P1,P2,MLS,ERKM,ERKM-nodal")
    parser.add_argument("--timeout", type=float, default=1800.0,
                        help="seconds a basis may take before it is stopped and recorded so")
    parser.add_argument("--out", type=Path, help="where the results go (default: a temporary "
                                                   "folder, removed)")
    args = parser.parse_args(argv)
    if args.out is not None:
        return study(["--count", str(args.count), "--bases", args.bases, "--out",
                      str(args.out), "--no-figures", "--timeout", str(args.timeout)])
    with tempfile.TemporaryDirectory() as out:
        return study(["--count", str(args.count), "--bases", args.bases, "--out", out,
                      "--no-figures", "--timeout", str(args.timeout)])


if __name__ == "__main__":
    raise SystemExit(main())
