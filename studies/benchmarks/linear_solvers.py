"""Benchmark: the kinds of :func:`tensionfield.solution.linear_solvers.factorise` on real SPD
stiffnesses.

Each system is the small-strain stiffness of a 48 x 12 cantilever (plane stress, clamped on the
left edge, end shear on the right), with the clamp enforced by a penalty, ``K + α GᵀG``
(``--boundary penalty``, α = 1e8 times the mean stiffness diagonal, as ``[boundary] penalty``),
or by Nitsche's method (``--boundary nitsche``).  A case is an approximant at a target count of
approximation nodes (``n_dofs``: P2's count its mid-side nodes, so every case at one size has
the same number of unknowns).  One process builds each system and saves it; every solver kind
then runs in a fresh process of its own, so that its peak resident memory (``ru_maxrss`` less the
resident size after loading the system) is its own.  Prints one line per case and kind: set-up
(factorisation or AMG hierarchy) and solve seconds, the stored non-zeros relative to nnz(A),
the memory delta, the relative residual ``‖A x - b‖ / ‖b‖`` and the CG iterations (AMG).

Kinds: ``lu``, ``cholesky`` (scikit-sparse), ``amg`` (translations as near-null space),
``amg-rbm`` (the three rigid-body modes), ``auto``.  Set ``OMP_NUM_THREADS=1`` for one-core
figures (CHOLMOD's supernodal factor calls BLAS).  Usage::

    OMP_NUM_THREADS=1 python studies/benchmarks/linear_solvers.py \\
        [--sizes 10000,50000,100000] [--cases fem,fem2,mls] [--kinds lu,cholesky,amg-rbm,auto]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = {
    "fem": ({"type": "fem", "order": 1}, 1),
    "fem2": ({"type": "fem", "order": 2}, 2),     # nodes per vertex spacing along an edge
    "mls": ({"type": "mls", "degree": 1}, 1),
}
LENGTH, DEPTH = 48.0, 12.0


def _resident_mb() -> float:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * resource.getpagesize() / 2**20


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def build(case: str, nodes: int, boundary: str, path: str) -> dict:
    """Build the system of ``case`` at about ``nodes`` approximation nodes; save it to ``path``."""
    import numpy as np
    import scipy.sparse as sp


    from tensionfield.problem.config import load_config
    from tensionfield.solution.linear_solvers import rigid_body_modes
    from tensionfield.solution.solver import build_problem

    start = time.perf_counter()
    approximant, per_spacing = CASES[case]
    # (L/h' + 1)(D/h' + 1) = nodes with h' = h / per_spacing the spacing of approximation nodes
    ratio = LENGTH / DEPTH
    root = (-(1 + ratio) + np.sqrt((1 + ratio) ** 2 + 4 * ratio * (nodes - 1))) / (2 * ratio)
    spacing = per_spacing * DEPTH / root
    clamp = {"name": "clamp", "on": {"edge": "left"}}
    raw = {
        "geometry": {"kind": "rectangle", "size": [LENGTH, DEPTH], "origin": [0.0, -DEPTH / 2]},
        "nodes": {"spacing": float(spacing), "layout": "grid"},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": 3e7, "poisson_ratio": 0.3,
                     "thickness": 1.0},
        "analysis": {"kinematics": "small"},
        "boundary": {"method": boundary, "fixed": [clamp]},
        "load": {"traction": [{"on": {"edge": "right"}, "vector": [0.0, -1000.0 / DEPTH]}]},
    }
    problem = build_problem(load_config(raw))
    built = time.perf_counter()
    H = np.zeros((problem.rule.n_points, 2, 2))
    response = problem.model.evaluate(H, cells=problem.rule.cells, weights=problem.rule.weights)
    K = problem.assembler.tangent(response.tangent, response.cell_tangent)
    if problem.stabilisation is not None:
        K = K + problem.stabilisation
    rhs = problem.external_force.copy()
    if boundary == "penalty":
        G = problem.constraints.matrix
        alpha = problem.config["boundary"]["penalty"] * float(np.mean(np.abs(K.diagonal())))
        A = K + alpha * (G.T @ G)
        rhs += alpha * (G.T @ problem.constraints.values(1.0))
    else:
        A = K + problem.nitsche.stiffness(response, linear=True)
        rhs -= problem.nitsche.force(np.zeros(len(rhs)), 1.0, response)
    A = sp.csr_array(A)
    A.sum_duplicates()
    np.savez(path, data=A.data, indices=A.indices, indptr=A.indptr, shape=A.shape, rhs=rhs,
             modes=rigid_body_modes(problem.approximant.dof_positions))
    return {"case": case, "nodes": int(problem.approximant.n_dofs), "dofs": int(A.shape[0]),
            "nnz": int(A.nnz), "build_s": built - start,
            "assemble_s": time.perf_counter() - built}


def run(path: str, kind: str, tolerance: float) -> dict:
    """Load the saved system, prepare the solver ``kind``, solve; times, memory, residual."""
    import numpy as np
    import scipy.sparse as sp

    from tensionfield.solution.linear_solvers import factorise, is_symmetric

    saved = np.load(path)
    A = sp.csr_array((saved["data"], saved["indices"], saved["indptr"]),
                     shape=tuple(saved["shape"]))
    rhs = saved["rhs"]
    options = {}
    if kind.startswith("amg"):
        options["tolerance"] = tolerance
        if kind == "amg-rbm":
            options["near_nullspace"] = saved["modes"]
    resident = _resident_mb()
    start = time.perf_counter()
    symmetric = None if kind == "auto" else is_symmetric(A)
    symmetry_s = time.perf_counter() - start
    solver = factorise(A, "amg" if kind.startswith("amg") else kind, symmetric, **options)
    setup = time.perf_counter() - start - (0.0 if kind == "auto" else symmetry_s)
    start = time.perf_counter()
    x = solver.solve(rhs)
    solve_s = time.perf_counter() - start
    peak = _peak_mb()
    residual = float(np.linalg.norm(A @ x - rhs) / np.linalg.norm(rhs))
    return {"kind": kind, "chosen": solver.name, "setup_s": setup, "solve_s": solve_s,
            "symmetry_s": symmetry_s, "fill": solver.fill / A.nnz,
            "memory_mb": peak - resident, "residual": residual,
            "iterations": getattr(solver, "iterations", None)}


def _child(args: list[str], timeout: float) -> dict:
    """Run this script with ``args`` in a fresh process; its JSON line, or the error."""
    try:
        out = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True,
                             timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"took more than {timeout:.0f} s"}
    if out.returncode:
        lines = out.stderr.strip().splitlines()
        return {"error": lines[-1] if lines else f"exit {out.returncode}"}
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10000,50000,100000")
    parser.add_argument("--cases", default="fem,fem2,mls")
    parser.add_argument("--kinds", default="lu,cholesky,amg,amg-rbm,auto")
    parser.add_argument("--boundary", default="penalty", choices=("penalty", "nitsche"))
    parser.add_argument("--tolerance", type=float, default=1e-10,
                        help="relative residual of the AMG-preconditioned CG")
    parser.add_argument("--build-timeout", type=float, default=180.0,
                        help="skip a size whose system takes longer to build (seconds)")
    parser.add_argument("--solve-timeout", type=float, default=600.0)
    parser.add_argument("--build", nargs=3, metavar=("CASE", "NODES", "PATH"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--run", nargs=2, metavar=("PATH", "KIND"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.build:
        case, nodes, path = args.build
        print(json.dumps(build(case, int(nodes), args.boundary, path)))
        return
    if args.run:
        print(json.dumps(run(*args.run, args.tolerance)))
        return
    print(f"boundary {args.boundary}; OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', '-')}; "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; times in seconds; "
          f"fill = stored non-zeros / nnz(A); mem = peak RSS delta (MB)", flush=True)
    print(f"{'case':<6}{'nodes':>8}{'dofs':>8}{'nnz(A)':>10}{'build':>7} {'kind':<9}"
          f"{'setup':>8}{'solve':>8}{'fill':>6}{'mem':>7}{'residual':>10}{'its':>5}", flush=True)
    with tempfile.TemporaryDirectory() as scratch:
        for case in args.cases.split(","):
            for size in (int(s) for s in args.sizes.split(",")):
                path = str(Path(scratch) / f"{case}-{size}.npz")
                system = _child(["--boundary", args.boundary, "--build", case, str(size), path],
                                args.build_timeout)
                if "error" in system:
                    print(f"{case:<6}{size:>8}  skipped: {system['error']}", flush=True)
                    continue
                head = (f"{case:<6}{system['nodes']:>8}{system['dofs']:>8}{system['nnz']:>10}"
                        f"{system['build_s'] + system['assemble_s']:>7.1f} ")
                for kind in args.kinds.split(","):
                    r = _child(["--tolerance", str(args.tolerance), "--run", path, kind],
                               args.solve_timeout)
                    if "error" in r:
                        print(f"{head}{kind:<9} failed: {r['error']}", flush=True)
                        continue
                    label = kind if kind != "auto" else f"auto:{r['chosen']}"
                    its = "" if r["iterations"] is None else str(r["iterations"])
                    print(f"{head}{label:<9}{r['setup_s']:>8.3f}{r['solve_s']:>8.3f}"
                          f"{r['fill']:>6.1f}{r['memory_mb']:>7.0f}{r['residual']:>10.1e}"
                          f"{its:>5}", flush=True)
                os.unlink(path)


if __name__ == "__main__":
    main()
