"""The plugin system: discovery through a real entry point, duplicates, misspelt hooks."""

from __future__ import annotations

import sys

import pytest

from tensionfield import hookspecs
from tensionfield.errors import PluginError
from tensionfield.registry import KINDS, Registry, hookimpl, make_plugin_manager
from tensionfield.testing.contract import (check_partition_of_unity, check_reproduction,
                                           check_traits, interior_points)
from tensionfield.testing.fixtures import rectangle_scattered

TOY_PLUGIN = '''
"""A third-party approximant: RKPM of degree 1 under another name."""
from tensionfield.registry import ApproximantSpec, hookimpl
from tensionfield.schema import Schema
from tensionfield_rkpm import RkpmApproximant


class ToyApproximant(RkpmApproximant):
    name = "toy"


@hookimpl
def tensionfield_approximants():
    return [ApproximantSpec(name="toy", factory=lambda d, **p: ToyApproximant(d, degree=1),
                            schema=Schema(()), description="a test plugin")]
'''


@pytest.fixture
def installed_toy_plugin(tmp_path, monkeypatch):
    """An installed distribution on sys.path: module plus dist-info with an entry point, found
    by importlib.metadata exactly as an installed wheel is."""
    (tmp_path / "toy_tensionfield_plugin.py").write_text(TOY_PLUGIN)
    info = tmp_path / "toy_tensionfield_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-tensionfield-plugin\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text("[tensionfield]\ntoy = toy_tensionfield_plugin\n")
    (info / "RECORD").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield
    sys.modules.pop("toy_tensionfield_plugin", None)


def test_entry_point_plugin_is_discovered_and_passes_the_contract(installed_toy_plugin):
    registry = Registry(make_plugin_manager())
    assert "toy" in registry.names("approximant")
    assert "toy-tensionfield-plugin" in registry.source("approximant", "toy")
    disc = rectangle_scattered(n=60, seed=2)
    approximant = registry.get("approximant", "toy").factory(disc)
    points = interior_points(disc, 50)
    check_traits(approximant, "toy")
    check_partition_of_unity(approximant, points)
    check_reproduction(approximant, disc, points)


def test_without_entry_points_the_toy_is_absent(installed_toy_plugin):
    registry = Registry(make_plugin_manager(entry_points=False))
    assert "toy" not in registry.names("approximant")


class _Duplicate:
    @hookimpl
    def tensionfield_approximants(self):
        from tensionfield_fem import FEM_SPEC

        return [FEM_SPEC]


def test_duplicate_names_are_an_error():
    with pytest.raises(PluginError, match="registered twice"):
        Registry(make_plugin_manager(entry_points=False, extra=(_Duplicate(),)))


class _Misspelt:
    @hookimpl
    def tensionfield_aproximants(self):
        return []


def test_misspelt_hook_fails_loudly():
    with pytest.raises(PluginError, match="tensionfield_aproximants"):
        make_plugin_manager(entry_points=False, extra=(_Misspelt(),))


class _WrongRecord:
    @hookimpl
    def tensionfield_integrators(self):
        return [object()]


def test_wrong_record_type_is_an_error():
    with pytest.raises(PluginError, match="IntegratorSpec"):
        Registry(make_plugin_manager(entry_points=False, extra=(_WrongRecord(),)))


def test_every_hook_is_documented():
    for hook_name in KINDS.values():
        doc = getattr(hookspecs, hook_name).__doc__
        assert doc and len(doc.strip()) > 10, hook_name


def test_every_component_has_a_description_and_schema():
    registry = Registry(make_plugin_manager(entry_points=False))
    for kind in KINDS:
        for entry in registry.entries(kind):
            assert entry.spec.description, entry.spec.name
            for name, _type, _default, doc in entry.spec.schema.describe():
                assert doc, f"{kind} {entry.spec.name}: key {name} undocumented"


def test_plugins_command_lists_components(capsys):
    from tensionfield.cli import main

    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    for name in ("erkm", "mls", "rkpm", "fem", "linear-elastic", "gauss"):
        assert name in out
    assert "tensionfield_erkm" in out
