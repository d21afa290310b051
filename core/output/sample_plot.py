"""Figures of a sampled sweep (a ``[design]`` other than the grid): a recorded quantity against
its sampled factors, one point per run.

The runs of a Sobol', Morris or Latin-hypercube design are ordered by the sampler, so a line
against the run number shows nothing; a scatter against a factor shows how the output follows
it and how much the other factors spread it (the picture first-order indices summarise).
``tensionfield plot SWEEP.nc --field QUANTITY`` draws one panel per factor, ``--against KEY``
one panel against that factor (its config key or its dimension's name).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from ..errors import ResultError
from .plotting import DPI, _axis_label, _check_output, _save, sweep_lines

PANEL = (4.2, 3.4)


def is_sampled(ds: xr.Dataset) -> bool:
    """Whether a sweep dataset was run with a sampled design (one dimension ``sample``)."""
    return "tensionfield_design" in ds.attrs and "sample" in ds.dims


def factor_dims(ds: xr.Dataset) -> dict[str, str]:
    """``{config key: coordinate name}`` of the design's factors, in the design's order."""
    found = {str(c.attrs["config_key"]): str(name) for name, c in ds.coords.items()
             if c.dims == ("sample",) and "config_key" in c.attrs}
    order = [str(k) for k in np.asarray(ds["parameter"])] if "parameter" in ds.coords else []
    return {k: found[k] for k in order if k in found} or found


def against_dims(ds: xr.Dataset, against: str | None) -> list[str]:
    """The coordinates to draw against: every factor's, or the one ``against`` names (a config
    key or a coordinate name)."""
    factors = factor_dims(ds)
    if against is None:
        return list(factors.values())
    if against in factors:
        return [factors[against]]
    if against in factors.values():
        return [against]
    raise ResultError(f"--against {against!r} is not a sampled factor of this sweep: choose "
                      f"one of {', '.join(factors)}")


def plot_samples(ds: xr.Dataset, quantity: str, output: str | Path, against: str | None = None,
                 hue: str | None = None, select: dict | None = None, *, dpi: int = DPI) -> Path:
    """Scatter of a sampled sweep's ``quantity`` against its factors (one panel each, or the
    one ``against`` names); a dimension of the quantity other than ``sample`` is fixed by
    ``select`` or drawn as ``hue`` (one colour per value).  Failed runs are left out and
    counted in the title.  Written whole or not at all."""
    if not is_sampled(ds):
        raise ResultError("this sweep was not run with a sampled design: --against needs a "
                          "[design] of sobol, morris or latin-hypercube (a grid sweep is drawn "
                          "against its axes with --x)")
    output = _check_output(output)
    dims = against_dims(ds, against)
    values = sweep_lines(ds, quantity, x="sample", hue=hue, select=select)
    rows = values.values.reshape(-1, values.sizes["sample"])
    hue = str(values.dims[0]) if values.ndim == 2 else None
    labels = ([str(v) for v in np.asarray(ds[hue])] if hue in ds.coords else
              [str(k) for k in range(len(rows))]) if hue else [None]
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(PANEL[0] * len(dims), PANEL[1] + 0.4), layout="constrained")
    FigureCanvasAgg(fig)
    for k, dim in enumerate(dims):
        ax = fig.add_subplot(1, len(dims), k + 1)
        for row, label in zip(rows, labels):
            ax.scatter(np.asarray(ds[dim]), row, s=9, alpha=0.7, label=label)
        ax.set_xlabel(_axis_label(ds, dim))
        if k == 0:
            ax.set_ylabel(_axis_label(ds, quantity))
        ax.grid(True, alpha=0.3)
    if hue is not None:
        fig.axes[-1].legend(title=_axis_label(ds, hue), fontsize="small")
    failed = int((ds["status"] != 0).sum()) if "status" in ds else 0
    notes = [f"{d} = {v}" for d, v in (select or {}).items()]
    notes += [f"{ds.sizes['sample']} runs of a {ds.attrs.get('design_method', 'sampled')} "
              f"design" + (f", {failed} failed or not run (left out)" if failed else "")]
    fig.suptitle(f"{ds[quantity].attrs.get('long_name', quantity)}\n{'; '.join(notes)}",
                 fontsize="medium")
    return _save(fig, output, dpi)
