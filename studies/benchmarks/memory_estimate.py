"""Benchmark (issue 31): the memory estimate that ``check`` and ``run`` refuse by, against the peak.

:func:`tensionfield.problem.memory.memory_need` counts the integration points, the stencil width
and the tangent's entries of a built problem, before its shape functions or tangent exist, and
``build_components`` refuses a problem whose need exceeds the machine's memory.  Here each case
(a 2 x 1 sheet stretched by an edge traction, finite kinematics, no wrinkling, one load step)
runs in a process of its own: it prints the estimate, then builds and solves the problem and
prints the process' peak resident memory (``resource.getrusage``, ``ru_maxrss``) less the
resident memory before the build (the interpreter and its imports); the ratio measured /
estimated says how good the estimate is.  Measured 2026-12-24 (2 cores, the machine shared):
0.72 (P1, h = 0.025) to 2.97 (ERKM, h = 0.05); 0.78-1.09 for MLS with 7 Gauss points on 4
sub-triangles per cell, where the assembler's operators dominate.

    python studies/benchmarks/memory_estimate.py [--spacings 0.05,0.035,0.025]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from provenance import provenance, summary_line  # noqa: E402

BASES = {"P1": {"type": "fem", "order": 1}, "P2": {"type": "fem", "order": 2},
         "MLS": {"type": "mls"}, "ERKM": {"type": "erkm"},
         # many points per triangle: the assembler's operators grow with points x stencil
         "MLS, 7 points x 4 sub-triangles": {"type": "mls"}}
INTEGRATION = {"MLS, 7 points x 4 sub-triangles": {"type": "gauss", "points": 7,
                                                   "subdivisions": 1}}


def sheet(basis: dict, spacing: float, integration: dict | None = None) -> dict:
    return {**({"integration": integration} if integration else {}),"geometry": {"kind": "rectangle", "size": [2.0, 1.0]},
            "nodes": {"spacing": spacing}, "approximant": basis,
            "material": {"type": "linear-elastic", "youngs_modulus": 1e6, "poisson_ratio": 0.3},
            "analysis": {"kinematics": "finite"},
            "boundary": {"fixed": [{"on": {"edge": "left"}, "components": ["x"]},
                                   {"on": {"edge": "bottom"}, "components": ["y"]}]},
            "load": {"traction": [{"on": {"edge": "right"}, "vector": [1e3, 0.0]}]},
            "solver": {"steps": 1}}


def one_case(name: str, spacing: float) -> dict:
    """In this process: the estimate, then the build and solve and the peak memory."""
    import resource

    from tensionfield.problem.config import load_config
    from tensionfield.problem.memory import memory_need
    from tensionfield.solution.solver import build_components, build_problem, solve

    config = load_config(sheet(BASES[name], spacing, INTEGRATION.get(name)))
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    need = memory_need(build_components(config))
    solve(build_problem(config))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {"basis": name, "spacing": spacing, "nodes": need.nodes, "points": need.points,
            "stencil": need.stencil, "estimate": need.bytes, "measured": peak - before}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spacings", default="0.05,0.035,0.025")
    parser.add_argument("--case", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.case:
        print(json.dumps(one_case(args.case[0], float(args.case[1]))))
        return
    print(summary_line(provenance()))
    print("| basis | h | nodes | points | stencil | estimate (MB) | measured peak (MB) | "
          "measured / estimate |")
    print("|---|---|---|---|---|---|---|---|")
    for name in BASES:
        for spacing in map(float, args.spacings.split(",")):
            done = subprocess.run([sys.executable, __file__, "--case", name, str(spacing)],
                                  capture_output=True, text=True)
            if done.returncode != 0:
                print(f"| {name} | {spacing} | failed: "
                      f"{(done.stderr.strip().splitlines() or ['?'])[-1][:80]} |")
                continue
            r = json.loads(done.stdout.strip().splitlines()[-1])
            print(f"| {name} | {spacing} | {r['nodes']} | {r['points']} | {r['stencil']} | "
                  f"{r['estimate'] / 1e6:.1f} | {r['measured'] / 1e6:.1f} | "
                  f"{r['measured'] / r['estimate']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
