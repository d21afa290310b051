"""Benchmark: a large small-strain plane-stress solve (or a hub torsion), time split, peak memory.

Each approximant runs at its defaults (mesh-free: nodal integration and Nitsche; FEM: Gauss
cells) unless the case name says ``-paper`` (``recipe = "shaw-roy-2007"``: Gauss cells and
collocated multipliers).  ``--problem torsion`` solves the wrinkled hub torsion (annulus 50/300,
0.92 degrees, slack-extended, finite kinematics) instead of the clamped square plate.

Each approximant runs in its own process so that the peak resident memory is its own.  Prints
one line per case: nodes, dofs, neighbours per integration point, stiffness non-zeros, times
(importing the compiled loops of the numba backend, once per process; approximant construction
with a_min; the neighbour searches of the kernel approximants; the rest of the shape functions,
constraints and loads; assembly; solve) and the resident memory after the set-up and at its
peak.  A case ``name:backend`` picks the kernel backend (``numba``
or ``numpy``; default: the approximant's own).  Usage::

    python studies/benchmarks/solve_small_strain.py [--nodes 10000] [--cases fem,mls,erkm3:numpy]
    python studies/benchmarks/solve_small_strain.py --nodes 100000 --cases fem,mls
    python studies/benchmarks/solve_small_strain.py --problem torsion --nodes 20000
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
    # the paper's ERKM (degree 3, window 1.2 a_min, Gauss cells), as the paper's studies use it
    "erkm3-paper": {"type": "erkm", "degree": 3, "support": 1.2, "recipe": "shaw-roy-2007"},
    "mls-paper": {"type": "mls", "degree": 1, "support": 2.0, "recipe": "shaw-roy-2007"},
}


def _resident_mb() -> float:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * resource.getpagesize() / 2**20


def one(case: str, nodes: int, problem_kind: str = "plate") -> dict:
    import numpy as np

    from tensionfield.discretisation.meshfree import KernelApproximant, resolve_backend
    from tensionfield.problem.config import load_config
    from tensionfield.solution.solver import build_problem, solve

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

        import tensionfield.discretisation.kernels.compiled  # noqa: F401
    jit_s = time.perf_counter() - start
    if problem_kind == "torsion":
        # annulus area π (300² - 50²): a grid spacing that gives about ``nodes`` nodes
        spacing = float(np.sqrt(np.pi * (300.0**2 - 50.0**2) / nodes))
        raw = {
            "geometry": {"kind": "annulus", "inner_radius": 50.0, "outer_radius": 300.0},
            "nodes": {"spacing": spacing},
            "approximant": approximant,
            "material": {"type": "linear-elastic", "youngs_modulus": 1002.6,
                         "poisson_ratio": 0.267},
            "wrinkling": {"type": "slack-extended"},
            "boundary": {"fixed": [{"name": "rim", "on": {"boundary": "outer"}}],
                         "rotation": [{"name": "hub", "on": {"boundary": "inner"},
                                       "angle_deg": 0.92, "center": [0.0, 0.0]}]},
        }
    else:
        side = int(round(np.sqrt(nodes)))
        raw = {
            "geometry": {"kind": "rectangle", "size": [1000.0, 1000.0]},
            "nodes": {"spacing": 1000.0 / (side - 1), "layout": "grid"},
            "approximant": approximant,
            "material": {"type": "linear-elastic", "youngs_modulus": 100.0,
                         "poisson_ratio": 0.3},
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
    from tensionfield.solution.solver import constraint_reactions, stencil_sizes

    _, moment = constraint_reactions(solution, solution.steps[-1])
    return {
        "case": case, "nodes": problem.discretisation.n_nodes,
        "integration": problem.config["integration"]["type"],
        "stencil_mean": stencil_sizes(problem)[0],
        "iterations": sum(s.iterations for s in solution.steps),
        "torque": float(abs(moment[problem.constraint_names.index("hub")]))
        if problem_kind == "torsion" else float("nan"),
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
    parser.add_argument("--cases", default="fem,fem2,mls,rkpm,erkm,erkm3,mls-paper,erkm3-paper")
    parser.add_argument("--problem", choices=("plate", "torsion"), default="plate")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one, args.nodes, args.problem)))
        return
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; times in seconds")
    print(f"{'case':<13}{'integr':>7}{'nodes':>7}{'dofs':>8}{'stencil':>8}{'K nnz':>11}"
          f"{'jit':>6}{'approx':>7}{'search':>7}{'shape':>7}{'assem':>7}{'solve':>7}"
          f"{'total':>8}{'setup MB':>9}{'peak MB':>8}{'its':>4}"
          + (f"{'torque':>12}" if args.problem == "torsion" else ""))
    for case in args.cases.split(","):
        out = subprocess.run([sys.executable, __file__, "--one", case, "--nodes",
                              str(args.nodes), "--problem", args.problem],
                             capture_output=True, text=True)
        if out.returncode:
            print(f"{case:<13} failed: {out.stderr.strip().splitlines()[-1]}")
            continue
        r = json.loads(out.stdout)
        print(f"{r['case']:<13}{r['integration']:>7}{r['nodes']:>7}{r['dofs']:>8}"
              f"{r['stencil_mean']:>8.1f}{r['stiffness_nnz']:>11}{r['jit_s']:>6.2f}"
              f"{r['approximant_s']:>7.2f}{r['neighbours_s']:>7.2f}"
              f"{r['shape_functions_s']:>7.2f}{r['assembly_s']:>7.2f}{r['solve_s']:>7.2f}"
              f"{r['total_s']:>8.2f}{r['setup_rss_mb']:>9.0f}{r['peak_rss_mb']:>8.0f}"
              f"{r['iterations']:>4}"
              + (f"{r['torque']:>12.6g}" if args.problem == "torsion" else ""), flush=True)


if __name__ == "__main__":
    main()
