"""The sweep file: a base config, the axes to vary by dotted key, and what to record.

```toml
base = "square_corner_loads.toml"        # relative to this file
set = ["nodes.spacing=25"]               # optional overrides of the base, applied to every case
                                         # ("approximant={type=\"a\", order=2}" replaces a table)
time_limit = 600.0                       # optional: seconds a case may take; one over it is
                                         # stopped and recorded as failed, the sweep goes on
[axes]                                   # one dimension per key; the full grid of cases runs
"approximant.type" = ["a", "b", "c"]     # registered names (tensionfield plugins)
"approximant.support" = [1.0, 2.0, 3.0]
# a section name swaps whole tables (keys that only one type knows):
# "approximant" = [{label = "A3", type = "a", degree = 3}, {label = "B2", type = "b", order = 2}]
[record]
probes = [{name = "centre", at = [250.0, 250.0]}]
derivatives = ["material.youngs_modulus"]   # optional: each case's adjoint derivatives
```

A ``[design]`` table samples the axes instead (:mod:`tensionfield.sweeps.design`: Sobol',
Morris or a Latin hypercube; an axis is then a list, a range ``{min, max}`` or a distribution),
and a grid axis may be a range ``{min, max, count}``.

A sweep file is data: read with :mod:`tomllib`, validated here before any case runs.  Each case
is identified by a digest of its resolved raw config (and the framework version), so a resumed
sweep recognises finished cases even if axes were reordered or values added, and never reuses a
result computed from a different base config.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import attrs

from .. import __version__
from ..problem.config import (MAX_DEPTH, apply_overrides, load_config, nesting_depth, plain_data,
                              read_toml)
from ..errors import SweepError, TensionfieldError
from ..problem.schema import shown, unknown_key_message
from .design import Factor, SampledDesign, grid_range, parse_design, parse_factor

TOP_LEVEL_KEYS = ("base", "set", "design", "axes", "record", "time_limit")
#: largest per-case time budget (seconds): a year
MAX_TIME_LIMIT = 3.2e7
#: most cases of one sweep
MAX_CASES = 10_000
RECORD_KEYS = ("probes", "derivatives")

# Physical quantity of the axis keys that have one (units then come from the base's [units]).
AXIS_QUANTITIES = {
    "nodes.spacing": "length", "geometry.size": "length", "geometry.inner_radius": "length",
    "geometry.outer_radius": "length", "approximant.support": "dimensionless",
    "approximant.support_radius": "length", "approximant.degree": "dimensionless",
    "material.youngs_modulus": "stress", "material.poisson_ratio": "dimensionless",
    "material.thickness": "length", "solver.steps": "dimensionless",
    "solver.tolerance": "dimensionless", "solver.regularization": "dimensionless",
}


@attrs.frozen
class Axis:
    """One swept config key and its values; ``dim`` is its dimension name in the dataset."""

    key: str
    values: tuple

    @property
    def dim(self) -> str:
        return self.key.replace(".", "_").replace("-", "_")

    @property
    def scalar(self) -> bool:
        return all(isinstance(v, (str, int, float, bool)) for v in self.values)

    def labels(self) -> list:
        """Coordinate values: the values themselves; for tables their ``label`` key, or else
        their JSON text."""
        if self.scalar:
            return list(self.values)
        if all(isinstance(v, dict) and isinstance(v.get("label"), str) for v in self.values):
            return [v["label"] for v in self.values]
        return [json.dumps(plain_data(v), sort_keys=True) for v in self.values]

    def config_value(self, i: int) -> Any:
        """The value set in the config (a table's ``label`` only names it)."""
        value = self.values[i]
        if isinstance(value, dict):
            return {k: v for k, v in value.items() if k != "label"}
        return value


@attrs.frozen(eq=False)
class Case:
    """One point of the grid: its position, the axis values and the resolved raw config."""

    index: tuple[int, ...]
    flat: int
    values: Mapping[str, Any]
    raw: Mapping[str, Any]
    digest: str
    labels: Mapping[str, Any] = attrs.field(factory=dict)

    def label(self) -> str:
        shown = self.labels or self.values
        return ", ".join(f"{k}={json.dumps(v)}" for k, v in shown.items())

    def file_name(self) -> str:
        return f"case{self.flat:04d}-{self.digest}.nc"


@attrs.frozen(eq=False)
class Sweep:
    """A parsed, validated sweep file."""

    source: Path
    base: Path
    base_raw: Mapping[str, Any]
    axes: tuple[Axis, ...]
    record_probes: tuple[Mapping[str, Any], ...]
    document: Mapping[str, Any]
    #: wall-clock seconds a case may take before it is stopped and recorded as failed
    time_limit: float | None = None
    #: a sampled design (its unit sample drawn); None: the grid of the axes
    design: SampledDesign | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        if self.design is not None:
            return (self.design.runs,)
        return tuple(len(a.values) for a in self.axes)

    @property
    def dims(self) -> tuple[str, ...]:
        """The combined dataset's case dimensions: one per grid axis, or ``sample``."""
        if self.design is not None:
            return ("sample",)
        return tuple(a.dim for a in self.axes)

    @property
    def factors(self) -> tuple[Factor, ...]:
        return () if self.design is None else self.design.factors

    @property
    def base_dir(self) -> Path:
        return self.base.parent

    @functools.cached_property
    def invalid_cases(self) -> dict[int, str]:
        """``{flat: message}`` of the cases whose config is invalid (each validated once: a
        sampled design's thousands take seconds)."""
        invalid = {}
        for case in self.cases():
            try:
                load_config(case.raw, base_dir=self.base_dir)
            except TensionfieldError as exc:
                invalid[case.flat] = str(exc)
        return invalid

    def cases(self) -> list[Case]:
        if self.design is not None:
            return self._sampled_cases()
        out = []
        for flat, index in enumerate(itertools.product(*(range(n) for n in self.shape))):
            values = {a.key: a.config_value(i) for a, i in zip(self.axes, index)}
            raw = case_raw(self.base_raw, values, self.record_probes)
            labels = {a.key: a.labels()[i] for a, i in zip(self.axes, index)}
            out.append(Case(index, flat, values, raw, case_digest(raw), labels))
        return out

    def _sampled_cases(self) -> list[Case]:
        out = []
        for row in range(self.design.runs):
            values = dict(self.design.points[row])
            raw = case_raw(self.base_raw, values, self.record_probes)
            out.append(Case((row,), row, values, raw, case_digest(raw), dict(values)))
        return out


def set_dotted(raw: dict, key: str, value: Any) -> None:
    """Set ``raw[a][b]...`` from ``"a.b..."``; an integer part indexes an array of tables."""
    parts = key.split(".")
    node: Any = raw
    for depth, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            node = _list_item(node, part, ".".join(parts[:depth]), key)
        else:
            node = node.setdefault(part, {})
        if not isinstance(node, (dict, list)):
            raise SweepError(f"sweep axis {key!r}: {'.'.join(parts[:depth + 1])!r} is a value, "
                             f"not a table")
    last = parts[-1]
    if isinstance(node, list):
        _list_item(node, last, ".".join(parts[:-1]), key)
        node[int(last)] = value
    else:
        node[last] = value


def _list_item(items: list, part: str, where: str, key: str):
    if not part.isdigit() or int(part) >= len(items):
        raise SweepError(f"sweep axis {key!r}: {where!r} is an array of {len(items)} tables; "
                         f"index it with 0..{len(items) - 1}, e.g. {where}.0.<key>")
    return items[int(part)]


def case_raw(base_raw: Mapping, values: Mapping[str, Any], probes) -> dict:
    raw = copy.deepcopy(dict(base_raw))
    for key, value in values.items():
        set_dotted(raw, key, copy.deepcopy(value))
    if probes:
        output = raw.setdefault("output", {})
        output["probes"] = list(output.get("probes", [])) + [dict(p) for p in probes]
    return raw


@functools.cache
def source_fingerprint() -> str:
    """A digest of the source of the framework and of every registered plugin package.

    Stored in each case file: a resumed sweep can then tell which finished cases another
    version of the code computed (they are reported, and recomputed with ``--rerun-stale``).
    Computed once per process: the code a process runs is the code it imported, and a worker
    writing thousands of case files hashed the sources again for each (10 ms a case).
    """
    import importlib
    import sys

    from ..plugin_framework.registry import KINDS, get_registry

    registry = get_registry()
    packages = {"tensionfield"} | {
        getattr(e.spec.factory, "__module__", "tensionfield").split(".")[0]
        for kind in KINDS for e in registry.entries(kind)}
    digest = hashlib.sha256()
    for name in sorted(packages):
        module = sys.modules.get(name) or importlib.import_module(name)
        files = getattr(module, "__file__", None)
        root = Path(files).parent if files else None
        if root is None:
            continue
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root.parent)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def case_digest(raw: Mapping) -> str:
    text = json.dumps({"config": plain_data(raw), "tensionfield": __version__}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_sweep(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Sweep:
    """Read and check a sweep file; every case's config is validated before anything runs.

    ``overrides`` (``section.key=value``, the command line's ``--set``) apply to the base after
    the file's own ``set``; they are part of every case's digest.
    """
    path = Path(path)
    document = read_toml(path)
    for key in document:
        if key not in TOP_LEVEL_KEYS:
            raise SweepError(f"{path}: " + unknown_key_message(key, list(TOP_LEVEL_KEYS), ""))
    if not isinstance(document.get("base"), str):
        raise SweepError(f"{path}: give the base config as base = \"file.toml\" (relative to the "
                         f"sweep file)")
    base = (path.resolve().parent / document["base"]).resolve()
    if not base.is_file():
        raise SweepError(f"{path}: the base config {str(base)!r} does not exist")
    extra, overrides = overrides, document.get("set", [])
    if not isinstance(overrides, list) or not all(isinstance(s, str) for s in overrides):
        raise SweepError(f"{path}: set must be an array of \"section.key=value\" strings")
    base_raw = _apply_set(path, read_toml(base), list(overrides) + list(extra))
    options = parse_design(str(path), document.get("design"))
    if options["method"] == "grid":
        axes, design = _axes(path, document.get("axes")), None
    else:
        axes, design = (), _sampled_design(path, options, document.get("axes"))
    record = document.get("record", {})
    if not isinstance(record, dict):
        raise SweepError(f"{path}: [record] must be a table")
    for key in record:
        if key not in RECORD_KEYS:
            raise SweepError(f"{path}: " + unknown_key_message(key, list(RECORD_KEYS), "record"))
    probes = record.get("probes", [])
    if not isinstance(probes, list) or not all(isinstance(p, dict) for p in probes):
        raise SweepError(f"{path}: record.probes must be an array of tables "
                         f"{{name = ..., at = [x, y]}}")
    derivatives = record.get("derivatives")
    if derivatives is not None:
        if not isinstance(derivatives, list) or not all(isinstance(d, str) for d in derivatives):
            raise SweepError(f"{path}: record.derivatives must be an array of config paths "
                             f"(\"material.youngs_modulus\", ...)")
        # every case differentiates its outputs by them (the case config's [record]): the
        # derivative-based measures of tensionfield sensitivity
        base_raw.setdefault("record", {})["derivatives"] = list(derivatives)
    time_limit = document.get("time_limit")
    if time_limit is not None and (isinstance(time_limit, bool)
                                   or not isinstance(time_limit, (int, float))
                                   or not 0 < time_limit <= MAX_TIME_LIMIT):
        raise SweepError(f"{path}: time_limit must be a number of seconds per case, above 0 and "
                         f"at most {MAX_TIME_LIMIT:g}, got {shown(time_limit)}")
    sweep = Sweep(path, base, base_raw, axes, tuple(probes), document,
                  None if time_limit is None else float(time_limit), design)
    check_cases(sweep)
    return sweep


def _apply_set(path: Path, raw: dict, overrides: list[str]) -> dict:
    """``set`` entries: ``section.key=value`` as ``--set``, or ``section={...}`` replacing a whole
    table (to swap to a component type whose keys differ)."""
    whole = [s for s in overrides if "." not in s.split("=", 1)[0]]
    raw = apply_overrides(raw, [s for s in overrides if s not in whole])
    for item in whole:
        key, _, text = item.partition("=")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except (tomllib.TOMLDecodeError, RecursionError):
            value = None
        if isinstance(value, dict) and nesting_depth(value) > MAX_DEPTH:
            raise SweepError(f"{path}: set {item!r}: the table nests more than {MAX_DEPTH} "
                             f"levels deep")
        if not isinstance(value, dict):
            raise SweepError(f"{path}: set {item!r}: give section.key=value, or section = an "
                             f"inline table {{type = ..., ...}} to replace the whole section")
        raw[key.strip()] = value
    return raw


def _axes(path: Path, table) -> tuple[Axis, ...]:
    if not isinstance(table, dict) or not table:
        raise SweepError(f"{path}: give at least one axis under [axes], e.g. "
                         f"\"approximant.support\" = [1.0, 2.0]")
    axes = []
    for key, values in table.items():
        if isinstance(values, dict):
            values = grid_range(str(path), key, values, MAX_CASES)
        if not isinstance(values, list) or not values:
            raise SweepError(f"{path}: axis {key!r} needs a non-empty array of values")
        whole_tables = "." not in key and all(isinstance(v, dict) for v in values)
        if not all(key.split(".")) or ("." not in key and not whole_tables):
            raise SweepError(f"{path}: axis {key!r} must be a dotted config key such as "
                             f"\"approximant.type\", or a section name whose values are whole "
                             f"tables (\"approximant\" = [{{type = ..., degree = 2}}, ...])")
        texts = [json.dumps(plain_data(v), sort_keys=True) for v in values]
        if len(set(texts)) != len(texts):
            raise SweepError(f"{path}: axis {key!r} repeats a value: {values}")
        axis = Axis(key, tuple(values))
        if len(set(map(str, axis.labels()))) != len(values):
            raise SweepError(f"{path}: axis {key!r} has repeated labels {axis.labels()}")
        kinds = {"number" if type(v) in (int, float) else type(v).__name__ for v in values}
        if axis.scalar and len(kinds) > 1:
            raise SweepError(f"{path}: axis {key!r} mixes types {values}; use one type")
        axes.append(axis)
    count = math.prod(len(a.values) for a in axes)
    if count > MAX_CASES:
        raise SweepError(f"{path}: the axes make {count} cases (at most {MAX_CASES}, each a "
                         f"full solve, all validated before any runs); split the sweep into "
                         f"several files or give fewer values")
    dims = [a.dim for a in axes]
    if len(set(dims)) != len(dims):
        raise SweepError(f"{path}: two axes map to the same dimension name: {dims}")
    return tuple(axes)


def _sampled_design(path: Path, options: dict, table) -> SampledDesign:
    """The factors of a sampled design checked, its size bounded, its unit sample drawn."""
    if not isinstance(table, dict) or not table:
        raise SweepError(f"{path}: give at least one axis under [axes], e.g. "
                         f"\"material.thickness\" = {{min = 0.9, max = 1.1}}")
    factors = []
    for key, value in table.items():
        if not all(key.split(".")) or "." not in key:
            raise SweepError(f"{path}: axis {key!r} must be a dotted config key such as "
                             f"\"material.youngs_modulus\" (a sampled design sets values, not "
                             f"whole tables)")
        factors.append(parse_factor(str(path), key, value, options["method"]))
    dims = [f.dim for f in factors]
    if len(set(dims)) != len(dims):
        raise SweepError(f"{path}: two axes map to the same dimension name: {dims}")
    design = SampledDesign(factors=tuple(factors), **options)
    if design.runs > MAX_CASES:
        raise SweepError(f"{path}: the {design.method} design of {design.samples} samples and "
                         f"{len(factors)} factors runs {design.runs} cases ({design.block_size} "
                         f"per sample; at most {MAX_CASES}, each a full solve); give fewer "
                         f"samples or split the factors")
    return design.draw()


def check_cases(sweep: Sweep) -> dict[int, str]:
    """Validate every case's config; return ``{flat: message}`` for those that are invalid.

    A message that every case shares is an error in the sweep itself (a misspelt key, a bad
    base) and is raised before anything runs; an invalid case among valid ones (an impossible
    material in one corner of the grid) is recorded as failed and the sweep goes on.
    """
    invalid = sweep.invalid_cases
    if invalid and len(invalid) == len(sweep.cases()):
        first = next(iter(invalid.values()))
        raise SweepError(f"{sweep.source}: no case of the sweep is a valid config: {first}")
    return dict(invalid)
