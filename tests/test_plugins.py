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
    """An isolated manager holds the plugins it is given and nothing of the entry points."""
    registry = Registry(make_plugin_manager(entry_points=False, extra=("tensionfield_fem",)))
    assert registry.names("approximant") == ["fem"]
    assert registry.names("material") == []


def test_the_builtins_register_through_the_entry_point_group():
    """The built-ins are entry points of the tensionfield distribution, as a third party's are
    of its own; the registry says so for each of them."""
    from tensionfield.plugin_framework.registry import entry_point_modules, get_registry

    modules = entry_point_modules("tensionfield")
    assert {"tensionfield_erkm", "tensionfield_mls", "tensionfield_rkpm", "tensionfield_fem",
            "tensionfield_materials", "tensionfield_wrinkle_models"} <= set(modules)
    registry = get_registry()
    for kind in KINDS:
        for entry in registry.entries(kind):
            assert entry.source.endswith("from tensionfield (entry point)"), (kind, entry)


class _Duplicate:
    @hookimpl
    def tensionfield_approximants(self):
        from tensionfield_fem import FEM_SPEC

        return [FEM_SPEC]


def test_duplicate_names_are_an_error():
    with pytest.raises(PluginError, match="registered twice"):
        Registry(make_plugin_manager(entry_points=False,
                                     extra=("tensionfield_fem", _Duplicate())))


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
    registry = Registry(make_plugin_manager())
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
    under slack-extended, which takes the closed form: the two relaxations agree.  Its
    integrator solves the same problem to the same answer.  Then the plugin's own contract
    suite passes."""
    import json

    import xarray as xr

    from tensionfield.cli import main

    run, work = example_environment
    listing = run("-m", "tensionfield.cli", "plugins")
    assert listing.returncode == 0, listing.stderr
    for name in ("lame-svk", "pipkin", "edge-midpoint"):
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

    # the plugin's integrator: P1 gradients are constant per cell, so any rule with the cells'
    # areas gives the same equilibrium as the default Gauss cells
    midpoint = run("-m", "tensionfield.cli", "run", "example.toml", "-o", "midpoint.nc", "-q",
                   "--set", "integration.type=edge-midpoint")
    assert midpoint.returncode == 0, midpoint.stderr
    edge = xr.load_dataset(work / "midpoint.nc")
    assert json.loads(edge.attrs["tensionfield_config"])["integration"]["type"] == "edge-midpoint"
    # other points than the Gauss points, weighted to the same area (the unit square)
    assert not np.allclose(edge["point_position"].values, plugin["point_position"].values)
    assert np.isclose(float(edge["point_weight"].sum()), 1.0)
    assert np.abs(edge["displacement"].values - u).max() <= 1e-8 * np.abs(u).max()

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


# -- a plugin's knowledge travels in its record -----------------------------------------------

def test_the_per_cell_plot_follows_the_wrinkle_model_record(monkeypatch):
    """``plot`` draws β per cell for a wrinkle model whose record says ``uniform_per_cell``,
    whatever its name: a third-party model gets the same plot by declaring it."""
    import json

    import attrs
    import xarray as xr

    from tensionfield.output import plotting
    from tensionfield.plugin_framework import registry as registry_module

    def result(name):
        return xr.Dataset(attrs={"tensionfield_config": json.dumps({"wrinkling": {"type": name}})})

    registry = registry_module.get_registry()
    for entry in registry.entries("wrinkle_model"):
        assert plotting.cell_wise(result(entry.spec.name)) is entry.spec.uniform_per_cell
    assert any(e.spec.uniform_per_cell for e in registry.entries("wrinkle_model"))

    class CellPlugin:
        @hookimpl
        def tensionfield_wrinkle_models(self):
            base = registry.get("wrinkle_model", "slack-extended")
            return [attrs.evolve(base, name="cells-of-mine", uniform_per_cell=True)]

    assert not plotting.cell_wise(result("cells-of-mine"))            # not registered here
    extended = Registry(make_plugin_manager(extra=(CellPlugin(),)))
    monkeypatch.setattr(registry_module, "get_registry", lambda: extended)
    assert plotting.cell_wise(result("cells-of-mine"))


def test_erkm_companions_travel_in_its_record():
    """The core reads a basis's companions from its record: ERKM's derivative formula and
    window come from the ERKM plugin, not from the core's shared recipes."""
    from tensionfield.discretisation import recipes
    from tensionfield.plugin_framework.registry import get_registry
    from tensionfield.problem.config import approximant_companions

    assert not hasattr(recipes, "erkm_companions")
    spec = get_registry().get("approximant", "erkm")
    assert spec.companions.__module__.startswith("tensionfield_erkm")
    paper = approximant_companions({"type": "erkm", "recipe": "shaw-roy-2007"})
    assert paper["approximant"]["gradients"] == "eq49"
    assert paper["integration"] == {"type": "gauss", "points": 3}


# -- the public plugin module ------------------------------------------------------------------

def _imported_modules(path: Path) -> list[tuple[str, int]]:
    """``(module, line)`` of every absolute import in the file (relative ones are the plugin's
    own modules)."""
    import ast

    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            found.append((node.module, node.lineno))
    return found


def test_the_example_plugin_imports_only_the_public_plugin_module():
    """Every import of tensionfield (or of a built-in plugin) in the shipped example plugin, its
    package and its contract suite, is of ``tensionfield.plugin``."""
    files = sorted(EXAMPLE_PLUGIN.rglob("*.py"))
    assert len(files) >= 3, files
    imported = {(str(f.relative_to(EXAMPLE_PLUGIN)), module, line)
                for f in files for module, line in _imported_modules(f)}
    ours = [(f, m, line) for f, m, line in imported if m.split(".")[0].startswith("tensionfield")]
    assert ours, "the example imports nothing of tensionfield"
    stray = sorted((f, m, line) for f, m, line in ours if m != "tensionfield.plugin")
    assert not stray, f"the example plugin imports more than tensionfield.plugin: {stray}"


def test_the_import_check_sees_a_stray_import(tmp_path):
    """The check above parses what it claims: a private import is found, with its line."""
    source = tmp_path / "plugin.py"
    source.write_text("import numpy\nfrom tensionfield.plugin import hookimpl\n"
                      "from .own import thing\n"
                      "def f():\n    from tensionfield_materials import IsotropicSVK\n")
    assert _imported_modules(source) == [("numpy", 1), ("tensionfield.plugin", 2),
                                         ("tensionfield_materials", 5)]


def test_the_plugin_module_exports_what_it_lists_without_pytest():
    """``tensionfield.plugin``: every name of ``__all__`` resolves, the records and interfaces
    are the framework's own objects, and importing it does not import pytest (the contract
    suite, which does, is imported on first use)."""
    import tensionfield.plugin as plugin
    from tensionfield.discretisation.approximant import Approximant
    from tensionfield.physics.material_protocol import MembraneMaterial
    from tensionfield.plugin_framework.registry import MaterialSpec

    assert plugin.Approximant is Approximant and plugin.MaterialSpec is MaterialSpec
    assert plugin.MembraneMaterial is MembraneMaterial and plugin.hookimpl is hookimpl
    for name in ("hookimpl", "ApproximantSpec", "MaterialSpec", "WrinkleModelSpec",
                 "IntegratorSpec", "Approximant", "ShapeFunctions", "ConstitutiveModel",
                 "MaterialResponse", "MembraneStress", "OutputField", "MembraneMaterial",
                 "WrinkleModel", "Integrator", "QuadratureRule", "ConfigError",
                 "WrinkleModelContract"):
        assert name in plugin.__all__, name
    assert all(getattr(plugin, name) is not None for name in plugin.__all__)
    code = ("import sys, tensionfield.plugin as p; assert 'pytest' not in sys.modules, "
            "'pytest imported'; p.MaterialContract; assert 'pytest' in sys.modules")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr


def test_the_plugin_guide_documents_every_extension_point():
    """docs/plugins.md: every hook and its record named, a worked example for each kind, and
    each Python example parses and imports of tensionfield only ``tensionfield.plugin``."""
    import ast
    import re

    from tensionfield.plugin_framework.registry import _SPEC_TYPES

    guide = (Path(__file__).parent.parent / "docs" / "plugins.md").read_text()
    for kind, hook_name in KINDS.items():
        assert f"`{hook_name}`" in guide, hook_name
        assert f"`{_SPEC_TYPES[kind].__name__}`" in guide, kind
    sections = re.split(r"^## ", guide, flags=re.M)
    for title in ("Approximants", "Integrators", "Materials", "Wrinkle models"):
        section = next((s for s in sections if s.startswith(title + "\n")), None)
        assert section is not None, f"no section {title!r}"
        assert "**Worked example**" in section and "```python" in section, title
    blocks = re.findall(r"```python\n(.*?)```", guide, flags=re.S)
    assert len(blocks) >= 5
    for block in blocks:
        for node in ast.walk(ast.parse(block)):
            if isinstance(node, ast.ImportFrom) and node.module.startswith("tensionfield"):
                assert node.module == "tensionfield.plugin", node.module
