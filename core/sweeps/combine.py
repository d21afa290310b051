"""Case files and the combined sweep dataset.

Each case's full result is its own netCDF file (the run's dataset, with the case's axis values,
digest, status, error and wall time as attributes; a case that failed before producing a
result gets a file with the attributes only).  The combined dataset is a pure function of the
folder of case files: one dimension per axis, the recorded quantities per case, a status flag.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import xarray as xr

from .. import __version__
from ..output.results import variable_units, write_dataset
from ..problem.config import plain_data
from ..solution.records import MEAN_RAY_ANGLE, mean_ray_angle
from .design import SampledDesign
from .spec import AXIS_QUANTITIES, Case, Sweep, source_fingerprint

STATUS_MEANINGS = ("done", "failed", "not_run")
STATUS = {name: code for code, name in enumerate(STATUS_MEANINGS)}


def case_folder(output: str | Path) -> Path:
    """The folder of case files beside the combined dataset ``OUT.nc`` -> ``OUT_cases/``."""
    output = Path(output)
    return output.with_name(output.stem + "_cases")


def index_case_files(folder: Path) -> dict[str, Path]:
    """``{digest: path}`` of the finished case files in a folder (temporary files are not)."""
    if not folder.is_dir():
        return {}
    return {p.stem.split("-", 1)[1]: p for p in sorted(folder.glob("case*-*.nc"))}


def write_case(path: Path, ds: xr.Dataset | None, case: Case, status: str, error: str,
               wall_time: float) -> Path:
    """Write one case's result whole (temporary name, then rename), marked with its status."""
    if ds is None:
        ds = xr.Dataset(attrs={"Conventions": "CF-1.10",
                               "title": "tensionfield sweep case without a result",
                               "source": f"tensionfield {__version__}"})
    ds.attrs.update({
        "sweep_case": json.dumps(plain_data(dict(case.values)), sort_keys=True),
        "sweep_case_digest": case.digest,
        "case_status": status,
        "case_error": error,
        "case_wall_time": float(wall_time),
        "source_fingerprint": source_fingerprint(),
    })
    return write_dataset(ds, path)


#: the variables of a case file that :func:`case_record` reads (with their coordinates); the
#: rest of the result (fields at the points and nodes, solver statistics) is never opened
RECORD_VARIABLES = ("iterations", "load_factor", "displacement", "probe_displacement",
                    "reaction", "reaction_moment", "strain_energy", "beta1", "beta2",
                    "area_fraction", "state", "tension_ray_angle", "point_weight",
                    "derivative", "derivative_units", "derivative_flag", "residual_stiffness",
                    "residual_energy", "step", "probe", "constraint", "component",
                    "membrane_state", "output", "parameter")


def case_attributes(path: Path) -> dict:
    """Status and source fingerprint of a case file (its global attributes only, by netCDF4:
    resume reads every finished case's)."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        attrs = {name: nc.getncattr(name) for name in nc.ncattrs()}
    return {"status": str(attrs.get("case_status", "failed")),
            "source_fingerprint": str(attrs.get("source_fingerprint", ""))}


def case_record(path: Path) -> xr.Dataset:
    """The quantities a sweep records for one case, read from its file (last converged step;
    only :data:`RECORD_VARIABLES` are opened, not the whole result: a sampled design combines
    thousands of files)."""
    import netCDF4

    nc = netCDF4.Dataset(path)
    try:
        drop = [name for name in nc.variables if name not in RECORD_VARIABLES]
        store = xr.backends.NetCDF4DataStore(nc)
    except Exception:
        nc.close()
        raise
    with xr.open_dataset(store, drop_variables=drop) as ds:   # (closes the file)
        return _record(ds, path)


def _record(ds: xr.Dataset, path: Path) -> xr.Dataset:
    status = str(ds.attrs.get("case_status", "failed"))
    record = {
        "status": ((), np.int8(STATUS.get(status, STATUS["failed"]))),
        "error": ((), str(ds.attrs.get("case_error", ""))),
        "wall_time": ((), float(ds.attrs.get("case_wall_time", np.nan)),
                      {"units": "s", "long_name": "wall time of the case"}),
        "case_file": ((), path.name),
        "source_fingerprint": ((), str(ds.attrs.get("source_fingerprint", ""))),
    }
    if "iterations" in ds:
        record["iterations"] = ((), float(ds.iterations.sum()),
                                {"units": "1", "long_name": "Newton iterations, all steps"})
        record["load_factor_reached"] = ((), float(ds.load_factor[-1]),
                                         {"units": "1", "long_name": "last converged load "
                                                                     "factor"})
    if status == "done":
        last = ds.isel(step=-1)
        length = ds.displacement.attrs["units"]
        magnitude = np.linalg.norm(last.displacement.values, axis=-1)   # 2 or 3 components
        record.update({
            "probe_displacement": (last.probe_displacement.dims, last.probe_displacement.values,
                                   last.probe_displacement.attrs),
            "reaction": (last.reaction.dims, last.reaction.values, last.reaction.attrs),
            "reaction_moment": (last.reaction_moment.dims, last.reaction_moment.values,
                                last.reaction_moment.attrs),
            "strain_energy": ((), float(last.strain_energy), last.strain_energy.attrs),
            "max_displacement": ((), float(magnitude.max()),
                                 {"units": length, "long_name": "largest displacement "
                                                                "magnitude at the nodes"}),
            "node_count": ((), float(ds.sizes["node"]), {"units": "1",
                                                         "long_name": "number of nodes"}),
        })
        for name in ("beta1", "beta2"):
            if name in ds:
                record[f"{name}_max"] = ((), float(last[name].max()),
                                         {"units": "1", "long_name": f"largest {name} over the "
                                                                     f"integration points"})
        if "area_fraction" in ds:
            record["area_fraction"] = (last.area_fraction.dims, last.area_fraction.values,
                                       last.area_fraction.attrs)
        if "tension_ray_angle" in ds and "state" in ds:
            record["mean_ray_angle"] = ((), _mean_ray_angle(ds, last), {
                "units": "rad", "long_name": MEAN_RAY_ANGLE[2]})
        if "derivative" in ds:
            # [record] derivatives: the adjoint's, by their own parameter dimension (a sampled
            # design's "parameter" is its factors)
            for name in ("derivative", "derivative_units"):
                record[name] = (("output", "derivative_parameter"), ds[name].values,
                                ds[name].attrs)
            record["derivative_flag"] = (("output",), ds.derivative_flag.values,
                                         ds.derivative_flag.attrs)
        if "residual_stiffness" in ds:
            # a case the solver had to regularise is marked (0: the exact relaxed energy)
            record["residual_stiffness"] = ((), float(last.residual_stiffness),
                                            last.residual_stiffness.attrs)
        if "residual_energy" in ds:
            # by name, as the error and the case file are ("" where a case has no result)
            meanings = str(last.residual_energy.attrs["flag_meanings"]).split()
            record["residual_energy"] = ((), meanings[int(last.residual_energy)],
                                         {"long_name": "energy the residual stiffness kept ("
                                                       + ", ".join(meanings) + ")"})
    coords = {d: ds[d].load() for v in record.values() for d in v[0] if d in ds.coords}
    if "derivative" in record:
        coords["derivative_parameter"] = xr.Variable(
            ("derivative_parameter",), ds.parameter.values,
            {"long_name": "config path the outputs are differentiated by", "units": "1"})
    return xr.Dataset({k: xr.Variable(*v) for k, v in record.items()}, coords=coords)


def _mean_ray_angle(ds: xr.Dataset, last: xr.Dataset) -> float:
    """The result's ``mean_ray_angle`` (:func:`tensionfield.solution.records.mean_ray_angle`)."""
    meanings = str(ds.state.attrs.get("flag_meanings", "taut wrinkled slack")).split()
    codes = np.atleast_1d(ds.state.attrs.get("flag_values", np.arange(len(meanings))))
    wrinkled = np.asarray(last.state.values) == codes[meanings.index("wrinkled")]
    return mean_ray_angle(ds.point_weight.values, wrinkled, last.tension_ray_angle.values)


def _blank(template: xr.Dataset | None) -> xr.Dataset:
    """A record for a case without results: NaN quantities, status "not run"."""
    base = {"status": ((), np.int8(STATUS["not_run"])), "error": ((), ""),
            "wall_time": ((), np.nan, {"units": "s", "long_name": "wall time of the case"}),
            "case_file": ((), ""), "source_fingerprint": ((), "")}
    blank = xr.Dataset({k: xr.Variable(*v) for k, v in base.items()})
    if template is not None:
        for name, var in template.data_vars.items():
            if name not in blank:
                blank[name] = (xr.full_like(var, "", dtype=var.dtype) if var.dtype.kind in "USO"
                               else xr.full_like(var, np.nan, dtype=float))
    return blank


def combine(sweep: Sweep, folder: Path) -> xr.Dataset:
    """The sweep dataset: one dimension per axis (values as coordinates), quantities per case."""
    files = index_case_files(folder)
    cases = sweep.cases()
    records = [case_record(files[c.digest]) if c.digest in files else None for c in cases]
    done = [r for r in records if r is not None and int(r.status) == STATUS["done"]]
    template = done[0] if done else next((r for r in records if r is not None), None)
    blank = _blank(template)
    filled = []
    for record in records:
        record = blank if record is None else record
        for name, var in blank.data_vars.items():
            if name not in record:
                record = record.assign({name: var})
        filled.append(record[list(blank.data_vars)])
    stacked = xr.concat(filled, dim="case", join="outer", combine_attrs="override",
                        coords="minimal", compat="override")
    dims = sweep.dims
    data = {}
    for name, var in stacked.data_vars.items():
        values = np.asarray(var.values).reshape(sweep.shape + var.shape[1:])
        data[name] = xr.Variable(dims + var.dims[1:], values, var.attrs)
    data["status"].attrs.update({"long_name": "case status", "units": "1",
                                 "flag_values": np.arange(3, dtype=np.int8),
                                 "flag_meanings": " ".join(STATUS_MEANINGS)})
    data["error"].attrs.update({"long_name": "error message of a failed case"})
    data["source_fingerprint"].attrs.update({"long_name": "digest of the code that computed "
                                                          "the case"})
    data["case_file"].attrs.update({"long_name": "file of the case's full result, in "
                                                 f"{folder.name}/"})
    coords = {d: stacked[d] for d in stacked.dims if d != "case" and d in stacked.coords}
    units = _base_units(sweep)
    for axis in sweep.axes:
        attrs = {"config_key": axis.key, "long_name": f"sweep axis: {axis.key}"}
        if axis.key in AXIS_QUANTITIES:
            attrs["units"] = variable_units(AXIS_QUANTITIES[axis.key], units)
        elif not axis.scalar or isinstance(axis.values[0], str):
            attrs["units"] = "1"
        coords[axis.dim] = xr.Variable((axis.dim,), np.asarray(axis.labels()), attrs)
    if sweep.design is not None:
        coords.update(design_coordinates(sweep.design, units))
    ds = xr.Dataset(data, coords=coords)
    stamp = datetime.now(UTC).isoformat(timespec="seconds")
    ds.attrs = {
        "Conventions": "CF-1.10",
        "title": "tensionfield parameter sweep",
        "source": f"tensionfield {__version__}",
        "history": f"{stamp} tensionfield {__version__} sweep {sweep.source}",
        "tensionfield_sweep": json.dumps(plain_data(dict(sweep.document)), sort_keys=True),
        "tensionfield_base_config": json.dumps(plain_data(dict(sweep.base_raw)),
                                               sort_keys=True),
        "base_config_file": str(sweep.base),
        "case_folder": folder.name,
    }
    if sweep.design is not None:
        ds.attrs.update({"design_method": sweep.design.method,
                         "design_seed": sweep.design.seed,
                         "design_samples": sweep.design.samples,
                         "tensionfield_design": json.dumps(sweep.design.describe())})
    return ds


def design_coordinates(design: SampledDesign, units: dict) -> dict:
    """A sampled design's coordinates: each factor's value per ``sample`` (with its config key,
    distribution and units), the ``sample`` number, the ``block`` it belongs to (a Saltelli
    base sample, a Morris trajectory) and the ``unit_sample(sample, parameter)`` the estimators
    read."""
    coords = {"sample": xr.Variable(("sample",), np.arange(design.runs),
                                    {"long_name": "run of the sampled design", "units": "1"}),
              "parameter": xr.Variable(("parameter",), [f.key for f in design.factors],
                                       {"long_name": "sampled config key"})}
    for factor in design.factors:
        attrs = {"config_key": factor.key, "long_name": f"sampled factor: {factor.key}",
                 "distribution": json.dumps(factor.describe())}
        if factor.key in AXIS_QUANTITIES:
            attrs["units"] = variable_units(AXIS_QUANTITIES[factor.key], units)
        elif not factor.numeric:
            attrs["units"] = "1"
        coords[factor.dim] = xr.Variable(("sample",),
                                         np.asarray([p[factor.key] for p in design.points]),
                                         attrs)
    coords["block"] = xr.Variable(("sample",), np.arange(design.runs) // design.block_size,
                                  {"long_name": f"block of {design.block_size} runs the "
                                                f"{design.method} estimator uses together",
                                   "units": "1"})
    coords["unit_sample"] = xr.Variable(("sample", "parameter"), design.unit,
                                        {"long_name": "design point in the unit hypercube "
                                                      "(the factor's quantile)", "units": "1"})
    return coords


def _base_units(sweep: Sweep) -> dict:
    from ..problem.config import UNITS_SCHEMA

    return UNITS_SCHEMA.validate(dict(sweep.base_raw.get("units", {})), "units")


def write_combined(sweep: Sweep, output: Path) -> xr.Dataset:
    ds = combine(sweep, case_folder(output))
    write_dataset(ds, output)
    return ds
