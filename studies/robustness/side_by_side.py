"""Two or more source trees (or settings) of the solver side by side on the corpus, case by case.

    python studies/robustness/side_by_side.py --quick \\
        --variant old:/tmp/tf/old --variant new:. \\
        --variant new-tr:.:solver.globalisation="trust-region"

Each variant is ``NAME:SOURCE[:KEY=VALUE;...]``: a source tree holding ``core/`` and
``plugins/`` (an archive of the baseline commit, ``git archive``) and optional config
overrides (TOML values, as ``run_corpus.py --set``).  A tree with a ``.venv`` of its own (the
archive installed there, ``pip install .``) runs with that interpreter, so that its entry points
are its own; without one, its packages are put first on the path of this interpreter.  Its
commit is read from a ``COMMIT`` file in the tree where it is not a git checkout.  Every case of the grid is run with every
variant before the next case starts, each in its own process (``run_corpus.launch``), and the
order of the variants rotates from case to case, so that a change of machine load hits them
alike.  Records go to ``results/side-by-side-<mode>/<variant>/`` (one JSON per case, stamped
with the provenance of the code it ran); finished ones are kept, so an interrupted run resumes.

Prints per variant: cases converged, solved with the exact energy (no residual stiffness in any
step), the linear solves of the kept steps in all, the wall time in all (every process from build to
its record: a regularised run's failed exact attempt and the regularisation estimate included,
the estimate also apart;
a case that errs before solving counts none), the largest step's solves, the cases not
converged by kind; then, against the first variant, the cases lost (converged
or exact there, not here) and the largest relative difference of the answers of the cases solved
exactly by both: the largest displacement over the nodes both determine, and the sum of the
reaction magnitudes (the records' ``max_determined_displacement`` and ``reaction_sum_abs``; a
sum below ``compare_records.ROUND_OFF_FORCE`` in both is round-off, a difference of 0).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from run_corpus import (APPROXIMANTS, WRINKLING, launch, problem_files,  # noqa: E402
                        select, source_path)
from provenance import provenance  # noqa: E402
from compare_records import ROUND_OFF_FORCE  # noqa: E402


def parse_variant(text: str) -> tuple[str, Path, list[str]]:
    name, _, rest = text.partition(":")
    source, _, settings = rest.partition(":")
    if not name or not source:
        raise SystemExit(f"--variant {text!r}: give NAME:SOURCE[:KEY=VALUE;...]")
    path = Path(source).resolve()
    if not (path / "core").is_dir():
        raise SystemExit(f"--variant {text!r}: {path} holds no core/ folder")
    return name, path, [s for s in settings.split(";") if s]


def exact(record: dict) -> bool:
    return record.get("status") == "converged" and \
        max(record.get("residual_stiffness") or [0.0]) == 0.0


def solves(record: dict) -> int:
    return int(sum(record.get("iterations") or []))


def relative(a, b, floor: float = 0.0) -> float:
    """``|a - b| / max(|a|, |b|)``; 0 where both are at most ``floor`` (round-off)."""
    if a is None or b is None:
        return float("nan")
    if max(abs(a), abs(b)) <= floor:
        return 0.0
    scale = max(abs(a), abs(b))
    return abs(a - b) / scale if scale > 0 else 0.0


def summary(variants, records: dict, cases) -> str:
    lines = ["| variant | cases | converged | exact | solves | wall (s) | of it, regularisation "
             "estimate (s) | largest step | not converged |", "|---|---|---|---|---|---|---|---|---|"]
    for name, _, _ in variants:
        rs = [records[name][c] for c in cases if c in records[name]]
        ok = [r for r in rs if r.get("status") == "converged"]
        largest = max((max(r["iterations"]) for r in ok if r.get("iterations")), default=0)
        wall = sum(r["wall"] for r in rs if r.get("wall") == r.get("wall"))
        # records made before the estimate was timed apart have no "regularisation_check"
        check = sum(r.get("regularisation_check", 0.0) for r in ok)
        others = {}
        for r in rs:
            if r.get("status") != "converged":
                others[r.get("status")] = others.get(r.get("status"), 0) + 1
        lines.append(f"| {name} | {len(rs)} | {len(ok)} | {sum(map(exact, rs))} | "
                     f"{sum(solves(r) for r in ok)} | {wall:.0f} | {check:.0f} | {largest} | "
                     f"{', '.join(f'{n} {k}' for k, n in others.items()) or '-'} |")
    base = variants[0][0]
    for name, _, _ in variants[1:]:
        both = [c for c in cases if c in records[base] and c in records[name]]
        lost = [c for c in both if records[base][c].get("status") == "converged"
                and records[name][c].get("status") != "converged"]
        lost_exact = [c for c in both if exact(records[base][c]) and not exact(records[name][c])]
        gained = [c for c in both if records[base][c].get("status") != "converged"
                  and records[name][c].get("status") == "converged"]
        gained_exact = [c for c in both if not exact(records[base][c]) and exact(records[name][c])]
        common = [c for c in both if exact(records[base][c]) and exact(records[name][c])]
        floors = {"max_determined_displacement": 0.0, "reaction_sum_abs": ROUND_OFF_FORCE}
        worst = {key: max((relative(records[base][c].get(key), records[name][c].get(key),
                                    floor) for c in common), default=float("nan"))
                 for key, floor in floors.items()}
        lines.append("")
        lines.append(f"{name} against {base}: {len(lost)} converged cases lost "
                     f"{['__'.join(c) for c in lost]}, {len(lost_exact)} exact cases lost "
                     f"{['__'.join(c) for c in lost_exact]}, {len(gained)} converged cases "
                     f"gained, {len(gained_exact)} exact cases gained "
                     f"{['__'.join(c) for c in gained_exact]}; over the "
                     f"{len(common)} cases exact in both the largest relative difference of the "
                     f"largest determined displacement is {worst['max_determined_displacement']:.2e},"
                     f" of the reaction sum {worst['reaction_sum_abs']:.2e}")
        over = [("__".join(c), relative(records[base][c].get("reaction_sum_abs"),
                                        records[name][c].get("reaction_sum_abs"),
                                        ROUND_OFF_FORCE))
                for c in common]
        over = [(c, d) for c, d in over if d > 1e-8]
        if over:
            lines.append(f"  reactions differing by more than 1e-8: {over}")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", action="append", required=True,
                        help="NAME:SOURCE[:KEY=VALUE;...] (at least two; the first is the "
                        "baseline)")
    parser.add_argument("--quick", action="store_true", help="coarse meshes")
    parser.add_argument("--problems", help="comma-separated problem names, prefixes or numbers")
    parser.add_argument("--bases", help=f"comma-separated subset of {','.join(APPROXIMANTS)}")
    parser.add_argument("--wrinkling", help=f"comma-separated subset of {','.join(WRINKLING)}")
    parser.add_argument("--cases", type=Path, help="a file of case names "
                        "(PROBLEM__BASIS__WRINKLING, one a line): only those of the grid")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per case")
    parser.add_argument("--workers", type=int, default=1, help="processes side by side")
    parser.add_argument("--table-only", action="store_true", help="print the tables of the "
                        "records there are, computing none")
    args = parser.parse_args(argv)
    variants = [parse_variant(v) for v in args.variant]
    pythons = {name: (str(source / ".venv" / "bin" / "python")
                      if (source / ".venv" / "bin" / "python").exists() else None)
               for name, source, _ in variants}
    paths = {name: None if pythons[name] else source_path(source)
             for name, source, _ in variants}
    if len(variants) < 2 or len({v[0] for v in variants}) != len(variants):
        raise SystemExit("give at least two --variant with distinct names")
    problems = select([p.stem for p in problem_files()], args.problems)
    bases = args.bases.split(",") if args.bases else list(APPROXIMANTS)
    wrinkling = args.wrinkling.split(",") if args.wrinkling else list(WRINKLING)
    cases = [(p, b, w) for p in problems for b in bases for w in wrinkling]
    if args.cases:
        wanted = {line.strip() for line in args.cases.read_text().splitlines() if line.strip()}
        cases = [c for c in cases if "__".join(c) in wanted]
    out = HERE / "results" / f"side-by-side-{'quick' if args.quick else 'full'}"
    records: dict = {name: {} for name, _, _ in variants}
    jobs = []
    for i, case in enumerate(cases):
        for k in range(len(variants)):
            name, source, settings = variants[(i + k) % len(variants)]
            path = out / name / ("__".join(case) + ".json")
            if path.exists():
                records[name][case] = json.loads(path.read_text())
            elif not args.table_only:
                jobs.append((case, name, source, settings, path))
    start = time.perf_counter()

    def one(job):
        case, name, source, settings, path = job
        path.parent.mkdir(parents=True, exist_ok=True)
        record = launch(case, path, args.quick, args.timeout, paths[name],
                        overrides=settings, source=source, python=pythons[name])
        records[name][case] = record
        print(f"{'__'.join(case):55s} {name:10s} {record.get('status'):9s} "
              f"{solves(record):5d} solves {record.get('wall', 0.0):7.1f} s "
              f"{'exact' if exact(record) else ''}", flush=True)

    with ThreadPoolExecutor(max_workers=args.workers) as pool:
        list(pool.map(one, jobs))
    stamp = provenance(HERE.parent.parent / "core")
    print(f"\n{len(jobs)} runs in {time.perf_counter() - start:.0f} s; tables made by "
          f"{json.dumps(stamp)}\n")
    for name, source, settings in variants:
        commit = provenance(source / "core").get("commit", "unknown")
        if commit == "unknown" and (source / "COMMIT").exists():
            commit = (source / "COMMIT").read_text().strip()
        print(f"{name}: {source} {settings or ''} (commit {commit})")
    print()
    print(summary(variants, records, cases))


if __name__ == "__main__":
    main()
