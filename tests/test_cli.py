"""The command line: run, check and their error paths (one message, exit 2, no output file)."""

from __future__ import annotations


import pytest
import xarray as xr

from tensionfield.cli import main

SMALL = ["--set", "nodes.spacing=100.0", "--set", "approximant.degree=2"]


def test_run_writes_a_result(example, tmp_path, capsys):
    out = tmp_path / "out.nc"
    assert main(["run", str(example), "-o", str(out), *SMALL]) == 0
    text = capsys.readouterr().out
    assert "reaction clamp" in text and "probe centre" in text
    with xr.open_dataset(out) as ds:
        # the clamp balances the 1 N/mm traction on the 500 mm edge
        assert float(ds.reaction.isel(step=-1).sel(constraint="clamp", component="x")) == \
            pytest.approx(-500.0, rel=1e-8)
        assert "tensionfield_config" in ds.attrs


def test_output_defaults_to_the_config_entry(example, tmp_path):
    assert main(["run", str(example), *SMALL]) == 0
    assert (tmp_path / "plate_tension.nc").is_file()


def test_check_validates_without_solving(example, tmp_path, capsys):
    assert main(["check", str(example), *SMALL]) == 0
    assert "valid" in capsys.readouterr().out
    assert not any(tmp_path.glob("*.nc"))


@pytest.mark.parametrize("override,message", [
    (["--set", "approximant.suport=2.0"], "did you mean 'support'"),
    (["--set", "material.poisson_ratio=0.7"], "poisson_ratio"),
    (["--set", "material.youngs_modulus=-1.0"], "youngs_modulus must be > 0"),
    (["--set", "approximant.type=erkn"], "did you mean 'erkm'"),
    (["--set", "approximant.support=0.5"], "support must be >= 1.0"),
    (["--set", "approximant.support_radius=1.0"], "a_min"),
    (["--set", "boundary.fixed=[{on = {edge = \"lft\"}}]"], "lft"),
    (["--set", "boundary.fixed=[{on = {point = [1.0, 1.0]}}]"], "point"),
    (["--set", "integration.type=gauss", "--set", "integration.points=4"],
     "points must be one of"),
    (["--set", "integration.points=4"], "set [integration] type = \"gauss\""),
    (["--set", "geometry.size=[-1.0, 5.0]"], "size"),
])
@pytest.mark.parametrize("command", ["run", "check"])
def test_bad_input_is_one_clear_message(example, tmp_path, capsys, override, message, command):
    code = main([command, str(example), "-o", str(tmp_path / "x.nc"), *SMALL, *override]
                if command == "run" else [command, str(example), *SMALL, *override])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert "Traceback" not in err and err.count("\n") == 1
    assert not any(tmp_path.glob("*.nc")) and not any(tmp_path.glob(".*.tmp"))


def test_missing_file_and_bad_toml(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[geometry\nkind = 1")
    assert main(["check", str(bad)]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_singular_problem_is_reported(example, tmp_path, capsys):
    # only the x component fixed: the panel can slide in y
    code = main(["run", str(example), "-o", str(tmp_path / "x.nc"), *SMALL, "--set",
                 'boundary.fixed=[{on = {edge = "left"}, components = ["x"]}]'])
    assert code == 2
    assert "rigid-body motion free (translation in y)" in capsys.readouterr().err
    assert not (tmp_path / "x.nc").exists()


def test_console_script_entry_point():
    from importlib.metadata import entry_points

    (ep,) = [e for e in entry_points(group="console_scripts") if e.name == "tensionfield"]
    assert ep.value == "tensionfield.cli:main"


COMPRESSED_BAR = '''
[geometry]
kind = "rectangle"
size = [100.0, 20.0]
[nodes]
spacing = 10.0
[approximant]
type = "fem"
[material]
type = "linear-elastic"
youngs_modulus = 100.0
poisson_ratio = 0.3
[[boundary.fixed]]
on = {edge = "left"}
[[load.traction]]
on = {edge = "right"}
vector = [-60.0, 0.0]     # crushes the St. Venant-Kirchhoff bar: Newton cannot follow
[solver]
load_factors = [0.01, 1.0]
max_iterations = 8
max_cutbacks = 2
'''


@pytest.mark.slow
def test_divergence_keeps_the_converged_steps(tmp_path, capsys):
    """A load step that diverges after every cut-back: one message naming the load factor, exit
    2, and a complete file holding the converged step, marked as failed, beside the output
    (``bar.failed.nc``): an existing complete result at the output is left as it was."""
    config = tmp_path / "bar.toml"
    config.write_text(COMPRESSED_BAR)
    out = tmp_path / "bar.nc"
    out.write_bytes(b"an earlier complete result")
    assert main(["run", str(config), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "diverged at load factor" in err and "cut-backs" in err
    assert "Traceback" not in err
    assert "bar.failed.nc" in err and "is left as it was" in err
    assert out.read_bytes() == b"an earlier complete result"
    with xr.open_dataset(tmp_path / "bar.failed.nc") as ds:
        assert ds.sizes["step"] == 1
        assert float(ds.load_factor[0]) == pytest.approx(0.01)
        assert ds.attrs["status"] == "failed"



SLACK_SHEET = '''
[geometry]
kind = "rectangle"
size = [1.0, 1.0]

[nodes]
spacing = 0.2

[approximant]
type = "fem"

[material]
type = "linear-elastic"
youngs_modulus = 100.0
poisson_ratio = 0.3

[wrinkling]
type = "slack-extended"
residual_stiffness = 0.0

[analysis]
kinematics = "finite"

[boundary]
fixed = [{on = {edge = "bottom"}}]
displacement = [{on = {edge = "top"}, value = [0.05, -0.05]}]

[solver]
steps = 1
'''


@pytest.mark.parametrize("residual_stiffness, said", [("0.0", True), ("1e-3", False)])
def test_run_says_where_the_displacement_is_not_determined(tmp_path, capsys,
                                                           residual_stiffness, said):
    """A sheet pushed down and sideways goes partly slack: with the exact energy the summary
    says how many nodes' displacements the answer does not determine (the result marks them);
    regularised, every node is determined and nothing is said."""
    config = tmp_path / "slack.toml"
    config.write_text(SLACK_SHEET.replace("residual_stiffness = 0.0",
                                          f"residual_stiffness = {residual_stiffness}"))
    out = tmp_path / "slack.nc"
    assert main(["run", str(config), "-o", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    with xr.open_dataset(out) as ds:
        free = int((ds.displacement_determined.isel(step=-1) == 0).sum())
        nodes = ds.sizes["node"]
    assert (free > 0) == said
    assert ("displacement not determined at" in text) == said
    if said:
        assert f"displacement not determined at {free} of {nodes} nodes" in text


# issue 31: plot and export check what they read; a full disk is a message


@pytest.fixture
def result(example, tmp_path):
    out = tmp_path / "r.nc"
    assert main(["run", str(example), "-o", str(out), "-q", *SMALL]) == 0
    return out


def _one_message(capsys, command):
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    assert captured.err.startswith(f"tensionfield {command}: error: ")
    assert captured.err.count("\n") == 1
    return captured.err


@pytest.mark.parametrize("content", [b"hello\n", b"[geometry]\nkind = 1\n", bytes(range(256))])
@pytest.mark.parametrize("command", ["plot", "export"])
def test_a_file_that_is_not_netcdf_is_one_message(tmp_path, capsys, content, command):
    path = tmp_path / "not.nc"
    path.write_bytes(content)
    out = tmp_path / ("f.png" if command == "plot" else "f.vtu")
    extra = ["--field", "displacement"] if command == "plot" else []
    assert main([command, str(path), *extra, "-o", str(out)]) == 2
    err = _one_message(capsys, command)
    assert "is not a netCDF dataset" in err and "engine" not in err and "xarray" not in err
    assert not out.exists()


def _damaged(result, tmp_path, how):
    with xr.open_dataset(result) as ds:
        ds = ds.load()
    if how == "index-beyond":
        ds["cell_node"][0, 0] = ds.sizes["node"] + 7
    elif how == "index-negative":
        ds["cell_node"][-1, 2] = -1
    elif how == "point-cell-beyond":
        ds["point_cell"][0] = ds.sizes["cell"]
    elif how == "displacement-nan":
        ds["displacement"][-1, 0, 0] = float("nan")
    elif how == "position-inf":
        ds["reference_position"][1, 1] = float("inf")
    path = tmp_path / f"{how}.nc"
    ds.to_netcdf(path)
    return path


@pytest.mark.parametrize("how,fragment", [
    ("index-beyond", "cell_node holds indices outside"),
    ("index-negative", "cell_node holds indices outside"),
    ("point-cell-beyond", "point_cell holds indices outside"),
    ("displacement-nan", "displacement holds 1 value(s) that are not finite"),
    ("position-inf", "reference_position holds 1 value(s) that are not finite"),
])
@pytest.mark.parametrize("command", ["plot", "export"])
def test_a_damaged_result_is_refused_before_drawing(result, tmp_path, capsys, how, fragment,
                                                    command):
    path = _damaged(result, tmp_path, how)
    out = tmp_path / ("f.png" if command == "plot" else "f.vtu")
    extra = ["--field", "displacement"] if command == "plot" else []
    assert main([command, str(path), *extra, "-o", str(out)]) == 2
    err = _one_message(capsys, command)
    assert fragment in err and "damaged" in err
    assert not out.exists()


def test_a_full_disk_is_one_message_and_leaves_no_file(example, tmp_path, capsys, monkeypatch):
    def full(self, *args, **kwargs):
        raise RuntimeError("NetCDF: HDF error")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", full)
    out = tmp_path / "r.nc"
    assert main(["run", str(example), "-o", str(out), "-q", *SMALL]) == 2
    err = _one_message(capsys, "run")
    assert "could not write" in err and "NetCDF: HDF error" in err and "disk may be full" in err
    assert not out.exists() and not list(tmp_path.glob(".*.tmp"))
