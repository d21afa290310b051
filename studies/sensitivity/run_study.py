"""Sobol' indices and derivative-based measures of the sheared Kapton film (issue 30's study):
the reactions, the mean tension-ray angle and the wrinkled area over E, ν, t and the shear.

    python studies/sensitivity/run_study.py                   # 32 base samples, 2 workers
    python studies/sensitivity/run_study.py --samples 2 --set nodes.spacing=38.0 --out /tmp/s

Runs, each through the real command line: ``tensionfield sweep film_sobol.toml`` on a local
cluster (``--workers``), ``tensionfield sensitivity`` and ``tensionfield plot`` of the
indices.  Writes to ``--out`` (default ``results/``): the sweep dataset ``film_sobol.nc`` (its
case files in ``film_sobol_cases/``, not committed), the indices ``film_sobol_indices.nc``, the
figure ``indices.png`` and the record ``study.json`` (stamped by ``studies/provenance.py``),
and prints the cost (solves, wall time), the failed cases and the table of README.md.  A run
interrupted is resumed by the same command (finished cases are kept; the wall time printed
is then that of the resumed part).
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


def elasticities(sweep: xr.Dataset, output: str) -> dict[str, float]:
    """Mean over the finished runs of ``d ln J / d ln p = (p / J) dJ/dp`` from the recorded
    derivatives, per parameter."""
    done = np.asarray(sweep.status) == 0
    J = _output_values(sweep, output)[done]
    out = {}
    for key in PARAMETERS:
        p = np.asarray(sweep[_dim(sweep, key)])[done]
        d = np.asarray(sweep.derivative.sel(output=output, derivative_parameter=key))[done]
        out[key] = float(np.mean(p * d / J))
    return out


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
    head = ("| output | mean ± sd | parameter | S1 | ST | DGSM ν | bound on ST |")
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
            lines.append(
                f"| {output if k == 0 else ''} | "
                f"{f'{np.mean(y):.4g} ± {np.std(y):.2g} {units}' if k == 0 else ''} | "
                f"{SHORT[key]} | {float(at.first_order):.3f} ± "
                f"{float(at.first_order_confidence):.3f} | {float(at.total_order):.3f} ± "
                f"{float(at.total_order_confidence):.3f} | "
                f"{'—' if np.isnan(dgsm) else f'{dgsm:.3g}'} | "
                f"{'—' if np.isnan(bound) else f'{bound:.3g}'} |")
    return "\n".join(lines)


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
    tensionfield("plot", str(indices_nc), "-o", str(picture), "--field", ",".join(drawn))
    stamp = provenance()
    spent = cost(sweep, wall, args.workers)
    ratios = {o: elasticities(sweep, o) for o in ("reaction.top.x", "reaction.top.y")}
    record = {"cost": spent, "elasticities": ratios, "provenance": stamp,
              "design": json.loads(sweep.attrs["tensionfield_design"]),
              "indices": {o: {k: {name: float(indices[name].sel(output=o, parameter=k))
                                  for name in ("first_order", "first_order_confidence",
                                               "total_order", "total_order_confidence",
                                               "dgsm", "dgsm_total_bound")
                                  if name in indices}
                              for k in PARAMETERS}
                          for o in OUTPUTS if o in indices.output}}
    (args.out / "study.json").write_text(json.dumps(record, indent=1) + "\n")
    print(f"{summary_line(stamp)}")
    print(f"cost: {spent['runs']} solves ({spent['done']} done, {len(spent['failed'])} "
          f"failed, {spent['not_run']} not run), {spent['newton_solves']} Newton linear "
          f"solves; sweep wall time {wall:.0f} s on {args.workers} workers (cases "
          f"{spent['case_seconds']:.0f} s in all, {spent['case_seconds'] / max(spent['done'], 1):.2f} s each)")
    for case in spent["failed"]:
        print(f"failed: sample {case['sample']}: {case['error']}")
    for output, by in ratios.items():
        print(f"d ln {output} / d ln p (mean over runs): "
              + ", ".join(f"{SHORT[k]} {v:.4f}" for k, v in by.items()))
    print(table(indices, sweep))
    print(f"figure: {picture}; record: {args.out / 'study.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
