"""Solver variants side by side, in one process: what a change of a setting does to the solves.

    python studies/robustness/compare_variants.py --quick --problems 01,02 --bases P1,MLS \\
        --variant default: --variant steps10:solver.steps=10 \\
        --variant slowgain:newton.GAIN_DOWN=0.5

Each variant is ``NAME:SETTING=VALUE,...`` (an empty list: the defaults).  A setting is either
a config key (``solver.steps``, ``solver.damping``, any ``section.key``; the value in TOML
syntax, as ``run_corpus.py --set``) or a numeric constant of the Newton module
(``newton.NAME``, e.g. ``GAIN_DOWN``, ``HARD_SOLVES``, ``EXACT_STEP_SOLVES``: the step rule's
and the globalisation's constants), of the linear solvers (``linear_solvers.NAME``, e.g.
``linear_solvers.DENSE_MAX_UNKNOWNS=0``: no dense LU) or of the assembly (``assembly.NAME``, e.g.
``assembly.SYMMETRY_TOLERANCE=-1``: every tangent filled whole), set for that variant's runs
and restored after.  Values are
parsed, never executed.  Every case is run with each variant in turn, so that a change of
machine load hits them alike; the runs share the process (and its numba caches), so the wall
times compare.

Prints one line per case (status, solves in all, the largest per step, wall time, per variant),
then per variant: cases converged, with the exact energy, total solves, steps above 25 solves,
and the solves in attempts not kept.  Cases over ``--timeout`` seconds of wall time are not
interrupted (one process) but are flagged.
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import run_corpus  # noqa: E402

#: the per-step solve count the robustness issue aims at
STEP_TARGET = 25
#: the modules whose numeric constants a variant may set, by the prefix it names them with
MODULES = {"newton": "tensionfield.solution.newton",
           "assembly": "tensionfield.physics.assembly",
           "linear_solvers": "tensionfield.solution.linear_solvers"}


def parse_variant(text: str) -> tuple[str, list[str], dict[str, float]]:
    """``NAME:a.b=1,newton.C=2`` -> (name, config overrides, module constants by
    ``"module.NAME"``)."""
    name, _, settings = text.partition(":")
    if not name:
        raise SystemExit(f"compare_variants: a variant needs a name before ':', got {text!r}")
    overrides, constants = [], {}
    for item in filter(None, (s.strip() for s in settings.split(","))):
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"compare_variants: {item!r} in variant {name!r} is not KEY=VALUE")
        if key.partition(".")[0] in MODULES:
            constants[key] = tomllib.loads(f"v = {value}")["v"]
        else:
            overrides.append(item)
    return name, overrides, constants


def run(path: Path, basis: str, wrinkling: str, quick: bool, overrides, constants) -> dict:
    import importlib

    import numpy as np

    from tensionfield.errors import SolverError, TensionfieldError
    from tensionfield.problem.config import load_config
    from tensionfield.solution.newton import IncrementFailed
    from tensionfield.solution.solver import build_problem, solve

    saved = {}
    for key, value in constants.items():
        prefix, _, name = key.partition(".")
        module = importlib.import_module(MODULES[prefix])
        current = getattr(module, name, None)
        if not isinstance(current, (int, float)) or isinstance(current, bool):
            raise SystemExit(f"compare_variants: {key} is not a numeric constant")
        saved[module, name] = current
        setattr(module, name, type(current)(value))
    start = time.perf_counter()
    try:
        try:
            problem = build_problem(load_config(
                run_corpus.case_config(path, basis, wrinkling, quick, overrides=overrides),
                base_dir=path.parent))
        except TensionfieldError:
            # the case cannot be set up (e.g. ERKM's degree on the strip's coarse nodes)
            steps, status = (), "error"
        else:
            try:
                steps, status = solve(problem).steps, "converged"
            except IncrementFailed as exc:
                steps, status = exc.steps, "failed"
            except (SolverError, ArithmeticError, np.linalg.LinAlgError):
                steps, status = (), "failed"
    finally:
        for (module, name), value in saved.items():
            setattr(module, name, value)
    iterations = [int(s.iterations) for s in steps]
    return {"status": status, "wall": time.perf_counter() - start, "iterations": iterations,
            "exact": status == "converged" and all(s.residual_stiffness == 0 for s in steps),
            "not_kept": sum(int(a.solves) for s in steps for a in s.attempts
                            if not a.converged)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", action="append", required=True,
                        help="NAME:SETTING=VALUE,... (repeat; at least two to compare)")
    parser.add_argument("--quick", action="store_true", help="coarse meshes")
    parser.add_argument("--problems", help="comma-separated problem names, prefixes or numbers")
    parser.add_argument("--bases", help=f"subset of {','.join(run_corpus.APPROXIMANTS)}")
    parser.add_argument("--wrinkling", help=f"subset of {','.join(run_corpus.WRINKLING)}")
    parser.add_argument("--timeout", type=float, default=600.0,
                        help="flag cases slower than this (s)")
    args = parser.parse_args(argv)
    variants = [parse_variant(v) for v in args.variant]
    problems = {p.stem: p for p in run_corpus.problem_files()}
    chosen = run_corpus.select(list(problems), args.problems)
    bases = run_corpus.select(list(run_corpus.APPROXIMANTS), args.bases)
    models = run_corpus.select(list(run_corpus.WRINKLING), args.wrinkling)
    totals = {name: {"cases": 0, "converged": 0, "exact": 0, "solves": 0, "over": 0,
                     "not_kept": 0, "wall": 0.0} for name, _, _ in variants}
    for stem in chosen:
        for basis in bases:
            for wrinkling in models:
                cells = []
                for name, overrides, constants in variants:
                    r = run(problems[stem], basis, wrinkling, args.quick, overrides, constants)
                    t = totals[name]
                    t["cases"] += 1
                    t["converged"] += r["status"] == "converged"
                    t["exact"] += r["exact"]
                    t["solves"] += sum(r["iterations"])
                    t["over"] += sum(i > STEP_TARGET for i in r["iterations"])
                    t["not_kept"] += r["not_kept"]
                    t["wall"] += r["wall"]
                    flag = " (slow)" if r["wall"] > args.timeout else ""
                    kind = "exact" if r["exact"] else ("regularised" if r["status"] ==
                                                       "converged" else r["status"])
                    cells.append(f"{name}: {kind} {sum(r['iterations'])} max "
                                 f"{max(r['iterations'], default=0)} {r['wall']:.0f} s{flag}")
                print(f"{stem} {basis} {wrinkling} | " + " | ".join(cells), flush=True)
    print()
    for name, t in totals.items():
        print(f"{name}: {t['converged']}/{t['cases']} converged, {t['exact']} exact, "
              f"{t['solves']} solves, {t['over']} steps above {STEP_TARGET}, "
              f"{t['not_kept']} solves not kept, {t['wall']:.0f} s")


if __name__ == "__main__":
    main()
