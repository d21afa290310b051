"""A result step as a ParaView file, and the per-cell views of a result that figures share.

:func:`export_vtu` writes the background triangles of one step through meshio, in the reference
configuration or on the deformed surface (:func:`deformed_positions`; the rays carried onto it
by each cell's stretch, :func:`cell_gradients`, :func:`deformed_rays`): the nodal fields
as point data (``displacement`` as a 3-vector, so ParaView's *Warp By Vector* applies it), every
integration-point field averaged over each cell as cell data.  The helpers below it
(:func:`step_index`, :func:`cell_average`, :func:`cell_majority`, :func:`cell_direction`,
are the single implementation that :mod:`tensionfield.output.plotting` uses too; files are written
by :func:`tensionfield.output.safe_output.atomic_path`, as every writer.

>>> import tensionfield as tf                                        # doctest: +SKIP
>>> ds = tf.run(tf.example_path("plate_tension.toml"))               # doctest: +SKIP
>>> export_vtu(ds, "plate.vtu")                                      # doctest: +SKIP
PosixPath('plate.vtu')
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import xarray as xr

from ..errors import ResultError
from .safe_output import atomic_path

#: variables that only a run with a wrinkling model records
WRINKLING_VARIABLES = ("state", "beta1", "beta2", "tension_ray_angle", "principal_stress",
                       "principal_strain", "thickness", "nodal_beta1", "nodal_beta2",
                       "area_fraction")


def step_index(ds: xr.Dataset, step: int) -> int:
    """The non-negative index of ``step`` (negative counts from the end), checked."""
    if "tensionfield_sweep" in ds.attrs:
        raise ResultError("this file is a parameter sweep, not a single run: plot its recorded "
                          "quantities with plot_sweep (tensionfield plot-sweep)")
    n = ds.sizes.get("step", 0)
    if n == 0:
        raise ResultError("this dataset has no 'step' dimension: it is not a tensionfield "
                          "result (written by tensionfield run)")
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)):
        raise ResultError(f"step must be an integer, got {step!r}")
    if not -n <= step < n:
        factors = ", ".join(f"{v:g}" for v in np.asarray(ds["load_factor"]).ravel()) \
            if "load_factor" in ds else "?"
        raise ResultError(f"step {step} is out of range: this file has {n} step(s), 0 to "
                          f"{n - 1} (or -1 to -{n} counting from the last); load factors "
                          f"{factors}")
    return int(step) % n


def check_result(ds: xr.Dataset, where: str = "the result") -> None:
    """Refuse a single run's result that cannot be drawn or exported faithfully: node positions
    or displacements that are not finite, triangles or integration points whose indices lie
    outside the nodes and cells (a file edited or damaged after the run wrote it)."""
    if any(name not in ds for name in ("reference_position", "displacement", "cell_node")):
        return   # not a run's result: plot and export say what it lacks
    positions = np.asarray(ds["reference_position"])
    n_nodes = ds.sizes.get("node", 0)
    if positions.ndim != 2 or positions.shape[1] not in (2, 3) \
            or not np.issubdtype(positions.dtype, np.floating):
        raise ResultError(f"{where}: reference_position is not (node, 2) numbers (or (node, 3) "
                          f"of a spatial membrane): the file is damaged; run the config again")
    for name in ("reference_position", "displacement", "point_position", "point_weight"):
        if name in ds and not np.isfinite(np.asarray(ds[name], dtype=float)).all():
            bad = int((~np.isfinite(np.asarray(ds[name], dtype=float))).sum())
            raise ResultError(f"{where}: {name} holds {bad} value(s) that are not finite "
                              f"numbers: the file is damaged; run the config again")
    for name, dim, low in (("cell_node", "node", 0), ("point_cell", "cell", -1)):
        if name not in ds:
            continue
        index = np.asarray(ds[name])
        count = n_nodes if dim == "node" else ds.sizes.get("cell", 0)
        if not np.issubdtype(index.dtype, np.integer) or (
                index.size and (index.min() < low or index.max() >= count)):
            raise ResultError(f"{where}: {name} holds indices outside the {count} {dim}s (or "
                              f"not integers): the file is damaged; run the config again")


def _wrinkle_model_names() -> list[str]:
    from ..plugin_framework.registry import get_registry

    return get_registry().names("wrinkle_model")


def wrinkling_hint(ds: xr.Dataset) -> str:
    """Why a wrinkling variable is missing from ``ds`` and what to change."""
    try:
        wrinkling = json.loads(ds.attrs["tensionfield_config"]).get("wrinkling", {}).get("type")
    except (KeyError, TypeError, ValueError, AttributeError):
        wrinkling = None
    if wrinkling is None and "state" not in ds:
        return ("no wrinkling model in this run ([wrinkling] type is not set: the plain "
                "elastic law, no membrane states); run with a [wrinkling] type: one of "
                + ", ".join(_wrinkle_model_names()) + " (tensionfield plugins describes them)")
    return "the file does not record it"


def require(ds: xr.Dataset, names, purpose: str) -> None:
    """Raise :class:`ResultError` naming the variables of ``names`` that ``ds`` lacks."""
    missing = [name for name in names if name not in ds]
    if missing:
        why = (wrinkling_hint(ds) if set(missing) & set(WRINKLING_VARIABLES)
               else "the file does not record it")
        raise ResultError(f"{purpose} needs {', '.join(missing)}, which this file lacks: {why}. "
                          f"Its variables: {', '.join(sorted(map(str, ds.data_vars)))}")


def cell_integration(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray, int]:
    """``(point_cell, point_weight, n_cells)``, points of no cell (``-1``) weighted zero."""
    require(ds, ("cell_node", "point_cell", "point_weight"), "a per-cell field")
    cells = np.asarray(ds["point_cell"], dtype=np.int64)
    weights = np.where(cells >= 0, np.asarray(ds["point_weight"], dtype=float), 0.0)
    return np.maximum(cells, 0), weights, int(ds.sizes["cell"])


def cell_average(values: np.ndarray, point_cell: np.ndarray, point_weight: np.ndarray,
                 n_cells: int) -> np.ndarray:
    """Weight-averaged point values per cell: ``(n_points, ...) -> (n_cells, ...)``.

    NaN where a cell holds no integration weight.

    >>> cell_average(np.array([1.0, 3.0, 5.0]), np.array([0, 0, 1]), np.array([1.0, 3.0, 1.0]), 3)
    array([2.5, 5. , nan])
    """
    values = np.asarray(values, dtype=float)
    flat = values.reshape(len(values), -1)
    k = flat.shape[1]
    index = (point_cell[:, None] * k + np.arange(k)).ravel()
    sums = np.bincount(index, weights=(point_weight[:, None] * flat).ravel(),
                       minlength=n_cells * k).reshape(n_cells, k)
    total = np.bincount(point_cell, weights=point_weight, minlength=n_cells)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(total[:, None] > 0, sums / total[:, None], np.nan)
    return mean.reshape(n_cells, *values.shape[1:])


def cell_majority(flags: np.ndarray, codes: np.ndarray, point_cell: np.ndarray,
                  point_weight: np.ndarray, n_cells: int) -> np.ndarray:
    """Per cell, the flag code holding most of its integration weight (-1: no weight).

    A tie goes to the code listed first in ``codes``.

    >>> cell_majority(np.array([0, 1, 1, 2]), np.array([0, 1, 2]), np.array([0, 0, 0, 1]),
    ...               np.array([3.0, 1.0, 1.0, 1.0]), 3)
    array([ 0,  2, -1])
    """
    codes = np.asarray(codes)
    rank = np.searchsorted(codes, flags)
    unknown = (rank >= len(codes)) | (codes[np.minimum(rank, len(codes) - 1)] != flags)
    if np.any(unknown):
        raise ResultError(f"flag value {flags[unknown][0]} is not one of the flag_values "
                          f"{codes.tolist()}")
    tally = np.bincount(point_cell * len(codes) + rank, weights=point_weight,
                        minlength=n_cells * len(codes)).reshape(n_cells, len(codes))
    return np.where(tally.sum(axis=1) > 0, codes[np.argmax(tally, axis=1)], -1)


def cell_direction(angle: np.ndarray, point_cell: np.ndarray, point_weight: np.ndarray,
                   n_cells: int) -> np.ndarray:
    """Weight-averaged line directions per cell (radians from x in (-π/2, π/2], NaN: none).

    Lines have no sense, so the average is that of the doubled angle: θ and θ + π agree.

    >>> np.round(cell_direction(np.array([1.5, -1.5]), np.array([0, 0]), np.ones(2), 1), 6)
    array([1.570796])
    """
    doubled = np.stack([np.cos(2 * angle), np.sin(2 * angle)], axis=-1)
    mean = cell_average(doubled, point_cell, point_weight, n_cells)
    direction = 0.5 * np.arctan2(mean[:, 1], mean[:, 0])
    return np.where(direction <= -np.pi / 2 + 1e-12, direction + np.pi, direction)


def state_flags(ds: xr.Dataset) -> tuple[np.ndarray, list[str]]:
    """The ``state`` variable's ``(flag_values, flag_meanings)``, sorted by code."""
    require(ds, ("state",), "the membrane state")
    attrs = ds["state"].attrs
    codes = np.atleast_1d(np.asarray(attrs.get("flag_values", [0, 1, 2]), dtype=np.int64))
    meanings = str(attrs.get("flag_meanings", "taut wrinkled slack")).split()
    if len(meanings) != len(codes):
        raise ResultError(f"state: flag_values {codes.tolist()} and flag_meanings {meanings} "
                          f"differ in length")
    order = np.argsort(codes)
    return codes[order], [meanings[i] for i in order]


def cell_state(ds: xr.Dataset, step: int) -> np.ndarray:
    """Per cell, the membrane state code holding most of its integration weight (-1: none)."""
    i = step_index(ds, step)
    codes, _ = state_flags(ds)
    cells, weights, n_cells = cell_integration(ds)
    flags = np.asarray(ds["state"][i], dtype=np.int64)
    return cell_majority(flags, codes, cells, weights, n_cells)


def _pad3(vectors: np.ndarray) -> np.ndarray:
    """Points or vectors with three components (a plane result's with z = 0)."""
    if vectors.shape[1] == 3:
        return vectors
    return np.concatenate([vectors, np.zeros((len(vectors), 1))], axis=1)


def _labels(ds: xr.Dataset, dim: str) -> list[str]:
    if dim in ds.coords:
        return [str(v) for v in np.asarray(ds[dim])]
    return [str(k) for k in range(ds.sizes[dim])]


def deformed_positions(ds: xr.Dataset, step: int = -1, scale: float = 1.0) -> np.ndarray:
    """``X + scale · u`` ``(N, 3)`` at the nodes (a plane result's with ``z = 0``)."""
    i = step_index(ds, step)
    require(ds, ("reference_position", "displacement"), "the deformed surface")
    reference = np.asarray(ds["reference_position"], dtype=float)
    u = np.asarray(ds["displacement"][i], dtype=float)
    positions = reference + scale * u
    if positions.shape[1] == 2:
        positions = np.column_stack([positions, np.zeros(len(positions))])
    return positions


def reference_frames(reference: np.ndarray, triangles: np.ndarray,
                     axis=(1.0, 0.0, 0.0)) -> np.ndarray:
    """The orthonormal tangent frames ``T (M, 3, 2)`` of the reference triangles in which the
    result's directions (ray angles, stress components) are given: ``x``, ``y`` for a plane
    reference; for a curved one ``T₁`` the frame axis (``[geometry] frame_axis``) on the
    triangle's plane, ``T₂ = n × T₁`` (:func:`tensionfield.problem.surfaces.tangent_frames`,
    at the flat triangle through the corners)."""
    from ..problem.surfaces import tangent_frames

    reference = np.asarray(reference, dtype=float)
    if reference.shape[1] == 2 or np.ptp(reference[:, 2]) <= 1e-12 * (
            float(np.ptp(reference, axis=0).max()) or 1.0):
        return np.broadcast_to(np.eye(3, 2), (len(triangles), 3, 2))
    X = reference[triangles]
    return tangent_frames(np.stack([X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]], axis=-1),
                          axis)[0][:, :, :2]


def cell_gradients(reference: np.ndarray, positions: np.ndarray, triangles: np.ndarray,
                   frames: np.ndarray | None = None) -> np.ndarray:
    """``F (M, 3, 2)`` of the linear map of each reference triangle onto the triangle of
    ``positions`` ``(N, 3)``, by the coordinates of its frame (``frames``, default
    :func:`reference_frames`): ``F = Δx (ΔXᵀΔX)⁻¹ ΔXᵀ T`` with ``ΔX``, ``Δx`` the edge
    matrices ``[·₁ − ·₀, ·₂ − ·₀]`` (``ΔX T`` reduces to ``ΔX`` on a plane reference).

    >>> X = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    >>> x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [0.0, 1.0, 0.0]])   # x turned up, ×2
    >>> cell_gradients(X, x, np.array([[0, 1, 2]]))[0].round(12).tolist()
    [[0.0, 0.0], [0.0, 1.0], [2.0, 0.0]]
    """
    reference = _pad3(np.asarray(reference, dtype=float))
    if frames is None:
        frames = reference_frames(reference, triangles)
    X, x = reference[triangles], positions[triangles]
    dX = np.stack([X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]], axis=-1)    # (M, 3, 2)
    dx = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]], axis=-1)    # (M, 3, 2)
    # the edge coordinates of the frame's directions: (ΔXᵀΔX)⁻¹ ΔXᵀ T
    coordinates = np.linalg.solve(np.einsum("mia,mib->mab", dX, dX),
                                  np.einsum("mia,mib->mab", dX, frames))
    return dx @ coordinates


def _frame_axis(ds: xr.Dataset):
    try:
        config = json.loads(ds.attrs["tensionfield_config"])
        return tuple(float(v) for v in config["geometry"].get("frame_axis", (1.0, 0.0, 0.0)))
    except (KeyError, TypeError, ValueError, AttributeError):
        return (1.0, 0.0, 0.0)


def deformed_rays(ds: xr.Dataset, step: int = -1) -> np.ndarray:
    """Unit 3-vectors ``(M, 3)`` per cell along its tension ray on the deformed surface (the
    cell's weight-averaged reference ray, in its frame, carried by its ``F``); NaN where a cell
    has none."""
    i = step_index(ds, step)
    require(ds, ("tension_ray_angle", "cell_node"), "the tension rays on the deformed surface")
    triangles = np.asarray(ds["cell_node"], dtype=np.int64)
    reference = np.asarray(ds["reference_position"], dtype=float)
    frames = reference_frames(reference, triangles, _frame_axis(ds))
    F = cell_gradients(reference, deformed_positions(ds, i), triangles, frames)
    cells, weights, n_cells = cell_integration(ds)
    theta = cell_direction(np.asarray(ds["tension_ray_angle"][i], dtype=float), cells, weights,
                           n_cells)
    ray = np.einsum("mij,mj->mi", F, np.stack([np.cos(theta), np.sin(theta)], axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return ray / np.linalg.norm(ray, axis=1, keepdims=True)


def vtu_fields(ds: xr.Dataset, step: int, deformed: bool = False) -> tuple[dict, dict]:
    """``(point_data, cell_data)`` of a step as meshio expects them (cell data unwrapped).

    Point data: every ``(step, node[, component])`` variable, vectors padded to 3 components.
    Cell data: every ``(step, point[, dim])`` variable averaged over each cell, one scalar per
    label of ``dim`` (``stress_xx``, ``principal_stress_major``); flags (``state``) as the
    majority by weight (int32, -1 for a cell without points); ``tension_ray_angle`` as the unit
    3-vector ``tension_ray`` (for glyphs), in the reference plane, or on the deformed surface
    (:func:`deformed_rays`) where ``deformed``.
    """
    i = step_index(ds, step)
    point_data, cell_data = {}, {}
    cells, weights, n_cells = cell_integration(ds)
    for name, var in ds.data_vars.items():
        dims = var.dims
        if dims[:2] == ("step", "node") and len(dims) <= 3:
            values = np.asarray(var[i], dtype=float)
            point_data[str(name)] = _pad3(values) if values.ndim == 2 and values.shape[1] == 2 \
                else values
        elif dims[:2] == ("step", "point") and len(dims) <= 3:
            values = np.asarray(var[i])
            if "flag_values" in var.attrs:
                codes = np.sort(np.atleast_1d(np.asarray(var.attrs["flag_values"], np.int64)))
                cell_data[str(name)] = cell_majority(values.astype(np.int64), codes, cells,
                                                     weights, n_cells).astype(np.int32)
            elif name == "tension_ray_angle" and deformed:
                cell_data["tension_ray"] = deformed_rays(ds, i)
            elif name == "tension_ray_angle":
                theta = cell_direction(values, cells, weights, n_cells)
                cell_data["tension_ray"] = np.stack([np.cos(theta), np.sin(theta),
                                                     np.zeros(n_cells)], axis=1)
            elif len(dims) == 2:
                cell_data[str(name)] = cell_average(values, cells, weights, n_cells)
            else:
                mean = cell_average(values, cells, weights, n_cells)
                for k, label in enumerate(_labels(ds, dims[2])):
                    cell_data[f"{name}_{label}"] = mean[:, k]
    return point_data, cell_data


def export_vtu(ds: xr.Dataset, output: str | Path, step: int = -1,
               deformed: bool = False) -> Path:
    """Write one step of a result as a VTK unstructured grid (``.vtu``) for ParaView.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`tensionfield.run` (or the file it wrote, opened).
    output : path ending in ``.vtu``
        Written whole or not at all (temporary file beside it, then renamed).
    step : int
        Load step (negative counts from the last).
    deformed : bool
        Place the points at the deformed positions ``X + u`` (a spatial membrane's inflated
        surface, as it is), with the tension rays on it; otherwise at the reference positions
        (z = 0), where ParaView's *Warp By Vector* applies ``displacement``.

    Returns
    -------
    Path
        ``output``.  Cells are the background triangles; see :func:`vtu_fields` for the
        data.  Fields that are ``NaN`` mark cells
        without integration points.  meshio's VTU writer drops ``field_data``, so the step and
        load factor are not in the file: put them in its name.
    """
    import meshio

    output = Path(output)
    if output.suffix.lower() != ".vtu":
        raise ResultError(f"export_vtu writes VTK XML unstructured grids: give a file name "
                          f"ending in .vtu, got {str(output)!r}")
    require(ds, ("reference_position", "cell_node", "displacement"), "a ParaView export")
    point_data, cell_data = vtu_fields(ds, step, deformed)
    points = (deformed_positions(ds, step) if deformed
              else _pad3(np.asarray(ds["reference_position"], dtype=float)))
    mesh = meshio.Mesh(points,
                       [("triangle", np.asarray(ds["cell_node"], dtype=np.int64))],
                       point_data=point_data,
                       cell_data={name: [values] for name, values in cell_data.items()})
    with atomic_path(output) as tmp:
        meshio.write(tmp, mesh, file_format="vtu")
    return output
