"""The plugin system: discovery through a real entry point, duplicates, misspelt hooks."""

from __future__ import annotations

import sys

import numpy as np

import pytest

from tensionfield.plugin_framework import hookspecs
from tensionfield.errors import PluginError
from tensionfield.plugin_framework.registry import KINDS, Registry, hookimpl, make_plugin_manager
from tensionfield.testing.contract import (check_partition_of_unity, check_reproduction,
                                           check_traits, interior_points)
from tensionfield.testing.fixtures import rectangle_scattered

TOY_PLUGIN = '''
"""A third-party approximant: RKPM of degree 1 under another name."""
from tensionfield.plugin_framework.registry import ApproximantSpec, hookimpl
from tensionfield.problem.schema import Schema
from tensionfield_rkpm import RkpmApproximant


class ToyApproximant(RkpmApproximant):
    name = "toy"


@hookimpl
def tensionfield_approximants():
    return [ApproximantSpec(name="toy", factory=lambda d, **p: ToyApproximant(d, degree=1),
                            schema=Schema(()), description="a test plugin")]
'''


def write_dist_info(site: Path, module: str, distribution: str, entry: str) -> None:
    """A dist-info for ``module`` in ``site`` with its entry point in the ``tensionfield``
    group: what installing a wheel leaves, found by importlib.metadata."""
    info = site / f"{module}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {distribution}\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text(f"[tensionfield]\n{entry} = {module}\n")
    (info / "RECORD").write_text("")


@pytest.fixture
def installed_toy_plugin(tmp_path, monkeypatch):
    """An installed distribution on sys.path: module plus dist-info with an entry point, found
    by importlib.metadata exactly as an installed wheel is."""
    (tmp_path / "toy_tensionfield_plugin.py").write_text(TOY_PLUGIN)
    write_dist_info(tmp_path, "toy_tensionfield_plugin", "toy-tensionfield-plugin", "toy")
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


# -- a third-party material and wrinkle model, installed for real -----------------------------

import os  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
from pathlib import Path  # noqa: E402

EXAMPLE_PLUGIN = Path(__file__).parent / "example_plugin"


@pytest.fixture
def example_environment(tmp_path):
    """``tests/example_plugin`` installed in a temporary environment: the package and a
    dist-info with its entry point in ``site``, on ``PYTHONPATH`` of the processes run there
    (found by importlib.metadata exactly as an installed wheel is).  Returns ``(run, work)``:
    ``run(*args)`` runs the interpreter there, ``work`` holds the example's config and suite."""
    site = tmp_path / "site"
    shutil.copytree(EXAMPLE_PLUGIN / "tensionfield_example", site / "tensionfield_example")
    write_dist_info(site, "tensionfield_example", "tensionfield-example", "example")
    work = tmp_path / "work"
    work.mkdir()
    for name in ("example.toml", "approximant.toml", "contract_suite.py"):
        shutil.copy(EXAMPLE_PLUGIN / name, work / name)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(site)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))

    def run(*args):
        return subprocess.run([sys.executable, *args], cwd=work, env=env, capture_output=True,
                              text=True, timeout=600)

    return run, work


@pytest.mark.slow
def test_example_plugin_runs_end_to_end_and_passes_the_contract(example_environment, tmp_path):
    """Listed by ``tensionfield plugins``, selected from a TOML config and solved through the
    CLI; the answer is that of the built-in linear-elastic material (the same law in E, ν)
    under slack-extended, which takes the closed form: the two relaxations agree.  Then the
    plugin's own contract suite passes."""
    import xarray as xr

    from tensionfield.cli import main

    run, work = example_environment
    listing = run("-m", "tensionfield.cli", "plugins")
    assert listing.returncode == 0, listing.stderr
    for name in ("lame-svk", "pipkin"):
        line = next(line for line in listing.stdout.splitlines() if line.split()[:1] == [name])
        assert "tensionfield-example (entry point)" in line
    solved = run("-m", "tensionfield.cli", "run", "example.toml", "-o", "plugin.nc", "-q")
    assert solved.returncode == 0, solved.stderr
    plugin = xr.load_dataset(work / "plugin.nc")
    assert (plugin["state"].isel(step=-1) == 1).any()            # wrinkled somewhere
    # the plugin lives in the temporary environment only, not in this process
    assert "tensionfield_example" not in sys.modules
    assert "lame-svk" not in Registry(make_plugin_manager()).names("material")

    lam, mu = 60.0, 40.0
    youngs, poisson = mu * (3 * lam + 2 * mu) / (lam + mu), lam / (2 * (lam + mu))
    text = (work / "example.toml").read_text()
    plugin_tables = text[text.index("[material]"):text.index("[solver]")]
    builtin_config = tmp_path / "builtin.toml"
    builtin_config.write_text(text.replace(plugin_tables, (
        f'[material]\ntype = "linear-elastic"\nyoungs_modulus = {youngs!r}\n'
        f'poisson_ratio = {poisson!r}\nthickness = 0.1\n[wrinkling]\n'
        f'type = "slack-extended"\n')))
    assert main(["run", str(builtin_config), "-o", str(tmp_path / "builtin.nc"), "-q"]) == 0
    builtin = xr.load_dataset(tmp_path / "builtin.nc")
    u, u0 = plugin["displacement"].values, builtin["displacement"].values
    assert np.abs(u - u0).max() <= 1e-8 * np.abs(u0).max()
    assert np.array_equal(plugin["state"].values, builtin["state"].values)

    suite = run("-m", "pytest", "contract_suite.py", "-q", "-p", "no:cacheprovider")
    assert suite.returncode == 0, suite.stdout[-3000:] + suite.stderr[-2000:]
    assert " passed" in suite.stdout and "failed" not in suite.stdout and \
        "skipped" not in suite.stdout


@pytest.mark.slow
def test_example_approximant_solves_as_the_builtin_mls(example_environment, tmp_path):
    """The example plugin's degree-1 moving least squares, written on the public hooks of
    KernelApproximant only, is listed, selected from a config and solved through the CLI with
    the companions it declares (nodal integration, Nitsche); the answer is that of the built-in
    ``mls`` at degree 1 with the same keys, to rounding.  (The plugin's contract suite, run in
    the test above, holds its ApproximantContract.)"""
    import json

    import xarray as xr

    from tensionfield.cli import main

    run, work = example_environment
    listing = run("-m", "tensionfield.cli", "plugins")
    assert listing.returncode == 0, listing.stderr
    line = next(line for line in listing.stdout.splitlines()
                if line.split()[:1] == ["example-mls"])
    assert "tensionfield-example (entry point)" in line
    solved = run("-m", "tensionfield.cli", "run", "approximant.toml", "-o", "plugin.nc", "-q")
    assert solved.returncode == 0, solved.stderr
    plugin = xr.load_dataset(work / "plugin.nc")
    config = json.loads(plugin.attrs["tensionfield_config"])
    assert config["integration"]["type"] == "nodal" and config["boundary"]["method"] == "nitsche"

    text = (work / "approximant.toml").read_text()
    builtin_config = tmp_path / "builtin.toml"
    builtin_config.write_text(text.replace('type = "example-mls"', 'type = "mls"'))
    assert main(["run", str(builtin_config), "-o", str(tmp_path / "builtin.nc"), "-q"]) == 0
    builtin = xr.load_dataset(tmp_path / "builtin.nc")
    u, u0 = plugin["displacement"].values, builtin["displacement"].values
    assert np.abs(u - u0).max() <= 1e-10 * np.abs(u0).max()
    assert np.array_equal(plugin["state"].values, builtin["state"].values)


@pytest.mark.slow
def test_example_plugin_bad_parameters_are_refused(example_environment):
    run, _ = example_environment
    checked = run("-m", "tensionfield.cli", "check", "example.toml", "--set",
                  "material.lame_lambda=-30.0")
    assert checked.returncode == 2
    assert "lame_lambda must be > -2/3 shear_modulus" in checked.stderr
    assert "Traceback" not in checked.stderr
