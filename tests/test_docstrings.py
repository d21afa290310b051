"""The docstring examples of the package run and hold (``python -m doctest`` over every
module of tensionfield and of the built-in plugins, the modules the tensionfield distribution
registers in the entry-point group, imported by their package names)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import tensionfield
from tensionfield.plugin_framework.registry import entry_point_modules


def _modules() -> list[str]:
    names = {module.name for module in pkgutil.walk_packages(tensionfield.__path__,
                                                              "tensionfield.")}
    for plugin in entry_point_modules("tensionfield"):
        package = importlib.import_module(plugin)
        names.add(plugin)
        if hasattr(package, "__path__"):
            names |= {m.name for m in pkgutil.walk_packages(package.__path__, plugin + ".")}
    finder = doctest.DocTestFinder()
    return sorted(name for name in names
                  if any(t.examples for t in finder.find(importlib.import_module(name))))


MODULES = _modules()


def test_the_examples_are_found():
    """The finder sees the modules known to hold examples (so an empty list cannot pass)."""
    assert {"tensionfield.problem.config", "tensionfield.problem.schema",
            "tensionfield.problem.geometry",
            "tensionfield.plugin_framework.registry", "tensionfield_fem",
            "tensionfield_materials.isotropic"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS,
                             report=True)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
