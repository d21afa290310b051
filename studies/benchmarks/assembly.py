"""Tangent assembly: the compiled loop into the node-pair pattern against the sparse product.

For the robustness corpus' sheared rectangle (problem 04, full spacing) and triangle (06) with
every basis at its defaults, builds the problem once and times
:meth:`tensionfield.physics.assembly.Assembler.tangent` with ``backend = "numpy"`` (the
reference, ``K = Bᵀ (W A B)`` by scipy's sparse product) and ``backend = "numba"``, for a
pointwise tangent (slack-extended) and with Roddeman's cell coupling, on random tangents of the
right shapes with the major symmetry ``A_iJkL = A_kLiJ`` that every built-in model's tangent
has (the second derivative of an energy: the compiled loop then fills the upper blocks and
mirrors them); prints the stencil (nodes per point), the milliseconds per tangent (smallest CPU
time of the repeats, the backends interleaved so that a change of machine load hits both), the
speed-up, the largest difference relative to the largest entry, and the compiled time for an
unsymmetric tangent of the same shape (filled whole).

Run: ``python studies/benchmarks/assembly.py [repeats]`` (default 5).  The first compiled call
(numba compilation, cached on disk afterwards) is not timed.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from tensionfield.physics.assembly import Assembler  # noqa: E402
from tensionfield.physics.constitutive import CellTangent  # noqa: E402
from tensionfield.problem.config import load_config  # noqa: E402
from tensionfield.solution.solver import build_problem  # noqa: E402

PROBLEMS = Path(__file__).resolve().parents[1] / "robustness" / "problems"
CASES = ("04_wp_sheared_rectangle", "06_triangle_apex_displacement")
BASES = {"FEM P1": {"type": "fem", "order": 1}, "FEM P2": {"type": "fem", "order": 2},
         "MLS": {"type": "mls"}, "RKPM": {"type": "rkpm"}, "ERKM": {"type": "erkm"}}


def cpu_seconds(function):
    start = time.process_time()
    result = function()
    return time.process_time() - start, result


def symmetric(moduli: np.ndarray) -> np.ndarray:
    """The part of ``(n, 2, 2, 2, 2)`` moduli with the major symmetry."""
    return 0.5 * (moduli + moduli.transpose(0, 3, 4, 1, 2))


def main(repeats: int = 5) -> None:
    rng = np.random.default_rng(0)
    print(f"{'problem':<32} {'basis':<7} {'model':<15} {'dofs':>5} {'stencil':>7} "
          f"{'sparse ms':>9} {'compiled ms':>11} {'speed-up':>8} {'difference':>10} "
          f"{'unsym. ms':>12}")
    for case in CASES:
        path = PROBLEMS / f"{case}.toml"
        for basis, approximant in BASES.items():
            for model in ("slack-extended", "roddeman"):
                raw = tomllib.loads(path.read_text())
                raw["approximant"] = dict(approximant)
                raw["wrinkling"] = {"type": model}
                raw.pop("output", None)
                problem = build_problem(load_config(raw, base_dir=path.parent))
                shape, weights = problem.rule.shape, problem.rule.weights
                n = len(weights)
                unsymmetric = rng.standard_normal((n, 2, 2, 2, 2))
                tangent = symmetric(unsymmetric)
                cell = unsymmetric_cell = None
                if model == "roddeman":
                    cells = np.asarray(problem.rule.cells)
                    m = int(cells.max()) + 1
                    F = np.eye(2) + 0.1 * rng.standard_normal((n, 2, 2))
                    moduli = rng.standard_normal((m, 2, 2, 2, 2))
                    cell = CellTangent(cells, symmetric(moduli), F)
                    unsymmetric_cell = CellTangent(cells, moduli, F)
                assemblers = {b: Assembler(shape, weights, backend=b)
                              for b in ("numpy", "numba")}
                runs = {"numpy": (assemblers["numpy"], tangent, cell),
                        "numba": (assemblers["numba"], tangent, cell),
                        "whole": (assemblers["numba"], unsymmetric, unsymmetric_cell)}
                results = {b: a.tangent(t, c) for b, (a, t, c) in runs.items()}
                best = {b: np.inf for b in runs}
                for _ in range(repeats):
                    for b, (a, t, c) in runs.items():
                        seconds, results[b] = cpu_seconds(lambda: a.tangent(t, c))
                        best[b] = min(best[b], seconds)
                reference = results["numpy"]
                difference = abs(results["numba"] - reference).max() / abs(reference).max()
                print(f"{case:<32} {basis:<7} {model:<15} {2 * shape.n_dofs:>5} "
                      f"{shape.indices.shape[1]:>7} {1e3 * best['numpy']:>9.1f} "
                      f"{1e3 * best['numba']:>11.1f} {best['numpy'] / best['numba']:>7.1f}x "
                      f"{difference:>10.1e} {1e3 * best['whole']:>12.1f}", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
