"""Compare two folders of corpus records case by case: what a config change does to the answers.

    python studies/robustness/compare_records.py results/quick results/quick-eps1e-3

For every case converged in both: the relative change of the largest displacement, of the largest
over the nodes both answers determine (records that say which: ``undetermined_nodes``, the
nodes a flat direction of the exact energy moves, ``tensionfield.solution.determinacy``), and of
the sum of the reaction magnitudes, and the solves per step of each.  Prints a Markdown table and the
statistics of the changes.  ``--exact-first``: only the cases the first folder solved with the
exact energy (eps 0: where the exact answer is known); ``--exclude PREFIX``: leave problems out
(the statistics are printed with and without them).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
#: a sum of reaction magnitudes below this (N) is round-off in every corpus problem
ROUND_OFF_FORCE = 1e-8


def records(folder: Path) -> dict:
    out = {}
    for path in sorted(folder.glob("*__*__*.json")):
        record = json.loads(path.read_text())
        out[(record["problem"], record["basis"], record["wrinkling"])] = record
    return out


def relative(a: float, b: float) -> float:
    scale = max(abs(a), abs(b))
    return abs(a - b) / scale if scale > 0 else 0.0


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    parser.add_argument("--exact-first", action="store_true",
                        help="only the cases the first folder solved with the exact energy")
    parser.add_argument("--exclude", action="append", default=[], metavar="PREFIX",
                        help="problems also summarised without (e.g. 12, the pure-slack one)")
    args = parser.parse_args(argv)
    first, second = (records(p if p.is_absolute() else HERE / p)
                     for p in (args.first, args.second))
    rows, disp, determined, react = [], [], [], []
    eps = lambda r: max(r.get("residual_stiffness") or [0.0])  # noqa: E731
    for key in sorted(set(first) & set(second)):
        a, b = first[key], second[key]
        if a["status"] != "converged" or b["status"] != "converged":
            continue
        if args.exact_first and eps(a) != 0.0:
            continue
        du = relative(a["max_displacement"], b["max_displacement"])
        # over the nodes whose displacement both answers determine (records that say so)
        key_d = "max_determined_displacement"
        dd = (relative(a[key_d], b[key_d]) if key_d in a and key_d in b else float("nan"))
        free = (f"{a['undetermined_nodes']} / {b['undetermined_nodes']}"
                if "undetermined_nodes" in a and "undetermined_nodes" in b else "–")
        # reactions at round-off in both (Nitsche conditions carry theirs outside the constraint
        # rows the records sum): no change to measure
        quiet = max(a["reaction_sum_abs"], b["reaction_sum_abs"]) < ROUND_OFF_FORCE
        dr = float("nan") if quiet else relative(a["reaction_sum_abs"], b["reaction_sum_abs"])
        disp.append((key[0], du))
        determined.append((key[0], dd))
        react.append((key[0], dr))
        rows.append(f"| {key[0]} | {key[1]} | {key[2]} | {eps(a):g} / {eps(b):g} | {du:.1e} "
                    f"| {'–' if dd != dd else f'{dd:.1e}'} | {free} "
                    f"| {'–' if dr != dr else f'{dr:.1e}'} | {np.median(a['iterations']):g} / "
                    f"{np.median(b['iterations']):g} |")
    print(f"{len(rows)} cases converged in both {args.first} and {args.second}"
          + (" (exact in the first)" if args.exact_first else "") + "\n")
    print("| problem | basis | wrinkling | eps | Δ max displacement | Δ at determined nodes "
          "| undetermined nodes | Δ reactions | solves/step median |")
    print("|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    print()
    for label, keep in [("all", lambda name: True)] + [
            (f"without {p}", lambda name, p=p: not name.startswith(p)) for p in args.exclude]:
        for what, pairs in (("displacement", disp),
                            ("displacement at determined nodes", determined),
                            ("reactions", react)):
            values = np.array([v for name, v in pairs if keep(name) and v == v])
            if values.size:
                print(f"{label}: {what} change over {values.size} cases: median "
                      f"{np.median(values):.1e}, 90 % below {np.quantile(values, 0.9):.1e}, "
                      f"largest {values.max():.2e}")


if __name__ == "__main__":
    main()
