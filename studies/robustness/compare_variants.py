"""Solver variants side by side, in one process: what a change of a setting does to the solves.

    python studies/robustness/compare_variants.py --quick --problems 01,02 --bases P1,MLS \\
        --variant default: --variant steps10:solver.steps=10 \\
        --variant lowgain:solver.damping=0.01

Each variant is ``NAME:SETTING=VALUE,...`` (an empty list: the defaults).  A setting is a
config key (``solver.steps``, ``solver.damping``, ``solver.strategies``, any ``section.key``;
the value in TOML syntax, as ``run_corpus.py --set``), checked against the config's sections
and, for the fixed tables, their keys before any case runs.  The solver's tuning values
(``tensionfield.solution.settings.NewtonSettings``) are not config keys: a study of one
derives the problem's settings with ``attrs.evolve`` in a script of its own.  Values are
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
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import run_corpus  # noqa: E402

#: the per-step solve count the robustness issue aims at
STEP_TARGET = 25
def _schemas() -> dict:
    """The config's sections, and the schema of each whose keys are fixed (the component
    tables' keys depend on their type)."""
    from tensionfield.problem import config

    fixed = {"solver": config.SOLVER_SCHEMA, "analysis": config.ANALYSIS_SCHEMA,
             "boundary": config.BOUNDARY_SCHEMA, "load": config.LOAD_SCHEMA,
             "output": config.OUTPUT_SCHEMA, "units": config.UNITS_SCHEMA,
             "wrinkling": config.WRINKLING_SCHEMA}
    return {section: fixed.get(section) for section in config.SECTIONS}


def parse_variant(text: str) -> tuple[str, list[str]]:
    """``NAME:a.b=1,c.d=2`` -> (name, config overrides); a key that is not ``section.key``
    of the config is refused, naming the nearest."""
    from tensionfield.problem.schema import unknown_key_message

    name, _, settings = text.partition(":")
    if not name:
        raise SystemExit(f"compare_variants: a variant needs a name before ':', got {text!r}")
    schemas = _schemas()
    overrides = []
    for item in filter(None, (s.strip() for s in settings.split(","))):
        key, sep, _ = item.partition("=")
        if not sep:
            raise SystemExit(f"compare_variants: {item!r} in variant {name!r} is not KEY=VALUE")
        section, _, field = key.strip().partition(".")
        if section not in schemas or not field:
            raise SystemExit(f"compare_variants: {key!r} in variant {name!r} is not a config "
                             f"key: {unknown_key_message(section, list(schemas), '')}")
        schema = schemas[section]
        if schema is not None and field.split(".")[0] not in schema.names():
            raise SystemExit(f"compare_variants: {key!r} in variant {name!r} is not a config "
                             f"key: {unknown_key_message(field, schema.names(), section)}")
        overrides.append(item)
    return name, overrides


def run(path: Path, basis: str, wrinkling: str, quick: bool, overrides) -> dict:
    import numpy as np

    from tensionfield.errors import SolverError, TensionfieldError
    from tensionfield.problem.config import load_config
    from tensionfield.solution.records import IncrementFailed
    from tensionfield.solution.solver import build_problem, solve

    start = time.perf_counter()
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
                     "not_kept": 0, "wall": 0.0} for name, _ in variants}
    for stem in chosen:
        for basis in bases:
            for wrinkling in models:
                cells = []
                for name, overrides in variants:
                    r = run(problems[stem], basis, wrinkling, args.quick, overrides)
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
