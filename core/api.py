"""The Python API, mirroring the CLI: load a config, solve, get an :class:`xarray.Dataset`.

>>> import tensionfield as tf
>>> ds = tf.run(tf.example_path("plate_tension.toml"))            # doctest: +SKIP
>>> float(ds.displacement.sel(component="x").max())               # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources
from pathlib import Path

import xarray as xr

from .output.results import to_dataset, write_dataset
from .problem.config import Config, load_config
from .solution.solver import build_problem, solve


def run(config: Config | str | Path | Mapping, overrides=(), output: str | Path | None = None
        ) -> xr.Dataset:
    """Solve a config (a path, a mapping, or a loaded :class:`Config`); optionally write it.

    Mappings may hold callables where the file format holds numbers: ``value`` of a
    ``boundary.displacement`` (``X -> u``), ``vector``/``normal`` of a ``load.traction`` and
    ``load.body`` (``X -> b``), each evaluated at arrays of positions ``(n, 2)``.
    """
    if not isinstance(config, Config):
        config = load_config(config, overrides)
    ds = to_dataset(solve(build_problem(config)))
    if output is not None:
        write_dataset(ds, output)
    return ds


def example_path(name: str) -> Path:
    """Path of a bundled example config."""
    return Path(str(resources.files("tensionfield.examples") / name))
