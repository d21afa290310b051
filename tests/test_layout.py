"""The package layout: every folder of ``tensionfield`` holding modules is a package whose
docstring names each of its modules and sub-packages, one line each, starting with the name (so
a newcomer finds each concept from the folder names, and a module added without a line fails)."""

from __future__ import annotations

import importlib
import pkgutil
import re
from pathlib import Path

import pytest

import tensionfield

ROOT = Path(tensionfield.__file__).parent
PACKAGES = ["tensionfield"] + sorted(
    m.name for m in pkgutil.walk_packages(tensionfield.__path__, "tensionfield.") if m.ispkg)


def test_the_sub_packages_are_found():
    assert {"tensionfield.problem", "tensionfield.discretisation",
            "tensionfield.discretisation.kernels", "tensionfield.physics", "tensionfield.solution",
            "tensionfield.output", "tensionfield.plugin_framework"} <= set(PACKAGES)


def test_every_folder_of_modules_is_a_package():
    """A folder without ``__init__.py`` would import as a namespace package, docstring-less and
    missing from a non-editable install (``packages`` in pyproject.toml)."""
    folders = [ROOT, *(p for p in ROOT.rglob("*") if p.is_dir() and p.name != "__pycache__")]
    bare = [str(f.relative_to(ROOT)) for f in folders
            if any(f.glob("*.py")) and not (f / "__init__.py").exists()]
    assert not bare, f"folders with modules but no __init__.py: {bare}"


@pytest.mark.parametrize("name", PACKAGES)
def test_package_docstring_names_each_module(name):
    package = importlib.import_module(name)
    doc = package.__doc__ or ""
    members = [m.name for m in pkgutil.iter_modules(package.__path__)]
    missing = [m for m in members if not re.search(rf"^\s*{re.escape(m)}\b", doc, re.M)]
    assert members, f"{name} holds no modules"
    assert not missing, (f"the docstring of {name} has no line starting with the module(s) "
                         f"{', '.join(missing)}")
