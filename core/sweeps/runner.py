"""Running a sweep on dask.distributed: a local cluster of processes, or an existing scheduler.

Each case runs in a worker process (netCDF-C is not thread-safe, so one thread per worker) and
writes its own file; the client only schedules, reports progress and combines the files.  With
an existing cluster the workers must see the same file system (the base config, its meshes and
the case folder).  Nothing computed is lost: a finished case is never run again, an interrupted
sweep (Ctrl-C, a killed worker, a crash) is resumed by running the same command, and a case
that fails is recorded with its message while the sweep goes on.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import attrs
import xarray as xr

from ..errors import TensionfieldError
from .combine import case_attributes, case_folder, index_case_files, write_case, write_combined
from .spec import Case, Sweep, SweepError, check_cases, source_fingerprint

ProgressSink = Callable[[str], None]


def run_case(case: Case, base_dir: str, path: str, time_limit: float | None = None) -> str:
    """Solve one case and write its file (runs on a worker); returns its status.

    With a ``time_limit`` (seconds) the case runs in a process of its own, stopped when the
    limit is reached and then recorded as failed (a thread cannot be stopped)."""
    if time_limit is not None:
        return _run_case_in_process(case, base_dir, path, time_limit)
    from ..output.results import to_dataset
    from ..problem.config import load_config
    from ..solution.records import IncrementFailed
    from ..solution.solver import build_problem, solve

    start = time.perf_counter()
    ds, status, error = None, "done", ""
    try:
        config = load_config(case.raw, base_dir=base_dir)
        ds = to_dataset(solve(build_problem(config)))
    except IncrementFailed as exc:
        status, error = "failed", str(exc)
        if exc.solution is not None:
            ds = to_dataset(exc.solution)
    except TensionfieldError as exc:
        status, error = "failed", str(exc)
    except Exception as exc:  # noqa: BLE001 - one case's defect is recorded; the sweep goes on
        status = "failed"
        error = f"{type(exc).__name__}: {exc} ({traceback.format_exc(limit=-1).strip()})"
    write_case(Path(path), ds, case, status, error, time.perf_counter() - start)
    return status


def _run_case_in_process(case: Case, base_dir: str, path: str, time_limit: float) -> str:
    import subprocess

    start = time.perf_counter()
    command = [sys.executable, "-c", "from tensionfield.sweeps.runner import case_process_main; "
                                     "case_process_main()"]
    process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE)
    try:
        message = json.dumps({"case": attrs.asdict(case), "base_dir": str(base_dir),
                              "path": str(path)})
        _, err = process.communicate(message.encode(), timeout=time_limit)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        for leftover in Path(path).parent.glob(f".{Path(path).name}.*.tmp"):
            leftover.unlink()
        write_case(Path(path), None, case, "failed",
                   f"stopped at the sweep's time_limit of {time_limit:g} s per case (raise "
                   f"time_limit, or make the case smaller)", time.perf_counter() - start)
        return "failed"
    if process.returncode != 0:
        last = (err.decode(errors="replace").strip().splitlines() or ["no message"])[-1]
        write_case(Path(path), None, case, "failed",
                   f"the case's process ended with status {process.returncode} ({last[:200]})",
                   time.perf_counter() - start)
        return "failed"
    return case_attributes(Path(path))["status"]


def case_process_main() -> None:
    """The process of one time-limited case: its arguments as JSON on standard input (the case
    is plain data: axis values and the resolved TOML config), parsed, never unpickled."""
    message = json.loads(sys.stdin.buffer.read())
    fields = message["case"]
    case = Case(tuple(fields["index"]), fields["flat"], fields["values"], fields["raw"],
                fields["digest"], fields["labels"])
    run_case(case, message["base_dir"], message["path"])


@attrs.define
class Progress:
    """Counts and a time-left estimate, printed after each finished case."""

    total: int
    workers: int
    sink: ProgressSink
    done: int = 0
    failed: int = 0
    start: float = attrs.field(factory=time.perf_counter)

    def finished(self, case: Case, status: str, running: int) -> None:
        if status == "done":
            self.done += 1
        else:
            self.failed += 1
        finished = self.done + self.failed
        elapsed = time.perf_counter() - self.start
        left = (self.total - finished) * elapsed / finished
        self.sink(f"[{finished}/{self.total}] done {self.done}, failed {self.failed}, running "
                  f"{running}; elapsed {_clock(elapsed)}, about {_clock(left)} left "
                  f"({case.label()}: {status})")


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def check_cluster(workers: int | None = None, scheduler: str | None = None) -> None:
    """Refuse a worker count below 1 or a scheduler address dask cannot parse (before any
    work; whether the scheduler answers is known only on connecting).

    >>> check_cluster(scheduler="tcp://10.0.0.5:8786")
    >>> check_cluster(scheduler="tcp://10.0.0.5")
    Traceback (most recent call last):
    ...
    tensionfield.errors.SweepError: --scheduler 'tcp://10.0.0.5': the address has no port; give PROTOCOL://HOST:PORT, e.g. tcp://10.0.0.5:8786
    """
    if workers is not None and workers < 1:
        raise SweepError(f"--workers must be at least 1, got {workers}")
    if scheduler is None:
        return
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import backends

    usage = "give PROTOCOL://HOST:PORT, e.g. tcp://10.0.0.5:8786"
    try:
        scheme, location = parse_address(scheduler)
    except (ValueError, TypeError) as exc:
        raise SweepError(f"--scheduler {scheduler!r}: not an address ({exc}); {usage}") from None
    if scheme not in backends:
        raise SweepError(f"--scheduler {scheduler!r}: unknown protocol {scheme!r} (dask knows "
                         f"{', '.join(sorted(backends))}); {usage}")
    if scheme != "inproc":
        try:
            host, port = parse_host_port(location)
        except (ValueError, TypeError) as exc:
            missing = "missing port" in str(exc)
            raise SweepError(f"--scheduler {scheduler!r}: "
                             + ("the address has no port" if missing else
                                f"not a host and port ({exc})") + f"; {usage}") from None
        if not host or not 0 < int(port) < 65536:
            raise SweepError(f"--scheduler {scheduler!r}: host {host!r}, port {port}: a port "
                             f"is 1 to 65535 and the host not empty; {usage}")


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None):
    """A client of an existing scheduler (``scheduler`` = its address) or of a new local cluster
    of ``workers`` single-threaded processes (default: one per core)."""
    import dask
    from dask.distributed import Client, LocalCluster

    check_cluster(workers, scheduler)
    if scheduler is not None:
        try:  # waits up to dask's distributed.comm.timeouts.connect (30 s unless configured)
            client = Client(scheduler, timeout=dask.config.get("distributed.comm.timeouts.connect"))
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f"cannot reach the dask scheduler at {scheduler!r} ({exc}); check "
                             f"the address, or leave out --scheduler to use a local cluster"
                             ) from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    one_thread = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    # the compiled loops of each worker share the cores with the other workers
    one_thread["NUMBA_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // n))
    # the workers preload this module (dask_setup): Ctrl-C reaches the client alone, which
    # closes the cluster, instead of every worker printing its KeyboardInterrupt
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR,
                      env=one_thread, preload=[__name__]) as cluster, \
            Client(cluster) as client:
        yield client


def dask_setup(worker) -> None:
    """Preloaded by each local worker process: ignore SIGINT (Ctrl-C in the terminal goes to
    the whole process group; the client stops the sweep and the cluster)."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def sweep_inputs(sweep: Sweep) -> list[Path]:
    """Every file a sweep reads: the sweep file, its base config and each case's mesh."""
    from ..problem.geometry import mesh_path

    files = [Path(sweep.source), Path(sweep.base)]
    for case in sweep.cases():
        geometry = case.raw.get("geometry")
        mesh = mesh_path(geometry, sweep.base_dir) if isinstance(geometry, dict) else None
        if mesh is not None and mesh not in files:
            files.append(mesh)
    return files


def check_case_folder(output: Path, inputs=()) -> None:
    """Refuse, before any work, a case folder ``OUT_cases`` that is not a folder, or that holds
    a case file which is a symbolic link or an input (the sweep writes only its own files
    there, never through a link)."""
    from ..output.safe_output import output_target

    folder = case_folder(output)
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        raise SweepError(f"the case folder {str(folder)!r} exists and is not a folder (or is a "
                         f"symbolic link); move it away or give another -o")
    if not folder.exists():
        return
    resolved = {os.path.realpath(p) for p in inputs}
    for path in sorted(folder.glob("case*")):
        if path.is_symlink() or os.path.realpath(path) in resolved:
            raise SweepError(f"{str(path)!r} in the case folder is a symbolic link or an input "
                             f"file: the sweep does not write through it; remove it")
    output_target(folder / "case.nc", what="case folder")


@attrs.frozen
class Plan:
    todo: list[Case]
    finished: int
    stale: int        # finished cases kept although computed by other code
    moved: tuple[tuple[Path, Path], ...] = ()   # unreadable case files and where they went
    repeated: int = 0  # cases whose config another case of the sweep has (run once for both)


def move_aside(path: Path) -> Path:
    """Rename an unreadable case file to ``NAME.unreadable`` (``NAME.unreadable.1``, ... if
    taken), out of the case files' pattern, so the case runs again and nothing is deleted."""
    target = path.with_name(path.name + ".unreadable")
    k = 0
    while target.exists():
        k += 1
        target = path.with_name(f"{path.name}.unreadable.{k}")
    os.replace(path, target)
    return target


def plan(sweep: Sweep, output: Path, retry_failed: bool = False,
         rerun_stale: bool = False) -> Plan:
    """The cases still to run, after recording the invalid ones; and how many are finished."""
    folder = case_folder(output)
    check_case_folder(output)
    folder.mkdir(exist_ok=True)   # beside the output, whose folder exists (output_target)
    for leftover in folder.glob(".case*.tmp"):  # left by a worker killed while writing
        leftover.unlink()
    files = index_case_files(folder)
    invalid = check_cases(sweep)
    current = source_fingerprint()
    todo, finished, stale, moved = [], 0, 0, []
    scheduled, repeated = set(), 0
    for case in sweep.cases():
        if case.digest in scheduled:   # a design point drawn twice (Morris' trajectories may
            repeated += 1              # cross): one run, one file, read for both cases
            continue
        scheduled.add(case.digest)
        path = files.get(case.digest)
        try:
            attributes = case_attributes(path) if path is not None else {}
        except Exception:  # noqa: BLE001 - truncated, not netCDF: netCDF4 raises many types
            moved.append((path, move_aside(path)))
            path, attributes = None, {}
        other_code = attributes.get("source_fingerprint") != current
        rerun = (retry_failed and attributes.get("status") != "done") or (
            rerun_stale and other_code)
        if path is not None and not rerun:
            finished += 1
            stale += other_code
        elif case.flat in invalid:
            write_case(folder / case.file_name(), None, case, "failed",
                       f"invalid config: {invalid[case.flat]}", 0.0)
            finished += 1
        else:
            if path is not None and path.name != case.file_name():
                os.replace(path, folder / case.file_name())   # kept until its rerun replaces it
            todo.append(case)
    return Plan(todo, finished, stale, tuple(moved), repeated)


def run_sweep(sweep: Sweep, output: str | Path, workers: int | None = None,
              scheduler: str | None = None, retry_failed: bool = False,
              rerun_stale: bool = False, progress: ProgressSink | None = None) -> xr.Dataset:
    """Run every unfinished case of a sweep in parallel and write the combined dataset."""
    output = Path(output)
    sink = progress or (lambda line: print(line, file=sys.stderr, flush=True))
    planned = plan(sweep, output, retry_failed, rerun_stale)
    todo = planned.todo
    folder = case_folder(output)
    repeats = (f", {planned.repeated} repeating another case's config (run once)"
               if planned.repeated else "")
    sink(f"sweep {sweep.source}: {len(sweep.cases())} cases, {planned.finished} already "
         f"finished, {len(todo)} to run{repeats}; case files in {folder}")
    for path, target in planned.moved:
        sink(f"note: case file {path.name} could not be read (truncated or not netCDF); moved "
             f"it to {target.name} and its case runs again")
    if planned.stale:
        sink(f"note: {planned.stale} finished case(s) were computed by a different version of "
             f"the code (source fingerprint differs); kept; --rerun-stale recomputes them")
    if todo:
        try:
            _run_cases(sweep, todo, folder, workers, scheduler, sink)
        except KeyboardInterrupt:
            ds = write_combined(sweep, output)
            sink(f"interrupted: {int((ds.status == 2).sum())} case(s) not run; wrote what is "
                 f"finished to {output}; run the same command again to resume")
            raise
    ds = write_combined(sweep, output)
    failed = int((ds.status == 1).sum())
    sink(f"wrote {output}: {int((ds.status == 0).sum())} done, {failed} failed")
    return ds


def _run_cases(sweep: Sweep, todo: list[Case], folder: Path, workers, scheduler,
               sink: ProgressSink) -> None:
    from dask.distributed import as_completed

    with dask_client(workers, scheduler) as client:
        n_workers = len(client.scheduler_info()["workers"])
        sink(f"running on {n_workers} dask worker(s) at {client.scheduler.address}"
             + ("; the cases wait until workers join this scheduler" if not n_workers else ""))
        progress = Progress(len(todo), n_workers, sink)
        futures = {}
        for case in todo:
            future = client.submit(run_case, case, str(sweep.base_dir),
                                   str(folder / case.file_name()), sweep.time_limit,
                                   pure=False)
            futures[future] = case
        pending = set(futures)
        try:
            for future in as_completed(futures):
                pending.discard(future)
                case = futures[future]
                try:
                    status = future.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker and the like: recorded
                    status = "failed"
                    write_case(folder / case.file_name(), None, case, status,
                               f"the worker running this case died or could not run it "
                               f"({type(exc).__name__}: {exc})", 0.0)
                running = min(n_workers, len(pending))
                progress.finished(case, status, running)
        except BaseException:
            client.cancel(list(pending))
            raise
