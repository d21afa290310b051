"""Property-based fuzzing of the command line (issue 10).

Configs are generated from the schemas (every table's :class:`~tensionfield.problem.schema.Param`):
valid values, and mutated ones (wrong types, non-finite and out-of-range numbers, dates, deep
nesting, missing and unknown keys), random bytes as a config file, and ``--set`` strings.  The
property: ``check`` (or a tiny ``run``) exits 0 with its result, or exits 2 with one message and
no traceback; and it touches no file but its output.

Profiles: ``ci`` (the default; about 30 s on two cores, derandomised so a CI failure reproduces)
and ``long`` (``HYPOTHESIS_PROFILE=long python -m pytest tests/test_fuzz.py``).  Every failure
found becomes an explicit case in tests/test_bad_inputs.py.
"""

from __future__ import annotations

import contextlib
import datetime
import io
import json
import os
import string
import tempfile
import tomllib
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")   # the test extra installs it

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from tensionfield.cli import main  # noqa: E402
from tensionfield.plugin_framework.registry import get_registry  # noqa: E402
from tensionfield.problem import config as cfg  # noqa: E402
from tensionfield.problem.geometry import GEOMETRY_SCHEMAS, NODES_SCHEMA  # noqa: E402

settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("long", max_examples=3000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")

# a tiny problem (P1 elements, 15 nodes): check and run take milliseconds
BASE = {
    "geometry": {"kind": "rectangle", "size": [2.0, 1.0]},
    "nodes": {"spacing": 0.5},
    "approximant": {"type": "fem", "order": 1},
    "material": {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3},
    "boundary": {"fixed": [{"on": {"edge": "left"}, "name": "clamp"}]},
    "load": {"traction": [{"on": {"edge": "right"}, "vector": [1.0, 0.0]}]},
    "output": {"file": "result.nc", "probes": [{"name": "tip", "at": [2.0, 0.5]}]},
    "analysis": {"kinematics": "small"},
}


def _schemas() -> dict:
    """``{section: Schema}`` of the base's component types and the fixed sections."""
    registry = get_registry()
    return {
        "geometry": GEOMETRY_SCHEMAS["rectangle"], "nodes": NODES_SCHEMA,
        "approximant": registry.get("approximant", "fem").schema,
        "material": registry.get("material", "linear-elastic").schema,
        "integration": registry.get("integrator", "gauss").schema,
        "boundary": cfg.BOUNDARY_SCHEMA, "load": cfg.LOAD_SCHEMA, "output": cfg.OUTPUT_SCHEMA,
        "units": cfg.UNITS_SCHEMA, "analysis": cfg.ANALYSIS_SCHEMA,
        "solver": cfg.SOLVER_SCHEMA, "wrinkling": cfg.WRINKLING_SCHEMA,
        "fixed": cfg.FIXED_SCHEMA, "displacement": cfg.DISPLACEMENT_SCHEMA,
        "rotation": cfg.ROTATION_SCHEMA, "point": cfg.POINT_LOAD_SCHEMA,
        "traction": cfg.TRACTION_SCHEMA, "probes": cfg.PROBE_SCHEMA,
    }


SCHEMAS = _schemas()
SECTION_KEYS = [(section, param) for section in cfg.SECTIONS if section in SCHEMAS
                for param in SCHEMAS[section].params]
# keys inside arrays of tables: (section, array key, schema of an item)
ITEM_KEYS = [("boundary", "fixed"), ("boundary", "displacement"), ("boundary", "rotation"),
             ("load", "point"), ("load", "traction"), ("output", "probes")]

finite = st.floats(-1e6, 1e6, allow_nan=False)
numbers = st.one_of(st.integers(-10**6, 10**6), finite)
pairs = st.lists(finite, min_size=2, max_size=2)


def valid_value(param) -> st.SearchStrategy:
    """Values the schema accepts for ``param`` (before the checks across keys)."""
    if param.choices is not None:
        return st.sampled_from(param.choices)
    kinds = param.kind if isinstance(param.kind, tuple) else (param.kind,)
    options = []
    for kind in kinds:
        if kind in (float, int):
            low = param.minimum if param.minimum is not None else -1e6
            high = param.maximum if param.maximum is not None else 1e6
            if kind is int:
                options.append(st.integers(int(low) + (param.exclusive_minimum and low == int(low)),
                                           int(min(high, 10**6))))
            else:
                options.append(st.floats(low, high, allow_nan=False,
                                         exclude_min=param.exclusive_minimum))
        elif kind is bool:
            options.append(st.booleans())
        elif kind is str:
            options.append(st.text(string.ascii_letters + "-_ ", max_size=12))
        elif kind in (list, tuple):
            options.append(pairs)
        elif kind is type(None):
            options.append(st.none())
        elif kind is dict:
            options.append(st.fixed_dictionaries({"edge": st.sampled_from(
                ["left", "right", "top", "bottom", "lft"])}))
    return st.one_of(options)


def toml_values(depth: int = 3) -> st.SearchStrategy:
    """Any TOML value: scalars (non-finite floats, dates, huge integers) and nested arrays and
    tables."""
    scalars = st.one_of(
        st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=True, allow_infinity=True),
        st.booleans(), st.text(max_size=20),
        st.dates(min_value=datetime.date(1, 1, 1)),
        st.sampled_from([float("inf"), float("-inf"), float("nan"), 0, -1, 1e308, 10**18]))
    return st.recursive(scalars, lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.text(string.ascii_lowercase + "_", min_size=1, max_size=8), inner,
                        max_size=3)), max_leaves=8)


def hostile_value(param) -> st.SearchStrategy:
    """Values a careless or hostile user might give: out of range, wrong type, non-finite."""
    out = [toml_values(), st.sampled_from([float("inf"), float("nan"), -1.0, 0.0, 1e300, -1e300,
                                           10**9, "", "none", [], {}, [1.0], [[1.0, 2.0]]])]
    if param.minimum is not None:
        out.append(st.floats(min(-1e9, param.minimum), param.minimum))
    if param.maximum is not None:   # above the bound (some bounds lie above 1e12 themselves)
        out.append(st.floats(param.maximum, max(1e12, 1e3 * param.maximum)))
    return st.one_of(out)


COMPONENTS = {"approximant": "approximant", "material": "material",
              "integration": "integrator"}


@st.composite
def component(draw, section: str) -> dict:
    """A ``[section]`` table of any registered type, with some keys drawn from its schema."""
    registry = get_registry()
    name = draw(st.sampled_from(registry.names(COMPONENTS[section])))
    table = {"type": name}
    for param in registry.get(COMPONENTS[section], name).schema.params:
        if param.required or draw(st.booleans()):
            _put(table, param.name, draw(valid_value(param)))
    return table


@st.composite
def geometries(draw) -> dict:
    """A whole problem on another domain (an annulus or a star-shaped polygon), clamped all
    round and loaded by a body force, with a probe inside: the sections it replaces."""
    import math

    kind = draw(st.sampled_from(["annulus", "polygon"]))
    if kind == "annulus":
        inner, width = draw(st.floats(0.05, 2.0)), draw(st.floats(0.2, 3.0))
        geometry = {"kind": kind, "inner_radius": inner, "outer_radius": inner + width}
        probe, size = [inner + width / 2, 0.0], width
    else:
        m = draw(st.integers(3, 12))
        radii = draw(st.lists(st.floats(0.5, 2.0), min_size=m, max_size=m))
        geometry = {"kind": kind, "vertices": [
            [r * math.cos(2 * math.pi * k / m), r * math.sin(2 * math.pi * k / m)]
            for k, r in enumerate(radii)]}
        probe, size = [0.0, 0.0], min(radii) * math.sin(math.pi / m)
    return {"geometry": geometry,
            "nodes": {"spacing": size / draw(st.sampled_from([2.0, 3.0, 5.0])),
                      "layout": draw(st.sampled_from(["grid", "scattered"]))},
            "boundary": {"fixed": [{"on": {"boundary": "all"}}]},
            "load": {"body": draw(pairs)},
            "output": {"probes": [{"name": "p", "at": probe}]}}


@st.composite
def configs(draw) -> dict:
    """A config: the base with some keys set from the schema (valid or hostile values),
    deleted, or unknown keys added."""
    raw = tomllib.loads(_dump(BASE))
    for _ in range(draw(st.integers(1, 4))):
        action = draw(st.sampled_from(["valid", "valid", "hostile", "delete", "unknown",
                                       "item", "section", "component", "geometry"]))
        if action == "component":
            section = draw(st.sampled_from(sorted(COMPONENTS)))
            raw[section] = draw(component(section))
        elif action == "geometry":
            raw.update(draw(geometries()))
        elif action in ("valid", "hostile"):
            section, param = draw(st.sampled_from(SECTION_KEYS))
            value = draw(valid_value(param) if action == "valid" else hostile_value(param))
            table = raw.setdefault(section, {})
            if isinstance(table, dict):
                _put(table, param.name, value)
        elif action == "item":
            section, key = draw(st.sampled_from(ITEM_KEYS))
            param = draw(st.sampled_from(SCHEMAS[key].params))
            value = draw(st.one_of(valid_value(param), hostile_value(param)))
            table = raw.setdefault(section, {})
            items = table.setdefault(key, [{}]) if isinstance(table, dict) else None
            if isinstance(items, list) and items and isinstance(items[0], dict):
                _put(items[0], param.name, value)
        elif action == "delete":
            section = draw(st.sampled_from(sorted(raw)))
            if isinstance(raw[section], dict) and raw[section] and draw(st.booleans()):
                del raw[section][draw(st.sampled_from(sorted(raw[section])))]
            else:
                del raw[section]
        elif action == "unknown":
            section = draw(st.sampled_from(sorted(raw) + ["bogus"]))
            name = draw(st.text(string.ascii_lowercase + "_", min_size=1, max_size=10))
            target = raw.setdefault(section, {})
            if isinstance(target, dict):
                target[name] = draw(toml_values())
        else:
            raw[draw(st.sampled_from(cfg.SECTIONS))] = draw(toml_values())
        if not raw:
            break
    return raw


def _put(table: dict, key: str, value) -> None:
    """Set a key; ``None`` (TOML has no null: "left out") removes it."""
    if value is None:
        table.pop(key, None)
    else:
        table[key] = value


def _dump(value, prefix: str = "") -> str:
    """TOML text of a config (inline tables and arrays; enough for what is generated here)."""
    lines, tables = [], []
    for key, item in value.items():
        if isinstance(item, dict) and not prefix:
            tables.append((key, item))
        else:
            lines.append(f"{_key(key)} = {_inline(item)}")
    for key, item in tables:
        lines.append(f"[{_key(key)}]")
        lines.extend(f"{_key(k)} = {_inline(v)}" for k, v in item.items())
    return "\n".join(lines) + "\n"


def _key(key: str) -> str:
    bare = key and all(c in string.ascii_letters + string.digits + "_-" for c in key)
    return key if bare else json.dumps(key, ensure_ascii=False)


def _inline(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return {float("inf"): "inf", float("-inf"): "-inf"}.get(value, "nan" if value != value
                                                                 else repr(value))
    if isinstance(value, (int, datetime.date)):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_inline(v) for v in value) + "]"
    return "{" + ", ".join(f"{_key(k)} = {_inline(v)}" for k, v in value.items()) + "}"


def _listing(folder: Path) -> dict:
    return {p.relative_to(folder): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in folder.rglob("*")}


def _cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def assert_one_outcome(command: str, code: int, out: str, err: str) -> None:
    """Exit 0 with its result, or exit 2 with one message and no traceback."""
    assert "Traceback" not in out + err
    if code == 0:
        assert ("valid;" in out) if command == "check" else ("wrote " in out)
        return
    assert code == 2, (code, out, err)
    lines = [line for line in err.splitlines() if line.strip()]
    if command == "run":   # a solve that fails says where its converged steps went first
        lines = [line for line in lines if not line.startswith("wrote the ")]
    assert len(lines) == 1 and lines[0].startswith(f"tensionfield {command}: error: "), err


#: nodes a generated job may have: the bound is exercised, and a fuzzing run beside other
#: work never builds a problem of the machine's size
FUZZ_NODE_LIMIT = 2000


def _check_in_folder(text: bytes | str, sets: list[str] = (), command: str = "check") -> None:
    from unittest import mock

    with tempfile.TemporaryDirectory() as name, mock.patch(
            "tensionfield.problem.geometry.node_limit", lambda: FUZZ_NODE_LIMIT):
        folder = Path(name)
        path = folder / "c.toml"
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        before = _listing(folder)
        argv = [command, str(path), *(f"--set={s}" for s in sets)]
        if command == "run":
            argv += ["-q", "-o", str(folder / "out.nc")]
        code, out, err = _cli(argv)
        assert_one_outcome(command, code, out, err)
        after = _listing(folder)
        made = {p for p in after if p not in before}
        changed = {p for p in before if after.get(p) != before[p]}
        assert not changed, changed                       # the config itself untouched
        allowed = {Path("out.nc"), Path("out.failed.nc")} if command == "run" else set()
        assert made <= allowed, made


@pytest.mark.slow
@settings(settings.get_profile(PROFILE))
@given(configs())
def test_check_on_generated_configs(raw):
    _check_in_folder(_dump(raw))


@pytest.mark.slow
@settings(settings.get_profile(PROFILE), max_examples=min(
    settings.get_profile(PROFILE).max_examples, 25))
@given(configs())
def test_tiny_run_on_generated_configs(raw):
    _check_in_folder(_dump(raw), command="run")


@settings(settings.get_profile(PROFILE))
@given(st.binary(max_size=300))
def test_check_on_random_bytes(data):
    _check_in_folder(data)


@settings(settings.get_profile(PROFILE))
@given(st.binary(max_size=200).map(lambda b: _dump(BASE).encode() + b))
def test_check_on_a_config_with_trailing_garbage(data):
    _check_in_folder(data)


set_keys = st.one_of(
    st.sampled_from([f"{s}.{p.name}" for s, p in SECTION_KEYS]),
    st.text(string.ascii_letters + "._- ", max_size=20))
set_values = st.one_of(toml_values().map(_inline), st.text(max_size=30))


@settings(settings.get_profile(PROFILE))
@given(st.lists(st.one_of(st.tuples(set_keys, set_values).map("=".join),
                          st.text(max_size=30)), min_size=1, max_size=3))
def test_check_with_generated_set_strings(sets):
    _check_in_folder(_dump(BASE), sets)


# --set values of every type where another is expected (issue 31: a list where a name belongs
# crashed with "unhashable type", strings where numbers belong with "could not convert")
typed_values = st.one_of(
    st.integers(-10**6, 10**6), finite, st.booleans(),
    st.sampled_from(["left", "all", "1.0", "nan", "", "x", "inner"]),
    st.dates(min_value=datetime.date(1, 1, 1)),
    st.lists(st.one_of(finite, st.text(string.ascii_letters, max_size=4)), max_size=3),
    st.lists(st.lists(st.one_of(finite, st.sampled_from(["a", "b"])), max_size=3), max_size=3),
    st.dictionaries(st.sampled_from(["a", "edge", "x"]), finite, min_size=1, max_size=2),
    st.lists(st.dictionaries(st.sampled_from(["on", "at", "name"]), finite, max_size=2),
             min_size=1, max_size=2))
#: a valid item of each array of tables, into which one key is set to a value of any type
ITEMS = {("boundary", "fixed"): {"on": {"edge": "left"}},
         ("boundary", "displacement"): {"on": {"edge": "right"}, "value": [0.1, 0.0]},
         ("boundary", "rotation"): {"on": {"edge": "right"}, "angle_deg": 1.0},
         ("load", "point"): {"at": [1.0, 0.5], "force": [1.0, 0.0]},
         ("load", "traction"): {"on": {"edge": "right"}, "vector": [1.0, 0.0]},
         ("output", "probes"): {"name": "p", "at": [1.0, 0.5]}}
SELECTOR_NAMES = ["edge", "boundary", "point", "box", "group"]


@st.composite
def typed_set_strings(draw) -> str:
    """``section.key=VALUE`` with VALUE of any type: a top-level key, a key of an item of an
    array of tables (the other keys valid), or a region selector's value."""
    where = draw(st.sampled_from(["key", "item", "selector"]))
    if where == "key":
        section, param = draw(st.sampled_from(SECTION_KEYS))
        return f"{section}.{param.name}={_inline(draw(typed_values))}"
    (section, key), item = draw(st.sampled_from(sorted(ITEMS.items())))
    item = dict(item)
    if where == "selector" and "on" in item:
        item["on"] = {draw(st.sampled_from(SELECTOR_NAMES)): draw(typed_values)}
    else:
        param = draw(st.sampled_from(SCHEMAS[key].params))
        item[param.name] = draw(typed_values)
    return f"{section}.{key}={_inline([item])}"


@settings(settings.get_profile(PROFILE))
@given(st.lists(typed_set_strings(), min_size=1, max_size=2))
def test_check_with_set_values_of_every_type(sets):
    _check_in_folder(_dump(BASE), sets)


@pytest.mark.parametrize("sets", [
    ['boundary.fixed=[{on={edge=["left"]}}]'],
    ['boundary.displacement=[{on={edge="right"},gradient=[["a","b"],["c","d"]]}]'],
    ['boundary.fixed=[{on={boundary={a=1}}}]'],
    ['output.probes=[{name="p\\u0000q",at=[1.0,0.5]}]'],
])
def test_check_with_the_set_values_that_crashed(sets):
    """The cases of issue 31 that ended in a traceback (now one message, exit 2)."""
    _check_in_folder(_dump(BASE), sets)


def test_dump_round_trips_the_base():
    """The generator's TOML writer is exact on the base (so generated files mean what was
    drawn)."""
    assert tomllib.loads(_dump(BASE)) == BASE
