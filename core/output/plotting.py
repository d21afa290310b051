"""Figures of a result (state map, β fields, tension rays, displacement, stress) and of a sweep.

Figures are drawn on a bare :class:`matplotlib.figure.Figure` with the Agg canvas: no pyplot,
no display, no global figure registry (nothing to close), so plotting is safe in scripts,
servers and worker processes.  Files are written whole or not at all.

>>> import tensionfield as tf                                              # doctest: +SKIP
>>> ds = tf.run("studies/paper_examples/annulus_hub_torsion.toml")         # doctest: +SKIP
>>> plot_result(ds, "rays", "rays.png")                                    # doctest: +SKIP
PosixPath('rays.png')
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap, TwoSlopeNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.tri import Triangulation

from ..discretisation.nodes import boundary_edges_of
from .export import (
    ResultError,
    atomic_path,
    cell_average,
    cell_direction,
    cell_integration,
    cell_state,
    require,
    state_flags,
    step_index,
    wrinkling_hint,
)

#: the variables each field of :func:`plot_result` draws from
FIELD_VARIABLES = {
    "state": ("state",),
    "beta1": ("nodal_beta1",),
    "beta2": ("nodal_beta2",),
    "rays": ("tension_ray_angle", "state"),
    "displacement": ("displacement",),
    "stress": ("stress",),
}
COMPONENTS = {"displacement": ("magnitude", "x", "y", "z"),
              "stress": ("major", "minor", "xx", "yy", "xy")}
STATE_COLOURS = {"taut": "#9ecae1", "wrinkled": "#e6550d", "slack": "#bcbddc"}
#: the automatic magnification draws the largest displacement at this fraction of the extent
MAGNIFIED_FRACTION = 0.1
FIGSIZE = (6.4, 5.2)
DPI = 150


def is_sweep(ds: xr.Dataset) -> bool:
    """Whether ``ds`` is a parameter sweep (made by :mod:`tensionfield.sweeps`)."""
    return "tensionfield_sweep" in ds.attrs


def available_fields(ds: xr.Dataset) -> list[str]:
    """The fields of :func:`plot_result` that ``ds`` can draw."""
    return [f for f, names in FIELD_VARIABLES.items() if all(n in ds for n in names)]


def units_label(units: str | None) -> str:
    """A CF units string for display: ``"N mm-2"`` -> ``"[N mm⁻²]"``, ``"1"`` -> ``"[1]"``."""
    if not units:
        return ""
    table = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
    return "[" + re.sub(r"(?<=[A-Za-z])(-?\d+)", lambda m: m.group(1).translate(table),
                        str(units)) + "]"


def magnification(reference: np.ndarray, displacement: np.ndarray) -> float:
    """The default displacement scale of deformed shapes.

    The largest number of the 1-2-5 series that draws the largest displacement at most
    :data:`MAGNIFIED_FRACTION` of the domain's largest extent; 1 (true scale) when the
    displacements are that large already, or zero.

    >>> magnification(np.array([[0.0, 0.0], [600.0, 600.0]]), np.array([[0.8, 0.0], [0, 0]]))
    50.0
    """
    extent = float(np.ptp(reference, axis=0).max())
    largest = float(np.max(np.linalg.norm(displacement, axis=-1), initial=0.0))
    if not largest > 0 or not np.isfinite(largest):
        return 1.0
    target = MAGNIFIED_FRACTION * extent / largest
    if target <= 1.0:
        return 1.0
    decade = 10.0 ** np.floor(np.log10(target))
    return float(max(m for m in (1.0, 2.0, 5.0) if m * decade <= target * (1 + 1e-12)) * decade)


def _check_request(ds: xr.Dataset, field: str, component: str | None, scale) -> None:
    if is_sweep(ds):
        raise ResultError("this file is a parameter sweep, not a single run: use plot_sweep")
    if field not in FIELD_VARIABLES:
        raise ResultError(f"unknown field {field!r}: choose one of "
                          f"{', '.join(FIELD_VARIABLES)} (this file has "
                          f"{', '.join(available_fields(ds)) or 'none of them'})")
    names = FIELD_VARIABLES[field]
    if field == "stress" and "stress" not in ds and "principal_stress" in ds:
        names = ("principal_stress",)
    missing = [n for n in names if n not in ds]
    if missing:
        raise ResultError(f"field {field!r} needs {', '.join(missing)}, which this file lacks: "
                          f"{wrinkling_hint(ds)}. Fields this file has: "
                          f"{', '.join(available_fields(ds)) or 'none'}")
    choices = COMPONENTS.get(field, ())
    if field == "displacement" and ds.sizes.get("component", 2) == 2:
        choices = choices[:-1]          # z: a spatial membrane's only
    if component is not None and component not in choices:
        raise ResultError(f"field {field!r} has no component {component!r}"
                          + (f": choose one of {', '.join(choices)}" if choices
                             else "; it has no components, drop the option"))
    number = isinstance(scale, (int, float, np.number)) and not isinstance(scale, bool)
    if scale is not None and not (number and np.isfinite(scale) and scale >= 0):
        raise ResultError(f"scale must be a finite number >= 0, got {scale!r}")


def _check_output(output: str | Path) -> Path:
    output = Path(output)
    formats = FigureCanvasAgg(Figure()).get_supported_filetypes()
    if output.suffix.lstrip(".").lower() not in formats:
        raise ResultError(f"cannot write a figure as {str(output)!r}: give a file name ending "
                          f"in one of {', '.join('.' + f for f in sorted(formats))}")
    return output


def _save(fig: Figure, output: Path, dpi: int) -> Path:
    with atomic_path(output) as tmp:
        fig.savefig(tmp, dpi=dpi, format=output.suffix.lstrip(".").lower())
    return output


def _new_axes(figsize) -> tuple[Figure, object]:
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _boundary_segments(positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """``(E, 2, 2)`` end points of the domain outline (edges of one triangle only)."""
    return positions[boundary_edges_of(triangles)]


def _title(ds: xr.Dataset, what: str, i: int, extra: str = "") -> str:
    factor = f", load factor {float(ds['load_factor'][i]):.4g}" if "load_factor" in ds else ""
    return f"{what}\nstep {i} (of 0–{ds.sizes['step'] - 1}){factor}{extra}"


def plot_result(ds: xr.Dataset, field: str, output: str | Path, step: int = -1,
                deformed: bool | None = None, scale: float | None = None,
                component: str | None = None, *, figsize: tuple[float, float] = FIGSIZE,
                dpi: int = DPI, taut_rays: bool = True, max_rays: int = 2500) -> Path:
    """Draw one field of one step of a result and write it (PNG, PDF, SVG, ... by suffix).

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`tensionfield.run`, or the netCDF file it wrote, opened.
    field : {"state", "beta1", "beta2", "rays", "displacement", "stress"}
        ``state``: per background cell the membrane state holding most of its integration
        weight, in three colours, the legend giving each state's area fraction.
        ``beta1``/``beta2``: filled contours of the nodal (projected) β fields.
        ``rays``: the tension-ray line field, one segment per cell (subsampled to ``max_rays``)
        along the weight-averaged ray direction, dark where the cell is wrinkled, light grey
        along the major principal direction where taut (``taut_rays``), none where slack;
        always in the reference configuration (the recorded angle is a reference direction).
        ``displacement``: contours of its magnitude or a component, on the deformed shape.
        ``stress``: a stress component per cell (weight average).
    output : path
        Written whole or not at all; the suffix picks the format.
    step : int
        Load step (negative counts from the last).
    deformed : bool or None
        Draw on ``position + scale · displacement``; None: for ``displacement`` only.
    scale : float or None
        Displacement magnification of deformed shapes; None: :func:`magnification` (shown in
        the title).
    component : str or None
        ``displacement``: ``magnitude`` (default), ``x``, ``y``; ``stress``: ``major``
        (default), ``minor`` (principal), ``xx``, ``yy``, ``xy``.
    figsize, dpi
        Figure size in inches and resolution: the image is ``figsize · dpi`` pixels.
    taut_rays : bool
        ``rays``: also draw the major principal direction of taut cells (light grey).
    max_rays : int
        ``rays``: at most this many segments (see :func:`ray_segments`).

    Raises
    ------
    ResultError
        For a field the file lacks (saying why), an unknown field or component, a step out of
        range: before anything is drawn.
    """
    _check_request(ds, field, component, scale)
    output = _check_output(output)
    step_index(ds, step)
    fig, ax = _new_axes(figsize)
    draw_result(fig, ax, ds, field, step, deformed, scale, component, taut_rays=taut_rays,
                max_rays=max_rays)
    return _save(fig, output, dpi)


def plot_panels(panels, field: str, output: str | Path, step: int = -1, columns: int = 2,
                component: str | None = None, *, panel_size: tuple[float, float] = (5.0, 4.2),
                dpi: int = DPI, **options) -> Path:
    """Results side by side: ``panels`` is a sequence of ``(caption, dataset)``, each drawn as
    :func:`plot_result` would, captioned, in a grid of ``columns``."""
    panels = list(panels)
    if not panels:
        raise ResultError("plot_panels needs at least one (caption, dataset) panel")
    for _, ds in panels:
        _check_request(ds, field, component, options.get("scale"))
        step_index(ds, step)
    output = _check_output(output)
    rows = -(-len(panels) // columns)
    cols = min(columns, len(panels))
    fig = Figure(figsize=(panel_size[0] * cols, panel_size[1] * rows), layout="constrained")
    FigureCanvasAgg(fig)
    for k, (caption, ds) in enumerate(panels):
        ax = fig.add_subplot(rows, cols, k + 1)
        before = len(fig.legends)
        draw_result(fig, ax, ds, field, step, component=component, **options)
        # a panel's legend (its states' area fractions) goes under its own axes, not the figure
        for legend in fig.legends[before:]:
            fig.legends.remove(legend)
            ax.legend(handles=legend.legend_handles,
                      labels=[t.get_text() for t in legend.get_texts()], loc="upper center",
                      bbox_to_anchor=(0.5, -0.14), ncols=2, fontsize="x-small", frameon=False)
        ax.set_title(f"{caption}\n{ax.get_title()}", fontsize="small")
    return _save(fig, output, dpi)


def draw_result(fig: Figure, ax, ds: xr.Dataset, field: str, step: int = -1,
                deformed: bool | None = None, scale: float | None = None,
                component: str | None = None, *, taut_rays: bool = True,
                max_rays: int = 2500) -> None:
    """Draw one field of one step on the given axes (the options of :func:`plot_result`)."""
    _check_request(ds, field, component, scale)
    i = step_index(ds, step)
    require(ds, ("reference_position", "cell_node", "displacement"), f"field {field!r}")
    if deformed is None:
        deformed = field == "displacement"
    if field == "rays" and deformed:
        raise ResultError("tension rays are drawn in the reference configuration (the recorded "
                          "angle is a reference direction): drop the deformed option")
    reference = np.asarray(ds["reference_position"], dtype=float)
    displacement = np.asarray(ds["displacement"][i], dtype=float)
    triangles = np.asarray(ds["cell_node"], dtype=np.int64)
    if deformed and scale is None:
        scale = magnification(reference, displacement)
    positions = reference + (scale or 0.0) * displacement if deformed else reference
    # a spatial membrane in plan view (its out-of-plane displacement: component z)
    reference, positions = reference[:, :2], positions[:, :2]
    tri = Triangulation(positions[:, 0], positions[:, 1], triangles)
    draw = {"state": _draw_state, "beta1": _draw_beta, "beta2": _draw_beta, "rays": _draw_rays,
            "displacement": _draw_displacement, "stress": _draw_stress}[field]
    what = draw(fig, ax, ds, i, tri, field=field, component=component, taut_rays=taut_rays,
                max_rays=max_rays)
    if deformed:
        ax.add_collection(LineCollection(_boundary_segments(reference, triangles), colors="0.5",
                                         linewidths=0.6, linestyles="--"))
    ax.add_collection(LineCollection(_boundary_segments(positions, triangles), colors="k",
                                     linewidths=0.6))
    ax.set_aspect("equal")
    ax.autoscale_view()
    length = units_label(ds["reference_position"].attrs.get("units"))
    ax.set_xlabel(f"x {length}".strip())
    ax.set_ylabel(f"y {length}".strip())
    extra = f", deformed shape (displacements ×{scale:g})" if deformed else ""
    ax.set_title(_title(ds, what, i, extra), fontsize="medium")


def state_legend(ds: xr.Dataset, i: int) -> tuple[np.ndarray, np.ndarray, list, list]:
    """``(state per cell, its rank among the flag codes, a colour per code, legend handles)``
    of step ``i``: the handles of the states present, each with its area fraction."""
    codes, meanings = state_flags(ds)
    state = cell_state(ds, i)
    rank = np.searchsorted(codes, state)
    fallback = ("#1b9e77", "#7570b3", "#e7298a", "#66a61e")
    colours = [STATE_COLOURS.get(m, fallback[k % len(fallback)]) for k, m in enumerate(meanings)]
    flags = np.asarray(ds["state"][i])
    weights = np.asarray(ds["point_weight"], dtype=float)
    fraction = np.array([weights[flags == c].sum() for c in codes]) / weights.sum()
    handles = [Patch(facecolor=colours[k], edgecolor="k", linewidth=0.5,
                     label=f"{meanings[k]} ({100 * fraction[k]:.0f} % of the area)")
               for k in np.unique(rank[state >= 0])]
    return state, rank, colours, handles


def _draw_state(fig, ax, ds, i, tri, **_) -> str:
    state, rank, colours, handles = state_legend(ds, i)
    tri.set_mask(state < 0)
    ax.tripcolor(tri, facecolors=np.where(state < 0, 0, rank).astype(float),
                 cmap=ListedColormap(colours), vmin=-0.5, vmax=len(colours) - 0.5,
                 edgecolors="face", linewidth=0.3)
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize="small",
               frameon=False)
    return "membrane state per cell (majority of the integration weight)"


def _levels(values: np.ndarray):
    """Contour levels: 11 automatic ones, or a thin band around a constant field."""
    low, high = float(np.nanmin(values)), float(np.nanmax(values))
    if high > low:
        return 11
    width = 1e-6 * max(abs(low), 1.0)
    return np.array([low - width, low + width])


def _contours(fig, ax, tri, values, label) -> None:
    filled = ax.tricontourf(tri, values, levels=_levels(values), cmap="viridis")
    bar = fig.colorbar(filled, ax=ax, shrink=0.85)
    bar.set_label(label)
    if np.ptp(values) == 0:
        bar.set_ticks([float(values[0])])


def cell_wise(ds: xr.Dataset) -> bool:
    """True for a run whose wrinkle model declares its state uniform per cell (the trait
    ``uniform_per_cell`` of its registered record): its β fields are drawn per cell, as the model
    defines them, not as a projection that would smear (and overshoot below zero at) the jumps
    between cells.  False for a model that is not registered here."""
    from ..errors import PluginError
    from ..plugin_framework.registry import get_registry

    try:
        config = json.loads(ds.attrs.get("tensionfield_config", "{}"))
    except ValueError:
        return False
    name = (config.get("wrinkling") or {}).get("type")
    if not isinstance(name, str):
        return False
    try:
        return bool(get_registry().get("wrinkle_model", name).uniform_per_cell)
    except PluginError:
        return False


def _draw_beta(fig, ax, ds, i, tri, field, **_) -> str:
    symbol = {"beta1": "β₁", "beta2": "β₂"}[field]
    if cell_wise(ds) and field in ds:
        var = ds[field]
        cells, weights, n_cells = cell_integration(ds)
        mean = cell_average(np.asarray(var[i], dtype=float), cells, weights, n_cells)
        tri.set_mask(~np.isfinite(mean))
        mesh = ax.tripcolor(tri, facecolors=np.nan_to_num(mean), cmap="viridis",
                            edgecolors="face", linewidth=0.3)
        units = units_label(var.attrs.get("units"))
        fig.colorbar(mesh, ax=ax, shrink=0.85).set_label(f"{symbol} {units}, per cell")
        return f"{symbol}: {var.attrs.get('long_name', field)} {units}, uniform per cell"
    var = ds[f"nodal_{field}"]
    values = np.asarray(var[i], dtype=float)
    units = units_label(var.attrs.get("units"))
    _contours(fig, ax, tri, values, f"{symbol} {units}")
    meaning = ds[field].attrs.get("long_name", field) if field in ds else field
    constant = f" = {values[0]:g} everywhere" if np.ptp(values) == 0 else ""
    return f"{symbol}{constant}: {meaning} {units}, nodal projection"


def ray_segments(ds: xr.Dataset, step: int = -1, max_rays: int = 2500
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Tension-ray segments of a step: ``(segments (n, 2, 2), state (n,))``, one per cell.

    Each segment is centred at the cell's weight-averaged integration point, along the cell's
    weight-averaged ray direction (:func:`~tensionfield.output.export.cell_direction`), of length
    0.8 times the mean spacing of the segments; when there are more cells than ``max_rays``, one
    cell per square of a grid is kept, the grid coarsened until at most ``max_rays`` remain.
    """
    i = step_index(ds, step)
    if isinstance(max_rays, bool) or not isinstance(max_rays, (int, np.integer)) or max_rays < 1:
        raise ResultError(f"max_rays must be a positive integer, got {max_rays!r}")
    require(ds, ("tension_ray_angle", "state", "point_position"), "the tension rays")
    cells, weights, n_cells = cell_integration(ds)
    centre = cell_average(np.asarray(ds["point_position"], dtype=float), cells, weights, n_cells)
    angle = cell_direction(np.asarray(ds["tension_ray_angle"][i], dtype=float), cells, weights,
                           n_cells)
    state = cell_state(ds, i)
    keep = np.flatnonzero(np.isfinite(angle) & (state >= 0))
    area = float(weights.sum())
    side = np.sqrt(area / max_rays)
    while len(keep) > max_rays:  # a few passes: partly covered squares add to the count
        square = np.floor(centre[keep] / side).astype(np.int64)
        _, first = np.unique(square, axis=0, return_index=True)
        if len(first) <= max_rays:
            keep = keep[np.sort(first)]
        side *= 1.1 * np.sqrt(len(first) / max_rays)
    half = 0.4 * np.sqrt(area / max(len(keep), 1))
    offset = half * np.stack([np.cos(angle[keep]), np.sin(angle[keep])], axis=-1)
    segments = np.stack([centre[keep] - offset, centre[keep] + offset], axis=1)
    return segments, state[keep]


def _draw_rays(fig, ax, ds, i, tri, taut_rays, max_rays, **_) -> str:
    codes, meanings = state_flags(ds)
    segments, state = ray_segments(ds, i, max_rays)
    code = {m: c for c, m in zip(codes, meanings)}
    handles = []
    if taut_rays and "taut" in code:
        ax.add_collection(LineCollection(segments[state == code["taut"]], colors="0.7",
                                         linewidths=0.8))
        handles.append(Line2D([], [], color="0.7", linewidth=0.8,
                              label="taut: major principal direction"))
    if "wrinkled" in code:
        ax.add_collection(LineCollection(segments[state == code["wrinkled"]], colors="k",
                                         linewidths=1.2))
        handles.append(Line2D([], [], color="k", linewidth=1.2, label="wrinkled: tension ray"))
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize="small",
               frameon=False)
    return "tension rays (wrinkled cells), reference configuration"


def _draw_displacement(fig, ax, ds, i, tri, component, **_) -> str:
    var = ds["displacement"]
    u = np.asarray(var[i], dtype=float)
    component = component or "magnitude"
    values = np.linalg.norm(u, axis=1) if component == "magnitude" else \
        u[:, "xyz".index(component)]
    what = f"displacement {component if component == 'magnitude' else component + ' component'}"
    label = f"{what} {units_label(var.attrs.get('units'))}"
    _contours(fig, ax, tri, values, label)
    if "displacement_determined" in ds:
        # the nodes whose displacement the answer does not determine (a flat direction of the
        # exact relaxed energy moves them): their colour is one of many equilibria's
        free = np.asarray(ds["displacement_determined"][i]) == 0
        if free.any():
            ax.scatter(np.asarray(tri.x)[free], np.asarray(tri.y)[free], marker="x", s=14,
                       c="k", linewidths=0.8, zorder=3,
                       label=f"displacement not determined ({int(free.sum())} nodes)")
            ax.legend(loc="upper right", fontsize="small", framealpha=0.8)
    return label


def principal_values(symmetric: np.ndarray) -> np.ndarray:
    """``(..., 3)`` components xx, yy, xy -> ``(..., 2)`` principal values (minor, major)."""
    mean = 0.5 * (symmetric[..., 0] + symmetric[..., 1])
    radius = np.hypot(0.5 * (symmetric[..., 0] - symmetric[..., 1]), symmetric[..., 2])
    return np.stack([mean - radius, mean + radius], axis=-1)


def _draw_stress(fig, ax, ds, i, tri, component, **_) -> str:
    component = component or "major"
    cells, weights, n_cells = cell_integration(ds)
    kind = ds["stress"].attrs.get("long_name", "stress") if "stress" in ds else "stress"
    if component in ("major", "minor"):
        k = ("minor", "major").index(component)
        if "principal_stress" in ds:
            var = ds["principal_stress"]
            values = np.asarray(var[i], dtype=float)[:, k]
        else:
            var = ds["stress"]
            values = principal_values(np.asarray(var[i], dtype=float))[:, k]
        what = f"{component} principal value of the {kind}"
        short = f"{component} principal stress"
    else:
        var = ds["stress"]
        labels = [str(c) for c in np.asarray(ds["tensor_component"])]
        values = np.asarray(var[i], dtype=float)[:, labels.index(component)]
        what, short = f"{kind}, {component} component", f"stress {component}"
    mean = cell_average(values, cells, weights, n_cells)
    tri.set_mask(~np.isfinite(mean))
    low, high = float(np.nanmin(mean)), float(np.nanmax(mean))
    norm = TwoSlopeNorm(0.0, low, high) if low < 0 < high else None
    mesh = ax.tripcolor(tri, facecolors=np.nan_to_num(mean), cmap="RdBu_r" if norm else
                        "viridis", norm=norm, edgecolors="face", linewidth=0.3)
    units = units_label(var.attrs.get("units"))
    fig.colorbar(mesh, ax=ax, shrink=0.85).set_label(f"{short} {units}, cell average")
    return f"{what} {units}"


def sweep_axes(ds: xr.Dataset) -> list[str]:
    """The sweep's axis dimensions: those whose coordinate names a ``config_key``."""
    return [str(d) for d in ds.dims if d in ds.coords and "config_key" in ds[d].attrs]


def _describe(ds: xr.Dataset, dim: str) -> str:
    values = np.asarray(ds[dim]).tolist() if dim in ds.coords else f"{ds.sizes[dim]} positions"
    return f"{dim} ({values})"


def sweep_lines(ds: xr.Dataset, quantity: str, x: str | None = None, hue: str | None = None,
                select: dict | None = None) -> xr.DataArray:
    """The values :func:`plot_sweep` draws: ``quantity`` with dims ``(hue, x)`` or ``(x,)``.

    ``x`` defaults to the first sweep axis of length > 1 with numeric values (else the first of
    length > 1), ``hue`` to the next remaining one.  Every other dimension must be fixed by
    ``select`` (a coordinate value, or an integer position for a dimension without
    coordinate) or have length 1.  Cases whose ``status`` is not 0 (failed, not run) are NaN.
    """
    if not is_sweep(ds):
        raise ResultError("this file is not a parameter sweep (no tensionfield_sweep attribute): "
                          "plot a single run with plot_result")
    recorded = [str(n) for n, v in ds.data_vars.items() if v.dtype.kind in "biuf"]
    if quantity not in recorded:
        raise ResultError(f"unknown sweep quantity {quantity!r}: choose one of "
                          f"{', '.join(recorded)}")
    var = ds[quantity]
    select = dict(select or {})
    for dim, value in select.items():
        if dim not in var.dims:
            raise ResultError(f"select: {quantity} has no dimension {dim!r} (its dimensions: "
                              f"{', '.join(map(str, var.dims))})")
        if dim in ds.coords and value not in np.asarray(ds[dim]).tolist():
            raise ResultError(f"select: {dim} = {value!r} is not one of "
                              f"{np.asarray(ds[dim]).tolist()}")
        if dim not in ds.coords and value not in range(ds.sizes[dim]):
            raise ResultError(f"select: {dim} has no coordinate; give a position 0 to "
                              f"{ds.sizes[dim] - 1}, got {value!r}")
    free = [str(d) for d in var.dims if d not in select and var.sizes[d] > 1]
    axes = sweep_axes(ds)
    if x is None:
        numeric = [d for d in free if d in axes and np.asarray(ds[d]).dtype.kind in "iuf"]
        candidates = numeric or [d for d in free if d in axes] or free
        if not candidates:
            raise ResultError(f"{quantity} varies along no dimension here: nothing to plot "
                              f"against")
        x = candidates[0]
    if hue is None:
        rest = [d for d in free if d != x]
        hue = next((d for d in rest if d in axes), rest[0] if rest else None)
    for name, dim in (("x", x), ("hue", hue)):
        if dim is not None and (dim not in var.dims or dim in select):
            raise ResultError(f"{name} = {dim!r} is not a free dimension of {quantity} (free: "
                              f"{', '.join(free) or 'none'})")
    if hue == x:
        raise ResultError(f"x and hue are both {x!r}: give two different dimensions")
    unfixed = [d for d in free if d not in (x, hue)]
    if unfixed:
        named = ", ".join(_describe(ds, d) for d in unfixed)
        raise ResultError(f"{quantity} also varies along {named}: fix each with select (e.g. "
                          f"select={{{unfixed[0]!r}: ...}}) or use it as x or hue")
    by_label = {d: v for d, v in select.items() if d in ds.coords}
    by_position = {d: v for d, v in select.items() if d not in ds.coords}
    values = var.sel(by_label).isel(by_position)
    if "status" in ds:
        status = ds["status"]
        status = status.sel({d: v for d, v in by_label.items() if d in status.dims})
        values = values.where(status == 0)
    values = values.squeeze([d for d in values.dims if d not in (x, hue)], drop=True)
    return values.transpose(*[d for d in (hue, x) if d is not None])


def _axis_label(ds: xr.Dataset, name: str) -> str:
    if name not in ds.variables:
        return name
    var = ds[name]
    units = units_label(var.attrs.get("units")) if var.dtype.kind in "biuf" else ""
    return f"{var.attrs.get('long_name', name)} {units}".strip()


def plot_sweep(ds: xr.Dataset, quantity: str, output: str | Path, x: str | None = None,
               hue: str | None = None, select: dict | None = None, *,
               figsize: tuple[float, float] = FIGSIZE, dpi: int = DPI) -> Path:
    """Line plot of a sweep's recorded ``quantity`` against ``x``, one line per ``hue`` value.

    Failed and skipped cases (``status`` != 0) are gaps; see :func:`sweep_lines` for the
    defaults of ``x``/``hue`` and the use of ``select``.  Written whole or not at all.

    Raises
    ------
    ResultError
        For a dataset that is not a sweep, an unknown quantity, or a dimension left neither
        selected, nor ``x``/``hue``, nor of length 1 (named, with its values).
    """
    output = _check_output(output)
    lines = sweep_lines(ds, quantity, x, hue, select)
    x = str(lines.dims[-1])
    hue = str(lines.dims[0]) if lines.ndim == 2 else None
    xs = np.asarray(ds[x]) if x in ds.coords else np.arange(lines.sizes[x])
    categorical = xs.dtype.kind not in "iuf"
    positions = np.arange(len(xs)) if categorical else xs
    fig, ax = _new_axes(figsize)
    rows = lines.values.reshape(-1, lines.sizes[x])
    labels = [str(v) for v in np.asarray(ds[hue])] if hue in ds.coords else \
        [str(k) for k in range(len(rows))] if hue else [None]
    for row, label in zip(rows, labels):  # one line per hue value
        ax.plot(positions, row, marker="o", linestyle="none" if categorical else "-",
                label=label)
    if categorical:
        ax.set_xticks(positions, [str(v) for v in xs])
    ax.set_xlabel(_axis_label(ds, x))
    ax.set_ylabel(_axis_label(ds, quantity))
    if hue is not None:
        ax.legend(title=_axis_label(ds, hue), fontsize="small")
    fixed = ", ".join(f"{d} = {v}" for d, v in (select or {}).items())
    failed = 0
    if "status" in ds:
        status = ds["status"]
        chosen = {d: v for d, v in (select or {}).items() if d in status.dims}
        failed = int((status.sel(chosen) != 0).sum())
    notes = "; ".join(n for n in (fixed, f"{failed} failed or skipped case(s) left as gaps"
                                  if failed else "") if n)
    ax.set_title(ds[quantity].attrs.get("long_name", quantity) + (f"\n{notes}" if notes else ""),
                 fontsize="medium")
    ax.grid(True, alpha=0.3)
    return _save(fig, output, dpi)
