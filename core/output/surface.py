"""A spatial membrane's deformed surface: its cells' stretch, its tension rays in space, and the
3-D view of a field on it (:func:`plot_surface`).

The surface drawn (and written by :func:`tensionfield.output.export.export_vtu` with
``deformed=True``) is the background triangles at the nodes' deformed positions ``x = X + u``:
the linear interpolation of the nodal displacements, exact for P1 and the drawing's chord
surface for the other bases.  On each triangle the map from the reference plane to the drawn
surface has the constant gradient

    F = [x₁ − x₀, x₂ − x₀] [X₁ − X₀, X₂ − X₀]⁻¹        (3 × 2, the reference triangle 2 × 2)

by the coordinates of the reference plane (of the triangle's frame on a curved reference, the
frame the result's directions are given in)
(:func:`~tensionfield.output.export.cell_gradients`), and a tension ray of reference direction ``r = (cos θ, sin θ)`` (the
recorded angle, weight-averaged over the cell as a line direction) lies along ``F r / |F r|``
on it (:func:`~tensionfield.output.export.deformed_rays`): material lines are carried by ``F``.  A ray is drawn where the
cell holds one (a wrinkled cell's ray, a taut cell's major principal direction).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.figure import Figure

from .export import (ResultError, cell_integration, deformed_positions, deformed_rays, require,
                     state_flags, step_index)
from .plotting import _check_output, _save, state_legend

#: the fields :func:`plot_surface` draws
SURFACE_FIELDS = ("state", "rays", "beta1", "beta2", "displacement")


def _face_values(ds: xr.Dataset, i: int, field: str, component: str | None):
    """``(values per face, label)`` of a scalar field on the faces."""
    triangles = np.asarray(ds["cell_node"], dtype=np.int64)
    if field in ("beta1", "beta2"):
        require(ds, (f"nodal_{field}",), f"field {field!r}")
        nodal, label = np.asarray(ds[f"nodal_{field}"][i], dtype=float), field.replace(
            "beta", "β")
    else:
        u = np.asarray(ds["displacement"][i], dtype=float)
        component = component or "magnitude"
        if component not in ("magnitude", "x", "y", "z")[:u.shape[1] + 1]:
            raise ResultError(f"field 'displacement' has no component {component!r}")
        nodal = (np.linalg.norm(u, axis=1) if component == "magnitude"
                 else u[:, "xyz".index(component)])
        units = ds["displacement"].attrs.get("units", "")
        label = f"displacement {component} [{units}]" if units else f"displacement {component}"
    return nodal[triangles].mean(axis=1), label


def plot_surface(ds: xr.Dataset, field: str, output: str | Path, step: int = -1,
                 component: str | None = None, *, elevation: float = 30.0,
                 azimuth: float = -60.0, figsize: tuple[float, float] = (7.0, 5.6),
                 dpi: int = 150) -> Path:
    """Draw a field on the deformed surface in a 3-D view (true scale) and write it.

    ``field``: ``state`` (the state per cell), ``rays`` (the state with the tension rays on
    the surface, :func:`~tensionfield.output.export.deformed_rays`), ``beta1``/``beta2`` (face averages of the nodal β),
    ``displacement`` (``component`` magnitude, x, y or z, face averages).  The view looks from
    ``elevation`` and ``azimuth`` (degrees, matplotlib's convention).  Written whole or not at
    all.
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    if field not in SURFACE_FIELDS:
        raise ResultError(f"the 3-D view draws {', '.join(SURFACE_FIELDS)}; got {field!r}")
    i = step_index(ds, step)
    require(ds, ("reference_position", "cell_node", "displacement"), "the 3-D view")
    output = _check_output(output)
    positions = deformed_positions(ds, i)
    triangles = np.asarray(ds["cell_node"], dtype=np.int64)
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    # the rays drawn over the faces: matplotlib's depth sort of whole collections would hide them
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    faces = Poly3DCollection(positions[triangles], linewidths=0.15, edgecolors="0.35")
    if field in ("state", "rays"):
        state, rank, colours, handles = state_legend(ds, i)
        faces.set_facecolor(ListedColormap(colours + ["#ffffff"])(
            np.where(state < 0, len(colours), rank)))
        fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize="small",
                   frameon=False)
    else:
        values, label = _face_values(ds, i, field, component)
        norm = Normalize(np.nanmin(values), np.nanmax(values))
        faces.set_array(values)
        faces.set_norm(norm)
        faces.set_cmap("viridis")
        fig.colorbar(faces, ax=ax, shrink=0.6, label=label)
    ax.add_collection3d(faces)
    if field == "rays":
        ray = deformed_rays(ds, i)
        keep = np.isfinite(ray).all(axis=1) & (state == _code(ds, "wrinkled"))
        centre = positions[triangles].mean(axis=1)
        cells, weights, _ = cell_integration(ds)
        half = 0.4 * np.sqrt(float(weights.sum()) / max(len(triangles), 1))
        segments = np.stack([centre - half * ray, centre + half * ray], axis=1)[keep]
        ax.add_collection3d(Line3DCollection(segments, colors="k", linewidths=0.8, zorder=3))
    low, high = positions.min(axis=0), positions.max(axis=0)
    ax.set(xlim=(low[0], high[0]), ylim=(low[1], high[1]), zlim=(low[2], high[2]))
    ax.set_box_aspect(np.maximum(high - low, 1e-3 * float(np.max(high - low))))
    ax.view_init(elev=elevation, azim=azimuth)
    units = ds["reference_position"].attrs.get("units", "")
    for axis, name in zip("xyz", ("x", "y", "z")):
        getattr(ax, f"set_{axis}label")(f"{name} [{units}]" if units else name)
    factor = f", load factor {float(ds['load_factor'][i]):.4g}" if "load_factor" in ds else ""
    ax.set_title(f"{field} on the deformed surface (true scale)\nstep {i}{factor}",
                 fontsize="medium")
    return _save(fig, output, dpi)


def _code(ds: xr.Dataset, meaning: str) -> int | None:
    codes, meanings = state_flags(ds)
    return int(codes[meanings.index(meaning)]) if meaning in meanings else None
