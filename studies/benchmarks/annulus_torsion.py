"""Benchmark: the annulus under hub torsion (the paper's example 4) with ERKM and with FEM.

The Miyamura annulus (a = 50 mm, b = 300 mm, E·D = 1002.6 N/mm, ν = 0.267), hub rotated 0.92°,
finite kinematics, slack-extended wrinkling.  Prints, per run: nodes, wall time, Newton
iterations per step, peak memory (RSS), the time split (approximant, shape functions, assembly,
constitutive/state evaluation, solve), the hub torque and its error against a reference torque:
the first-order Richardson extrapolation 2 M(h/2) - M(h) of FEM P1 at the two finest spacings
(the finite rotation departs from the small-rotation formula, so the reference is a converged
solution of the same relaxed model; P2 references were too slow with SuperLU here).  FEM P1 is
refined until its torque error matches ERKM's, so accuracy per second is measured.

    python studies/benchmarks/annulus_torsion.py [--erkm-spacing 7.4] [--reference-spacing 5]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time


def config(approximant, spacing, extra=None):
    return {
        "geometry": {"kind": "annulus", "inner_radius": 50.0, "outer_radius": 300.0},
        "nodes": {"spacing": spacing},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": 1002.6, "poisson_ratio": 0.267},
        "wrinkling": {"type": "slack-extended"},
        "integration": {"type": "gauss", "points": 3, **(extra or {})},
        "boundary": {"fixed": [{"name": "rim", "on": {"boundary": "outer"}}],
                     "rotation": [{"name": "hub", "on": {"boundary": "inner"},
                                   "angle_deg": 0.92}]},
        "solver": {"steps": 1},
    }


def one(kind: str, spacing: float) -> dict:
    from tensionfield.config import load_config
    from tensionfield.results import to_dataset
    from tensionfield.solver import build_problem, solve

    approximant, extra = {
        "erkm": ({"type": "erkm", "degree": 2, "support": 2.0}, {"correction": "vci"}),
        "fem1": ({"type": "fem", "order": 1}, {}),
        "fem2": ({"type": "fem", "order": 2}, {}),
    }[kind]
    start = time.perf_counter()
    problem = build_problem(load_config(config(approximant, spacing, extra)))
    solution = solve(problem)
    wall = time.perf_counter() - start
    ds = to_dataset(solution)
    t = solution.timings
    return {"kind": kind, "spacing": spacing, "nodes": problem.discretisation.n_nodes,
            "wall_s": wall, "iterations": [int(s.iterations) for s in solution.steps],
            "torque": float(ds.reaction_moment.isel(step=-1).sel(constraint="hub")),
            "wrinkled": float(ds.area_fraction.isel(step=-1).sel(membrane_state="wrinkled")),
            "split": {k: round(v, 2) for k, v in t.items()},
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def run(kind, spacing):
    out = subprocess.run([sys.executable, __file__, "--one", kind, str(spacing)],
                         capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(out.stderr)
    return json.loads(out.stdout)


def show(r, reference=None):
    err = "" if reference is None else f" error {r['torque'] / reference - 1:+.4%}"
    print(f"{r['kind']:<5} h={r['spacing']:<6} nodes {r['nodes']:>6}  {r['wall_s']:7.1f} s  "
          f"iterations {r['iterations']}  peak {r['peak_rss_mb']:.0f} MB  torque "
          f"{r['torque']:.2f} N mm{err}  wrinkled {r['wrinkled']:.3f}\n      split {r['split']}",
          flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--erkm-spacing", type=float, default=7.4)
    parser.add_argument("--reference-spacing", type=float, default=5.0)
    parser.add_argument("--one", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], float(args.one[1]))))
        return
    fine = [run("fem1", 2 * args.reference_spacing), run("fem1", args.reference_spacing)]
    reference = 2 * fine[1]["torque"] - fine[0]["torque"]
    print(f"reference torque {reference:.2f} N mm (Richardson, FEM P1 h = "
          f"{2 * args.reference_spacing:g} and {args.reference_spacing:g})")
    for r in fine:
        show(r, reference)
    erkm = run("erkm", args.erkm_spacing)
    show(erkm, reference)
    target = abs(erkm["torque"] / reference - 1)
    spacing = 20.0
    while spacing > args.reference_spacing:
        fem = run("fem1", spacing)
        show(fem, reference)
        if abs(fem["torque"] / reference - 1) <= target:
            break
        spacing /= 1.5
    print(f"ERKM error {target:.4%}; the FEM P1 line with an error no larger is the last above "
          f"(if none, P1 needs a spacing below {args.reference_spacing:g})")


if __name__ == "__main__":
    main()
