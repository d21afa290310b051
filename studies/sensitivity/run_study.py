"""Sobol' indices and derivative-based measures of the sheared Kapton film (issue 30's study):
the reactions, the mean tension-ray angle and the wrinkled area over E, ν, t and the shear.

    python studies/sensitivity/run_study.py                   # 32 base samples, 2 workers
    python studies/sensitivity/run_study.py --samples 2 --set nodes.spacing=38.0 --out /tmp/s

Runs, each through the real command line: ``tensionfield sweep film_sobol.toml`` on a local
cluster (``--workers``), ``tensionfield sensitivity`` and ``tensionfield plot`` of the
indices.  Writes to ``--out`` (default ``results/``): the sweep dataset ``film_sobol.nc`` (its
case files in ``film_sobol_cases/``, not committed), the indices ``film_sobol_indices.nc``, the
figure ``indices.png`` (the script's: DGSM bounds screened; ``indices_cli.png`` is
``tensionfield plot``'s) and the record ``study.json`` (stamped by ``studies/provenance.py``),
and prints the cost (solves, wall time), the failed cases and the table of README.md.  A run
interrupted is resumed by the same command (finished cases are kept; the wall time printed
adds the resumed part to the one ``study.json`` recorded).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from provenance import provenance, summary_line  # noqa: E402  (studies/provenance.py)

SWEEP = HERE / "film_sobol.toml"
#: the outputs of the table, as ``tensionfield sensitivity`` labels them
OUTPUTS = ("reaction.top.x", "reaction.top.y", "reaction_moment.top", "mean_ray_angle",
           "area_fraction.wrinkled")
PARAMETERS = ("material.youngs_modulus", "material.poisson_ratio", "material.thickness",
              "boundary.displacement.0.value.0")
SHORT = dict(zip(PARAMETERS, ("E", "ν", "t", "shear")))


def tensionfield(*args: str) -> None:
    """Run the command line (the installed script beside this interpreter, else on PATH)."""
    exe = Path(sys.executable).with_name("tensionfield")
    command = [str(exe) if exe.exists() else (shutil.which("tensionfield") or "tensionfield")]
    subprocess.run(command + list(args), check=True)


def sweep_file(samples: int | None, out: Path) -> Path:
    """The study's sweep file, or a copy in ``out`` with another number of base samples (its
    base named by absolute path)."""
    if samples is None:
        return SWEEP
    text = SWEEP.read_text()
    text = re.sub(r"^samples = \d+", f"samples = {samples}", text, count=1, flags=re.M)
    base = re.search(r'^base = "(.+)"', text, flags=re.M).group(1)
    text = text.replace(f'base = "{base}"', f'base = "{(HERE / base).resolve().as_posix()}"')
    copy = out / SWEEP.name
    copy.write_text(text)
    return copy


def elasticities(sweep: xr.Dataset, output: str, statistic=np.nanmedian) -> dict[str, float]:
    """``d ln J / d ln p = (p / J) dJ/dp`` from the recorded derivatives, per parameter: its
    median over the finished runs whose derivative is defined (NaN: flagged singular_tangent,
    see README), or another ``statistic``."""
    done = np.asarray(sweep.status) == 0
    J = _output_values(sweep, output)[done]
    out = {}
    for key in PARAMETERS:
        p = np.asarray(sweep[_dim(sweep, key)])[done]
        d = np.asarray(sweep.derivative.sel(output=output, derivative_parameter=key))[done]
        value = statistic(p * d / J)
        out[key] = float(value) if np.ndim(value) == 0 else value
    return out


def _log_slopes(sweep: xr.Dataset, output: str, key: str) -> np.ndarray:
    """``(p / J) dJ/dp`` of every finished run."""
    return np.asarray(elasticities(sweep, output, statistic=lambda v: v)[key])


def _dim(sweep: xr.Dataset, key: str) -> str:
    return next(name for name, c in sweep.coords.items() if c.attrs.get("config_key") == key
                and c.dims == ("sample",))


def _output_values(sweep: xr.Dataset, label: str) -> np.ndarray:
    name, *rest = label.split(".")
    var = sweep[name]
    if name == "reaction":
        var = var.sel(constraint=rest[0], component=rest[1])
    elif name == "reaction_moment":
        var = var.sel(constraint=rest[0])
    elif name == "area_fraction":
        var = var.sel(membrane_state=rest[0])
    return np.asarray(var, dtype=float)


def table(indices: xr.Dataset, sweep: xr.Dataset) -> str:
    """README's table: S1 ± and ST ± per output and parameter, the DGSM bound on ST, the
    output's mean and spread over the runs."""
    head = ("| output | mean ± sd | parameter | S1 | ST | DGSM ν | bound on ST | screened ν "
            "| screened bound (runs out) |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    done = np.asarray(sweep.status) == 0
    for output in OUTPUTS:
        if output not in indices.output:
            continue
        row = indices.sel(output=output)
        y = _output_values(sweep, output)[done]
        units = str(row.output_units.values)
        for k, key in enumerate(PARAMETERS):
            at = row.sel(parameter=key)
            dgsm = float(at.dgsm) if "dgsm" in at else np.nan
            bound = float(at.dgsm_total_bound) if "dgsm_total_bound" in at else np.nan
            screened = "— | —"
            if not np.isnan(dgsm):
                nu, limit, out = screened_dgsm(sweep, output, key)
                screened = f"{nu:.3g} | {limit:.3g} ({out})"
            lines.append(
                f"| {output if k == 0 else ''} | "
                f"{f'{np.mean(y):.4g} ± {np.std(y):.2g} {units}' if k == 0 else ''} | "
                f"{SHORT[key]} | {float(at.first_order):.3f} ± "
                f"{float(at.first_order_confidence):.3f} | {float(at.total_order):.3f} ± "
                f"{float(at.total_order_confidence):.3f} | "
                f"{'—' if np.isnan(dgsm) else f'{dgsm:.3g}'} | "
                f"{'—' if np.isnan(bound) else f'{bound:.3g}'} | {screened} |")
    return "\n".join(lines)


#: a run's derivative is screened out of the study's DGSM where it exceeds this many times
#: the median magnitude over the runs (README: adjoint solves on a numerically singular
#: tangent, the slack corners' undetermined nodes)
SCREEN = 1e3


def screened_dgsm(sweep: xr.Dataset, output: str, key: str) -> tuple[float, float, int]:
    """``(ν, bound on ST, runs screened out)``: the DGSM ``E[(∂J/∂p)²]`` and ``C ν / Var J`` over
    the finished runs whose derivative is within :data:`SCREEN` times the median magnitude."""
    from tensionfield.sweeps.sensitivity import poincare_constant

    done = np.asarray(sweep.status) == 0
    slope = np.asarray(sweep.derivative.sel(output=output, derivative_parameter=key))
    size = np.abs(slope[done])
    keep = done & np.isfinite(slope)
    if np.any(size > 0):      # (the median of the non-zero ones: ν's are mostly exactly 0)
        keep &= np.abs(slope) <= SCREEN * np.median(size[size > 0])
    y = _output_values(sweep, output)
    factor = next(f for f in json.loads(sweep.attrs["tensionfield_design"])["factors"]
                  if f["key"] == key)
    nu = float(np.mean(slope[keep] ** 2))
    return nu, poincare_constant(factor) * nu / float(np.var(y[keep], ddof=1)), \
        int(done.sum() - keep.sum())


def figure(indices: xr.Dataset, sweep: xr.Dataset, drawn: list[str], path: Path) -> Path:
    """One panel per output: S1 and ST with their 95 % intervals and the screened DGSM bound on
    ST (clipped at 1.5, its value written where it is larger)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3.3 * len(drawn), 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    x = np.arange(len(PARAMETERS))
    for k, output in enumerate(drawn):
        ax = fig.add_subplot(1, len(drawn), k + 1)
        row = indices.sel(output=output)
        for shift, name, label in ((-0.27, "first_order", "S1"), (0.0, "total_order", "ST")):
            ax.bar(x + shift, [float(row[name].sel(parameter=p)) for p in PARAMETERS], 0.27,
                   yerr=[float(row[f"{name}_confidence"].sel(parameter=p)) for p in PARAMETERS],
                   capsize=2, label=label)
        if not np.isnan(float(row.dgsm[0])):
            bounds = [screened_dgsm(sweep, output, p)[1] for p in PARAMETERS]
            ax.bar(x + 0.27, np.minimum(bounds, 1.5), 0.27, label="DGSM bound on ST (screened)")
            for j, b in enumerate(bounds):
                if b > 1.5:
                    ax.text(x[j] + 0.27, 1.45, f"{b:.2g}", ha="center", va="top",
                            fontsize="x-small", rotation=90)
        ax.set_xticks(x, [SHORT[p] for p in PARAMETERS])
        ax.set_ylim(-0.1, 1.55)
        ax.axhline(0.0, color="0.5", lw=0.5)
        ax.set_title(f"{output} ({str(row.output_units.values)})", fontsize="small")
        ax.grid(True, axis="y", alpha=0.3)
    fig.axes[0].legend(fontsize="x-small", loc="upper left")
    fig.suptitle(f"sheared Kapton film: Sobol' indices (95 % bootstrap intervals), "
                 f"{int(sweep.sizes['sample'])} runs", fontsize="medium")
    fig.savefig(path, dpi=110)
    return path


def cost(sweep: xr.Dataset, wall: float, workers: int) -> dict:
    status = np.asarray(sweep.status)
    failed = [{"sample": int(s), "error": str(e)} for s, e, st in
              zip(np.asarray(sweep.sample), np.asarray(sweep.error), status) if st == 1]
    return {"runs": int(status.size), "done": int(np.sum(status == 0)),
            "failed": failed, "not_run": int(np.sum(status == 2)),
            "newton_solves": int(np.nansum(sweep.iterations)),
            "case_seconds": float(np.nansum(sweep.wall_time)),
            "sweep_wall_s": wall, "workers": workers}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=None,
                        help="base samples N, a power of 2 (default: the sweep file's, 32)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--resamples", type=int, default=1000, help="bootstrap resamples")
    parser.add_argument("--out", type=Path, default=HERE / "results")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override of the base config for every case (tensionfield sweep "
                             "--set), e.g. nodes.spacing=38.0 for a quick look; repeatable")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    sweep_nc, indices_nc = args.out / "film_sobol.nc", args.out / "film_sobol_indices.nc"
    cases = sweep_nc.with_name(sweep_nc.stem + "_cases")
    before = len(list(cases.glob("case*.nc"))) if cases.is_dir() else 0
    start = time.perf_counter()
    tensionfield("sweep", str(sweep_file(args.samples, args.out)), "-o", str(sweep_nc),
                 "--workers", str(args.workers), *[f"--set={s}" for s in args.set])
    wall = time.perf_counter() - start
    tensionfield("sensitivity", str(sweep_nc), "-o", str(indices_nc),
                 "--resamples", str(args.resamples))
    with xr.open_dataset(sweep_nc) as sweep, xr.open_dataset(indices_nc) as indices:
        sweep, indices = sweep.load(), indices.load()
    picture = args.out / "indices.png"
    # the table's outputs that got indices (one constant over the sample gets none)
    drawn = [o for o in OUTPUTS if o in indices.output]
    tensionfield("plot", str(indices_nc), "-o", str(args.out / "indices_cli.png"), "--field",
                 ",".join(drawn))          # the command's figure (unscreened DGSM bounds)
    figure(indices, sweep, drawn, picture)
    stamp = provenance()
    spent = cost(sweep, wall, args.workers)
    if before and (args.out / "study.json").exists():
        # a resumed sweep: the cost is that of the runs that computed the cases, kept
        earlier = json.loads((args.out / "study.json").read_text())["cost"]
        spent["sweep_wall_s"] = earlier["sweep_wall_s"] + (wall if before < spent["runs"] else 0)
        wall = spent["sweep_wall_s"]
    spent["resumed_with"] = before
    ratios = {o: elasticities(sweep, o) for o in ("reaction.top.x", "reaction.top.y")}
    # the runs where d ln R / d ln E is 1 to 1e-6 (the test's statement) and the worst one
    exact = {o: [int(np.sum(np.abs(r - 1.0) <= 1e-6)), float(np.nanmax(np.abs(r - 1.0))),
                 int(np.sum(np.isnan(r)))]
             for o in ratios for r in [_log_slopes(sweep, o, PARAMETERS[0])]}
    record = {"cost": spent, "elasticities": ratios, "provenance": stamp,
              "runs_with_unit_E_elasticity": exact,
              "design": json.loads(sweep.attrs["tensionfield_design"]),
              "indices": {o: {k: {name: float(indices[name].sel(output=o, parameter=k))
                                  for name in ("first_order", "first_order_confidence",
                                               "total_order", "total_order_confidence",
                                               "dgsm", "dgsm_total_bound")
                                  if name in indices}
                              for k in PARAMETERS}
                          for o in OUTPUTS if o in indices.output},
              "screened_dgsm": {o: {k: dict(zip(("dgsm", "bound", "runs_out"),
                                                screened_dgsm(sweep, o, k)))
                                    for k in PARAMETERS}
                                for o in OUTPUTS if o in indices.output
                                and not np.isnan(float(indices.dgsm.sel(output=o)[0]))}}
    (args.out / "study.json").write_text(json.dumps(record, indent=1) + "\n")
    print(f"{summary_line(stamp)}")
    print(f"cost: {spent['runs']} solves ({spent['done']} done, {len(spent['failed'])} "
          f"failed, {spent['not_run']} not run), {spent['newton_solves']} Newton linear "
          f"solves; sweep wall time {wall:.0f} s on {args.workers} workers (cases "
          f"{spent['case_seconds']:.0f} s in all, {spent['case_seconds'] / max(spent['done'], 1):.2f} s each)")
    for case in spent["failed"]:
        print(f"failed: sample {case['sample']}: {case['error']}")
    for output, by in ratios.items():
        print(f"d ln {output} / d ln p (median over runs): "
              + ", ".join(f"{SHORT[k]} {v:.6f}" for k, v in by.items())
              + f"; d ln R / d ln E within 1e-6 of 1 in {exact[output][0]} of "
                f"{spent['done']} runs ({exact[output][2]} flagged singular_tangent, NaN), worst "
                f"of the others {exact[output][1]:.2g} off")
    print(table(indices, sweep))
    print(f"figure: {picture}; record: {args.out / 'study.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
