"""Benchmark: the kinds of :func:`tensionfield.solution.linear_solvers.factorise` on the
project's real Newton systems.

Two states (``--state``):

``taut``
    The small-strain stiffness of a 48 x 12 cantilever (plane stress, clamped on the left edge,
    end shear on the right) at rest.
``wrinkled``
    The finite-strain tangent of a 2 x 1 slack-extended sheet whose top edge is moved by
    (0.05, 0.01) over the fixed bottom one (``tests/test_scale_invariance.py``'s
    "wrinkle-displacement"), at the affine shear state that meets both edges (the interior's
    answer, the state Newton starts its first increment from at the whole load, wrinkled at
    every point), not at a converged state.

Each is the Newton system of :meth:`tensionfield.solution.equilibrium.Equilibrium.system` (in
the problem's dimensionless units) with the clamp enforced by a penalty (``--boundary penalty``:
``K + α GᵀG``), Nitsche's method (``nitsche``; at finite strain its Jacobian is not symmetric)
or multipliers (``lagrange``: the saddle point ``[[K, Gᵀ], [G, 0]]``), and its right-hand side
the Newton one.  A case is an approximant at a target count of approximation nodes (P2's count
its mid-side nodes).  One process builds each system and saves it; every solver kind then runs
in a fresh process of its own, so that its peak resident memory (``ru_maxrss`` less the
resident size after loading the system) is its own.  Prints one line per case and kind: set-up
(factorisation or AMG hierarchy) and solve seconds, the stored non-zeros relative to nnz(A)
(``~``: an estimate, the library hides its factor), the memory delta, the relative residual
``‖A x - b‖ / ‖b‖``, the CG iterations (AMG), and the library.

Kinds: ``lu``; ``cholesky`` (scikit-sparse where installed, in the order
:func:`~tensionfield.solution.linear_solvers.fill_reducing_ordering` chooses, else cholespy,
in its own); ``cholesky-own`` (CHOLMOD's own order), ``cholesky-rcm`` (the matrix handed over
permuted to the reverse Cuthill–McKee order, then factorised in CHOLMOD's own);
``cholesky-cholespy`` (scikit-sparse hidden); ``auto``; ``auto-hint`` (``definite=False`` for
a saddle point, as the Newton solver passes); ``amg`` (translations as near-null space),
``amg-rbm`` (the three rigid-body modes).  Set ``OMP_NUM_THREADS=1`` for
one-core figures (CHOLMOD's supernodal factor calls BLAS).  Usage::

    OMP_NUM_THREADS=1 python studies/benchmarks/linear_solvers.py [--state taut|wrinkled] \\
        [--boundary penalty|nitsche|lagrange] [--sizes 1000,10000,100000] \\
        [--cases fem,fem2,mls] [--kinds lu,cholesky,auto] [--whole]

``--whole`` solves each case's problem instead, with ``[solver] linear_solver`` each of the
kinds (``lu``, ``cholesky``, ``auto``), one process each, and prints its Newton solves, its
factorisations by library, wall and linear-solve seconds, peak memory and largest coefficient.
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
#: length and depth of the cantilever (taut) and of the sheared sheet (wrinkled)
SHAPES = {"taut": (48.0, 12.0), "wrinkled": (2.0, 1.0)}
#: the sheared sheet's top-edge displacement
SHEAR = (0.05, 0.01)


def _resident_mb() -> float:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * resource.getpagesize() / 2**20


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def config(case: str, nodes: int, boundary: str, state: str) -> dict:
    """The raw config of ``case`` at about ``nodes`` approximation nodes."""
    import numpy as np

    approximant, per_spacing = CASES[case]
    length, depth = SHAPES[state]
    # (L/h' + 1)(D/h' + 1) = nodes with h' = h / per_spacing the spacing of approximation nodes
    ratio = length / depth
    root = (-(1 + ratio) + np.sqrt((1 + ratio) ** 2 + 4 * ratio * (nodes - 1))) / (2 * ratio)
    spacing = per_spacing * depth / root
    raw = {"nodes": {"spacing": float(spacing), "layout": "grid"}, "approximant": approximant}
    if state == "taut":
        raw.update({
            "geometry": {"kind": "rectangle", "size": [length, depth], "origin": [0.0, -depth / 2]},
            "material": {"type": "linear-elastic", "youngs_modulus": 3e7, "poisson_ratio": 0.3,
                         "thickness": 1.0},
            "analysis": {"kinematics": "small"},
            "boundary": {"method": boundary, "fixed": [{"name": "clamp", "on": {"edge": "left"}}]},
            "load": {"traction": [{"on": {"edge": "right"}, "vector": [0.0, -1000.0 / depth]}]}})
    else:
        raw.update({
            "geometry": {"kind": "rectangle", "size": [length, depth]},
            "material": {"type": "linear-elastic", "youngs_modulus": 1e3, "poisson_ratio": 0.3,
                         "thickness": 1.0},
            "analysis": {"kinematics": "finite"}, "wrinkling": {"type": "slack-extended"},
            "boundary": {"method": boundary, "fixed": [{"on": {"edge": "bottom"}}],
                         "displacement": [{"on": {"edge": "top"}, "value": list(SHEAR)}]}})
    return raw


def build(case: str, nodes: int, boundary: str, state: str, path: str) -> dict:
    """Build the Newton system of ``case`` at about ``nodes`` approximation nodes in ``state``
    (at rest, or at the affine shear state); save it to ``path``."""
    import numpy as np
    import scipy.sparse as sp

    from tensionfield.problem.config import load_config
    from tensionfield.solution.equilibrium import Equilibrium
    from tensionfield.solution.linear_solvers import rigid_body_modes
    from tensionfield.solution.solver import build_problem

    start = time.perf_counter()
    problem = build_problem(load_config(config(case, nodes, boundary, state)))
    built = time.perf_counter()
    eq = Equilibrium(problem, {})
    X = problem.approximant.dof_positions
    d = np.zeros_like(X)
    if state == "wrinkled":      # u = y (0.05, 0.01): reproduced by the coefficients of
        d = np.outer(X[:, 1] / SHAPES[state][1], SHEAR)      # every basis of degree >= 1
    d = d.ravel()
    lam = np.zeros(eq.G.shape[0])
    ev = eq.evaluate(d, lam, 1.0, fit_multipliers=eq.saddle_point)
    A = sp.csr_array(eq.system(ev))
    A.sum_duplicates()
    rhs = -np.concatenate([ev.residual / problem.scales.force,
                           ev.violation / problem.scales.length])
    modes = rigid_body_modes(X)
    if eq.saddle_point:
        modes = np.vstack([modes, np.zeros((eq.G.shape[0], 3))])
    np.savez(path, data=A.data, indices=A.indices, indptr=A.indptr, shape=A.shape, rhs=rhs,
             modes=modes, saddle=eq.saddle_point)
    return {"case": case, "nodes": int(problem.approximant.n_dofs), "dofs": int(A.shape[0]),
            "nnz": int(A.nnz), "build_s": built - start,
            "assemble_s": time.perf_counter() - built}


def run(path: str, kind: str, tolerance: float) -> dict:
    """Load the saved system, prepare the solver ``kind``, solve; times, memory, residual."""
    if kind == "cholesky-cholespy":             # scikit-sparse hidden from this process
        sys.modules["sksparse"] = sys.modules["sksparse.cholmod"] = None
    import numpy as np
    import scipy.sparse as sp
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    from tensionfield.solution.linear_solvers import factorise, is_symmetric

    saved = np.load(path)
    A = sp.csr_array((saved["data"], saved["indices"], saved["indptr"]),
                     shape=tuple(saved["shape"]))
    rhs = saved["rhs"]
    base, _, variant = kind.partition("-")
    options = {}
    if base == "amg":
        options["tolerance"] = tolerance
        if variant == "rbm":
            options["near_nullspace"] = saved["modes"]
    resident = _resident_mb()
    start = time.perf_counter()
    symmetric = None if base == "auto" else is_symmetric(A)
    symmetry_s = time.perf_counter() - start
    if variant == "own":
        options["order"] = None
    elif variant == "rcm":           # the matrix handed over permuted (cholespy keeps no order)
        order = reverse_cuthill_mckee(A, symmetric_mode=True)
        A, rhs, options["order"] = sp.csr_array(A[order][:, order]), rhs[order], None
    definite = False if variant == "hint" and bool(saved["saddle"]) else None
    solver = factorise(A, base, symmetric, definite, **options)
    setup = time.perf_counter() - start - (0.0 if base == "auto" else symmetry_s)
    start = time.perf_counter()
    x = solver.solve(rhs)
    solve_s = time.perf_counter() - start
    peak = _peak_mb()
    residual = float(np.linalg.norm(A @ x - rhs) / np.linalg.norm(rhs))
    return {"kind": kind, "chosen": solver.label, "setup_s": setup, "solve_s": solve_s,
            "symmetry_s": symmetry_s, "fill": solver.fill / A.nnz,
            "estimated": bool(getattr(solver, "fill_estimated", False)),
            "memory_mb": peak - resident, "residual": residual,
            "iterations": getattr(solver, "iterations", None)}


def whole(case: str, nodes: int, boundary: str, state: str, kind: str) -> dict:
    """Solve the problem of ``case`` with ``[solver] linear_solver = kind``: the Newton solves
    and factorisations by library, wall and linear-solve seconds, peak memory, largest
    coefficient."""
    import numpy as np

    from tensionfield.problem.config import load_config
    from tensionfield.solution.solver import build_problem, solve

    raw = config(case, nodes, boundary, state)
    raw["solver"] = {"linear_solver": kind}
    start = time.perf_counter()
    solution = solve(build_problem(load_config(raw)))
    wall = time.perf_counter() - start
    by: dict[str, int] = {}
    for step in solution.steps:
        for label, count in step.factorised_by:
            by[label] = by.get(label, 0) + count
    return {"solves": sum(s.iterations for s in solution.steps), "factorised_by": by,
            "wall_s": wall, "solve_s": solution.timings.get("solve", 0.0),
            "peak_mb": _peak_mb(),
            "umax": float(np.abs(solution.steps[-1].coefficients).max())}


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


def _kinds(requested: str) -> list[str]:
    """The kinds asked for; ``cholesky-cholespy`` only where scikit-sparse is installed (else it
    is ``cholesky``)."""
    import importlib.util

    kinds = requested.split(",")
    if "cholesky-cholespy" in kinds and importlib.util.find_spec("sksparse") is None:
        kinds.remove("cholesky-cholespy")
    return kinds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1000,10000,100000")
    parser.add_argument("--cases", default="fem,fem2,mls")
    parser.add_argument("--kinds", default="lu,cholesky,cholesky-cholespy,auto")
    parser.add_argument("--state", default="taut", choices=tuple(SHAPES))
    parser.add_argument("--boundary", default="penalty",
                        choices=("penalty", "nitsche", "lagrange"))
    parser.add_argument("--tolerance", type=float, default=1e-10,
                        help="relative residual of the AMG-preconditioned CG")
    parser.add_argument("--build-timeout", type=float, default=300.0,
                        help="skip a size whose system takes longer to build (seconds)")
    parser.add_argument("--solve-timeout", type=float, default=600.0)
    parser.add_argument("--build", nargs=3, metavar=("CASE", "NODES", "PATH"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--run", nargs=2, metavar=("PATH", "KIND"), help=argparse.SUPPRESS)
    parser.add_argument("--whole", action="store_true",
                        help="solve each case whole with each kind (linear_solver values)")
    parser.add_argument("--solve-case", nargs=3, metavar=("CASE", "NODES", "KIND"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.solve_case:
        case, nodes, kind = args.solve_case
        print(json.dumps(whole(case, int(nodes), args.boundary, args.state, kind)))
        return
    if args.build:
        case, nodes, path = args.build
        print(json.dumps(build(case, int(nodes), args.boundary, args.state, path)))
        return
    if args.run:
        print(json.dumps(run(*args.run, args.tolerance)))
        return
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from provenance import provenance, summary_line

    from importlib.metadata import version

    print(f"{summary_line(provenance())}, cholespy {version('cholespy')}", flush=True)
    print(f"state {args.state}; boundary {args.boundary}; "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', '-')}; "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; times in seconds; "
          f"fill = stored non-zeros / nnz(A) (~ estimated); mem = peak RSS delta (MB)",
          flush=True)
    print(f"{'case':<6}{'nodes':>8}{'dofs':>8}{'nnz(A)':>10}{'build':>7} {'kind':<18}"
          f"{'setup':>8}{'solve':>8}{'fill':>7}{'mem':>7}{'residual':>10}{'its':>5}  library",
          flush=True)
    kinds = _kinds(args.kinds)
    if args.whole:
        _whole(args, kinds)
        return
    with tempfile.TemporaryDirectory() as scratch:
        for case in args.cases.split(","):
            for size in (int(s) for s in args.sizes.split(",")):
                path = str(Path(scratch) / f"{case}-{size}.npz")
                system = _child(["--boundary", args.boundary, "--state", args.state,
                                 "--build", case, str(size), path], args.build_timeout)
                if "error" in system:
                    print(f"{case:<6}{size:>8}  skipped: {system['error']}", flush=True)
                    continue
                head = (f"{case:<6}{system['nodes']:>8}{system['dofs']:>8}{system['nnz']:>10}"
                        f"{system['build_s'] + system['assemble_s']:>7.1f} ")
                for kind in kinds:
                    r = _child(["--tolerance", str(args.tolerance), "--run", path, kind],
                               args.solve_timeout)
                    if "error" in r:
                        print(f"{head}{kind:<18} failed: {r['error'][:90]}", flush=True)
                        continue
                    its = "" if r["iterations"] is None else str(r["iterations"])
                    fill = ("~" if r["estimated"] else "") + f"{r['fill']:.1f}"
                    print(f"{head}{kind:<18}{r['setup_s']:>8.3f}{r['solve_s']:>8.3f}"
                          f"{fill:>7}{r['memory_mb']:>7.0f}{r['residual']:>10.1e}"
                          f"{its:>5}  {r['chosen']}", flush=True)
                os.unlink(path)


def _whole(args, kinds: list[str]) -> None:
    """``--whole``: one line per case and kind, each solve in its own process."""
    for case in args.cases.split(","):
        for size in (int(s) for s in args.sizes.split(",")):
            for kind in kinds:
                r = _child(["--boundary", args.boundary, "--state", args.state,
                            "--solve-case", case, str(size), kind], args.solve_timeout)
                if "error" in r:
                    print(f"{case:<6}{size:>8} {kind:<10} failed: {r['error'][:90]}", flush=True)
                    continue
                by = ", ".join(f"{k} {v}" for k, v in r["factorised_by"].items())
                print(f"{case:<6}{size:>8} {kind:<10} solves {r['solves']:>4} ({by}); wall "
                      f"{r['wall_s']:.1f} s, linear solves {r['solve_s']:.1f} s, peak "
                      f"{r['peak_mb']:.0f} MB, max coefficient {r['umax']:.13g}", flush=True)


if __name__ == "__main__":
    main()
