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


# -- core names no plugin ---------------------------------------------------------------------

import shutil  # noqa: E402
import subprocess  # noqa: E402

#: the built-in plugins' component names, and their import names where they are not also hook
#: names (``tensionfield_materials`` is both: the import is caught by its forms)
PLUGIN_NAMES = (r"\berkm\b", r"\bmls\b", r"\brkpm\b", r"\bfem\b", r"\broddeman\b",
                r"beta-continuous", r"slack-extended", r"neo-hookean", r"neo_hookean",
                r"tensionfield_(erkm|mls|rkpm|fem)\b",
                r"(import|from)\s+tensionfield_(materials|wrinkle_models)\b",
                r"tensionfield_(materials|wrinkle_models)\.")
#: paths the test leaves out, each with its reason
EXCLUDED = {
    # the Newton solver, rewritten by its own session, which removes its names itself
    "core/solution": "the solver session",
}
#: single lines left out, each with its reason: the residual-energy option "neo-hookean" is a
#: value of the core's own [wrinkling] residual_energy key, not the material plugin (its
#: handling by name is the solver rewrite's to remove); the shipped example config selects a
#: basis, as every config must
ALLOWED_LINES = (
    ("core/output/results.py", 'RESIDUAL_ENERGY_MEANINGS = ("none", "taut", "neo-hookean")'),
    ("core/problem/config.py", '"neo-Hookean energy, which every step records'),
    ("core/problem/config.py", '"neo-hookean, eps of a neo-Hookean energy with the same'),
    ("core/problem/config.py", '"neo-hookean where that fails (README, Solver)'),
    ("core/problem/config.py", 'choices=("taut", "neo-hookean")),'),
    ("core/examples/plate_tension.toml", 'type = "erkm"'),
)


def _grep_plugin_names() -> list[str]:
    repo = ROOT.parent
    if shutil.which("git") is None or not (repo / ".git").exists():
        pytest.fail("git and the repository are needed to grep core/")
    pattern = "|".join(f"({p})" for p in PLUGIN_NAMES)
    done = subprocess.run(["git", "grep", "-n", "-i", "-E", pattern, "--", "core/",
                           *(f":(exclude){path}" for path in EXCLUDED)],
                          cwd=repo, capture_output=True, text=True)
    assert done.returncode in (0, 1), done.stderr           # 1: nothing found
    hits = [hit for hit in done.stdout.splitlines()
            if not any(hit.startswith(f"{path}:") and line in hit for path, line in ALLOWED_LINES)]
    # a citation of the paper (Roddeman et al. 1987) names its authors, not the plugin
    return [hit for hit in hits
            if re.search(pattern, re.sub(r"Roddeman et al\.", "", hit), flags=re.I)]


def test_core_names_no_plugin():
    """``git grep`` over core/ finds no built-in plugin's name (component or import name):
    what a plugin knows travels in its record, and a built-in is registered as a third party's
    is (core/solution excluded: see EXCLUDED)."""
    hits = _grep_plugin_names()
    assert not hits, "core/ names plugins:\n" + "\n".join(hits)


def test_the_plugin_name_grep_finds_a_name():
    """The grep above sees what it claims: the plugins' own folders name themselves, and a
    citation is told from a name."""
    pattern = "|".join(f"({p})" for p in PLUGIN_NAMES)
    assert not re.search(pattern, re.sub(r"Roddeman et al\.", "", "by Roddeman et al. (1987)"),
                         flags=re.I)
    assert re.search(pattern, 'if name == "roddeman":', flags=re.I)
    repo = ROOT.parent
    done = subprocess.run(["git", "grep", "-c", "-i", "-E", pattern, "--", "plugins/erkm/",
                           "plugins/wrinkle_models/"], cwd=repo, capture_output=True, text=True)
    assert done.returncode == 0 and "plugins/erkm/__init__.py" in done.stdout


def test_no_builtin_plugin_imports_another():
    """A built-in plugin imports the core and itself only: what one needs of another (the
    material a wrinkle model relaxes) comes through a record or the core's protocols."""
    import ast

    plugins = ROOT.parent / "plugins"
    found = []
    for folder in sorted(p for p in plugins.iterdir() if (p / "__init__.py").exists()):
        own = f"tensionfield_{folder.name}"
        for path in sorted(folder.rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                         [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0
                         else [])
                found += [(str(path.relative_to(plugins)), name) for name in names
                          if name.split(".")[0].startswith("tensionfield_")
                          and name.split(".")[0] != own]
    assert len(list(plugins.glob("*/__init__.py"))) >= 6
    assert not found, f"built-in plugins importing another: {found}"
