"""Exact tension-field answers that are not unique: one case solved twice, its tangents
differing by round-off only, and where the two equilibria differ.

    python studies/robustness/non_unique.py                 # 02 with P1, 03 with P1 and P2
    python studies/robustness/non_unique.py 03:P2 11:MLS    # PROBLEM:BASIS, quick spacing

Each case (slack-extended, quick spacing, the defaults) is solved with the tangents filled from
their upper node blocks and filled whole (``tensionfield.physics.assembly.SYMMETRY_TOLERANCE``
-1: the same tangent to round-off).  Prints the residual stiffness of both runs, the largest
nodal displacement difference relative to the largest displacement, how many nodes moved by
more than 1e-8 of it and how many of those support taut points (the others support only
wrinkled and slack points, where the relaxed energy has no stiffness across the wrinkles or
none at all), and the total potential of both equilibria.  Equal potentials with different
displacements are two minimisers of the same energy: the displacements there are not
determined by the problem.  For each answer it then prints how many nodes the determinacy filter
(``tensionfield.solution.determinacy``, the result's ``displacement_determined``) flags, and
whether the nodes where the answers differ are among them.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import run_corpus  # noqa: E402

DEFAULT_CASES = ("02:P1", "03:P1", "03:P2")
#: wall time of each solve of solve_twice, in order
SOLVE_TIMES: list[float] = []


def solve_twice(path: Path, basis: str):
    import tensionfield.physics.assembly as assembly
    from tensionfield.problem.config import load_config
    from tensionfield.solution.solver import build_problem, solve

    runs = []
    saved = assembly.SYMMETRY_TOLERANCE
    try:
        for tolerance in (saved, -1.0):
            assembly.SYMMETRY_TOLERANCE = tolerance
            problem = build_problem(load_config(
                run_corpus.case_config(path, basis, "slack-extended", True),
                base_dir=path.parent))
            start = time.perf_counter()
            runs.append((problem, solve(problem).steps[-1]))
            SOLVE_TIMES.append(time.perf_counter() - start)
    finally:
        assembly.SYMMETRY_TOLERANCE = saved
    return runs


def main(argv=None) -> None:
    from tensionfield.solution.determinacy import determinacy
    from tensionfield.solution.newton import Equilibrium

    cases = (argv if argv is not None else sys.argv[1:]) or DEFAULT_CASES
    problems = {p.stem[:2]: p for p in run_corpus.problem_files()}
    for case in cases:
        number, _, basis = case.partition(":")
        if number not in problems or basis not in run_corpus.APPROXIMANTS:
            raise SystemExit(f"non_unique: {case!r} is not PROBLEM:BASIS (e.g. 03:P2)")
        SOLVE_TIMES.clear()
        (problem, a), (_, b) = solve_twice(problems[number], basis)
        solve_times = dict(zip(("first", "second"), SOLVE_TIMES))
        difference = np.linalg.norm(a.coefficients - b.coefficients, axis=1)
        scale = float(np.abs(a.coefficients).max())
        shape = problem.rule.shape
        state = np.asarray(a.response.fields["state"].values).ravel()
        live = (np.abs(shape.gradients).sum(axis=-1) > 0) & (problem.rule.weights[:, None] > 0)
        taut = np.zeros(shape.n_dofs, dtype=bool)
        np.logical_or.at(taut, shape.indices[live & (state[:, None] == 0)], True)
        moved = difference > 1e-8 * scale
        eq = Equilibrium(problem, {})
        potentials = [eq.evaluate(s.coefficients.ravel(), np.asarray(s.multipliers), 1.0).potential
                      for s in (a, b)]
        print(f"{problems[number].stem} {basis}: residual stiffness {a.residual_stiffness:g} / "
              f"{b.residual_stiffness:g}; largest displacement difference "
              f"{difference.max() / scale:.2e} of the largest displacement; {moved.sum()} "
              f"coefficients moved, {(moved & taut).sum()} of them support taut points of "
              f"positive weight; potentials {potentials[0]:.16g} / {potentials[1]:.16g} "
              f"(relative difference "
              f"{abs(potentials[0] - potentials[1]) / abs(potentials[0]):.1e})", flush=True)
        # at the nodes: which the answers leave undetermined (tensionfield.solution.determinacy)
        ua, ub = (problem.node_shape.interpolate(s.coefficients) for s in (a, b))
        nodal = np.linalg.norm(ua - ub, axis=1) / float(np.abs(ua).max())
        for name, step in (("first", a), ("second", b)):
            start = time.perf_counter()
            det = determinacy(problem, step)
            spent = time.perf_counter() - start
            differ = nodal > 1e-8
            print(f"    {name} answer: {det.undetermined} of {len(nodal)} nodes undetermined; "
                  f"{differ.sum()} nodes differ by more than 1e-8, {(differ & det.determined).sum()}"
                  f" of them flagged determined; the largest difference at determined nodes "
                  f"{nodal[det.determined].max(initial=0.0):.1e}; the filter took {spent:.3f} s "
                  f"(the solve {solve_times[name]:.2f} s)", flush=True)


if __name__ == "__main__":
    main()
