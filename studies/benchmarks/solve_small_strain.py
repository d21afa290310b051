"""Benchmark: a ~10^4-node small-strain plane-stress solve, with its time split and peak memory.

Each approximant runs in its own process so that the peak resident memory is its own.  Prints
one line per case: nodes, dofs, neighbours per integration point, stiffness non-zeros, times
(approximant construction with neighbours and a_min, shape functions, assembly, solve) and the
peak RSS.  Usage::

    python studies/benchmarks/solve_small_strain.py [--nodes 10000] [--cases fem,mls,erkm]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

CASES = {
    "fem": {"type": "fem", "order": 1},
    "fem2": {"type": "fem", "order": 2},
    "mls": {"type": "mls", "degree": 1, "support": 2.0},
    "rkpm": {"type": "rkpm", "degree": 1, "support": 2.0},
    "erkm": {"type": "erkm", "degree": 1, "support": 2.0},
    "erkm3": {"type": "erkm", "degree": 3, "support": 1.5},
}


def one(case: str, nodes: int) -> dict:
    import numpy as np

    from tensionfield.config import load_config
    from tensionfield.solver import build_problem, solve

    side = int(round(np.sqrt(nodes)))
    raw = {
        "geometry": {"kind": "rectangle", "size": [1000.0, 1000.0]},
        "nodes": {"spacing": 1000.0 / (side - 1), "layout": "grid"},
        "approximant": CASES[case],
        "material": {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3},
        "integration": {"type": "gauss", "points": 3},
        "analysis": {"kinematics": "small"},
        "boundary": {"fixed": [{"on": {"edge": "left"}}]},
        "load": {"traction": [{"on": {"edge": "right"}, "vector": [1.0, 0.0]}]},
    }
    start = time.perf_counter()
    problem = build_problem(load_config(raw))
    solution = solve(problem)
    total = time.perf_counter() - start
    t = solution.timings
    K_nnz = problem.assembler.tangent(solution.steps[-1].response.tangent).nnz
    return {
        "case": case, "nodes": problem.discretisation.n_nodes,
        "dofs": 2 * problem.approximant.n_dofs,
        "neighbours": int(problem.rule.shape.indices.shape[1]),
        "points": problem.rule.n_points, "stiffness_nnz": int(K_nnz),
        "approximant_s": t.get("approximant", 0.0), "shape_functions_s": t["shape_functions"],
        "assembly_s": t["assembly"], "solve_s": t["solve"], "total_s": total,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=10_000)
    parser.add_argument("--cases", default="fem,fem2,mls,erkm,erkm3")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one, args.nodes)))
        return
    print(f"{'case':<7}{'nodes':>7}{'dofs':>8}{'nbrs':>6}{'K nnz':>11}{'approx':>8}"
          f"{'shape':>8}{'assem':>8}{'solve':>8}{'total':>8}{'peak MB':>9}")
    for case in args.cases.split(","):
        out = subprocess.run([sys.executable, __file__, "--one", case, "--nodes",
                              str(args.nodes)], capture_output=True, text=True)
        if out.returncode:
            print(f"{case:<7} failed: {out.stderr.strip().splitlines()[-1]}")
            continue
        r = json.loads(out.stdout)
        print(f"{r['case']:<7}{r['nodes']:>7}{r['dofs']:>8}{r['neighbours']:>6}"
              f"{r['stiffness_nnz']:>11}{r['approximant_s']:>8.2f}{r['shape_functions_s']:>8.2f}"
              f"{r['assembly_s']:>8.2f}{r['solve_s']:>8.2f}{r['total_s']:>8.2f}"
              f"{r['peak_rss_mb']:>9.0f}")


if __name__ == "__main__":
    main()
