"""Output never destroys a file (issue 10): the output path is checked before any work, written
through symlinks, with the umask's permissions, and never onto the input being read."""

from __future__ import annotations

import os
import stat

import pytest
import xarray as xr

from tensionfield.cli import main
from tensionfield.errors import ConfigError
from tensionfield.output.safe_output import atomic_path, failed_path, output_target

from test_cli import COMPRESSED_BAR, SMALL

@pytest.fixture
def config(example):
    """The shipped plate example (conftest's fixture), coarsened by test_cli's SMALL."""
    return example


def run(config, output, capsys):
    code = main(["run", str(config), "-o", str(output), "-q", *SMALL])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    return code, captured.err


def test_output_onto_the_config_is_refused_and_the_config_kept(config, capsys):
    text = config.read_text()
    code, err = run(config, config, capsys)
    assert code == 2 and "is the input file" in err and "another output path" in err
    assert config.read_text() == text


def test_output_onto_the_config_through_a_symlink_is_refused(config, tmp_path, capsys):
    text = config.read_text()
    link = tmp_path / "alias.nc"
    link.symlink_to(config)
    code, err = run(config, link, capsys)
    assert code == 2 and "is the input file" in err
    assert config.read_text() == text and link.is_symlink()


def test_a_directory_is_refused_before_any_work(config, tmp_path, capsys, monkeypatch):
    import tensionfield.solution.solver as solver

    def never(*args, **kwargs):
        raise AssertionError("the problem was built although the output is refused")

    monkeypatch.setattr(solver, "build_problem", never)
    code, err = run(config, tmp_path, capsys)
    assert code == 2 and "is a directory" in err and "regular file" in err


def test_a_fifo_is_refused_and_stays_a_fifo(config, tmp_path, capsys):
    fifo = tmp_path / "pipe.nc"
    os.mkfifo(fifo)
    code, err = run(config, fifo, capsys)
    assert code == 2 and "is a FIFO" in err
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_device_is_refused():
    with pytest.raises(ConfigError, match="is a device"):
        output_target("/dev/null")


def test_an_empty_output_path_is_refused(config, capsys):
    code, err = run(config, "", capsys)
    assert code == 2 and "path is empty" in err


def test_a_symlink_is_written_through_and_stays_a_link(config, tmp_path, capsys):
    target = tmp_path / "real.nc"
    target.write_bytes(b"old")
    link = tmp_path / "link.nc"
    link.symlink_to(target)
    code, _ = run(config, link, capsys)
    assert code == 0
    assert link.is_symlink() and os.readlink(link) == str(target)
    with xr.open_dataset(target) as ds:
        assert ds.sizes["step"] == 1


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_result_files_get_the_permissions_of_the_umask(config, tmp_path, capsys, umask, mode):
    old = os.umask(umask)
    try:
        code, _ = run(config, tmp_path / "out.nc", capsys)
    finally:
        os.umask(old)
    assert code == 0
    assert stat.S_IMODE(os.stat(tmp_path / "out.nc").st_mode) == mode


def test_a_failing_writer_leaves_the_existing_file_and_no_temporary(tmp_path):
    target = tmp_path / "keep.nc"
    target.write_bytes(b"complete")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("interrupted")
    assert target.read_bytes() == b"complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.nc"]


def test_the_failed_result_has_a_name_of_its_own():
    assert failed_path("runs/hub.nc").as_posix() == "runs/hub.failed.nc"
    assert failed_path("hub").as_posix() == "hub.failed.nc"


def test_a_sweep_cannot_write_onto_its_sweep_file(tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text("not even read: the output is refused first")
    assert main(["sweep", str(sweep), "-o", str(sweep)]) == 2
    err = capsys.readouterr().err
    assert "is the input file" in err and "Traceback" not in err
    assert sweep.read_text() == "not even read: the output is refused first"


def test_plot_and_export_refuse_to_write_onto_the_result(config, tmp_path, capsys):
    result = tmp_path / "r.nc"
    assert run(config, result, capsys)[0] == 0
    before = result.read_bytes()
    for command in (["plot", str(result), "--field", "state", "-o", str(result)],
                    ["export", str(result), "-o", str(result)]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert "is the input file" in err and "Traceback" not in err
    assert result.read_bytes() == before


@pytest.mark.slow
def test_plot_warns_on_a_failed_result(tmp_path, capsys):
    config = tmp_path / "bar.toml"
    config.write_text(COMPRESSED_BAR)
    assert main(["run", str(config), "-o", str(tmp_path / "bar.nc"), "-q"]) == 2
    capsys.readouterr()
    partial = tmp_path / "bar.failed.nc"
    assert main(["export", str(partial), "-o", str(tmp_path / "bar.vtu")]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "failed run" in err


def test_check_refuses_an_output_file_that_run_would_refuse(config, tmp_path, capsys):
    text = config.read_text()
    assert main(["check", str(config), "--set", f'output.file="{config}"']) == 2
    err = capsys.readouterr().err
    assert "[output] file" in err and "is the input file" in err and "Traceback" not in err
    assert config.read_text() == text
    assert main(["check", str(config), "--set", f'output.file="{tmp_path}"']) == 2
    assert "is a directory" in capsys.readouterr().err


# issue 31: every input protected, outputs checked before the solve, nothing created unasked


def _never_built(monkeypatch):
    import tensionfield.solution.solver as solver

    def never(*args, **kwargs):
        raise AssertionError("the problem was built although the output is refused")

    monkeypatch.setattr(solver, "build_problem", never)


def _listing(folder):
    return sorted((p.relative_to(folder).as_posix(), p.stat().st_mtime_ns)
                  for p in folder.rglob("*") if not p.is_symlink())


@pytest.mark.parametrize("given,fragment", [
    ("newdir/", "ends in '/'"),
    ("missing/out.nc", "does not exist; create it first"),
    ("x" * 250 + ".nc", "give a shorter name"),
])
def test_a_bad_output_path_is_refused_before_any_work(config, tmp_path, capsys, monkeypatch,
                                                      given, fragment):
    _never_built(monkeypatch)
    before = _listing(tmp_path)
    code, err = run(config, tmp_path / given if given != "newdir/" else f"{tmp_path}/newdir/",
                    capsys)
    assert code == 2 and fragment in err and err.count("\n") == 1
    assert _listing(tmp_path) == before          # no folder, no file named newdir


def test_the_folder_of_a_dangling_symlink_is_not_created(config, tmp_path, capsys, monkeypatch):
    _never_built(monkeypatch)
    link = tmp_path / "link.nc"
    link.symlink_to(tmp_path / "gone" / "deeper" / "r.nc")
    code, err = run(config, link, capsys)
    assert code == 2 and "does not exist; create it first" in err
    assert not (tmp_path / "gone").exists() and link.is_symlink()


def test_a_read_only_result_is_not_replaced(config, tmp_path, capsys, monkeypatch):
    result = tmp_path / "r.nc"
    result.write_bytes(b"an earlier result")
    result.chmod(0o444)
    _never_built(monkeypatch)
    code, err = run(config, result, capsys)
    assert code == 2 and "read-only" in err and "chmod u+w" in err
    assert result.read_bytes() == b"an earlier result"


def test_run_cannot_write_onto_the_mesh_it_read(tmp_path, capsys, monkeypatch):
    from test_bad_inputs import MESH, _l_shape_mesh

    mesh = _l_shape_mesh(tmp_path / "sheet.vtu")
    before = mesh.read_bytes()
    config = tmp_path / "m.toml"
    config.write_text(MESH)
    _never_built(monkeypatch)
    for argv in (["run", str(config), "-q", "-o", str(mesh)],
                 ["check", str(config), "--set", 'output.file="sheet.vtu"']):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "is the input file" in err and "sheet.vtu" in err
    assert mesh.read_bytes() == before


def test_the_failed_run_file_cannot_land_on_an_input(tmp_path, capsys, monkeypatch):
    """``-o r.toml`` puts a failed run's steps at ``r.failed.toml``: here the config itself."""
    from tensionfield import example_path

    config = tmp_path / "r.failed.toml"
    config.write_text(example_path("plate_tension.toml").read_text())
    text = config.read_text()
    _never_built(monkeypatch)
    code, err = run(config, tmp_path / "r.toml", capsys)
    assert code == 2 and "failed-run file" in err and "is the input file" in err
    assert config.read_text() == text


@pytest.mark.parametrize("file", ["../escape.nc", "/tmp/tensionfield-absolute.nc",
                                  "sub/../../escape.nc", "~/escape.nc"])
@pytest.mark.parametrize("command", ["check", "run"])
def test_a_configs_own_output_stays_in_its_folder(config, tmp_path, capsys, monkeypatch, file,
                                                 command):
    _never_built(monkeypatch)
    argv = [command, str(config), "--set", f"output.file={file!r}".replace("'", '"')]
    assert main(argv + (["-q"] if command == "run" else [])) == 2
    err = capsys.readouterr().err
    assert "leaves the config's folder" in err and "-o" in err and err.count("\n") == 1
    assert not (tmp_path.parent / "escape.nc").exists()


def test_o_chooses_a_path_outside_the_configs_folder(config, tmp_path, capsys):
    (tmp_path / "elsewhere").mkdir()
    inner = tmp_path / "cfg"
    inner.mkdir()
    moved = inner / "plate.toml"
    config.rename(moved)
    code, _ = run(moved, tmp_path / "elsewhere" / "r.nc", capsys)
    assert code == 0 and (tmp_path / "elsewhere" / "r.nc").is_file()
    assert main(["check", str(moved), "--set", 'output.file="sub/r.nc"']) == 2   # sub/ missing
    assert "does not exist" in capsys.readouterr().err


SWEEP = """base = "plate.toml"
set = ["nodes.spacing=100.0", "approximant.degree=2"]
[axes]
"material.poisson_ratio" = [0.2, 0.3]
"""


def test_a_sweep_cannot_write_onto_its_base_config(config, tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text(SWEEP)
    text = config.read_text()
    assert main(["sweep", str(sweep), "-o", str(config), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "is the input file" in err and "plate.toml" in err and "Traceback" not in err
    assert config.read_text() == text


def test_a_sweep_refuses_a_case_folder_that_is_a_file(config, tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text(SWEEP)
    (tmp_path / "out_cases").write_text("mine")
    assert main(["sweep", str(sweep), "-o", str(tmp_path / "out.nc"), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert "out_cases" in err and "is not a folder" in err and "Traceback" not in err
    assert (tmp_path / "out_cases").read_text() == "mine"
    assert not (tmp_path / "out.nc").exists()


def test_retry_failed_does_not_write_through_a_planted_symlink(config, tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text(SWEEP)
    victim = tmp_path / "victim.txt"
    victim.write_text("not a case")
    (tmp_path / "out_cases").mkdir()
    (tmp_path / "out_cases" / "case0-0123456789abcdef.nc").symlink_to(victim)
    assert main(["sweep", str(sweep), "-o", str(tmp_path / "out.nc"), "--workers", "1",
                 "--retry-failed"]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and "remove it" in err and "Traceback" not in err
    assert victim.read_text() == "not a case"
