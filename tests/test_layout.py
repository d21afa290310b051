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
#: the checkout these tests belong to (the package may be installed elsewhere, non-editable)
REPO = Path(__file__).resolve().parents[1]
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
#: paths the test leaves out, each with its reason (none)
EXCLUDED: dict = {}
#: single lines left out, each with its reason: the shipped example config selects a basis, as
#: every config must
ALLOWED_LINES = (
    ("core/examples/plate_tension.toml", 'type = "erkm"'),
    ("core/examples/airbag.toml", 'type = "fem"'),
    ("core/examples/airbag.toml", 'type = "slack-extended"'),
)


def _grep_plugin_names() -> list[str]:
    repo = REPO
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
    repo = REPO
    done = subprocess.run(["git", "grep", "-c", "-i", "-E", pattern, "--", "plugins/erkm/",
                           "plugins/wrinkle_models/"], cwd=repo, capture_output=True, text=True)
    assert done.returncode == 0 and "plugins/erkm/__init__.py" in done.stdout


def test_no_builtin_plugin_imports_another():
    """A built-in plugin imports the core and itself only: what one needs of another (the
    material a wrinkle model relaxes) comes through a record or the core's protocols."""
    import ast

    plugins = REPO / "plugins"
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


# -- the solver's layout shows the algorithm ---------------------------------------------------

import ast  # noqa: E402

SOLUTION = ROOT / "solution"
#: the rules of core/solution (issue 28): modules a reader takes in whole, functions read at once
MAX_MODULE_LINES, MAX_FUNCTION_LINES = 500, 80


def _solution_modules() -> dict[str, ast.Module]:
    return {path.stem: ast.parse(path.read_text(), str(path))
            for path in sorted(SOLUTION.glob("*.py"))}


def _function_lengths(tree: ast.Module):
    """``(name, lines)`` of every function and method: its body, docstring included, from the
    first line after the signature to the last."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node.name, node.end_lineno - node.body[0].lineno + 1


def _solution_imports(tree: ast.Module) -> set[str]:
    """The modules of tensionfield.solution a module imports, anywhere in it (a function's
    import is a dependency too)."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1:                 # from .records import ..., from . import x
                found |= {node.module.split(".")[0]} if node.module else \
                    {alias.name for alias in node.names}
            elif node.module and node.module.startswith("tensionfield.solution."):
                found.add(node.module.split(".")[2])
        elif isinstance(node, ast.Import):
            found |= {a.name.split(".")[2] for a in node.names
                      if a.name.startswith("tensionfield.solution.")}
    return found


def test_the_layout_rules_are_measured():
    """The measures below see what they claim: a function's lines and a module's imports."""
    tree = ast.parse('def f(x,\n      y):\n    """Doc."""\n    return x\n\n\n'
                     'def g():\n    from .records import A\n    from . import strategies\n')
    assert dict(_function_lengths(tree)) == {"f": 2, "g": 2}
    assert _solution_imports(tree) == {"records", "strategies"}
    assert {"newton", "stepping", "strategies", "settings", "solver"} <= set(_solution_modules())


@pytest.mark.parametrize("name", sorted(_solution_modules()))
def test_solution_modules_and_functions_are_short(name):
    """No module of core/solution over 500 lines, no function over 80 (its body, docstring
    included): each reads as one piece of the algorithm."""
    path = SOLUTION / f"{name}.py"
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_MODULE_LINES, f"{path.name} has {lines} lines"
    long = [(f, n) for f, n in _function_lengths(_solution_modules()[name])
            if n > MAX_FUNCTION_LINES]
    assert not long, f"functions of {path.name} over {MAX_FUNCTION_LINES} lines: {long}"


def test_solution_modules_import_one_another_without_a_cycle():
    """The modules of core/solution form a directed acyclic graph of imports (settings and
    records at the bottom, solver at the top), so that each can be read after the ones it
    uses."""
    modules = _solution_modules()
    graph = {name: _solution_imports(tree) & set(modules) - {name}
             for name, tree in modules.items()}
    assert graph["solver"] >= {"stepping", "settings"} and "solver" not in graph["stepping"]
    done, stack = set(), []

    def visit(name):
        if name in stack:
            raise AssertionError(f"import cycle: {' -> '.join(stack[stack.index(name):])} "
                                 f"-> {name}")
        if name in done:
            return
        stack.append(name)
        for other in sorted(graph[name]):
            visit(other)
        stack.pop()
        done.add(name)

    for name in sorted(graph):
        visit(name)


def test_the_output_layer_computes_nothing_of_the_solution():
    """core/output imports from the solution only its records (names and flags) at run time:
    reactions, energy and determinacy are computed by the Solution and handed to the writer
    (the Solution class itself is imported for type annotations only)."""
    imported = {}
    for path in sorted((ROOT / "output").glob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        typing_only = {id(node) for block in ast.walk(tree)
                       if isinstance(block, ast.If) and getattr(block.test, "id", None)
                       == "TYPE_CHECKING" for node in ast.walk(block)}
        for node in ast.walk(tree):
            if not isinstance(node, ast.ImportFrom) or id(node) in typing_only:
                continue
            module = node.module or ""
            if node.level == 2 and module.startswith("solution") \
                    or node.level == 0 and module.startswith("tensionfield.solution"):
                imported.setdefault(path.name, set()).add(module.split(".")[-1])
    assert imported == {"results.py": {"records"}}, imported


def test_one_strategy_class_per_configured_strategy_in_the_canonical_order():
    """``[solver] strategies`` names exactly the strategy classes, in their order (the config's
    canonical order and the records' are the same), each declaring a name and a scope and
    evaluating ``attempt``."""
    from tensionfield.problem.config import STRATEGIES
    from tensionfield.solution import strategies
    from tensionfield.solution.records import STEP_STRATEGIES

    classes = strategies.STRATEGIES
    assert tuple(c.name for c in classes) == STRATEGIES == STEP_STRATEGIES
    assert [c.scope for c in classes] == ["increment"] * 3 + ["step"] * 2 + ["run"]
    assert all(callable(getattr(c, "attempt", None)) for c in classes)
    chosen = strategies.strategies_of(["newton", "dynamic-relaxation", "regularisation"])
    assert [type(s) for s in chosen] == [strategies.Newton, strategies.DynamicRelaxation,
                                         strategies.Regularisation]
