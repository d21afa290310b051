"""Shape functions and tangent assembly on one thread and on every core.

For the hub torsion of issue 32 (annulus a = 5, b = 12.5, β-continuous) at a given node count,
each basis at its defaults (FEM P1, P2, MLS, RKPM, ERKM): builds the problem once, then, in
this one process, at 1 and at ``T`` numba threads (``numba.set_num_threads``; ``T`` = the cores)
in turn, the rounds interleaved so that a change of machine load hits both, times (wall clock,
the smallest of the repeats):

* ``search``: the neighbour search of the rule's points (mesh-free bases);
* ``shape``: ``approximant.evaluate(points, derivatives=1)`` at the rule's points (search,
  kernel data and the basis' formula; the formula of MLS and RKPM is numpy, one thread);
* ``tangent``: one :meth:`Assembler.tangent` of a random symmetric pointwise tangent, and one
  with a cell coupling of random symmetric moduli (the relaxation of models whose state lives
  on cells);

and prints the seconds at 1 thread, at ``T`` threads, the speed-up, and whether the two
tangents are the same to the bit (the row-owner loops add in the same order at any thread count).
BLAS and OpenMP pools of other libraries are held at one thread (only numba's count varies).

Run: ``python studies/benchmarks/threads.py [nodes] [repeats]`` (defaults 20000, 3).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from provenance import provenance, summary_line  # noqa: E402

from tensionfield.physics.assembly import Assembler  # noqa: E402
from tensionfield.physics.constitutive import CellTangent  # noqa: E402
from tensionfield.problem.config import load_config  # noqa: E402
from tensionfield.solution.solver import build_problem  # noqa: E402

BASES = {"FEM P1": {"type": "fem", "order": 1}, "FEM P2": {"type": "fem", "order": 2},
         "MLS": {"type": "mls"}, "RKPM": {"type": "rkpm"}, "ERKM": {"type": "erkm"}}


def torsion(approximant: dict, nodes: int) -> dict:
    """The issue's hub torsion with about ``nodes`` nodes (spacing from the annulus' area)."""
    a, b = 5.0, 12.5
    spacing = float(np.sqrt(np.pi * (b * b - a * a) / nodes))
    return {"geometry": {"kind": "annulus", "inner_radius": a, "outer_radius": b},
            "nodes": {"spacing": spacing, "layout": "grid"},
            "approximant": dict(approximant),
            "material": {"type": "linear-elastic", "youngs_modulus": 1.0,
                         "poisson_ratio": 0.3, "thickness": 1.0},
            "wrinkling": {"type": "beta-continuous"},
            "analysis": {"kinematics": "finite"},
            "boundary": {"fixed": [{"name": "rim", "on": {"boundary": "outer"}}],
                         "rotation": [{"name": "hub", "on": {"boundary": "inner"},
                                       "angle_deg": 0.0573, "center": [0.0, 0.0]}]},
            "solver": {"steps": 1}}


def wall(function, repeats: int) -> tuple[float, object]:
    best, result = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def symmetric(moduli: np.ndarray) -> np.ndarray:
    return 0.5 * (moduli + moduli.transpose(0, 3, 4, 1, 2))


def stages(problem, rng) -> dict:
    """The timed callables of one problem."""
    rule, approximant = problem.rule, problem.approximant
    n = len(rule.weights)
    assembler = Assembler(rule.shape, rule.weights, positions=rule.points)
    tangent = symmetric(rng.standard_normal((n, 2, 2, 2, 2)))
    cells = np.asarray(rule.cells) if rule.cells is not None else np.arange(n) // 3
    m = int(cells.max()) + 1
    cell = CellTangent(cells, symmetric(rng.standard_normal((m, 2, 2, 2, 2))),
                       np.eye(2) + 0.1 * rng.standard_normal((n, 2, 2)))
    out = {}
    if hasattr(approximant, "neighbours"):
        out["search"] = lambda: approximant.neighbours(rule.points)
    out["shape"] = lambda: approximant.evaluate(rule.points, derivatives=1)
    out["tangent"] = lambda: assembler.tangent(tangent)
    out["tangent + cells"] = lambda: assembler.tangent(tangent, cell)
    return out


def same(x, y) -> str:
    if hasattr(x, "tocsr"):
        x, y = x.tocsr(), y.tocsr()
        return "yes" if (x != y).nnz == 0 else f"no ({abs(x - y).max():.1e})"
    return ""


def main(nodes: int = 20_000, repeats: int = 3) -> None:
    threads = numba.config.NUMBA_NUM_THREADS
    print(f"threads: 1 against {threads} (numba {numba.__version__}, layer "
          f"{numba.config.THREADING_LAYER}); hub torsion, about {nodes} nodes; wall s, "
          f"smallest of {repeats}\n{summary_line(provenance())}")
    print(f"{'basis':<8} {'stage':<16} {'1 thread':>9} {f'{threads} threads':>10} "
          f"{'speed-up':>8} {'same bits':>9}")
    rng = np.random.default_rng(0)
    for basis, approximant in BASES.items():
        problem = build_problem(load_config(torsion(approximant, nodes)))
        for stage, function in stages(problem, rng).items():
            times, results = {}, {}
            for count in (1, threads):              # warm up (compile) at both counts
                numba.set_num_threads(count)
                function()
            for _ in range(repeats):
                for count in (1, threads):
                    numba.set_num_threads(count)
                    seconds, results[count] = wall(function, 1)
                    times[count] = min(times.get(count, np.inf), seconds)
            print(f"{basis:<8} {stage:<16} {times[1]:9.3f} {times[threads]:10.3f} "
                  f"{times[1] / times[threads]:8.2f} {same(results[1], results[threads]):>9}",
                  flush=True)
        numba.set_num_threads(threads)


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
