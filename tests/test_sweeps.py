"""Parameter sweeps: the grid, interruption and resume, failed cases, the combined dataset."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import tensionfield as tf
from tensionfield.cli import main
from tensionfield.sweeps import SweepError, case_folder, load_sweep, run_sweep
from tensionfield.sweeps.combine import index_case_files
from tensionfield.sweeps.runner import plan

BASE = """
[geometry]
kind = "rectangle"
size = [400.0, 200.0]
[nodes]
spacing = 100.0
[approximant]
type = "mls"
degree = 1
support_radius = 150.0
[material]
type = "linear-elastic"
youngs_modulus = 100.0
poisson_ratio = 0.3
[analysis]
kinematics = "small"
[units]
length = "mm"
[[boundary.fixed]]
name = "clamp"
on = { edge = "left" }
[[load.traction]]
name = "pull"
on = { edge = "right" }
vector = [1.0, 0.0]
"""

# 2 x 3 x 3 = 18 cases; support_radius = 10 mm is below a_min (fails on the worker, at build),
# Poisson's ratio 0.7 is an impossible material (fails validation, before anything runs).
SWEEP = """
base = "base.toml"
[axes]
"nodes.spacing" = [50.0, 25.0]
"approximant.support_radius" = [150.0, 200.0, 10.0]
"material.poisson_ratio" = [0.2, 0.3, 0.7]
[record]
probes = [{name = "centre", at = [200.0, 100.0]}]
"""


def _write(folder: Path, sweep: str = SWEEP) -> Path:
    (folder / "base.toml").write_text(BASE)
    path = folder / "sweep.toml"
    path.write_text(sweep)
    return path


def _sweep_command(path: Path, output: Path) -> list[str]:
    # Ctrl-C as at a terminal: a process started in the background of a non-interactive shell
    # (as CI may start the suite) inherits SIGINT ignored, so the child restores the default
    return [sys.executable, "-c", "import signal, sys; "
            "signal.signal(signal.SIGINT, signal.default_int_handler); "
            "from tensionfield.cli import main; sys.exit(main(sys.argv[1:]))",
            "sweep", str(path), "-o", str(output), "--workers", "2"]


@pytest.mark.slow
def test_interrupted_sweep_resumes_every_case_exactly_once(tmp_path):
    path = _write(tmp_path)
    output = tmp_path / "out.nc"
    folder = case_folder(output)
    proc = subprocess.Popen(_sweep_command(path, output), stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    # the 6 invalid cases are recorded before any case runs: interrupt after the first run one
    while len(index_case_files(folder)) < 7 and proc.poll() is None:
        assert time.monotonic() < deadline, "the sweep did not start"
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)                      # Ctrl-C
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "run the same command again to resume" in err

    partial = xr.open_dataset(output).load()
    assert (partial.status == 2).any(), "the interrupt came too late to test resuming"
    first = {d: (p, p.stat().st_mtime_ns) for d, p in index_case_files(folder).items()}
    # a worker stopped while writing may leave its temporary file; it is never a case
    assert all(p.suffix == ".nc" and not p.name.startswith(".") for p, _ in first.values())

    result = subprocess.run(_sweep_command(path, output), capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    assert f"{len(first)} already finished" in result.stderr

    files = index_case_files(folder)
    assert not list(folder.glob(".*.tmp"))                   # cleaned up by the resumed run
    sweep = load_sweep(path)
    assert sorted(files) == sorted(c.digest for c in sweep.cases())      # each case once
    assert len(list(folder.glob("*.nc"))) == 18
    for digest, (p, mtime) in first.items():                            # none run again
        assert files[digest] == p and p.stat().st_mtime_ns == mtime

    ds = xr.open_dataset(output).load()
    assert ds.status.dims == ("nodes_spacing", "approximant_support_radius",
                              "material_poisson_ratio")
    np.testing.assert_array_equal(ds.nodes_spacing, [50.0, 25.0])
    np.testing.assert_array_equal(ds.approximant_support_radius, [150.0, 200.0, 10.0])
    assert ds.nodes_spacing.attrs["units"] == "mm"
    assert ds.approximant_support_radius.attrs["config_key"] == "approximant.support_radius"
    impossible = ((ds.approximant_support_radius == 10.0) | (ds.material_poisson_ratio == 0.7)
                  ).broadcast_like(ds.status).transpose(*ds.status.dims)
    np.testing.assert_array_equal(ds.status.values == 1, impossible.values)
    assert (ds.status.values[~impossible.values] == 0).all()
    tiny = ds.error.sel(approximant_support_radius=10.0, material_poisson_ratio=0.2)
    assert all("a_min" in str(e) for e in tiny.values)
    bad_material = ds.error.sel(material_poisson_ratio=0.7).values.ravel()
    assert all("poisson_ratio" in str(e) for e in bad_material)
    assert np.isnan(ds.probe_displacement.where(ds.status == 1)).all()
    # the energy a residual stiffness kept, by name: none (the exact energy), "" without result
    assert set(ds.residual_energy.values[~impossible.values].ravel()) == {"none"}
    assert set(ds.residual_energy.values[impossible.values].ravel()) == {""}
    assert "tensionfield_base_config" in ds.attrs and "tensionfield_sweep" in ds.attrs
    assert set(ds.probe.values) == {"centre"}

    # the recorded quantity is the case's own result: rerun one case directly
    case = ds.sel(nodes_spacing=25.0, approximant_support_radius=200.0,
                  material_poisson_ratio=0.3)
    direct = tf.run(tmp_path / "base.toml", overrides=[
        "nodes.spacing=25.0", "approximant.support_radius=200.0", "material.poisson_ratio=0.3",
        'output.probes=[{name="centre", at=[200.0, 100.0]}]'])
    # the sweep's worker runs the compiled loops on its share of the cores, this process on
    # every core: the tangent's sums are associated differently (round-off of the field's size)
    probe = direct.probe_displacement.isel(step=-1).sel(probe="centre")
    np.testing.assert_allclose(case.probe_displacement.sel(probe="centre"), probe, rtol=1e-10,
                               atol=1e-12 * float(np.abs(probe).max()))
    full = xr.open_dataset(folder / str(case.case_file.values))
    field = direct.displacement.isel(step=-1)
    np.testing.assert_allclose(full.displacement.isel(step=-1), field, rtol=1e-10,
                               atol=1e-12 * float(np.abs(field).max()))


@pytest.mark.slow
def test_existing_cluster_by_its_address(tmp_path):
    """The same sweep on a cluster started elsewhere, reached by its address."""
    from dask.distributed import LocalCluster

    path = _write(tmp_path, SWEEP.replace("[50.0, 25.0]", "[50.0]")
                  .replace("[150.0, 200.0, 10.0]", "[150.0]").replace("[0.2, 0.3, 0.7]", "[0.3]"))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        lines = []
        ds = run_sweep(load_sweep(path), tmp_path / "remote.nc", scheduler=cluster.scheduler_address,
                       progress=lines.append)
    assert int(ds.status.sum()) == 0 and ds.status.size == 1
    assert any(cluster.scheduler_address in line for line in lines)
    assert any(line.startswith("[1/1] done 1, failed 0") for line in lines)

    # a finished case computed by other code is kept, reported, and recomputed on request
    import netCDF4

    (path_nc,) = index_case_files(case_folder(tmp_path / "remote.nc")).values()
    with netCDF4.Dataset(path_nc, "a") as nc:
        nc.source_fingerprint = "0000000000000000"
    kept = plan(load_sweep(path), tmp_path / "remote.nc")
    assert (kept.finished, kept.stale, kept.todo) == (1, 1, [])
    again = plan(load_sweep(path), tmp_path / "remote.nc", rerun_stale=True)
    assert again.finished == 0 and len(again.todo) == 1


def test_unreachable_scheduler_is_a_clear_error(tmp_path, capsys):
    import dask
    import distributed  # noqa: F401 - its defaults must be in dask's config before the set
    #                     below: a "distributed" table the set inserts is removed on leaving it

    path = _write(tmp_path)
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["sweep", str(path), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach the dask scheduler" in err and "Traceback" not in err


@pytest.mark.parametrize("text, message", [
    ("base = 'base.toml'\nbogus = 1\n[axes]\n'nodes.spacing' = [50.0]", "unknown key 'bogus'"),
    ("base = 'missing.toml'\n[axes]\n'nodes.spacing' = [50.0]", "does not exist"),
    ("base = 'base.toml'\n[axes]\n", "at least one axis"),
    ("base = 'base.toml'\n[axes]\n'nodes.spacing' = []", "non-empty array"),
    ("base = 'base.toml'\n[axes]\n'nodes.spacing' = [50.0, 50.0]", "repeats a value"),
    ("base = 'base.toml'\n[axes]\n'approximant.type' = ['mls', 1.0]", "mixes types"),
    ("base = 'base.toml'\n[axes]\n'approximant.suport' = [1.0, 2.0]", "no case of the sweep is "
                                                                      "a valid config"),
    ("base = 'base.toml'\n[axes]\n'approximant' = [1.0]", "dotted config key"),
    ("base = 'base.toml'\n[axes]\n'boundary.fixed.3.name' = ['a']", "array of 1 tables"),
    ("base = 'base.toml'\nset = ['approximant=3']\n[axes]\n'nodes.spacing' = [50.0]",
     "replace the whole section"),
    ("base = 'base.toml'\n[record]\nprobes = 1\n[axes]\n'nodes.spacing' = [50.0]",
     "record.probes"),
    ("base = 'base.toml'\ntime_limit = 0\n[axes]\n'nodes.spacing' = [50.0]", "time_limit must"),
    ("base = 'base.toml'\ntime_limit = '1h'\n[axes]\n'nodes.spacing' = [50.0]",
     "time_limit must"),
    ("base = 'base.toml'\ntime_limit = 1e300\n[axes]\n'nodes.spacing' = [50.0]",
     "time_limit must"),
])
def test_bad_sweep_files_fail_before_any_case_runs(tmp_path, capsys, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(SweepError, match=message):
        load_sweep(path)
    assert main(["sweep", str(path)]) == 2
    err = capsys.readouterr().err
    assert message.split("'")[0] in err and "Traceback" not in err
    assert not case_folder(path.with_suffix(".nc")).exists()


def test_whole_table_axis_swaps_approximants_with_different_keys(tmp_path):
    path = _write(tmp_path, """
base = "base.toml"
[axes]
"approximant" = [{type = "fem", order = 1}, {type = "mls", degree = 1, support_radius = 150.0}]
"material" = [{label = "soft", type = "linear-elastic", youngs_modulus = 50.0, poisson_ratio = 0.3},
              {label = "stiff", type = "linear-elastic", youngs_modulus = 200.0, poisson_ratio = 0.3}]
""")
    sweep = load_sweep(path)
    assert [c.raw["approximant"]["type"] for c in sweep.cases()] == ["fem"] * 2 + ["mls"] * 2
    assert sweep.axes[0].labels()[0] == '{"order": 1, "type": "fem"}'
    assert sweep.axes[1].labels() == ["soft", "stiff"]
    assert "label" not in sweep.cases()[0].raw["material"]       # a label only names the value
    assert len({c.digest for c in sweep.cases()}) == 4


def test_set_replaces_a_whole_section(tmp_path):
    path = _write(tmp_path, """
base = "base.toml"
set = ['approximant={type="fem", order=2}', "nodes.spacing=50.0"]
[axes]
"wrinkling.type" = ["none"]
""")
    (case,) = load_sweep(path).cases()
    assert case.raw["approximant"] == {"type": "fem", "order": 2}
    assert case.raw["nodes"]["spacing"] == 50.0


def test_case_digest_follows_the_base_config(tmp_path):
    path = _write(tmp_path)
    before = [c.digest for c in load_sweep(path).cases()]
    (tmp_path / "base.toml").write_text(BASE.replace("youngs_modulus = 100.0",
                                                     "youngs_modulus = 120.0"))
    after = [c.digest for c in load_sweep(path).cases()]
    assert not set(before) & set(after)          # a changed base never reuses old results
    assert os.path.exists(path)


def _sigint_ignored() -> bool:
    return signal.getsignal(signal.SIGINT) is signal.SIG_IGN


def test_local_workers_leave_ctrl_c_to_the_client():
    """Ctrl-C goes to the terminal's whole process group: each worker printed its
    KeyboardInterrupt traceback (issue 31); the workers now ignore SIGINT, and the client
    stops the sweep (exit 130, one message: test_interrupted_sweep_resumes_every_case_exactly_once)."""
    from tensionfield.sweeps.runner import dask_client

    before = _sigint_ignored()      # (a shell's background job starts with SIGINT ignored)
    with dask_client(workers=1) as client:
        answers = client.run(_sigint_ignored)
    assert answers and all(answers.values())
    assert _sigint_ignored() == before            # the client's own handling is left alone


def test_a_case_over_the_time_limit_is_stopped_and_recorded(tmp_path):
    """A case that hangs (or is slow) would hold a worker for ever: with ``time_limit`` it is
    stopped and recorded as failed, and the sweep goes on.  Starting a case's process alone
    takes longer than 0.2 s, so the limit is reached every time here."""
    path = _write(tmp_path, """
base = "base.toml"
time_limit = 0.2
[axes]
"material.poisson_ratio" = [0.2, 0.3]
""")
    output = tmp_path / "out.nc"
    ds = run_sweep(load_sweep(path), output, workers=1, progress=lambda line: None)
    assert (ds.status.values == 1).all()
    assert all("time_limit of 0.2 s" in str(e) for e in ds.error.values)
    folder = case_folder(output)
    assert len(index_case_files(folder)) == 2 and not list(folder.glob(".*.tmp"))


def test_a_case_within_the_time_limit_gives_the_result_of_an_unlimited_one(tmp_path):
    path = _write(tmp_path, """
base = "base.toml"
time_limit = 600
[axes]
"material.poisson_ratio" = [0.3]
""")
    limited = run_sweep(load_sweep(path), tmp_path / "a.nc", workers=1, progress=lambda l: None)
    assert (limited.status.values == 0).all()
    direct = tf.run(tmp_path / "base.toml")
    np.testing.assert_allclose(limited.reaction.isel(material_poisson_ratio=0).sel(
        constraint="clamp").values, direct.reaction.isel(step=-1).sel(constraint="clamp").values,
        rtol=1e-10)
