"""Benchmark: the annulus under hub torsion (the paper's example 4) with ERKM and with FEM P1.

The Miyamura annulus (a = 50 mm, b = 300 mm, E·D = 1002.6 N/mm, ν = 0.267), hub rotated 0.92°
in 5 equal steps, finite kinematics, slack-extended wrinkling, solved to the default tolerances
(relative residual 1e-10 and energy 1e-10), otherwise the solver defaults.  ERKM as the paper
and ``studies/paper_examples/annulus_hub_torsion.toml``: degree 3 (cubic B-spline kernels),
support 1.2 a_min, the paper's plain 3-point Gauss rule per background triangle (no vci: with
it the hub and rim torques differ by 1.8 %, the reactions miss the load), multiplier field on
the edges (weak-lagrange; collocation puts the torque 5 % high).  FEM (interpolating)
enforces the conditions exactly at its nodes.

Prints per run: nodes, unknowns (dofs + multipliers), wall time, Newton iterations (linear
solves) per step and how many of them factorised the tangent, peak memory (RSS of the run's own
process), the time split (approximant, shape functions, assembly, constitutive = state
evaluation, solve = factorisations + LU/GMRES solves), the hub torque and its error against a
reference: the three-grid Richardson extrapolation of FEM P1 at h, h/2, h/4 with the observed
order (the finite rotation departs from the small-rotation formula, so the reference is a
converged solution of the same relaxed model); FEM P2 at h and h/2 converges from below and
brackets it.  Then FEM P1 runs at the spacing predicted (from its fitted error law C h^p) to
give ERKM's torque error, or the reference's own uncertainty if ERKM's error is below it, when
that spacing is within reach (h/8); otherwise the prediction and the measured costs are printed.

    OMP_NUM_THREADS=1 python studies/benchmarks/annulus_torsion.py [--erkm-spacing 7.4]
        [--reference-spacing 10] [--steps 5]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time


def config(approximant, spacing, steps):
    return {
        "geometry": {"kind": "annulus", "inner_radius": 50.0, "outer_radius": 300.0},
        "nodes": {"spacing": spacing, "layout": "grid"},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": 1002.6, "poisson_ratio": 0.267,
                     "thickness": 1.0},
        "wrinkling": {"type": "slack-extended"},
        "analysis": {"kinematics": "finite"},
        "integration": {"type": "gauss", "points": 3},
        "boundary": {"method": "weak-lagrange",
                     "fixed": [{"name": "rim", "on": {"boundary": "outer"}}],
                     "rotation": [{"name": "hub", "on": {"boundary": "inner"},
                                   "angle_deg": 0.92, "center": [0.0, 0.0]}]},
        "solver": {"steps": steps},
    }


APPROXIMANTS = {
    "erkm": {"type": "erkm", "degree": 3, "support": 1.2},
    "fem1": {"type": "fem", "order": 1},
    "fem2": {"type": "fem", "order": 2},
}


def one(kind: str, spacing: float, steps: int) -> dict:
    from tensionfield.output.results import to_dataset
    from tensionfield.problem.config import load_config
    from tensionfield.solution.solver import build_problem, solve

    start = time.perf_counter()
    problem = build_problem(load_config(config(APPROXIMANTS[kind], spacing, steps)))
    solution = solve(problem)
    wall = time.perf_counter() - start
    ds = to_dataset(solution)
    moment = ds.reaction_moment.isel(step=-1)
    return {"kind": kind, "spacing": spacing, "nodes": problem.discretisation.n_nodes,
            "unknowns": 2 * problem.approximant.n_dofs + problem.constraints.n_rows,
            "wall_s": wall, "iterations": [int(s.iterations) for s in solution.steps],
            "factorisations": [int(s.factorisations) for s in solution.steps],
            "torque": float(moment.sel(constraint="hub")),
            "rim_torque": float(moment.sel(constraint="rim")),
            "wrinkled": float(ds.area_fraction.isel(step=-1).sel(membrane_state="wrinkled")),
            "split": {k: round(v, 2) for k, v in solution.timings.items()},
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def run(kind, spacing, steps):
    out = subprocess.run([sys.executable, __file__, "--one", kind, str(spacing), str(steps)],
                         check=False, capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(out.stderr)
    return json.loads(out.stdout)


def show(r, reference=None):
    err = "" if reference is None else f" error {r['torque'] / reference - 1:+.3%}"
    print(f"{r['kind']:<5} h={r['spacing']:<7.4g} nodes {r['nodes']:>6} unknowns {r['unknowns']:>6}"
          f"  {r['wall_s']:7.1f} s  iterations {r['iterations']} (factorised "
          f"{r['factorisations']})  peak {r['peak_rss_mb']:.0f} MB\n      torque hub "
          f"{r['torque']:.1f} / rim {r['rim_torque']:.1f} N mm{err}  wrinkled "
          f"{r['wrinkled']:.3f}\n      split {r['split']}", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--erkm-spacing", type=float, default=7.4)
    parser.add_argument("--reference-spacing", type=float, default=10.0,
                        help="coarsest of the three P1 spacings h, h/2, h/4 of the reference")
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--no-p2", action="store_true", help="skip the P2 bracket runs")
    parser.add_argument("--one", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one[0], float(args.one[1]), int(args.one[2]))))
        return
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores, "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}", flush=True)
    h = args.reference_spacing
    fine = [run("fem1", h / 2**k, args.steps) for k in range(3)]
    m1, m2, m3 = (r["torque"] for r in fine)
    order = math.log2((m1 - m2) / (m2 - m3))
    reference = m3 + (m3 - m2) / (2**order - 1)
    # the extrapolation's own uncertainty: against the order-2 (superconvergent) extrapolation
    spread = abs(reference - (m3 + (m3 - m2) / 3.0))
    print(f"reference torque {reference:.1f} N mm: Richardson of FEM P1 at h = {h:g}, {h / 2:g}, "
          f"{h / 4:g} with the observed order {order:.2f} (order 2 would give "
          f"{m3 + (m3 - m2) / 3.0:.1f}: uncertainty ~{spread / reference:.2%})")
    for r in fine:
        show(r, reference)
    if not args.no_p2:
        for r in (run("fem2", h, args.steps), run("fem2", h / 2, args.steps)):
            show(r, reference)
        print(f"P2 converges from below, P1 from above: the torque lies in "
              f"[{r['torque']:.1f}, {m3:.1f}] N mm")
    erkm = run("erkm", args.erkm_spacing, args.steps)
    show(erkm, reference)
    target = abs(erkm["torque"] / reference - 1)
    # P1 error law C h^p through the two finest reference runs
    e2, e3 = (abs(r["torque"] / reference - 1) for r in fine[1:])
    rate = math.log(e2 / e3) / math.log(2.0)
    resolvable = max(target, spread / reference)
    spacing = fine[2]["spacing"] * (resolvable / e3) ** (1.0 / rate)
    nodes = fine[2]["nodes"] * (fine[2]["spacing"] / spacing) ** 2
    print(f"ERKM torque error {target:.3%} (resolvable against this reference: "
          f"{spread / reference:.2%}); P1 error ~ h^{rate:.2f} reaches {resolvable:.2%} at "
          f"h = {spacing:.3g} mm (~{nodes:.0f} nodes)")
    if spacing >= 0.5 * fine[2]["spacing"]:
        show(run("fem1", spacing, args.steps), reference)
    else:
        print(f"(not run: P1 at h = {fine[2]['spacing']:g} mm, {fine[2]['nodes']} nodes, took "
              f"{fine[2]['wall_s']:.0f} s for an error of {e3:.2%}; ERKM at "
              f"{erkm['nodes']} nodes took {erkm['wall_s']:.0f} s for {target:.3%})")
    print(f"load average {os.getloadavg()[0]:.2f}", flush=True)


if __name__ == "__main__":
    main()
