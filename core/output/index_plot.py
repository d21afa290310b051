"""Figures of sensitivity indices: bars per parameter with their intervals, one panel per output.

The dataset is the one ``tensionfield sensitivity`` writes
(:func:`tensionfield.sweeps.sensitivity.sensitivity_indices`).  Sobol' designs draw the
first-order and total indices side by side, Morris designs μ* (with its interval) beside σ,
Latin hypercubes the first-order RBD-FAST index; each bar carries the half-width of its
bootstrap confidence interval as an error bar.  Where the runs recorded derivatives, Sobol'
panels add the derivative-based bound on the total index beside it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .export import ResultError
from .plotting import DPI, _check_output, _save, units_label

#: the bars of each design's panels: (variable, legend label)
BARS = {"sobol": (("first_order", "first order S_i"), ("total_order", "total S_Ti"),
                  ("dgsm_total_bound", "DGSM bound on S_Ti")),
        "morris": (("mu_star", "μ*"), ("sigma", "σ")),
        "latin-hypercube": (("first_order", "first order S_i (RBD-FAST)"),)}
PANEL_SIZE = (4.6, 3.4)


def is_indices(ds: xr.Dataset) -> bool:
    """Whether ``ds`` holds sensitivity indices (made by ``tensionfield sensitivity``)."""
    return "tensionfield_sensitivity" in ds.attrs


def _outputs(ds: xr.Dataset, outputs) -> list[str]:
    known = [str(o) for o in np.asarray(ds["output"])]
    if outputs is None:
        return known
    unknown = [o for o in outputs if o not in known]
    if unknown:
        raise ResultError(f"no indices of output(s) {', '.join(map(repr, unknown))} in this "
                          f"file: choose from {', '.join(known)}")
    return list(outputs)


def plot_indices(ds: xr.Dataset, output: str | Path, outputs: list[str] | None = None,
                 columns: int = 3, *, dpi: int = DPI) -> Path:
    """Bar charts of the indices of each output (all, or those named in ``outputs``), one
    panel per output in a grid of ``columns``, the parameters along x, the bootstrap intervals
    as error bars.  Written whole or not at all.

    Raises
    ------
    ResultError
        For a dataset that holds no indices, or an output it has no indices of.
    """
    if not is_indices(ds):
        raise ResultError("this file holds no sensitivity indices (no tensionfield_sensitivity "
                          "attribute): give the file tensionfield sensitivity wrote")
    output = _check_output(output)
    method = str(ds.attrs.get("design_method", ""))
    bars = [(v, label) for v, label in BARS.get(method, ()) if v in ds]
    if not bars:
        raise ResultError(f"this file holds no indices of a {method!r} design that can be drawn")
    chosen = _outputs(ds, outputs)
    rows = math.ceil(len(chosen) / columns)
    cols = min(columns, len(chosen))
    fig = Figure(figsize=(PANEL_SIZE[0] * cols, PANEL_SIZE[1] * rows), layout="constrained")
    FigureCanvasAgg(fig)
    parameters = [str(p) for p in np.asarray(ds["parameter"])]
    positions = np.arange(len(parameters))
    width = 0.8 / len(bars)
    for k, name in enumerate(chosen):
        ax = fig.add_subplot(rows, cols, k + 1)
        one = ds.sel(output=name)
        for j, (var, label) in enumerate(bars):
            values = np.asarray(one[var], dtype=float)
            conf = f"{var}_confidence"
            errors = np.asarray(one[conf], dtype=float) if conf in one else None
            ax.bar(positions + (j - (len(bars) - 1) / 2) * width, values, width, yerr=errors,
                   capsize=3, label=label)
        ax.axhline(0.0, color="0.4", linewidth=0.6)
        ax.set_xticks(positions, parameters, fontsize="x-small", rotation=25, ha="right")
        units = units_label(str(one["output_units"].values)) if method == "morris" else ""
        ax.set_title(f"{name}\n{int(one['sample_count'])} runs", fontsize="small")
        ax.set_ylabel(("elementary effect " + units).strip() if method == "morris"
                      else "index [1]", fontsize="small")
        ax.grid(True, axis="y", alpha=0.3)
        if k == 0:
            ax.legend(fontsize="x-small")
    level = ds.attrs.get("confidence_level", 0.95)
    fig.suptitle(f"sensitivity indices, {method} design; error bars: {100 * float(level):g} % "
                 f"bootstrap intervals", fontsize="medium")
    return _save(fig, output, dpi)
