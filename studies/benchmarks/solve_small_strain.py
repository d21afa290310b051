"""Benchmark: a ~10^4-node small-strain plane-stress solve, with its time split and peak memory.

Each approximant runs in its own process so that the peak resident memory is its own.  Prints
one line per case: nodes, dofs, neighbours per integration point, stiffness non-zeros, times
(importing the compiled loops of the numba backend, once per process; approximant construction
with a_min; the neighbour searches of the kernel approximants; the rest of the shape functions,
constraints and loads; assembly; solve) and the resident memory after the set-up and at its
peak.  A case ``name:backend`` picks the kernel backend (``numba``
or ``numpy``; default: the approximant's own).  Usage::

    python studies/benchmarks/solve_small_strain.py [--nodes 10000] [--cases fem,mls,erkm3:numpy]
"""

from __future__ import annotations

import argparse
import json
import os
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
    # the paper's ERKM (degree 3, window 1.2 a_min), as every study of studies/ uses it
    "erkm3-paper": {"type": "erkm", "degree": 3, "support": 1.2},
}


def _resident_mb() -> float:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * resource.getpagesize() / 2**20


def one(case: str, nodes: int) -> dict:
    import numpy as np

    from tensionfield.config import load_config
    from tensionfield.meshfree import KernelApproximant, resolve_backend
    from tensionfield.solver import build_problem, solve

    searching = {"seconds": 0.0}
    search = KernelApproximant.neighbours

    def timed_search(self, points):
        start = time.perf_counter()
        try:
            return search(self, points)
        finally:
            searching["seconds"] += time.perf_counter() - start

    KernelApproximant.neighbours = timed_search
    name, _, backend = case.partition(":")
    approximant = dict(CASES[name], **({"backend": backend} if backend else {}))
    start = time.perf_counter()
    if approximant["type"] != "fem" and resolve_backend(backend or "auto", name) == "numba":
        import tensionfield_erkm.compiled  # noqa: F401

        import tensionfield.kernels.compiled  # noqa: F401
    jit_s = time.perf_counter() - start
    side = int(round(np.sqrt(nodes)))
    raw = {
        "geometry": {"kind": "rectangle", "size": [1000.0, 1000.0]},
        "nodes": {"spacing": 1000.0 / (side - 1), "layout": "grid"},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3},
        "integration": {"type": "gauss", "points": 3},
        "analysis": {"kinematics": "small"},
        "boundary": {"fixed": [{"on": {"edge": "left"}}]},
        "load": {"traction": [{"on": {"edge": "right"}, "vector": [1.0, 0.0]}]},
    }
    problem = build_problem(load_config(raw))
    setup_mb = _resident_mb()
    solution = solve(problem)
    total = time.perf_counter() - start
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    t = solution.timings
    K_nnz = problem.assembler.tangent(solution.steps[-1].response.tangent).nnz
    return {
        "case": case, "nodes": problem.discretisation.n_nodes,
        "dofs": 2 * problem.approximant.n_dofs,
        "neighbours": int(problem.rule.shape.indices.shape[1]),
        "points": problem.rule.n_points, "stiffness_nnz": int(K_nnz),
        "jit_s": jit_s, "approximant_s": t.get("approximant", 0.0),
        "neighbours_s": searching["seconds"],
        "shape_functions_s": t["shape_functions"] - searching["seconds"],
        "assembly_s": t["assembly"], "solve_s": t["solve"], "total_s": total,
        "setup_rss_mb": setup_mb, "peak_rss_mb": peak_mb,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=10_000)
    parser.add_argument("--cases", default="fem,fem2,mls,erkm,erkm3-paper,erkm3")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one, args.nodes)))
        return
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; times in seconds")
    print(f"{'case':<13}{'nodes':>6}{'dofs':>7}{'nbrs':>5}{'K nnz':>10}{'jit':>6}{'approx':>7}"
          f"{'search':>7}{'shape':>7}{'assem':>7}{'solve':>7}{'total':>7}{'setup MB':>9}"
          f"{'peak MB':>8}")
    for case in args.cases.split(","):
        out = subprocess.run([sys.executable, __file__, "--one", case, "--nodes",
                              str(args.nodes)], capture_output=True, text=True)
        if out.returncode:
            print(f"{case:<13} failed: {out.stderr.strip().splitlines()[-1]}")
            continue
        r = json.loads(out.stdout)
        print(f"{r['case']:<13}{r['nodes']:>6}{r['dofs']:>7}{r['neighbours']:>5}"
              f"{r['stiffness_nnz']:>10}{r['jit_s']:>6.2f}{r['approximant_s']:>7.2f}"
              f"{r['neighbours_s']:>7.2f}"
              f"{r['shape_functions_s']:>7.2f}{r['assembly_s']:>7.2f}{r['solve_s']:>7.2f}"
              f"{r['total_s']:>7.2f}{r['setup_rss_mb']:>9.0f}{r['peak_rss_mb']:>8.0f}")


if __name__ == "__main__":
    main()
