"""Reproduce the numerical section (§6) of Shaw & Roy (2007): every dataset, figure and table.

    python studies/paper_examples/reproduce.py [--workers N] [--only NAME ...] [--figures-only]

1. Runs the sweeps of ``sweeps/`` on a local dask cluster into ``output/`` (one netCDF file per
   case plus the combined dataset per sweep).  Resumable: run the same command again after an
   interruption and only the unfinished cases run.
2. Draws ``figures/*.png``: the paper's figures (ERKM, slack-extended and β-continuous) and the
   same fields for all approximant x wrinkle-model pairs side by side; Table 2 and the torsion
   convergence study as plots.
3. Writes ``results/study.json`` (every number quoted in ``studies/README.md``) and prints the
   tables.

``--coarse`` runs every sweep at a coarse resolution into ``output_coarse/`` (the CI regression
of ``tests/test_studies.py`` uses the same functions).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from tensionfield.output.plotting import plot_panels, plot_result
from tensionfield.physics.references import hub_torsion, ray_tangency_error, richardson
from tensionfield.sweeps import case_folder, load_sweep, run_sweep

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from provenance import provenance  # noqa: E402  (studies/provenance.py: the record's stamp)
SWEEPS = ("ex1_models", "ex4_models", "table2_fem_reference", "torsion_convergence",
          "torsion_reference", "table2_support", "ex3_models", "ex2_models")
#: paper figure numbers of each example's fields (Shaw & Roy 2007)
FIGURES = {
    "ex1_models": {"rays": "Fig. 16", "beta1": "Fig. 17", "beta2": "Fig. 18", "state": None},
    "ex2_models": {"beta1": "Fig. 20", "beta2": "Fig. 21", "state": None, "rays": None},
    "ex3_models": {"rays": "Fig. 23", "beta1": "Fig. 24", "beta2": "Fig. 25", "state": None},
    "ex4_models": {"rays": "Fig. 27", "beta1": "Fig. 28", "state": None},
}
#: coarse settings (CI regression): extra overrides per sweep
COARSE = {
    "ex1_models": ["nodes.spacing=50.0", "solver.steps=2"],
    "ex2_models": ["nodes.spacing=50.0", "solver.steps=2"],
    "ex3_models": ["nodes.spacing=50.0", "solver.steps=2"],
    "ex4_models": ["nodes.spacing=25.0", "solver.steps=2"],   # 40 leaves 8 nodes on the hub
    "table2_fem_reference": ["solver.steps=2"],
    "torsion_convergence": ["solver.steps=2"],
    "torsion_reference": ["solver.steps=2"],
    "table2_support": ["nodes.spacing=50.0", "solver.steps=2"],
}
ANNULUS = {"inner_radius": 50.0, "outer_radius": 300.0, "angle_deg": 0.92, "stiffness": 1002.6}


def run_sweeps(names, output: Path, workers: int | None, coarse: bool = False) -> None:
    for name in names:
        sweep = load_sweep(HERE / "sweeps" / f"{name}.toml", COARSE[name] if coarse else ())
        run_sweep(sweep, output / f"{name}.nc", workers=workers)


def open_sweep(output: Path, name: str) -> xr.Dataset:
    with xr.open_dataset(output / f"{name}.nc") as ds:
        return ds.load()


def open_case(output: Path, name: str, sweep: xr.Dataset, **where) -> xr.Dataset | None:
    """The full result of one case of a sweep (None if it did not finish)."""
    case = sweep.sel(**where)
    if int(case.status) != 0:
        return None
    with xr.open_dataset(case_folder(output / f"{name}.nc") / str(case.case_file.values)) as ds:
        return ds.load()


# -- figures -----------------------------------------------------------------------------------

def example_figures(output: Path, figures: Path, name: str) -> list[str]:
    """The paper's figures (ERKM) and every approximant x model pair side by side."""
    sweep = open_sweep(output, name)
    approximants = [str(a) for a in sweep.approximant.values]
    models = [str(m) for m in sweep.wrinkling_type.values]
    cases = {(a, m): open_case(output, name, sweep, approximant=a, wrinkling_type=m)
             for a in approximants for m in models}
    written = []
    tag = name.split("_")[0]
    for field, paper in FIGURES[name].items():
        stem = f"{tag}_{paper.replace('. ', '').lower() + '_' if paper else ''}{field}"
        erkm = cases.get((approximants[0], "slack-extended"))
        if erkm is not None:
            written.append(str(plot_result(erkm, field, figures / f"{stem}.png")))
        panels = [(f"{a}, {m}", ds) for (a, m), ds in cases.items() if ds is not None]
        if panels:
            written.append(str(plot_panels(panels, field, figures / f"{stem}_compare.png",
                                           columns=len(models))))
    return written


def table2(output: Path, figures: Path) -> dict:
    """Centre displacement u_x of the square against the support size (Table 2)."""
    sweep = open_sweep(output, "table2_support")
    ux = sweep.probe_displacement.sel(probe="centre", component="x")
    ref = open_sweep(output, "table2_fem_reference")
    fem = ref.probe_displacement.sel(probe="centre", component="x")
    spacings = ref.nodes_spacing.values
    reference = {"fem_p2": {f"{h:g}": float(v) for h, v in zip(spacings, fem.values)}}
    if len(spacings) >= 3 and np.all(ref.status.values == 0):
        limit, order = richardson(fem.values, spacings)
        reference["richardson"] = {"limit": limit, "order": order}
    best = reference.get("richardson", {}).get("limit", float(fem.values[-1]))
    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for kind in sweep.approximant_type.values:
        values = ux.sel(approximant_type=kind).where(
            sweep.status.sel(approximant_type=kind) == 0)
        ax.plot(sweep.approximant_support, values, "o-", label=str(kind).upper())
    ax.axhline(best, color="k", ls="--", lw=0.8, label="FEM P2, converged")
    ax.set_xscale("log")
    ax.set_xlabel("support radius / a_min")
    ax.set_ylabel("centre displacement u_x [mm]")
    ax.set_title("Table 2: square with corner loads, support sensitivity")
    ax.legend()
    fig.savefig(figures / "table2_support.png", dpi=150)
    table = {str(k): {f"{s:g}": (float(ux.sel(approximant_type=k, approximant_support=s))
                                 if int(sweep.status.sel(approximant_type=k,
                                                         approximant_support=s)) == 0
                                 else str(sweep.error.sel(approximant_type=k,
                                                          approximant_support=s).values))
                      for s in sweep.approximant_support.values}
             for k in sweep.approximant_type.values}
    return {"centre_ux": table, "reference": reference, "reference_value": best,
            "spacing": json.loads(sweep.attrs["tensionfield_base_config"])["nodes"]["spacing"]}


def torsion_convergence(output: Path, figures: Path) -> dict:
    """Hub torque against node count per approximant, and its error against wall time."""
    sweep = open_sweep(output, "torsion_convergence")
    torque = sweep.reaction_moment.sel(constraint="hub")
    spacings = sweep.nodes_spacing.values
    ref = open_sweep(output, "torsion_reference")
    fine = ref.reaction_moment.sel(constraint="hub")
    limit, order = richardson(fine.values, ref.nodes_spacing.values)
    reference_runs = {f"{h:.4g}": {"torque": float(t), "nodes": float(n), "wall_s": float(w)}
                      for h, t, n, w in zip(ref.nodes_spacing.values, fine.values,
                                            ref.node_count.values, ref.wall_time.values)}
    fig = Figure(figsize=(11, 4.4), layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    rows = {}
    for label in sweep.approximant.values:
        ok = sweep.status.sel(approximant=label) == 0
        nodes = sweep.node_count.sel(approximant=label).where(ok)
        err = torque.sel(approximant=label).where(ok) / limit - 1       # signed
        wall = sweep.wall_time.sel(approximant=label).where(ok)
        left.loglog(nodes, np.abs(err), "o-", label=str(label))
        right.loglog(wall, np.abs(err), "o-", label=str(label))
        rows[str(label)] = [{"spacing": float(h), "nodes": float(n), "torque": float(t),
                             "relative_error": float(e), "wall_s": float(w),
                             "iterations": float(i)}
                            for h, n, t, e, w, i in zip(spacings, nodes.values,
                                                        torque.sel(approximant=label).values,
                                                        err.values, wall.values,
                                                        sweep.iterations.sel(
                                                            approximant=label).values)]
    left.set_xlabel("nodes")
    right.set_xlabel("wall time per case [s] (one worker process)")
    for ax in (left, right):
        ax.set_ylabel("|hub torque / reference − 1|")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize="small")
    fig.suptitle(f"Annulus under hub torsion (0.92°): reference torque {limit:.1f} N mm\n"
                 f"(Richardson extrapolation of FEM P2 at h = 10, 7.07, 5 mm, observed order "
                 f"{order:.2f}); MLS and RKPM coincide", fontsize="medium")
    fig.savefig(figures / "torsion_convergence.png", dpi=150)
    return {"reference_torque": limit, "reference_order": order, "runs": rows,
            "reference_runs": reference_runs, "mansfield_torque": hub_torsion(**ANNULUS)[1]}


def example_numbers(output: Path, name: str) -> dict:
    """Headline numbers of each case of an example sweep (last load step)."""
    sweep = open_sweep(output, name)
    out = {}
    c = hub_torsion(**ANNULUS)[0]
    for a in sweep.approximant.values:
        for m in sweep.wrinkling_type.values:
            case = sweep.sel(approximant=a, wrinkling_type=m)
            key = f"{a} / {m}"
            if int(case.status) != 0:
                out[key] = {"status": "failed", "error": str(case.error.values)}
                continue
            full = open_case(output, name, sweep, approximant=a, wrinkling_type=m)
            last = full.isel(step=-1)
            row = {
                "nodes": int(full.sizes["node"]), "wall_s": float(case.wall_time),
                "iterations": [int(k) for k in full.iterations.values],
                "area_fraction": dict(zip(["taut", "wrinkled", "slack"],
                                          map(float, last.area_fraction.values))),
                "beta1_max": float(last.beta1.max()), "beta2_max": float(last.beta2.max()),
                "nodal_beta2_min": float(last.nodal_beta2.min()),
                "probes": {str(p): [float(v) for v in last.probe_displacement.sel(probe=p)]
                           for p in full.probe.values},
                "reactions": {str(k): [float(v) for v in last.reaction.sel(constraint=k)]
                              for k in full.constraint.values},
                "moments": {str(k): float(last.reaction_moment.sel(constraint=k))
                            for k in full.constraint.values},
            }
            if name == "ex4_models":
                row["ray_tangency_error"] = ray_tangency_error(
                    full, ANNULUS["inner_radius"], ANNULUS["outer_radius"], c)
            out[key] = row
    return out


def markdown_tables(results: dict) -> str:
    """The tables of studies/README.md, from results/study.json."""
    lines = []
    for name in ("ex1_models", "ex2_models", "ex3_models", "ex4_models"):
        if name not in results:
            continue
        lines += [f"### {name.split('_')[0]}", "",
                  "| run | nodes | wall s | iterations per step | taut / wrinkled / slack | "
                  "β1 max | β2 max | nodal β2 min | probes (mm) | reactions |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for key, row in results[name].items():
            if "error" in row:
                lines.append(f"| {key} | failed: {row['error'][:160]} | | | | | | | | |")
                continue
            f = row["area_fraction"]
            probes = "; ".join(f"{p} ({v[0]:.4g}, {v[1]:.4g})" for p, v in row["probes"].items())
            reactions = "; ".join(
                f"{k} ({v[0]:.4g}, {v[1]:.4g}) N, {row['moments'][k]:.6g} N mm"
                for k, v in row["reactions"].items())
            extra = (f"; rays: mean abs(sin φ − c/r) {row['ray_tangency_error']:.4f}"
                     if "ray_tangency_error" in row else "")
            lines.append(f"| {key} | {row['nodes']} | {row['wall_s']:.0f} | "
                         f"{', '.join(map(str, row['iterations']))} | {f['taut']:.2f} / "
                         f"{f['wrinkled']:.2f} / {f['slack']:.3f} | {row['beta1_max']:.3g} | "
                         f"{row['beta2_max']:.3g} | {row['nodal_beta2_min']:.3g} | {probes} | "
                         f"{reactions}{extra} |")
        lines.append("")
    if "table2" in results:
        t = results["table2"]
        supports = list(next(iter(t["centre_ux"].values())))
        lines += ["### Table 2: centre u_x (mm) against the support (× a_min)", "",
                  "| basis | " + " | ".join(supports) + " |",
                  "|---|" + "---|" * len(supports)]
        for kind, row in t["centre_ux"].items():
            cells = [f"{v:.4g}" if isinstance(v, float) else "failed" for v in row.values()]
            lines.append(f"| {kind.upper()} | " + " | ".join(cells) + " |")
        ref = t["reference"]
        fem = ", ".join(f"{v:.4f} (h = {h})" for h, v in ref["fem_p2"].items())
        lines += ["", f"FEM P2: {fem}; converged value {t['reference_value']:.4f} mm"
                  + (f" (Richardson, observed order {ref['richardson']['order']:.2f})"
                     if "richardson" in ref else ""), ""]
    if "torsion_convergence" in results:
        t = results["torsion_convergence"]
        fine = ", ".join(f"{v['torque']:.1f} (h = {h})"
                         for h, v in t.get("reference_runs", {}).items())
        lines += ["### Hub torque against node count", "",
                  f"Reference {t['reference_torque']:.1f} N mm (Richardson extrapolation of "
                  f"FEM P2 {fine}, observed order {t['reference_order']:.2f}); Mansfield's "
                  f"small-rotation value {t['mansfield_torque']:.1f} N mm.", "",
                  "| basis | h (mm) | nodes | torque (N mm) | error | wall s | iterations |",
                  "|---|---|---|---|---|---|---|"]
        for label, rows in t["runs"].items():
            for r in rows:
                lines.append(f"| {label} | {r['spacing']:.4g} | {r['nodes']:.0f} | "
                             f"{r['torque']:.1f} | {r['relative_error']:+.2%} | "
                             f"{r['wall_s']:.1f} | {r['iterations']:.0f} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--only", nargs="*", default=None, choices=SWEEPS)
    parser.add_argument("--figures-only", action="store_true",
                        help="draw figures and tables from the datasets already in output/")
    parser.add_argument("--coarse", action="store_true",
                        help="coarse resolution into output_coarse/ (a quick check)")
    args = parser.parse_args(argv)
    output = HERE / ("output_coarse" if args.coarse else "output")
    figures = HERE / ("figures_coarse" if args.coarse else "figures")
    output.mkdir(exist_ok=True)
    figures.mkdir(exist_ok=True)
    names = args.only or list(SWEEPS)
    if not args.figures_only:
        run_sweeps(names, output, args.workers, args.coarse)
    results = {}
    for name in names:
        if not (output / f"{name}.nc").exists():
            print(f"{name}: no dataset yet (run without --figures-only)", file=sys.stderr)
            continue
        if name in FIGURES:
            results[name] = example_numbers(output, name)
            for path in example_figures(output, figures, name):
                print(f"wrote {path}")
    if "table2_support" in names and (output / "table2_fem_reference.nc").exists():
        results["table2"] = table2(output, figures)
    if "torsion_convergence" in names and (output / "torsion_reference.nc").exists():
        results["torsion_convergence"] = torsion_convergence(output, figures)
    target = HERE / "results" / ("study_coarse.json" if args.coarse else "study.json")
    previous = json.loads(target.read_text()) if target.exists() else {}
    previous.update(results)
    if results:     # the stamp of the run that summarised these numbers (a resumed sweep's
                    # earlier cases keep their own version in their output/ files)
        previous.setdefault("provenance", {}).update({name: provenance() for name in results})
    target.write_text(json.dumps(previous, indent=1, sort_keys=True) + "\n")
    tables = target.with_suffix(".md")
    tables.write_text(markdown_tables(previous))
    print(f"wrote {target} and {tables}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
