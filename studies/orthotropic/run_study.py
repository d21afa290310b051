"""Wong & Pellegrino's sheared rectangle: the isotropic Kapton film and an orthotropic coated
fabric with its stiff axis at several angles (FEM P1, slack-extended wrinkling).

    python studies/orthotropic/run_study.py                    # angles 0, 30, 60, 90
    python studies/orthotropic/run_study.py --spacing 22 --angles 30 --out /tmp/ortho

Writes one netCDF result per case (``results/film.nc``, ``results/fabric_<angle>.nc``), the
figure ``results/rays_and_states.png`` (membrane state and tension rays side by side, one row
per case), the record ``results/study.json`` (the rows, stamped by ``studies/provenance.py``)
and prints the table of README.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import tensionfield as tf
from tensionfield.output.export import state_flags
from tensionfield.output.plotting import draw_result

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from provenance import provenance, summary_line  # noqa: E402  (studies/provenance.py)

FILM, FABRIC = HERE / "film.toml", HERE / "fabric.toml"
ANGLES = (0.0, 30.0, 60.0, 90.0)


def case_config(angle: float | None, spacing: float | None = None):
    """The loaded config of one case: the film for ``angle=None``, else the fabric with its
    axis 1 at ``angle`` degrees from x; ``spacing`` replaces the node spacing."""
    overrides = [] if spacing is None else [f"nodes.spacing={spacing}"]
    if angle is None:
        return tf.load_config(FILM, overrides)
    return tf.load_config(FABRIC, overrides + [f"material.angle_deg={angle}"])


def mean_ray_angle(ds, step: int = -1) -> tuple[float, float]:
    """Area-weighted mean tension-ray direction over the wrinkled integration points, in
    degrees in [0, 180), as an axial mean (a ray has no sense: the mean of 2θ, halved), and the
    circular spread of the rays (degrees; 0 when all are parallel)."""
    last = ds.isel(step=step)
    codes, meanings = state_flags(ds)
    wrinkled = np.asarray(last.state) == codes[list(meanings).index("wrinkled")]
    if not wrinkled.any():
        return float("nan"), float("nan")
    w = np.asarray(ds.point_weight)[wrinkled]
    theta = np.asarray(last.tension_ray_angle)[wrinkled]
    resultant = np.sum(w * np.exp(2j * theta)) / np.sum(w)
    mean = np.degrees(0.5 * np.angle(resultant)) % 180.0
    spread = np.degrees(0.5 * np.sqrt(-2.0 * np.log(min(abs(resultant), 1.0))))
    return float(mean), float(spread)


def summary(ds) -> dict:
    """The table row of a result: area fractions, mean ray, reactions, Newton solves."""
    last = ds.isel(step=-1)
    fraction = {m: float(last.area_fraction.sel(membrane_state=m))
                for m in ("taut", "wrinkled", "slack")}
    mean, spread = mean_ray_angle(ds)
    reaction = {c: np.asarray(last.reaction.sel(constraint=c)) for c in ("bottom", "top")}
    return {**fraction, "ray": mean, "spread": spread, **reaction,
            "solves": int(ds.iterations.sum()), "cutbacks": int(ds.cutbacks.sum())}


def run_case(angle: float | None, spacing: float | None = None, output: Path | None = None):
    return tf.run(case_config(angle, spacing), output=output)


def label(angle: float | None) -> str:
    return "film (isotropic)" if angle is None else f"fabric, axis 1 at {angle:g}°"


def table(rows) -> str:
    head = ("| case | taut | wrinkled | slack | mean ray (°) | ray spread (°) | "
            "top reaction x, y (N) | bottom + top (N) | solves |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for angle, row, seconds in rows:
        balance = row["bottom"] + row["top"]
        lines.append(
            f"| {label(angle)} | {row['taut']:.3f} | {row['wrinkled']:.3f} | "
            f"{row['slack']:.3f} | {row['ray']:.1f} | {row['spread']:.1f} | "
            f"{row['top'][0]:.2f}, {row['top'][1]:.2f} | "
            f"{np.abs(balance).max():.1e} | {row['solves']} ({seconds:.0f} s) |")
    return "\n".join(lines)


def figure(results, output: Path) -> Path:
    """Membrane state (left) and tension rays (right), one row per case."""
    fig = Figure(figsize=(13.0, 2.6 * len(results) + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    for k, (angle, ds) in enumerate(results):
        row = summary(ds)
        for j, field in enumerate(("state", "rays")):
            ax = fig.add_subplot(len(results), 2, 2 * k + j + 1)
            draw_result(fig, ax, ds, field)
            fig.legends.clear()  # draw_result adds a figure legend per panel
            what = (f"taut {row['taut']:.0%}, wrinkled {row['wrinkled']:.0%}, "
                    f"slack {row['slack']:.0%}" if field == "state"
                    else f"mean ray {row['ray']:.1f}° (wrinkled zone)")
            ax.set_title(f"{label(angle)}: {what}", fontsize="small")
            if angle is not None and field == "rays":
                c = np.array([190.0, 64.0])
                d = 60.0 * np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle))])
                ax.annotate("", xy=c + d, xytext=c - d,
                            arrowprops={"arrowstyle": "<->", "color": "tab:red", "lw": 1.5})
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from tensionfield.output.plotting import STATE_COLOURS
    handles = [Patch(facecolor=c, edgecolor="k", linewidth=0.5, label=m)
               for m, c in STATE_COLOURS.items()]
    handles += [Line2D([], [], color="k", lw=1.2, label="wrinkled: tension ray"),
                Line2D([], [], color="0.7", lw=0.8, label="taut: major principal direction"),
                Line2D([], [], color="tab:red", lw=1.5, label="fabric axis 1 (stiff)")]
    fig.legend(handles=handles, loc="outside lower center", ncols=6, fontsize="small",
               frameon=False)
    output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(output, dpi=90)
    return output


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--angles", type=lambda s: [float(a) for a in s.split(",")],
                        default=list(ANGLES), help="fabric axis angles, degrees (comma list)")
    parser.add_argument("--spacing", type=float, default=None,
                        help="node spacing, mm (default: the configs', 11)")
    parser.add_argument("--out", type=Path, default=HERE / "results")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    results, rows = [], []
    start = time.perf_counter()
    for angle in [None, *args.angles]:
        name = "film" if angle is None else f"fabric_{angle:g}"
        t0 = time.perf_counter()
        ds = run_case(angle, args.spacing, args.out / f"{name}.nc")
        rows.append((angle, summary(ds), time.perf_counter() - t0))
        results.append((angle, ds))
    total = time.perf_counter() - start
    picture = figure(results, args.out / "rays_and_states.png")
    stamp = provenance()
    spacing = args.spacing if args.spacing is not None else \
        case_config(None)["nodes"]["spacing"]
    record = {"spacing": spacing, "wall_s": total, "provenance": stamp,
              "cases": [{"case": label(angle), "angle_deg": angle, "wall_s": seconds,
                         **{k: (v.tolist() if isinstance(v, np.ndarray) else v)
                            for k, v in row.items()}} for angle, row, seconds in rows]}
    (args.out / "study.json").write_text(json.dumps(record, indent=1) + "\n")
    print(f"{summary_line(stamp)}; FEM P1, slack-extended, spacing {spacing:g} mm, "
          f"{total:.0f} s in all; area fractions of the last step; mean ray angle from x over "
          f"the wrinkled points")
    print(table(rows))
    print(f"figure: {picture}; record: {args.out / 'study.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
