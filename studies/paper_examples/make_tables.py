"""Print markdown tables from the summaries in results/*.json.

    python studies/paper_examples/make_tables.py defaults   # the runs at the defaults (README.md)
    python studies/paper_examples/make_tables.py            # run_all.sh's single runs

The single runs' summaries are not committed (their tables are in docs/decisions.md,
2026-12-12): run ``run_all.sh`` first, or take the last committed ones from the history
(``git checkout 0418f1c -- studies/paper_examples/results``).
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
MAIN = ["ex1_erkm_h50", "ex1_erkm_h25", "ex1_fem2_h12.5",
        "ex1_fem1_h12.5",
        "ex2_erkm_h50", "ex2_erkm_h25", "ex2_fem2_h12.5", "ex2_fem1_h12.5",
        "ex3_erkm_h25", "ex3_erkm_h12.5", "ex3_fem2_h10",
        "ex4_erkm_h20", "ex4_erkm_h10", "ex4_fem2_h7.5"]
#: the probe and reaction each example's table reports
KEY_PROBE = {"triangle_apex_load": "mid_height", "triangle_apex_displacement": "left_mid",
             "square_corner_loads": "centre", "annulus_hub_torsion": "r100"}


#: what each sensitivity run changed against its config (the exact overrides are in README.md)
WHAT = {
    "s_ex1_patch10_erkm_h50": "ex1, 10 mm apex patch (vertices ..(505,990),(495,990)), 10 N/mm",
    "s_ex1_patch10_erkm_h25": "ex1, 10 mm apex patch, h=25",
    "s_ex1_patch10_fem2_h10": "ex1, 10 mm apex patch, FEM P2 h=10",
    "s_ex3_chamfer10": "ex3, 10 mm chamfers (loads 7.07 N/mm on 14.1 mm)",
    "s_ex1_betacontinuous": "ex1, wrinkling beta-continuous",
    "s_ex1_lagrange": "ex1, boundary lagrange (collocation)",
    "s_ex1_line_search_on": "ex1, line search on",
    "s_ex1_vci": "ex1, integration vci",
    "s_ex2_lagrange": "ex2, boundary lagrange",
    "s_ex2_tol1e-8": "ex2, tolerance 1e-8 (600 iterations)",
    "s_ex2_uy_free": "ex2, apex u_y free (only u_x = 2 prescribed)",
    "s_ex2_uy_free_fem2": "ex2, apex u_y free, FEM P2 h=25",
    "s_ex3_lagrange": "ex3, boundary lagrange",
    "s_ex3_lagrange_h12.5": "ex3, boundary lagrange, h=12.5",
    "s_ex3_P15": "ex3, P = 15 N (tractions x0.15)",
    "s_ex3_support1.0": "ex3, support 1.0 a_min",
    "s_ex3_support2.0": "ex3, support 2.0 a_min",
    "s_ex3_support3.0": "ex3, support 3.0 a_min",
    "s_ex3_support4.0": "ex3, support 4.0 a_min",
    "s_ex3_vci": "ex3, integration vci",
    "s_ex4_lagrange": "ex4, boundary lagrange",
    "s_ex4_vci": "ex4, integration vci",
}
MAIN_FAILED = {"ex2_fem2_h12.5": "Newton fails: relative residual 1.9e-5 after 200 iterations "
                                "and 2 cut-backs (FEM P1 below instead)"}
FAILED = {"s_ex2_vci": "ex2, integration vci: Newton fails (relative residual 2e-3 after 200 "
                       "iterations and 2 cut-backs)"}


def load(tag):
    path = HERE / "results" / f"{tag}.json"
    return json.loads(path.read_text()) if path.is_file() and path.stat().st_size else None


def g(x, digits=3):
    return "—" if x is None else f"{x:.{digits}g}"


def label(d):
    a = d["approximant"]
    order = a.get("order") or (2 if any('"order": 2' in s for s in d["set"]) else 1)
    name = "ERKM p=3" if a["type"] == "erkm" else f"FEM P{order}"
    return f"{name}, h={d['spacing']:g}"


def reactions_text(d, rim: bool = False) -> str:
    """The reactions column: the hub torque against Mansfield for the annulus (and the rim's
    moment), else each constraint's force."""
    if d["config"] == "annulus_hub_torsion":
        text = f"hub torque {d['torque_hub']:.0f} ({d['torque_error']:+.1%} vs Mansfield)"
        return text + (f", rim {d['moments']['rim']:.0f}" if rim else "")
    return "; ".join(f"{k} ({v[0]:.3g}, {v[1]:.3g})" for k, v in d["reactions"].items())


def main_table():
    print("| run | nodes | wall s | Newton iterations per step | taut / wrinkled / slack | "
          "β1 max (points) | β1 max, r > 100 mm | β2 max (points) | nodal β2 min | "
          "probe u (mm) | reactions (N; N mm) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for tag in MAIN:
        d = load(tag)
        if d is None:
            print(f"| {tag} | {MAIN_FAILED.get(tag, 'not run')} |" + " |" * 9)
            continue
        f = d["fractions"]
        probe = KEY_PROBE[d["config"]]
        u = d["probes"][probe]
        reac = reactions_text(d, rim=True)
        print(f"| ex{tag[2]} {label(d)} | {d['nodes']} | {d['wall_s']:.0f} | "
              f"{', '.join(map(str, d['iterations']))} | "
              f"{f['taut']:.2f} / {f['wrinkled']:.2f} / {f['slack']:.3f} | "
              f"{g(d['beta1_max'])} at ({d['beta1_max_at'][0]:.0f}, {d['beta1_max_at'][1]:.0f}) | "
              f"{g(d['beta1_max_r>100'])} | {g(d['beta2_max'])} | {g(d['nodal_beta2_min'])} | "
              f"{probe} ({u[0]:.4g}, {u[1]:.4g}) | {reac} |")


def probes_table():
    print("| run | " + "probe displacements (mm) |")
    print("|---|---|")
    for tag in MAIN:
        d = load(tag)
        if d is None:
            continue
        text = "; ".join(f"{k} ({v[0]:.4g}, {v[1]:.4g})" for k, v in d["probes"].items())
        extra = ""
        if d["config"] == "triangle_apex_displacement":
            extra = (f"; mean β1 left {d['mean_beta1_left']:.2g}, right "
                     f"{d['mean_beta1_right']:.2g}; slack area right of x=500: "
                     f"{d['slack_fraction_right']:.3f} of the total")
        if d["config"] == "annulus_hub_torsion":
            extra = f"; ray error mean abs(sin φ − c/r) {d['ray_error_mean_|sin(phi)-c/r|']:.4f}"
        print(f"| ex{tag[2]} {label(d)} | {text}{extra} |")


def sensitivity_table():
    print("| run | what changed | wall s | iterations | taut / wrinkled / slack | β1 max | "
          "key result |")
    print("|---|---|---|---|---|---|---|")
    for path in sorted((HERE / "results").glob("s_*.json")):
        d = load(path.stem)
        if d is None:
            continue
        f = d["fractions"]
        probe = KEY_PROBE[d["config"]]
        u = d["probes"].get(probe) or next(iter(d["probes"].values()))
        if d["config"] == "annulus_hub_torsion":
            key = (f"hub {d['moments']['hub']:.0f}, rim {d['moments']['rim']:.0f} N mm; "
                   f"Σ reaction ({d['reaction_sum'][0]:.3g}, {d['reaction_sum'][1]:.3g}) N")
        else:
            key = (f"{probe} u = ({u[0]:.4g}, {u[1]:.4g}); Σ reaction "
                   f"({d['reaction_sum'][0]:.4g}, {d['reaction_sum'][1]:.4g}) N")
        what = WHAT.get(path.stem, ", ".join(d["set"]))
        print(f"| {path.stem} | {what} | {d['wall_s']:.0f} | "
              f"{', '.join(map(str, d['iterations']))} | "
              f"{f['taut']:.2f} / {f['wrinkled']:.2f} / {f['slack']:.3f} | "
              f"{g(d['beta1_max'])} | {key} |")
    for tag, text in FAILED.items():
        print(f"| {tag} | {text} | | | | | |")


def defaults_table():
    """The runs of run_defaults.sh: each example at the solver's defaults, example 2 with every
    basis at its defaults (converged or not)."""
    print("| run | defaults | nodes | wall s | result | Newton iterations per step | "
          "taut / wrinkled / slack | key probe u (mm) | reactions (N; N mm) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for path in sorted((HERE / "results").glob("defaults_*.json")):
        d = load(path.stem)
        if d is None:
            continue
        tag = path.stem.removeprefix("defaults_")
        if "failed" in d:
            print(f"| {tag} | {d.get('defaults')} | | {d['wall_s']:.0f} | **failed**: "
                  f"{d['failed'][:160]} | | | | |")
            continue
        f = d["fractions"]
        probe = KEY_PROBE[d["config"]]
        u = d["probes"][probe]
        reac = reactions_text(d)
        eps = d.get("residual_stiffness", 0.0)
        result = "converged" + (f", regularised (eps {eps:g})" if eps else "")
        print(f"| {tag} | {d.get('defaults')} | {d['nodes']} | {d['wall_s']:.0f} | {result} | "
              f"{', '.join(map(str, d['iterations']))} | "
              f"{f['taut']:.2f} / {f['wrinkled']:.2f} / {f['slack']:.3f} | "
              f"{probe} ({u[0]:.4g}, {u[1]:.4g}) | {reac} |")


if __name__ == "__main__":
    import sys

    if sys.argv[1:] == ["defaults"]:
        defaults_table()
    else:
        main_table()
        print()
        probes_table()
        print()
        sensitivity_table()
