"""Output files written whole or not at all, and only where a file belongs (issue 10).

One implementation for every writer (results, sweeps, figures, VTU):

* :func:`output_target` checks a path *before any work*: it resolves symlinks (the result is
  written through a link, which stays a link), refuses a path that is an existing directory,
  device, FIFO or socket, an empty path, and one that resolves to an input being read (the
  config or sweep file), each with a message that says what to give instead;
* :func:`atomic_path` yields a temporary name beside the resolved target that replaces it only
  when the body succeeds; the file gets the permissions a new file would get (``0666`` less
  the umask), not the ``0600`` of :func:`tempfile.mkstemp`.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..errors import ConfigError

_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process umask (read by setting and restoring it, under a lock)."""
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def _kind(mode: int) -> str | None:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if not stat.S_ISREG(mode):
        return "not a regular file"
    return None


def output_target(path: str | Path, inputs: Iterable[str | Path] = (),
                  what: str = "output") -> Path:
    """The file ``path`` will write to (symlinks resolved), or :class:`ConfigError`.

    Refused: an empty name, an existing directory, device, FIFO or socket, a path whose parent
    is not a directory, and a path that is (after resolving links) one of ``inputs``.
    """
    text = str(path) if path is not None else ""
    if not text.strip():
        raise ConfigError(f"the {what} path is empty: give a file name, e.g. -o result.nc")
    target = Path(os.path.realpath(os.path.expanduser(text)))
    if target.exists():
        kind = _kind(target.stat().st_mode)
        if kind is not None:
            raise ConfigError(f"{what} {text!r} is {kind}: give the path of a regular file "
                              f"(new or to replace)")
    parent = target.parent
    if parent.exists() and not parent.is_dir():
        raise ConfigError(f"{what} {text!r}: {parent} is not a directory")
    for source in inputs:
        if source is None:
            continue
        if Path(os.path.realpath(os.path.expanduser(str(source)))) == target:
            raise ConfigError(f"{what} {text!r} is the input file {str(source)!r}: writing "
                              f"there would destroy it; give another output path")
    return target


@contextlib.contextmanager
def atomic_path(output: str | Path) -> Iterator[Path]:
    """A temporary name beside ``output`` that becomes ``output`` on success.

    ``output`` is resolved first (a symlink is written through, not replaced) and checked by
    :func:`output_target`.  Whatever the body raises, no file is left at the temporary name and
    ``output`` is untouched.
    """
    target = output_target(output)
    target.parent.mkdir(parents=True, exist_ok=True)
    # ".NAME.XXXX.tmp": a writer killed mid-way leaves a name the sweep runner's resume
    # recognises and removes (every writer names its format, none infers it from the suffix)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        yield Path(name)
        os.chmod(name, 0o666 & ~current_umask())
        os.replace(name, target)
    except BaseException:
        if os.path.exists(name):
            os.unlink(name)
        raise


def failed_path(output: str | Path) -> Path:
    """Where a failed run's converged steps go: ``NAME.failed.SUFFIX`` beside ``output``, so
    that an existing complete result is never replaced by a partial one."""
    output = Path(output)
    return output.with_name(f"{output.stem}.failed{output.suffix or '.nc'}")
