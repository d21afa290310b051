"""Print the markdown tables of README.md from the summaries in results/*.json.

    python studies/paper_examples/make_tables.py
"""

from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
MAIN = ["ex1_erkm_h50", "ex1_erkm_h25", "ex1_fem2_h12.5",
        "ex2_erkm_h50", "ex2_erkm_h25", "ex2_fem2_h12.5",
        "ex3_erkm_h25", "ex3_erkm_h12.5", "ex3_fem2_h10",
        "ex4_erkm_h20", "ex4_erkm_h10", "ex4_fem2_h7.5"]
#: the probe and reaction each example's table reports
KEY_PROBE = {"triangle_apex_load": "mid_height", "triangle_apex_displacement": "left_mid",
             "square_corner_loads": "centre", "annulus_hub_torsion": "r100"}


def load(tag):
    path = HERE / "results" / f"{tag}.json"
    return json.loads(path.read_text()) if path.is_file() and path.stat().st_size else None


def g(x, digits=3):
    return "—" if x is None else f"{x:.{digits}g}"


def label(d):
    a = d["approximant"]
    name = "ERKM p=3" if a["type"] == "erkm" else "FEM P2"
    return f"{name}, h={d['spacing']:g}"


def main_table():
    print("| run | nodes | wall s | Newton iterations per step | taut / wrinkled / slack | "
          "β1 max (points) | β1 max, r > 100 mm | β2 max (points) | nodal β2 min | "
          "probe u (mm) | reactions (N; N mm) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for tag in MAIN:
        d = load(tag)
        if d is None:
            print(f"| {tag} | failed or not run |" + " |" * 9)
            continue
        f = d["fractions"]
        probe = KEY_PROBE[d["config"]]
        u = d["probes"][probe]
        if d["config"] == "annulus_hub_torsion":
            reac = (f"hub torque {d['torque_hub']:.0f} ({d['torque_error']:+.1%} vs Mansfield), "
                    f"rim {d['moments']['rim']:.0f}")
        else:
            reac = "; ".join(f"{k} ({v[0]:.3g}, {v[1]:.3g})" for k, v in d["reactions"].items())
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
            print(f"| {path.stem} | failed | | | | | |")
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
        what = ", ".join(s.split("=", 1)[0] + "=" + s.split("=", 1)[1][:40] for s in d["set"])
        if d.get("scale_load", 1.0) != 1.0:
            what += f" load x{d['scale_load']:g}"
        print(f"| {path.stem} | {what or 'as config'} | {d['wall_s']:.0f} | "
              f"{', '.join(map(str, d['iterations']))} | "
              f"{f['taut']:.2f} / {f['wrinkled']:.2f} / {f['slack']:.3f} | "
              f"{g(d['beta1_max'])} | {key} |")


if __name__ == "__main__":
    main_table()
    print()
    probes_table()
    print()
    sensitivity_table()
