"""Where a study record came from: the code's commit, the date, the machine and the versions.

Every study script that writes a record stamps it with :func:`provenance` (the robustness
corpus' ``results/full/*.json``, the paper examples' ``summarise.py`` summaries and
``results/study.json``, the orthotropic study's table header).  Scripts in ``studies/<study>/``
import it with their parent folder on ``sys.path``::

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from provenance import provenance

>>> stamp = provenance()
>>> sorted(stamp)
['commit', 'date', 'machine', 'source', 'versions', 'working_tree']
>>> sorted(stamp["machine"])
['cores', 'memory_bytes', 'platform']
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

__all__ = ["provenance", "summary_line", "git_commit", "memory_bytes"]

#: the packages whose versions a record names (besides Python)
PACKAGES = ("numpy", "scipy", "tensionfield")


def _git(directory: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(["git", *args], cwd=directory, capture_output=True, text=True,
                              timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def git_commit(directory: Path) -> tuple[str, str]:
    """The commit checked out at ``directory`` and whether the checkout's code (``core/`` and
    ``plugins/``) differs from it (``"clean"``, ``"modified"``), or ``("unknown", "unknown")``
    outside a git checkout (a ``git archive`` copy run with ``run_corpus.py --source``, an
    installed wheel)."""
    commit = _git(directory, "rev-parse", "HEAD")
    if not commit:
        return "unknown", "unknown"
    top = Path(_git(directory, "rev-parse", "--show-toplevel") or directory)
    code = [name for name in ("core", "plugins") if (top / name).is_dir()] or ["."]
    changed = _git(top, "status", "--porcelain", "--untracked-files=no", "--", *code)
    return commit, ("unknown" if changed is None else "modified" if changed else "clean")


def memory_bytes() -> int | None:
    """The machine's physical memory: psutil where installed, else ``/proc/meminfo``, else
    ``sysconf``; None where none of them answers."""
    try:
        import psutil
    except ImportError:
        pass
    else:
        return int(psutil.virtual_memory().total)
    try:
        with open("/proc/meminfo") as info:
            for line in info:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def _package_version(name: str) -> str:
    try:
        return version(name)
    except PackageNotFoundError:
        return "not installed"


def provenance(code: Path | None = None) -> dict:
    """The stamp of a record made now by the tensionfield source at ``code`` (by default the
    package imported, i.e. the tree whose ``core/`` is on the path: with ``--source`` that is
    the other tree's).

    Keys: ``commit`` (the full hash, or ``"unknown"``), ``working_tree`` (``"clean"``,
    ``"modified"`` or ``"unknown"``), ``source`` (the folder of the code run), ``date`` (UTC,
    ISO 8601), ``machine`` (``cores`` = ``os.cpu_count()``, ``memory_bytes``, ``platform``)
    and ``versions`` (python, numpy, scipy, tensionfield: the installed distributions' versions,
    which for a ``--source`` tree are those of the environment it ran in).
    """
    if code is None:
        import tensionfield

        code = Path(tensionfield.__file__).resolve().parent
    code = Path(code).resolve()
    commit, tree = git_commit(code)
    versions = {"python": platform.python_version()}
    versions.update((name, _package_version(name)) for name in PACKAGES)
    return {
        "commit": commit,
        "working_tree": tree,
        "source": str(code),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": {"cores": os.cpu_count(), "memory_bytes": memory_bytes(),
                    "platform": f"{platform.system()} {platform.machine()}"},
        "versions": versions,
    }


def summary_line(stamp: dict) -> str:
    """One line for a printed table's header: commit, date, cores, memory, versions."""
    memory = stamp["machine"]["memory_bytes"]
    gib = f"{memory / 2**30:.0f} GiB" if memory else "memory unknown"
    versions = ", ".join(f"{k} {v}" for k, v in stamp["versions"].items())
    tree = "" if stamp["working_tree"] == "clean" else f" ({stamp['working_tree']})"
    return (f"commit {stamp['commit'][:12]}{tree}, {stamp['date']}, "
            f"{stamp['machine']['cores']} cores, {gib}; {versions}")


if __name__ == "__main__":      # print the stamp of this checkout
    import json

    print(json.dumps(provenance(), indent=1))
