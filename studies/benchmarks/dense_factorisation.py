"""Benchmark: dense LU (LAPACK) against SuperLU on the Newton systems of the robustness corpus.

For each corpus problem and basis (``studies/robustness/problems``, at the corpus' spacing times
``--refine``), one process builds the problem, evaluates it in the unloaded state and forms the
Newton system a first correction solves (the tangent plus the Levenberg–Marquardt shift, with the
constraint rows where multipliers impose them), then factorises it with both kinds side by side:
``lu`` (SuperLU in the ordering Newton chooses once per run) and ``dense``
(:class:`tensionfield.solution.linear_solvers.DenseFactorisation`), each ``--repeat`` times, the
fastest kept.  Prints one line per system: unknowns, stored entries and their share of n², the
set-up and the solve (with its refinement step) seconds of each kind, the set-up ratio, and what
``auto`` picks (:func:`tensionfield.solution.linear_solvers.is_dense`).  Usage::

    python studies/benchmarks/dense_factorisation.py [--problems 02,04] \\
        [--bases P1,P2,MLS,RKPM,ERKM] [--refine 1,0.7] [--repeat 3]

Measured on this project's 2-core machine (``OMP_NUM_THREADS=1``, as the corpus runs its cases,
beside a test run, 2026-12-23; ``--problems 02,04,06,10``), set-up seconds of SuperLU and of the
dense LU, and what ``auto`` picks (``DENSE_SHARE`` 0.3, ``DENSE_MAX_UNKNOWNS`` 2 000)::

    system                 refine     n   share   lu set-up  dense set-up  lu/dense  auto
    02 ERKM (corpus)         1.0     722  0.670     0.0616      0.0238       2.58    dense
    04 ERKM (corpus)         1.0     936  0.509     0.1142      0.0503       2.27    dense
    06 ERKM (corpus)         1.0     908  0.483     0.0808      0.0426       1.89    dense
    10 ERKM (corpus)         1.0     854  0.376     0.0423      0.0336       1.26    dense
    02 ERKM                  0.7    1458  0.368     0.3538      0.1582       2.24    dense
    04 ERKM                  0.7    1800  0.308     0.4380      0.5049       0.87    dense
    06 ERKM                  0.7    1778  0.279     0.4168      0.2749       1.52    sparse
    10 ERKM                  0.7    1740  0.253     0.1313      0.2542       0.52    sparse
    02 MLS (corpus)          1.0     722  0.161     0.0212      0.0194       1.09    sparse
    04 MLS (corpus)          1.0     936  0.124     0.0202      0.0466       0.43    sparse
    10 MLS (corpus)          1.0     854  0.117     0.0091      0.0315       0.29    sparse
    04 MLS                   1.6     368  0.302     0.0058      0.0038       1.51    dense
    06 MLS                   1.6     370  0.364     0.0073      0.0040       1.83    dense
    10 MLS                   1.6     380  0.219     0.0026      0.0039       0.65    sparse
    04 ERKM                  1.6     368  0.827     0.0149      0.0043       3.48    dense
    02 P1 (corpus)           1.0     760  0.014     0.0148      0.0491       0.30    sparse
    02 P2 (corpus)           1.0    2812  0.008     0.0236      1.7112       0.01    sparse

The dense solves (substitutions and one refinement step) are 1.2-1.6 times faster too where
the factorisation is.  Dense wins where at least about 0.3 of the entries are stored and loses
below, and its n³ cost makes it lose beyond ~2 000 unknowns whatever the share.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "studies" / "robustness"))


def system_of(path: Path, basis: str, refine: float):
    """The first Newton system of corpus problem ``path`` with ``basis`` at ``refine`` times its
    spacing."""
    import run_corpus

    from tensionfield.problem.config import load_config
    from tensionfield.solution.newton import Equilibrium
    from tensionfield.solution.solver import build_problem

    raw = run_corpus.case_config(path, basis, "slack-extended", False)
    raw["nodes"]["spacing"] *= refine
    problem = build_problem(load_config(raw, base_dir=path.parent))
    eq = Equilibrium(problem, {})
    ev = eq.evaluate(np.zeros(eq.n), np.zeros(eq.G.shape[0]), 1.0)
    return eq.system(ev, float(problem.config["solver"]["damping"]))


def best(repeat: int, build):
    """The fastest of ``repeat`` set-ups and solves of ``build()``: (set-up s, solve s, relative
    residual of the solve)."""
    setups, solves = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        solver = build()
        setups.append(time.perf_counter() - start)
        rhs = np.ones(solver.matrix.shape[0])
        start = time.perf_counter()
        x = solver.solve(rhs)
        solves.append(time.perf_counter() - start)
    residual = np.linalg.norm(solver.matrix @ x - rhs) / np.linalg.norm(rhs)
    return min(setups), min(solves), residual


def main() -> None:
    from tensionfield.solution.linear_solvers import (DenseFactorisation, Factorisation,
                                                      fill_reducing_ordering, is_dense)

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--problems", default="02,04")
    parser.add_argument("--bases", default="P1,P2,MLS,RKPM,ERKM")
    parser.add_argument("--refine", default="1")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    folder = ROOT / "studies" / "robustness" / "problems"
    print(f"{'problem':<28}{'basis':<6}{'refine':>7}{'n':>7}{'nnz':>10}{'share':>7}"
          f"{'lu set-up':>11}{'solve':>8}{'dense set-up':>14}{'solve':>8}{'lu/dense':>9}"
          f"  auto")
    for prefix in args.problems.split(","):
        path = next(folder.glob(f"{prefix}*.toml"))
        for basis in args.bases.split(","):
            for refine in (float(r) for r in args.refine.split(",")):
                A = system_of(path, basis, refine)
                n = A.shape[0]
                order = fill_reducing_ordering(A)
                lu = best(args.repeat, lambda: Factorisation(A, order))
                dense = best(args.repeat, lambda: DenseFactorisation(A))
                share = A.nnz / n**2
                print(f"{path.stem[:27]:<28}{basis:<6}{refine:>7.2f}{n:>7}{A.nnz:>10}"
                      f"{share:>7.3f}{lu[0]:>11.4f}{lu[1]:>8.4f}{dense[0]:>14.4f}"
                      f"{dense[1]:>8.4f}{lu[0] / dense[0]:>9.2f}  "
                      f"{'dense' if is_dense(A) else 'sparse'}"
                      f"  (residuals {lu[2]:.1e}, {dense[2]:.1e})", flush=True)


if __name__ == "__main__":
    main()
