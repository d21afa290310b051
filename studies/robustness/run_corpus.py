"""Run the robustness corpus: every problem x approximant x wrinkle model at the solver defaults.

Each case runs in its own subprocess with a wall-time limit (a case over it counts as failed,
"timeout"); its record (status, message, load factor reached, Newton iterations per step, wall
time, reaction balance, area fractions, and the ``provenance`` stamp of
``studies/provenance.py``: commit, date, machine, versions) is written to
``results/<mode>/<case>.json``, and the
table of all records replaces the one between the markers in ``README.md``::

    python studies/robustness/run_corpus.py                 # the full grid (120 cases)
    python studies/robustness/run_corpus.py --quick         # coarse meshes: a smoke test
    python studies/robustness/run_corpus.py --problems 01,hub_torsion --bases P1,ERKM

Finished cases are kept: running the same command again runs only the missing ones
(``--rerun`` runs them all again).  ``--source DIR`` runs another source tree (a checkout or a
``git archive`` export holding ``core/`` and ``plugins/``) instead of the installed one.  A grid
run in parts (``--bases P1,P2``, then ``--bases MLS``) keeps each part's time in ``run.json``;
``--table-only`` writes the tables from the records there are.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from provenance import provenance  # noqa: E402  (studies/provenance.py: the record's stamp)

PROBLEMS_DIR = HERE / "problems"
APPROXIMANTS = {
    "P1": {"type": "fem", "order": 1},
    "P2": {"type": "fem", "order": 2},
    "MLS": {"type": "mls"},
    "RKPM": {"type": "rkpm"},
    "ERKM": {"type": "erkm"},
}
WRINKLING = ("slack-extended", "roddeman")
QUICK_COARSENING = 3.0          # --quick: node spacing times this (a ninth of the nodes; 3 keeps
                                # the point supports of 05 on nodes)
WORKERS_NOTE = ""
TABLE_BEGIN, TABLE_END = "<!-- corpus-table:begin -->", "<!-- corpus-table:end -->"


def problem_files() -> list[Path]:
    return sorted(PROBLEMS_DIR.glob("*.toml"))


def apply_overrides(raw: dict, overrides: list[str]) -> None:
    """``section.key=value`` (the value in TOML syntax) into the raw config, in place."""
    for item in overrides:
        key, _, value = item.partition("=")
        *sections, name = key.strip().split(".")
        table = raw
        for section in sections:
            table = table.setdefault(section, {})
        table[name] = tomllib.loads(f"v = {value.strip()}")["v"]


def case_config(path: Path, basis: str, wrinkling: str, quick: bool,
                boundary: str | None = None, overrides: list[str] = ()) -> dict:
    """The problem's config with the approximant and the wrinkle model of the case (and, if
    given, a boundary method instead of the basis' default, and ``--set`` overrides)."""
    raw = tomllib.loads(path.read_text())
    raw["approximant"] = dict(APPROXIMANTS[basis])
    raw["wrinkling"] = {"type": wrinkling}
    if boundary is not None:
        raw.setdefault("boundary", {})["method"] = boundary
    raw.pop("output", None)
    if quick:
        raw["nodes"]["spacing"] *= QUICK_COARSENING
    apply_overrides(raw, list(overrides))
    return raw


# -- one case, in its own process ---------------------------------------------------------------

def run_case(path: Path, basis: str, wrinkling: str, quick: bool,
             boundary: str | None = None, overrides: list[str] = ()) -> dict:
    import numpy as np

    from tensionfield.problem.config import load_config
    from tensionfield.errors import SolverError
    from tensionfield.output.results import folded
    from tensionfield.physics.constitutive import TAUT
    from tensionfield.solution.determinacy import determinacy
    from tensionfield.solution.newton import IncrementFailed
    from tensionfield.solution.progress import state_fractions
    from tensionfield.solution.solver import (Solution, build_problem, constraint_reactions,
                                              equilibrium_balance, solve)

    record = {"problem": path.stem, "basis": basis, "wrinkling": wrinkling}
    start = time.perf_counter()
    problem = build_problem(load_config(case_config(path, basis, wrinkling, quick, boundary,
                                                    overrides), base_dir=path.parent))
    record["nodes"] = int(problem.discretisation.nodes.shape[0])
    record["dofs"] = int(2 * problem.approximant.n_dofs)
    try:
        solution = solve(problem)
        steps, status, message = solution.steps, "converged", ""
        # the regularisation estimate of a regularised run (issue 28, item 4): its cost is in
        # "wall", and apart here, so that the solve's own cost can be compared
        record["regularisation_check"] = float(solution.timings.get("regularisation_check",
                                                                    0.0))
        effect = getattr(solution, "regularisation", None)   # (older trees have none)
        if effect is not None:
            record["regularisation_change"] = effect.relative_change
            record["regularisation_displacement_change"] = getattr(
                effect, "displacement_change", None)
    except IncrementFailed as exc:
        steps, status, message = exc.steps, "failed", str(exc)
    except (SolverError, ArithmeticError, FloatingPointError, np.linalg.LinAlgError) as exc:
        steps, status, message = (), "failed", f"{type(exc).__name__}: {exc}"
    record["wall"] = time.perf_counter() - start
    record.update(status=status, message=message, steps=len(steps),
                  load_factor=steps[-1].load_factor if steps else 0.0,
                  iterations=[int(s.iterations) for s in steps],
                  cutbacks=[int(s.cutbacks) for s in steps])
    if steps:
        step = steps[-1]
        solution = Solution(problem, tuple(steps), {})
        force, _ = constraint_reactions(solution, step)
        imbalance, scale = equilibrium_balance(solution, step)      # as tests/conftest.py
        record["imbalance"] = imbalance
        record["balance"] = imbalance / scale
        record["reaction_sum_abs"] = float(np.abs(force).sum())
        record["area_fraction"] = list(state_fractions(problem.rule, step))
        nodal = np.abs(problem.node_shape.interpolate(step.coefficients))
        record["max_displacement"] = float(nodal.max())
        # the nodes whose displacement the answer does not determine (flat directions of the
        # exact relaxed energy), and the largest displacement of the others: what two runs of
        # one case must agree on
        determined = determinacy(problem, step).determined
        record["undetermined_nodes"] = int(np.count_nonzero(~determined))
        # the integration points the answer folds over (det F <= 0), and how many are taut
        turned = folded(problem, step)
        record["folded_points"] = int(np.count_nonzero(turned))
        state = step.response.fields.get("state")
        if record["folded_points"] and state is not None:
            record["folded_taut_points"] = int(np.count_nonzero(
                turned & (np.asarray(state.values) == TAUT)))
        record["max_determined_displacement"] = float(nodal[determined].max(initial=0.0))
        record["residual_stiffness"] = [float(s.residual_stiffness) for s in steps]
        record["residual_energy"] = [s.residual_energy for s in steps]
        # where each step's solves went (newton.SOLVER_STAGES), and those of failed attempts
        record["solves_by_stage"] = [s.solves_by_stage() for s in steps]
        record["failed_solves"] = [int(s.failed_solves) for s in steps]
        # the solves of each converged increment (the adaptive stepping's steps), per step
        record["increment_solves"] = [[int(k) for k in s.increment_solves] for s in steps]
        record["rescued"] = [any(a.stage in ("continuation", "fallback") for a in s.attempts)
                             for s in steps]
        record["notes"] = [s.note for s in steps if s.note]
    return record


def worker_main(args) -> None:
    path = PROBLEMS_DIR / f"{args.case[0]}.toml"
    try:
        record = run_case(path, args.case[1], args.case[2], args.quick, args.boundary,
                          args.set)
    except Exception as exc:          # an error building the case: record it, never hide it
        record = {"problem": path.stem, "basis": args.case[1], "wrinkling": args.case[2],
                  "status": "error", "message": f"{type(exc).__name__}: {exc}", "steps": 0,
                  "load_factor": 0.0, "iterations": [], "wall": float("nan")}
    record["provenance"] = provenance()      # the code this process imported, this machine
    write_whole(Path(args.json), json.dumps(record, indent=1))


# -- the grid ---------------------------------------------------------------------------------

def source_path(source: Path | None) -> str | None:
    """A directory of links naming ``source``'s packages as installed (for PYTHONPATH)."""
    if source is None:
        return None
    links = Path(tempfile.mkdtemp(prefix="tensionfield_source_"))
    (links / "tensionfield").symlink_to(source.resolve() / "core")
    # every built-in plugin package of that tree (a baseline may have fewer or other ones)
    for package in sorted((source.resolve() / "plugins").glob("*/__init__.py")):
        name = package.parent.name
        (links / f"tensionfield_{name}").symlink_to(package.parent)
    return str(links)


def launch(case, out: Path, quick: bool, timeout: float, pythonpath: str | None,
           boundary: str | None = None, overrides: list[str] = (),
           source: Path | None = None, python: str | None = None) -> dict:
    """Run one case in its own process; a case that times out or dies is recorded here,
    stamped with the provenance of the code it ran (``source``'s ``core/``, else the package
    installed).  ``python``: the interpreter to run it with (a baseline installed in a venv of
    its own, whose entry points are its own), else this one."""
    problem, basis, wrinkling = case
    stamp = provenance(None if source is None else source / "core")
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMBA_NUM_THREADS"):
        env[var] = "1"                 # one core per case; the cases run side by side
    if pythonpath:
        env["PYTHONPATH"] = pythonpath + os.pathsep + env.get("PYTHONPATH", "")
    command = [python or sys.executable, str(Path(__file__).resolve()), "--case", problem, basis,
               wrinkling, "--json", str(out)] + (["--quick"] if quick else []) \
        + (["--boundary", boundary] if boundary else []) \
        + [arg for item in overrides for arg in ("--set", item)]
    start = time.perf_counter()
    try:
        proc = subprocess.run(command, env=env, capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        record = {"problem": problem, "basis": basis, "wrinkling": wrinkling,
                  "status": "timeout", "message": f"over {timeout:.0f} s", "steps": 0,
                  "load_factor": float("nan"), "iterations": [], "wall": timeout,
                  "provenance": stamp}
        write_whole(out, json.dumps(record, indent=1))
        return record
    if proc.returncode != 0 or not out.exists():
        tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        record = {"problem": problem, "basis": basis, "wrinkling": wrinkling,
                  "status": "error", "message": f"exit {proc.returncode}: {tail}", "steps": 0,
                  "load_factor": 0.0, "iterations": [], "wall": time.perf_counter() - start,
                  "provenance": stamp}
        write_whole(out, json.dumps(record, indent=1))
        return record
    return json.loads(out.read_text())


def abbreviate(message: str) -> str:
    """The gist of a failure message, short enough for a table cell (of a regularised run:
    its own failure, marked)."""
    regularised = "; the regularised run failed too: "
    prefix = ""
    if regularised in message:
        message, prefix = message.split(regularised, 1)[1], "regularised, "
    m = message.split("; use more load steps")[0]
    m = re.sub(r"Newton diverged at load factor ([\d.e+-]+) \(from ([\d.e+-]+), after (\d+) "
               r"cut-backs\): ", r"λ \1 (from \2, \3 cut-backs): ", m)
    m = re.sub(r"no convergence within (\d+) iterations", r"no convergence in \1 it.", m)
    m = re.sub(r"relative residual", "res.", m)
    m = re.sub(r"(\d\.\d)\d+e", r"\1e", m)
    return (prefix + m).replace("|", "/")[:110]


def fmt(x, spec=".2g"):
    return "–" if x is None or x != x else format(x, spec)


def reached(record: dict) -> float:
    """The load factor reached: the last converged step's, or, for a failed step, the last
    converged sub-increment's (the "from" of the failure message)."""
    value = record.get("load_factor", float("nan"))
    m = re.search(r"\(from ([\d.e+-]+),", record.get("message", ""))
    return max(value, float(m.group(1))) if m and value == value else value


def neo_hookean(record: dict) -> bool:
    """Whether the regularised run that converged kept the neo-Hookean share (the solver's last
    resort until 2026-12-24, or configured), from the steps' ``residual_energy`` (in a record
    written before it was kept: from the first step's note)."""
    if "residual_energy" in record:
        return "neo-hookean" in record["residual_energy"]
    return "neo-Hookean residual energy" in " ".join(record.get("notes") or [])


def abandoned(record: dict) -> int | None:
    """The linear solves a regularised case spent on its abandoned exact attempt, from the
    first step's note ("... N Newton corrections spent on it" or "(N spent on it)"), or None."""
    found = re.search(r"(\d+) (?:Newton corrections )?spent on it",
                      " ".join(record.get("notes") or []))
    return int(found.group(1)) if found else None


def table(records: list[dict]) -> str:
    lines = ["| problem | basis | wrinkling | nodes | result | λ reached | it./step med / max "
             "| wall s | balance | taut / wrinkled / slack |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        it = r.get("iterations") or []
        iters = f"{statistics.median(it):g} / {max(it)}" if it else "–"
        eps = max(r.get("residual_stiffness") or [0.0])
        result = ("converged" + (f", eps {eps:g}" if eps else "")
                  + (" (neo-Hookean)" if neo_hookean(r) else "")
                  if r["status"] == "converged" else
                  f"**{r['status']}**: {abbreviate(r.get('message', ''))}")
        af = r.get("area_fraction")
        areas = " / ".join(f"{a:.2f}" for a in af) if af else "–"
        lines.append(f"| {r['problem']} | {r['basis']} | {r['wrinkling']} | "
                     f"{r.get('nodes', '–')} | {result} | {fmt(reached(r), '.3g')} | "
                     f"{iters} | {fmt(r.get('wall'), '.1f')} | {fmt(r.get('balance'), '.1e')} | "
                     f"{areas} |")
    return "\n".join(lines)


def stages(records: list[dict]) -> str:
    """Where the converged cases' solves went (their records' ``solves_by_stage`` and
    ``failed_solves``; records written before they were kept are left out), and how many of
    the steps above 25 solves needed the continuation or the fallback (``rescued``)."""
    kept = [r for r in records if "solves_by_stage" in r]
    if not kept:
        return ""
    totals: dict[str, int] = {}
    for r in kept:
        for step in r["solves_by_stage"]:
            for stage, n in step.items():
                totals[stage] = totals.get(stage, 0) + n
    failed = sum(sum(r["failed_solves"]) for r in kept)
    all_solves = sum(totals.values())
    if not all_solves:
        return ""
    hard = [rescued for r in kept
            for rescued, n in zip(r.get("rescued") or [False] * len(r["iterations"]),
                                  r["iterations"]) if n > 25]
    shares = ", ".join(f"{stage} {n / all_solves:.0%}" for stage, n in totals.items())
    text = (f"  Where the solves of the {len(kept)} converged cases went: {shares} (by the "
            f"stage of the Newton solve); {failed / all_solves:.0%} in attempts that failed.")
    if hard:
        text += (f"  Of the {len(hard)} steps above 25 solves, {sum(hard)} needed the "
                 f"continuation or the fallback.")
    return text


def provenance_note(records: list[dict]) -> str:
    """Which code made the records: each commit with its count, date range and machine (the
    records' ``provenance`` stamps), and how many records predate the stamp."""
    by_commit: dict[str, list[dict]] = {}
    for r in records:
        stamp = r.get("provenance")
        if stamp:
            key = stamp["commit"][:12] + ("" if stamp["working_tree"] == "clean"
                                          else f" ({stamp['working_tree']})")
            by_commit.setdefault(key, []).append(stamp)
    parts = []
    for commit, stamps in sorted(by_commit.items(), key=lambda item: -len(item[1])):
        dates = sorted(s["date"][:10] for s in stamps)
        machines = sorted({(s["machine"]["cores"], round((s["machine"]["memory_bytes"] or 0)
                                                         / 2**30)) for s in stamps})
        when = dates[0] if dates[0] == dates[-1] else f"{dates[0]} to {dates[-1]}"
        where = ", ".join(f"{cores} cores, {gib} GiB" for cores, gib in machines)
        plural = "s" if len(stamps) != 1 else ""
        parts.append(f"commit {commit}: {len(stamps)} record{plural}, {when}, {where}")
    unstamped = len(records) - sum(map(len, by_commit.values()))
    if unstamped:
        parts.append(f"{unstamped} record{'s' if unstamped != 1 else ''} without a stamp "
                     f"(made before it: the README says by which code)")
    return "  Provenance: " + "; ".join(parts) + "." if parts else ""


def summary(records: list[dict], wall: float | None) -> str:
    n = len(records)
    ok = [r for r in records if r["status"] == "converged"]
    by = {}
    for r in records:
        by.setdefault(r["status"], 0)
        by[r["status"]] += 1
    text = f"{len(ok)} of {n} cases converge (" + ", ".join(f"{k}: {v}" for k, v in
                                                              sorted(by.items())) + ")."
    for key, names in (("basis", list(APPROXIMANTS)), ("wrinkling", list(WRINKLING))):
        parts = []
        for name in names:
            sel = [r for r in records if r[key] == name]
            if sel:
                parts.append(f"{name} {sum(r['status'] == 'converged' for r in sel)}/{len(sel)}")
        text += f"  By {key}: " + ", ".join(parts) + "."
    regularised = [r for r in ok if max(r.get("residual_stiffness") or [0.0]) > 0.0]
    if regularised:
        text += (f"  Of the converged, {len(ok) - len(regularised)} with the exact energy and "
                 f"{len(regularised)} regularised (eps > 0, the solver's default where the exact "
                 f"energy fails), {sum(map(neo_hookean, regularised))} of them with the "
                 f"neo-Hookean share.")
    told = [r for r in ok if "undetermined_nodes" in r]
    free = [r for r in told if r["undetermined_nodes"]]
    if told:
        text += (f"  Of the {len(told)} converged cases whose records say it, {len(free)} end "
                 f"with nodes whose displacement the answer does not determine (a flat "
                 f"direction of the exact energy moves them, "
                 f"`tensionfield.solution.determinacy`)"
                 + (f": a median {statistics.median(r['undetermined_nodes'] for r in free):g} "
                    f"and at most {max(r['undetermined_nodes'] for r in free)} nodes, in "
                    f"{sum(max(r.get('residual_stiffness') or [0.0]) == 0.0 for r in free)} "
                    f"exact cases" if free else "") + ".")
    counted = [r for r in ok if "folded_points" in r]
    folded = [r for r in counted if r["folded_points"]]
    if counted:
        text += (f"  Of the {len(counted)} converged cases whose records say it, {len(folded)} "
                 f"end folded over at some integration points (det F <= 0)"
                 + (f": a median {statistics.median(r['folded_points'] for r in folded):g} "
                    f"and at most {max(r['folded_points'] for r in folded)} points, "
                    f"{sum(r.get('folded_taut_points', 0) for r in folded)} of them taut"
                    if folded else "") + ".")
    steps = [k for r in ok for k in r.get("iterations") or []]
    if steps:
        text += (f"  Solves per converged load step: median {statistics.median(steps):g}, "
                 f"{sum(k <= 8 for k in steps) / len(steps):.0%} at most 8, "
                 f"{sum(k <= 25 for k in steps) / len(steps):.0%} at most 25, largest "
                 f"{max(steps)} (a regularised case's steps only: the solves of its abandoned "
                 f"exact attempt are in its note).")
        per_increment = [k for r in ok for step in r.get("increment_solves") or []
                         for k in step]
        if per_increment:
            text += (f"  Per converged increment (the adaptive stepping's own steps, every "
                     f"attempt since the increment before included), in the "
                     f"{sum('increment_solves' in r for r in ok)} converged cases that record "
                     f"them: {len(per_increment)} increments, median "
                     f"{statistics.median(per_increment):g}, "
                     f"{sum(k <= 8 for k in per_increment) / len(per_increment):.0%} at most 8, "
                     f"{sum(k > 25 for k in per_increment)} above 25, largest "
                     f"{max(per_increment)}.")
        spent = [k for k in map(abandoned, regularised) if k is not None]
        if spent:
            text += (f"  The abandoned exact attempts of the regularised cases took a median "
                     f"{statistics.median(spent):g} and at most {max(spent)} solves each, "
                     f"before their regularised runs began.")
    text += stages(ok)
    text += provenance_note(records)
    total = sum(r["wall"] for r in records if r.get("wall") == r.get("wall"))
    text += f"  Sum of the case wall times: {total / 60:.1f} min"
    text += "." if wall is None else f"; elapsed ({WORKERS_NOTE}): {wall / 60:.1f} min summed over the logged runs."
    return text


def write_whole(path: Path, text: str) -> None:
    """``text`` into ``path`` whole or not at all (a table written while a part of the grid
    runs never reads half a record)."""
    partial = path.with_name(path.name + ".partial")
    partial.write_text(text)
    os.replace(partial, path)


def run_log(out_dir: Path, selection: str, elapsed: float, workers: int, timeout: float,
            launched: int, rerun: bool, stamp: dict | None = None) -> dict:
    """``run.json``: one entry per invocation that computed cases, keyed by its selection (a
    grid run in parts, e.g. ``--bases P1,P2`` then ``--bases MLS``, one after the other, keeps
    both times); a part run again without ``--rerun`` (its missing cases) adds to its entry; a
    ``--rerun`` of the whole grid starts the log afresh."""
    path = out_dir / "run.json"
    log = {} if (rerun and selection == "all") or not path.exists() \
        else json.loads(path.read_text())
    if "runs" not in log:               # the earlier format: one run, the whole grid
        log = {"runs": {"all": log}} if log else {"runs": {}}
    if launched:
        earlier = log["runs"].get(selection) if not rerun else None
        if earlier:
            elapsed += earlier["elapsed"]
            launched += earlier["launched"]
        log["runs"][selection] = {"elapsed": elapsed, "workers": workers, "timeout": timeout,
                                  "launched": launched,
                                  "finished": time.strftime("%Y-%m-%d %H:%M")}
        if stamp is not None:
            log["runs"][selection]["provenance"] = stamp
        write_whole(path, json.dumps(log, indent=1))
    return log


def write_readme(text: str) -> None:
    readme = HERE / "README.md"
    if not readme.exists():
        return
    body = readme.read_text()
    if TABLE_BEGIN in body and TABLE_END in body:
        head, rest = body.split(TABLE_BEGIN, 1)
        _, tail = rest.split(TABLE_END, 1)
        readme.write_text(f"{head}{TABLE_BEGIN}\n{text}\n{TABLE_END}{tail}")


def select(names: list[str], wanted: str | None) -> list[str]:
    if not wanted:
        return names
    keys = [w.strip() for w in wanted.split(",") if w.strip()]
    chosen = [n for n in names if any(n == k or n.startswith(k + "_") or k in n for k in keys)]
    if not chosen:
        raise SystemExit(f"no problem matches {wanted!r}; problems: {', '.join(names)}")
    return chosen


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse meshes (smoke test)")
    parser.add_argument("--problems", help="comma-separated problem names, prefixes or numbers")
    parser.add_argument("--bases", help=f"comma-separated subset of {','.join(APPROXIMANTS)}")
    parser.add_argument("--wrinkling", help=f"comma-separated subset of {','.join(WRINKLING)}")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds per case")
    parser.add_argument("--workers", type=int, default=2, help="cases run side by side")
    parser.add_argument("--rerun", action="store_true", help="rerun finished cases")
    parser.add_argument("--source", type=Path, help="source tree to run instead of the "
                        "installed package (holds core/ and plugins/)")
    parser.add_argument("--no-readme", action="store_true", help="leave README.md alone")
    parser.add_argument("--table-only", action="store_true", help="write the tables from the "
                        "records there are, computing none (a grid run in parts)")
    parser.add_argument("--boundary", help="boundary method for every case instead of each "
                        "basis' default (records go to results/<mode>-<method>/, the README "
                        "table is left alone)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="config override for every case, e.g. "
                        "wrinkling.residual_stiffness=1e-3 (needs --tag)")
    parser.add_argument("--tag", help="name of the records folder results/<mode>-<tag>/ for "
                        "a run with --set (the README table is left alone)")
    parser.add_argument("--case", nargs=3, help=argparse.SUPPRESS)
    parser.add_argument("--json", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.case:
        worker_main(args)
        return

    problems = select([p.stem for p in problem_files()], args.problems)
    bases = args.bases.split(",") if args.bases else list(APPROXIMANTS)
    wrinkling = args.wrinkling.split(",") if args.wrinkling else list(WRINKLING)
    unknown = [b for b in bases if b not in APPROXIMANTS] + \
        [w for w in wrinkling if w not in WRINKLING]
    if unknown:
        raise SystemExit(f"unknown basis or wrinkle model: {', '.join(unknown)}")
    if args.set and not args.tag:
        raise SystemExit("--set needs --tag (the records of a modified grid go to a folder of "
                         "their own)")
    mode = ("quick" if args.quick else "full") + (f"-{args.boundary}" if args.boundary else "") \
        + (f"-{args.tag}" if args.tag else "")
    out_dir = HERE / "results" / mode
    out_dir.mkdir(parents=True, exist_ok=True)
    cases = [(p, b, w) for p in problems for b in bases for w in wrinkling]
    pythonpath = source_path(args.source)
    start = time.perf_counter()
    done = [0]

    def one(case):
        out = out_dir / ("__".join(case) + ".json")
        if args.table_only:
            return json.loads(out.read_text()) if out.exists() else None
        if out.exists() and not args.rerun:
            record = json.loads(out.read_text())
        else:
            out.unlink(missing_ok=True)
            launched[0] += 1
            record = launch(case, out, args.quick, args.timeout, pythonpath, args.boundary,
                            args.set, args.source)
        done[0] += 1
        print(f"[{done[0]}/{len(cases)}] {' '.join(case)}: {record['status']} "
              f"(λ {fmt(reached(record), '.3g')}, {fmt(record.get('wall'), '.1f')} s)"
              f"{'' if record['status'] == 'converged' else ' ' + abbreviate(record['message'])}",
              flush=True)
        return record

    launched = [0]
    with ThreadPoolExecutor(max_workers=args.workers) as pool:
        records = list(pool.map(one, cases))
    wall = time.perf_counter() - start
    selection = " ".join(f"--{name} {','.join(sorted(value.split(',')))}" for name, value in
                         (("problems", args.problems), ("bases", args.bases),
                          ("wrinkling", args.wrinkling)) if value) or "all"
    runs = run_log(out_dir, selection, wall, args.workers, args.timeout, launched[0],
                   args.rerun and not args.table_only,
                   provenance(None if args.source is None else args.source / "core"))["runs"]
    if args.table_only:
        records = [r for r in records if r is not None]
    global WORKERS_NOTE
    WORKERS_NOTE = "; ".join(
        f"{name}: {run['workers']} cases side by side, {run['timeout']:.0f} s limit per case, "
        f"{run['launched']} cases computed, {run['elapsed'] / 60:.1f} min"
        for name, run in runs.items())
    wall = sum(run["elapsed"] for run in runs.values()) if runs else None
    text = summary(records, wall) + "\n\n" + table(records)
    (out_dir / "corpus.md").write_text(text + "\n")
    print("\n" + text)
    if not args.quick and not args.no_readme and not args.problems and not args.bases \
            and not args.boundary and not args.tag \
            and not args.wrinkling and len(records) == len(cases):
        write_readme(text)


if __name__ == "__main__":
    main()
