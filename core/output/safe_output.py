"""Output files written whole or not at all, and only where a file belongs (issue 10).

One implementation for every writer (results, sweeps, figures, VTU):

* :func:`output_target` checks a path *before any work*: it resolves symlinks (the result is
  written through a link, which stays a link), refuses a path that is an existing directory,
  device, FIFO or socket, a read-only file, an empty path or one ending in ``/``, a folder that
  does not exist or cannot be written (none is created), a name too long for the file system,
  and one that resolves to an input being read (the config, the sweep file, its base config,
  a mesh), each with a message that says what to give instead;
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


#: characters a temporary name adds to the output's name (".NAME.XXXXXXXX.tmp")
_TEMPORARY_EXTRA = 14


def output_target(path: str | Path, inputs: Iterable[str | Path] = (),
                  what: str = "output") -> Path:
    """The file ``path`` will write to (symlinks resolved), or :class:`ConfigError`.

    Refused, each before any work: an empty name or one ending in ``/`` (a folder); an
    existing directory, device, FIFO or socket; an existing file that is read-only (a result is
    not replaced behind the user's back); a folder that does not exist (none is created unasked:
    nor the target folder of a dangling symlink) or that cannot be written; a name longer than
    the file system allows; and a path that is (after resolving links) one of ``inputs``.
    """
    text = str(path) if path is not None else ""
    if not text.strip():
        raise ConfigError(f"the {what} path is empty: give a file name, e.g. -o result.nc")
    shown_text = _shown(text)
    if text.endswith(("/", os.sep)):
        example = f", e.g. {text}result.nc" if len(text) <= 60 and text.isprintable() else ""
        raise ConfigError(f"{what} {shown_text} ends in '/' (a folder): give the path of a "
                          f"file{example}")
    try:
        target = Path(os.path.realpath(os.path.expanduser(text)))
        mode = target.stat().st_mode if target.exists() else None
        parent = target.parent
        parent_is_dir = parent.is_dir()
        parent_exists = parent_is_dir or parent.exists()
        name_max = os.pathconf(parent, "PC_NAME_MAX") if parent_is_dir else 255
    except OSError as exc:
        raise ConfigError(f"{what} {shown_text} cannot be used ({exc.strerror or exc}); give "
                          f"another path") from None
    if mode is not None:
        kind = _kind(mode)
        if kind is not None:
            raise ConfigError(f"{what} {shown_text} is {kind}: give the path of a regular file "
                              f"(new or to replace)")
    if not parent_exists:
        raise ConfigError(f"{what} {shown_text}: the folder {_shown(str(parent))} does not "
                          f"exist; create it first (no folder is created unasked)")
    if not parent_is_dir:
        raise ConfigError(f"{what} {shown_text}: {_shown(str(parent))} is not a directory")
    if len(os.fsencode(target.name)) + _TEMPORARY_EXTRA > name_max:
        raise ConfigError(f"{what} {shown_text}: the file name has "
                          f"{len(os.fsencode(target.name))} bytes, and this file system allows "
                          f"{name_max - _TEMPORARY_EXTRA} for an output; give a shorter name")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} {shown_text}: the folder {_shown(str(parent))} is not "
                          f"writable; give a path in a folder you can write")
    if mode is not None and (not mode & 0o222 or not os.access(target, os.W_OK)):
        raise ConfigError(f"{what} {shown_text} exists and is read-only: it is not replaced; "
                          f"make it writable (chmod u+w) or give another path")
    for source in inputs:
        if source is None:
            continue
        if Path(os.path.realpath(os.path.expanduser(str(source)))) == target:
            raise ConfigError(f"{what} {shown_text} is the input file {_shown(str(source))}: "
                              f"writing there would destroy it; give another output path")
    return target


def config_output(config, output: str | Path | None = None) -> str | Path:
    """The output of a run of ``config``: ``output`` (``-o``) as given, or the config's own
    ``[output] file``, which must stay inside the config's folder (``..``, ``~`` and absolute
    paths leading out of it are refused; links are the user's own and are not followed here):
    a config from elsewhere does not choose where on the machine it writes."""
    if output is not None:
        return output
    file = config["output"]["file"]
    folder = os.path.abspath(config.base_dir)
    path = os.path.normpath(os.path.join(folder, os.path.expanduser(file)))
    if os.path.commonpath([folder, path]) != folder:
        raise ConfigError(f"output.file = {_shown(file)} leaves the config's folder: a config's "
                          f"own output stays beside it; give a path inside it, or choose "
                          f"the path with -o")
    return config.output_path()


def input_files(config) -> list[Path]:
    """The files a run of ``config`` reads: the config file and its mesh (if any)."""
    from ..problem.geometry import mesh_path

    files = [Path(config.source)] if config.source != "<dict>" else []
    mesh = mesh_path(config["geometry"], config.base_dir)
    return files + ([mesh] if mesh is not None else [])


def _shown(text: str) -> str:
    from ..problem.schema import shown

    return shown(text)


@contextlib.contextmanager
def atomic_path(output: str | Path) -> Iterator[Path]:
    """A temporary name beside ``output`` that becomes ``output`` on success.

    ``output`` is resolved first (a symlink is written through, not replaced) and checked by
    :func:`output_target`.  Whatever the body raises, no file is left at the temporary name and
    ``output`` is untouched.
    """
    target = output_target(output)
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
