"""Sensitivity indices of a sampled sweep: one set per recorded scalar output (SALib).

``tensionfield sensitivity SWEEP.nc -o INDICES.nc`` reads the combined dataset of a sweep run
with a ``[design]`` (never its case files), and estimates for every recorded scalar output the
indices of the design's method:

* ``sobol``: first-order and total Sobol' indices (Saltelli et al. 2010's estimators,
  :func:`SALib.analyze.sobol.analyze`) and, with ``second_order = true``, the second-order
  ones (Saltelli 2002), each with the half-width of its bootstrap confidence interval;
* ``morris``: μ* (with its bootstrap interval), μ and σ of the elementary effects
  (:func:`SALib.analyze.morris.analyze`), per unit of the factor's normalised range (its
  quantile, the unit sample's coordinate), in the output's units;
* ``latin-hypercube``: first-order indices by RBD-FAST (:func:`SALib.analyze.rbd_fast.analyze`,
  10 harmonics), with their bootstrap intervals.

The recorded scalar outputs are each component of the probe displacements and of the
reactions, the reaction moments, the strain energy, the wrinkled and slack area fractions and
the largest β1 (those the sweep recorded).

**Failed cases.**  The estimators combine runs in blocks (:attr:`SampledDesign.block_size`): a
Saltelli base sample's 2D + 2 runs (A, the D rows AB_i, the D rows BA_i, B), a Morris
trajectory's D + 1; a Latin hypercube's blocks are single runs.  A block with a run that failed
or did not run (or whose output is not a finite number) is dropped whole: its other runs are
useless without it.  The remaining blocks are an unbiased sample only if failures are
independent of the parameters; solver failures rarely are (they gather at extreme loads,
stiffnesses, thicknesses), and then the indices describe the input distribution less the
failing region.  So at most ``max_failed`` (default 5 %) of the blocks may be dropped: the
indices then describe at least 95 % of the design's probability mass, and every index says
how many runs and blocks it rests on (``sample_count``, ``block_count``).  Above that the
estimate is refused with a message that says which cases failed and how to rerun them.
"""

from __future__ import annotations

import itertools
import json
from datetime import UTC, datetime

import numpy as np
import xarray as xr

from .. import __version__
from ..errors import TensionfieldError
from ..solution.records import AREA_STATES, SCALAR_OUTPUTS

DEFAULT_MAX_FAILED = 0.05
DEFAULT_RESAMPLES = 1000
DEFAULT_CONFIDENCE = 0.95
#: an output whose spread is below this fraction of its variable's largest magnitude is
#: constant (round-off: a reaction component no load reaches); it gets no indices
CONSTANT_SPREAD = 1e-8
#: RBD-FAST's harmonics (it needs more than twice as many runs)
RBD_HARMONICS = 10


class SensitivityError(TensionfieldError):
    """Indices cannot be computed from this dataset (the message says what to change)."""


def sweep_design(ds: xr.Dataset, name: str = "the dataset") -> dict:
    """The sampled design a sweep dataset was run with (parsed JSON, checked against the
    dataset), or :class:`SensitivityError`."""
    if "tensionfield_sweep" not in ds.attrs:
        raise SensitivityError(f"{name} is not a sweep dataset (no tensionfield_sweep "
                               f"attribute): give the file tensionfield sweep wrote")
    if "tensionfield_design" not in ds.attrs:
        raise SensitivityError(f"{name} is a grid sweep: sensitivity indices need a sampled "
                               f"design; add [design] method = \"sobol\" (or \"morris\", "
                               f"\"latin-hypercube\") to the sweep file and run it")
    try:
        design = json.loads(ds.attrs["tensionfield_design"])
        runs, block, factors = design["runs"], design["block_size"], design["factors"]
        keys = [f["key"] for f in factors]
    except (ValueError, KeyError, TypeError):
        raise SensitivityError(f"{name}: its tensionfield_design attribute is damaged; run "
                               f"the sweep again") from None
    needed = ("status", "unit_sample", "sample")
    if any(n not in ds.variables for n in needed) or ds.sizes.get("sample") != runs \
            or list(np.asarray(ds["parameter"])) != keys or runs % block:
        raise SensitivityError(f"{name}: its sample does not match its design ({runs} runs of "
                               f"{keys}); run the sweep again")
    return design


def scalar_outputs(ds: xr.Dataset) -> list[tuple[str, xr.DataArray]]:
    """``(label, values(sample))`` of every recorded scalar output, e.g.
    ``probe_displacement.tip.x``, ``reaction.clamp.y``, ``strain_energy``,
    ``area_fraction.wrinkled``."""
    out = []
    for name in SCALAR_OUTPUTS:
        if name not in ds:
            continue
        var = ds[name]
        others = [d for d in var.dims if d != "sample"]
        labels = [[str(v) for v in np.asarray(ds[d])] if d in ds.coords
                  else [str(k) for k in range(var.sizes[d])] for d in others]
        for combination in itertools.product(*labels):
            if name == "area_fraction" and combination[-1] not in AREA_STATES:
                continue
            selected = var.isel({d: labels[k].index(c) for k, (d, c) in
                                 enumerate(zip(others, combination))})
            out.append((".".join([name, *combination]), selected))
    return out


def usable_blocks(valid: np.ndarray, block_size: int) -> np.ndarray:
    """Per block, whether every run of it is usable.

    >>> usable_blocks(np.array([True, True, False, True, True, True]), 3).tolist()
    [False, True]
    """
    return np.asarray(valid, dtype=bool).reshape(-1, block_size).all(axis=1)


def _constant(values: np.ndarray, scale: float) -> bool:
    return not np.ptp(values) > CONSTANT_SPREAD * scale


def _estimate(design: dict, unit: np.ndarray, y: np.ndarray, conf_level: float,
              resamples: int, seed: int) -> dict[str, np.ndarray]:
    """The method's indices of one output from its usable runs (SALib's keys)."""
    names = [f["key"] for f in design["factors"]]
    problem = {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names)}
    method = design["method"]
    if method == "sobol":
        from SALib.analyze import sobol

        result = sobol.analyze(problem, y, calc_second_order=design["second_order"],
                               num_resamples=resamples, conf_level=conf_level, seed=seed)
    elif method == "morris":
        from SALib.analyze import morris

        result = morris.analyze(problem, unit, y, num_resamples=resamples,
                                conf_level=conf_level, num_levels=design["levels"], seed=seed)
    else:
        from SALib.analyze import rbd_fast

        result = rbd_fast.analyze(problem, unit, y, M=RBD_HARMONICS, num_resamples=resamples,
                                  conf_level=conf_level, seed=seed)
    return {k: np.asarray(v, dtype=float) for k, v in result.items() if k != "names"}


#: the variables of each method: (name, SALib key, long name, dims beyond output)
INDEX_VARIABLES = {
    "sobol": (("first_order", "S1", "first-order Sobol' index S_i", 1),
              ("total_order", "ST", "total Sobol' index S_Ti", 1),
              ("second_order", "S2", "second-order Sobol' index S_ij (above the diagonal)", 2)),
    "morris": (("mu_star", "mu_star", "Morris mu*: mean absolute elementary effect", 1),
               ("mu", "mu", "Morris mu: mean elementary effect", 1),
               ("sigma", "sigma", "Morris sigma: standard deviation of the elementary "
                                  "effects", 1)),
    "latin-hypercube": (("first_order", "S1", "first-order index S_i (RBD-FAST)", 1),),
}


def sensitivity_indices(ds: xr.Dataset, max_failed: float = DEFAULT_MAX_FAILED,
                        conf_level: float = DEFAULT_CONFIDENCE,
                        resamples: int = DEFAULT_RESAMPLES, seed: int | None = None,
                        name: str = "the dataset") -> xr.Dataset:
    """The indices of every recorded scalar output of a sampled sweep (see the module).

    ``seed`` seeds the bootstrap (default: the design's seed + 1; SALib reads 0 as none), so
    the same sweep always gives the same intervals.  Raises :class:`SensitivityError` before
    any estimate when the dataset is not a sampled sweep, when more than ``max_failed`` of
    the blocks of an output are unusable, or when fewer than the estimator needs remain.
    """
    _check_options(max_failed, conf_level, resamples)
    design = sweep_design(ds, name)
    seed = int(design["seed"]) + 1 if seed is None else int(seed)
    block = design["block_size"]
    done = np.asarray(ds["status"]) == 0
    unit = np.asarray(ds["unit_sample"], dtype=float)
    estimates, constant, counts = {}, [], {}
    for label, values in scalar_outputs(ds):
        y = np.asarray(values, dtype=float)
        keep = np.repeat(usable_blocks(done & np.isfinite(y), block), block)
        _check_failures(ds, design, label, keep, max_failed, name)
        scale = float(np.nanmax(np.abs(np.asarray(ds[values.name], dtype=float)),
                                initial=0.0))
        if _constant(y[keep], scale):
            constant.append(label)
            continue
        estimates[label] = (_estimate(design, unit[keep], y[keep], conf_level, resamples,
                                      seed), values.attrs)
        counts[label] = (int(keep.sum()), int(keep.sum()) // block)
    if not estimates:
        raise SensitivityError(f"{name}: no recorded output varies over the sample (constant: "
                               f"{', '.join(constant) or 'none recorded'}); nothing to rank")
    out = _indices_dataset(ds, design, estimates, counts, constant, dict(
        max_failed=max_failed, conf_level=conf_level, resamples=resamples, seed=seed))
    if "derivative" in ds:
        out = out.assign(derivative_measures(ds, design, out, done))
    return out


def poincare_constant(factor: dict) -> float:
    """The Poincaré constant ``C`` of a factor's distribution, ``Var f ≤ C E[f'²]``, which
    bounds its total index by the derivative-based measure, ``S_T ≤ C ν / Var J`` (Sobol' &
    Kucherenko 2009, Theorem 2 for the uniform ``(b − a)²/π²``; Lamboni et al. 2013 for the
    normal ``σ²``; a truncated normal is log-concave on an interval, so the smaller of the
    two, by Bakry–Émery and Payne–Weinberger); NaN where there is none (lognormal: no finite
    constant; a list of values: no derivative).

    >>> round(poincare_constant({"distribution": "uniform", "min": 0.0, "max": np.pi}), 12)
    1.0
    """
    kind = factor["distribution"]
    if kind == "uniform":
        return (factor["max"] - factor["min"]) ** 2 / np.pi ** 2
    if kind == "normal":
        return factor["std"] ** 2
    if kind == "truncnorm":
        return min(factor["std"] ** 2, (factor["max"] - factor["min"]) ** 2 / np.pi ** 2)
    return float("nan")


def derivative_measures(ds: xr.Dataset, design: dict, indices: xr.Dataset,
                        done: np.ndarray) -> dict:
    """The derivative-based global sensitivity measures of every output the indices rank,
    by each design factor the cases were differentiated by (``[record] derivatives``):
    ``ν_i = E[(∂J/∂p_i)²]`` over the finished runs with a finite derivative, and the bound
    ``C_i ν_i / Var J`` on the total Sobol' index (:func:`poincare_constant`).  An output
    whose derivative some run flags piecewise constant (an area fraction: zero where defined)
    gets none: its variance comes from its jumps."""
    from ..solution.records import DERIVATIVE_FLAGS

    factors = design["factors"]
    outputs = list(np.asarray(indices["output"]))
    found = list(np.asarray(ds["derivative_parameter"]))
    derived = list(np.asarray(ds["output"]))
    measure = np.full((len(outputs), len(factors)), np.nan)
    bound = np.full_like(measure, np.nan)
    runs = np.zeros(len(outputs), dtype=np.int64)
    values = dict(scalar_outputs(ds))
    piecewise = DERIVATIVE_FLAGS.index("piecewise_constant")
    for k, label in enumerate(outputs):
        if label not in derived:
            continue
        flags = np.asarray(ds["derivative_flag"].sel(output=label), dtype=float)
        if np.any(flags[done] == piecewise):
            continue
        y = np.asarray(values[label], dtype=float)
        for j, factor in enumerate(factors):
            if factor["key"] not in found:
                continue
            slope = np.asarray(ds["derivative"].sel(output=label,
                                                    derivative_parameter=factor["key"]))
            use = done & np.isfinite(slope) & np.isfinite(y)
            runs[k] = max(runs[k], int(use.sum()))
            if use.sum() < 2:
                continue
            measure[k, j] = float(np.mean(slope[use] ** 2))
            spread = float(np.var(y[use], ddof=1))
            bound[k, j] = poincare_constant(factor) * measure[k, j] / spread \
                if spread > 0 else np.nan
    return {
        "dgsm": (("output", "parameter"), measure, {
            "long_name": "derivative-based global sensitivity measure nu_i = E[(dJ/dp_i)^2] "
                         "(adjoint derivatives of the runs; NaN: not differentiated by it, or "
                         "the output is piecewise constant)",
            "comment": "in the squared units of derivative(output, parameter) of the cases"}),
        "dgsm_total_bound": (("output", "parameter"), bound, {
            "units": "1", "long_name": "upper bound on the total Sobol' index from the DGSM, "
                                       "C_i nu_i / Var J (C_i the Poincare constant of the "
                                       "factor: (b - a)^2 / pi^2 for a uniform one; Sobol' & "
                                       "Kucherenko 2009)"}),
        "dgsm_sample_count": (("output",), runs, {"units": "1", "long_name": "runs the "
                                                  "derivative-based measures rest on"}),
    }


def _check_options(max_failed, conf_level, resamples) -> None:
    if not isinstance(max_failed, (int, float)) or not 0 <= max_failed < 1:
        raise SensitivityError(f"max_failed must be a fraction from 0 to below 1, got "
                               f"{max_failed!r}")
    if not isinstance(conf_level, (int, float)) or not 0 < conf_level < 1:
        raise SensitivityError(f"the confidence level must lie between 0 and 1, got "
                               f"{conf_level!r}")
    if isinstance(resamples, bool) or not isinstance(resamples, int) or not \
            2 <= resamples <= 100_000:
        raise SensitivityError(f"the bootstrap resamples must be an integer from 2 to 100000, "
                               f"got {resamples!r}")


def _check_failures(ds, design, label, keep, max_failed, name) -> None:
    block = design["block_size"]
    blocks = keep.size // block
    lost = blocks - int(keep.sum()) // block
    kind = {"sobol": f"Saltelli base samples ({block} runs each)",
            "morris": f"Morris trajectories ({block} runs each)",
            "latin-hypercube": "runs"}[design["method"]]
    least = {"sobol": 2, "morris": 2, "latin-hypercube": 2 * RBD_HARMONICS + 1}[design["method"]]
    if lost <= max_failed * blocks and blocks - lost >= least:
        return
    failed = np.flatnonzero(np.asarray(ds["status"]) != 0)
    shown = ", ".join(str(int(k)) for k in failed[:10]) + (" ..." if failed.size > 10 else "")
    why = (f"{failed.size} case(s) failed or did not run (samples {shown})" if failed.size
           else "the output is not a finite number in some finished cases")
    raise SensitivityError(
        f"{name}: {lost} of {blocks} {kind} are unusable for {label}: {why}. A failed run "
        f"invalidates its block, and the blocks left are a biased sample where failures "
        f"gather in one region; at most {max_failed:.0%} may be dropped and at least {least} "
        f"must remain. Rerun the sweep (tensionfield sweep ... --retry-failed) or make the "
        f"failing cases solvable; --max-failed raises the allowance")


def _indices_dataset(ds, design, estimates, counts, constant, options) -> xr.Dataset:
    method = design["method"]
    labels = list(estimates)
    names = [f["key"] for f in design["factors"]]
    data = {}
    for var, key, long_name, rank in INDEX_VARIABLES[method]:
        if key not in next(iter(estimates.values()))[0]:
            continue                                   # second order not computed
        dims = ("output", "parameter", "other_parameter")[:rank + 1]
        attrs = _index_attrs(method, long_name)
        data[var] = (dims, np.stack([estimates[o][0][key] for o in labels]), attrs)
        if f"{key}_conf" in estimates[labels[0]][0]:
            data[var][2]["ancillary_variables"] = f"{var}_confidence"
            data[f"{var}_confidence"] = (dims, np.stack(
                [estimates[o][0][f"{key}_conf"] for o in labels]), {
                **{k: v for k, v in attrs.items() if k in ("units", "comment")},
                "long_name": f"half-width of the bootstrap confidence interval of {var}",
                "confidence_level": options["conf_level"]})
    data["sample_count"] = (("output",), np.array([counts[o][0] for o in labels]),
                            {"units": "1", "long_name": "runs the indices rest on"})
    data["block_count"] = (("output",), np.array([counts[o][1] for o in labels]),
                           {"units": "1", "long_name": f"blocks of {design['block_size']} "
                                                       f"runs the indices rest on"})
    coords = {
        "output": ("output", labels, {"long_name": "recorded scalar output"}),
        "parameter": ("parameter", names, {"long_name": "sampled config key"}),
        "output_units": ("output", [str(estimates[o][1].get("units", "1")) for o in labels],
                         {"long_name": "units of the output"}),
        "output_long_name": ("output", [str(estimates[o][1].get("long_name", o))
                                        for o in labels], {"long_name": "what the output is"}),
    }
    if "second_order" in data:
        coords["other_parameter"] = ("other_parameter", names,
                                     {"long_name": "the second config key of a pair"})
    status = np.asarray(ds["status"])
    stamp = datetime.now(UTC).isoformat(timespec="seconds")
    out = xr.Dataset(data, coords=coords)
    out.attrs = {
        "Conventions": "CF-1.10",
        "title": f"tensionfield sensitivity indices ({method} design)",
        "source": f"tensionfield {__version__}",
        "history": f"{stamp} tensionfield {__version__} sensitivity",
        "design_method": method,
        "design_seed": int(design["seed"]),
        "design_samples": int(design["samples"]),
        "runs": int(status.size),
        "failed_runs": int((status == 1).sum()),
        "not_run": int((status == 2).sum()),
        "failed_samples": json.dumps(np.flatnonzero(status != 0).tolist()),
        "constant_outputs": json.dumps(constant),
        "confidence_level": options["conf_level"],
        "bootstrap_resamples": options["resamples"],
        "bootstrap_seed": options["seed"],
        "max_failed_fraction": options["max_failed"],
        "tensionfield_design": ds.attrs["tensionfield_design"],
        "tensionfield_sensitivity": json.dumps({"method": method, **options}),
    }
    return out


def _index_attrs(method: str, long_name: str) -> dict:
    if method == "morris":
        return {"long_name": long_name, "comment": "in the units of each output (output_units) "
                "per unit of the factor's normalised range (its quantile)"}
    return {"long_name": long_name, "units": "1"}


def write_indices(indices: xr.Dataset, path) -> None:
    """Write the indices whole or not at all (a temporary file, then renamed)."""
    from ..output.results import write_dataset

    write_dataset(indices, path)


def summary_lines(indices: xr.Dataset) -> list[str]:
    """What ``tensionfield sensitivity`` prints: the runs, failures, and per output each
    parameter's indices with their interval half-widths."""
    method = indices.attrs["design_method"]
    failed = json.loads(indices.attrs["failed_samples"])
    lines = [f"{indices.attrs['runs']} runs of a {method} design (seed "
             f"{indices.attrs['design_seed']}): {indices.attrs['failed_runs']} failed, "
             f"{indices.attrs['not_run']} not run"
             + (f" (samples {', '.join(map(str, failed[:20]))}"
                f"{' ...' if len(failed) > 20 else ''})" if failed else "")]
    shown = [(v, key) for v, key, _, rank in INDEX_VARIABLES[method] if rank == 1]
    width = max(len(str(p)) for p in indices.parameter.values)
    for output in indices.output.values:
        one = indices.sel(output=output)
        lines.append(f"  {output} [{one.output_units.values}]: {int(one.sample_count)} runs in "
                     f"{int(one.block_count)} blocks")
        for parameter in indices.parameter.values:
            cells = []
            for var, key in shown:
                value = float(one[var].sel(parameter=parameter))
                conf = f"{var}_confidence"
                spread = (f" ± {float(one[conf].sel(parameter=parameter)):.3g}"
                          if conf in one else "")
                cells.append(f"{key} {value:.3g}{spread}")
            if "dgsm" in one and np.isfinite(float(one.dgsm.sel(parameter=parameter))):
                # the derivative-based measures beside them ([record] derivatives)
                cells.append(f"DGSM {float(one.dgsm.sel(parameter=parameter)):.3g} "
                             f"(S_T <= {float(one.dgsm_total_bound.sel(parameter=parameter)):.3g})")
            lines.append(f"    {str(parameter):<{width}}  " + "   ".join(cells))
    constant = json.loads(indices.attrs["constant_outputs"])
    if constant:
        lines.append(f"  constant over the sample (no indices): {', '.join(constant)}")
    return lines
