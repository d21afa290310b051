"""Figures and ParaView export: files that decode, pictures that show what the data say, VTU
fields equal to independently computed cell values, and the errors a user can cause."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import matplotlib.image
import meshio
import numpy as np
import pytest
import xarray as xr

import tensionfield as tf
from tensionfield.cli import main
from tensionfield.errors import TensionfieldError
from tensionfield.output.export import ResultError, cell_state, export_vtu
from tensionfield.output.plotting import (
           STATE_COLOURS,
           is_sweep,
           magnification,
           plot_result,
           plot_sweep,
           principal_values,
           ray_segments,
           sweep_lines,
       )
from tensionfield.output.results import write_dataset

ROOT = Path(__file__).resolve().parents[1]
ANNULUS = ROOT / "studies" / "paper_examples" / "annulus_hub_torsion.toml"
COARSE = ["nodes.spacing=40", "solver.load_factors=[0.5, 1.0]"]
APPROXIMANTS = {"erkm": None, "mls": {"type": "mls"}, "rkpm": {"type": "rkpm"},
                "fem1": {"type": "fem", "order": 1}, "fem2": {"type": "fem", "order": 2}}
FIELDS = ["state", "beta1", "beta2", "rays", "displacement", "stress"]
#: small figures keep the suite fast; the image must be exactly figsize * dpi pixels
SMALL = {"figsize": (4.0, 3.2), "dpi": 60}
PIXELS = (192, 240)


def annulus(approximant=None) -> xr.Dataset:
    """The wrinkled hub-torsion annulus, coarse, in two load steps."""
    raw = tomllib.loads(ANNULUS.read_text())
    if approximant is not None:
        raw["approximant"] = approximant
    return tf.run(raw, overrides=COARSE)


@pytest.fixture(scope="module")
def wrinkled(tmp_path_factory) -> xr.Dataset:
    """The ERKM annulus as the CLI will see it: written to netCDF and opened again."""
    path = write_dataset(annulus(), tmp_path_factory.mktemp("run") / "annulus.nc")
    with xr.open_dataset(path) as ds:
        return ds.load()


@pytest.fixture(scope="module", params=list(APPROXIMANTS))
def by_approximant(request) -> xr.Dataset:
    return annulus(APPROXIMANTS[request.param])


@pytest.fixture(scope="module")
def plain() -> xr.Dataset:
    """The plate in tension: no wrinkling model, hence no states or β fields."""
    return tf.run(tf.example_path("plate_tension.toml"), overrides=["nodes.spacing=100"])


def image(path: Path) -> np.ndarray:
    picture = matplotlib.image.imread(path)
    assert picture.shape[:2] == PIXELS
    return picture[..., :3]


def colour_pixels(picture: np.ndarray, colour: str) -> int:
    """Pixels within 2/255 of ``colour`` in every channel."""
    rgb = np.array([int(colour[k:k + 2], 16) for k in (1, 3, 5)]) / 255
    return int(np.sum(np.all(np.abs(picture - rgb) <= 2 / 255 + 1e-9, axis=-1)))


def majority_by_loop(ds: xr.Dataset, step: int) -> np.ndarray:
    """The cell state computed the slow, obvious way (-1 for a cell without points)."""
    cells, weights = ds.point_cell.values, ds.point_weight.values
    state = ds.state.values[step]
    out = np.full(ds.sizes["cell"], -1)
    for c in range(ds.sizes["cell"]):
        here = cells == c
        if here.any():
            out[c] = max((0, 1, 2), key=lambda k: (weights[here & (state == k)].sum(), -k))
    return out


def average_by_loop(ds: xr.Dataset, values: np.ndarray) -> np.ndarray:
    cells, weights = ds.point_cell.values, ds.point_weight.values
    return np.array([np.average(values[cells == c], weights=weights[cells == c])
                     for c in range(ds.sizes["cell"])])


# --- figures -------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("field", FIELDS)
def test_every_field_writes_a_png_of_the_requested_size(wrinkled, field, tmp_path):
    out = plot_result(wrinkled, field, tmp_path / f"{field}.png", step=0, **SMALL)
    assert out == tmp_path / f"{field}.png"
    picture = image(out)
    assert len(np.unique(picture.reshape(-1, 3), axis=0)) > 20  # something is drawn
    assert [p.name for p in tmp_path.iterdir()] == [f"{field}.png"]  # no temporary left


@pytest.mark.slow
@pytest.mark.parametrize(("field", "options"), [
    ("beta1", {"deformed": True}), ("stress", {"component": "xy", "deformed": True}),
    ("stress", {"component": "minor"}), ("displacement", {"component": "y", "scale": 0.0}),
    ("state", {"deformed": True, "scale": 20.0})])
def test_options_draw(wrinkled, field, options, tmp_path):
    image(plot_result(wrinkled, field, tmp_path / "f.png", **options, **SMALL))


@pytest.mark.parametrize("field", ["displacement", "stress"])
def test_a_plain_run_draws_its_fields(plain, field, tmp_path):
    # no principal_stress variable without a wrinkling model: the plot derives it from stress
    image(plot_result(plain, field, tmp_path / "f.png", **SMALL))


def test_principal_values_are_the_eigenvalues():
    tensors = np.array([[3.0, 1.0, 0.0], [1.0, 1.0, 1.0], [2.0, -2.0, 0.5]])
    full = np.array([[[xx, xy], [xy, yy]] for xx, yy, xy in tensors])
    np.testing.assert_allclose(principal_values(tensors), np.linalg.eigvalsh(full))


@pytest.mark.slow
def test_every_approximant_gives_a_triangulation(by_approximant, tmp_path):
    # FEM P2 keeps the vertices as nodes (mid-edge dofs are only in dof_position): the
    # triangulation of cell_node over reference_position serves every approximant
    ds = by_approximant
    assert ds.cell_node.values.max() < ds.sizes["node"]
    for field in ("state", "beta1"):
        image(plot_result(ds, field, tmp_path / f"{field}.png", **SMALL))


def test_state_map_shows_the_colours_of_the_states_present(wrinkled, tmp_path):
    picture = image(plot_result(wrinkled, "state", tmp_path / "s.png", **SMALL))
    taut, wrinkled_px, slack = (colour_pixels(picture, STATE_COLOURS[k])
                                for k in ("taut", "wrinkled", "slack"))
    assert taut > 100 and wrinkled_px > 100
    assert slack == 0  # no slack cell: neither map nor legend shows its colour
    # the picture's proportions are the cells' majority areas (equal-aspect map)
    state = cell_state(wrinkled, -1)
    area = np.bincount(wrinkled.point_cell.values, weights=wrinkled.point_weight.values)
    expected = area[state == 1].sum() / area[state >= 0].sum()
    assert wrinkled_px / (taut + wrinkled_px) == pytest.approx(expected, abs=0.05)


def test_state_map_follows_the_flags(wrinkled, tmp_path):
    # slack on the right half, wrinkled on the left: the taut colour must vanish
    ds = wrinkled.copy(deep=True)
    right = ds.point_position.values[:, 0] > 0
    ds["state"].values[:] = np.where(right, 2, 1).astype(np.int8)
    picture = image(plot_result(ds, "state", tmp_path / "s.png", **SMALL))
    assert colour_pixels(picture, STATE_COLOURS["taut"]) == 0
    slack, wrinkled_px = (colour_pixels(picture, STATE_COLOURS[k]) for k in ("slack", "wrinkled"))
    assert slack > 100 and wrinkled_px > 100 and 0.8 < slack / wrinkled_px < 1.25


def test_cell_state_is_the_majority_of_the_integration_weight(wrinkled):
    for step in (0, 1):
        np.testing.assert_array_equal(cell_state(wrinkled, step), majority_by_loop(wrinkled, step))


def test_tension_rays_are_tangent_to_the_mansfield_circle():
    # small-rotation tension field (Mansfield): every ray is tangent to the circle
    # r = c = 45.96 mm; FEM P2 resolves it at this spacing (ERKM needs h = 20)
    segments, state = ray_segments(annulus(APPROXIMANTS["fem2"]), -1)
    rays = segments[state == 1]
    centre = rays.mean(axis=1)
    direction = rays[:, 1] - rays[:, 0]
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    distance = np.abs(centre[:, 0] * direction[:, 1] - centre[:, 1] * direction[:, 0])
    assert len(rays) > 100
    assert np.median(distance) == pytest.approx(45.96, rel=0.1)


def test_rays_are_subsampled_to_the_requested_density(wrinkled):
    segments, _ = ray_segments(wrinkled, -1, max_rays=60)
    assert 20 < len(segments) <= 60
    assert len(ray_segments(wrinkled, -1)[0]) == wrinkled.sizes["cell"]


def test_default_magnification_follows_the_1_2_5_rule():
    square = np.array([[0.0, 0.0], [100.0, 100.0]])
    assert magnification(square, np.array([[0.3, 0.4]])) == 20.0  # 0.1 * 100 / 0.5 = 20
    assert magnification(square, np.array([[0.03, 0.0]])) == 200.0  # 333 -> 200
    assert magnification(square, np.array([[40.0, 0.0]])) == 1.0  # large already
    assert magnification(square, np.zeros((1, 2))) == 1.0


# --- ParaView export -----------------------------------------------------------------------

@pytest.mark.slow
def test_vtu_reads_back_with_the_dataset_values(by_approximant, tmp_path):
    ds = by_approximant
    mesh = meshio.read(export_vtu(ds, tmp_path / "a.vtu", step=0))
    assert len(mesh.points) == ds.sizes["node"]
    assert mesh.cells_dict["triangle"].shape == (ds.sizes["cell"], 3)
    np.testing.assert_array_equal(mesh.cells_dict["triangle"], ds.cell_node.values)
    assert {"displacement", "nodal_beta1", "nodal_beta2",
            "displacement_determined"} <= set(mesh.point_data)
    np.testing.assert_array_equal(mesh.point_data["displacement_determined"],
                                  ds.displacement_determined.values[0])
    assert {"state", "beta1", "beta2", "stress_xx", "stress_yy", "stress_xy",
            "principal_stress_major", "principal_stress_minor", "thickness",
            "tension_ray"} <= set(mesh.cell_data)
    np.testing.assert_array_equal(mesh.point_data["displacement"][:, :2],
                                  ds.displacement.values[0])
    assert np.all(mesh.point_data["displacement"][:, 2] == 0)
    np.testing.assert_array_equal(mesh.cell_data["state"][0], majority_by_loop(ds, 0))
    np.testing.assert_allclose(mesh.cell_data["beta1"][0], average_by_loop(ds, ds.beta1[0].values),
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(mesh.cell_data["stress_xy"][0],
                               average_by_loop(ds, ds.stress[0, :, 2].values), rtol=1e-12)
    ray = mesh.cell_data["tension_ray"][0]
    np.testing.assert_allclose(np.linalg.norm(ray, axis=1), 1.0, rtol=1e-12)
    assert np.all(ray[:, 2] == 0)


def test_vtu_of_a_plain_run_has_no_wrinkling_fields(plain, tmp_path):
    mesh = meshio.read(export_vtu(plain, tmp_path / "p.vtu"))
    assert set(mesh.point_data) == {"displacement"}
    assert "stress_xx" in mesh.cell_data and "state" not in mesh.cell_data
    np.testing.assert_array_equal(mesh.point_data["displacement"][:, :2],
                                  plain.displacement.values[-1])


# --- errors and atomic writes --------------------------------------------------------------

@pytest.mark.parametrize("field", ["state", "beta1", "beta2", "rays"])
def test_wrinkling_fields_of_a_plain_run_are_refused(plain, field, tmp_path):
    with pytest.raises(ResultError, match=r"no wrinkling model in this run") as info:
        plot_result(plain, field, tmp_path / "f.png")
    assert isinstance(info.value, TensionfieldError)
    assert "[wrinkling] type" in str(info.value)
    assert "Fields this file has: displacement, stress" in str(info.value)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(("call", "fragment"), [
    (lambda ds, d: plot_result(ds, "strain", d / "f.png"), "'strain': choose one of state, "),
    (lambda ds, d: plot_result(ds, "state", d / "f.png", step=2), "step 2 is out of range: this"),
    (lambda ds, d: plot_result(ds, "beta1", d / "f.png", step=-3), "out of range"),
    (lambda ds, d: plot_result(ds, "stress", d / "f.png", component="zz"), "choose one of major"),
    (lambda ds, d: plot_result(ds, "state", d / "f.png", component="x"), "has no components"),
    (lambda ds, d: plot_result(ds, "rays", d / "f.png", deformed=True), "reference config"),
    (lambda ds, d: plot_result(ds, "state", d / "f.vtu"), "ending in one of"),
    (lambda ds, d: plot_result(ds, "displacement", d / "f.png", scale=-1.0), "scale must be"),
    (lambda ds, d: export_vtu(ds, d / "f.vtk"), "ending in .vtu"),
    (lambda ds, d: export_vtu(ds, d / "f.vtu", step=5), "out of range"),
])
def test_bad_requests_are_refused_before_any_file_is_made(wrinkled, call, fragment, tmp_path):
    with pytest.raises(ResultError, match=fragment.replace("(", r"\(")):
        call(wrinkled, tmp_path)
    assert not any(tmp_path.iterdir())


def test_a_failing_write_leaves_no_file(wrinkled, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    def half_then_fail(self, name, **kwargs):
        Path(name).write_bytes(b"\x89PNG half")
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", half_then_fail)
    with pytest.raises(OSError, match="disk full"):
        plot_result(wrinkled, "state", tmp_path / "s.png")
    monkeypatch.setattr(meshio, "write", lambda name, *a, **k: half_then_fail(None, name))
    with pytest.raises(OSError, match="disk full"):
        export_vtu(wrinkled, tmp_path / "s.vtu")
    assert not any(tmp_path.iterdir())


# --- sweeps --------------------------------------------------------------------------------

def synthetic_sweep() -> xr.Dataset:
    """Two approximants × three supports, fem at support 2.0 failed; probe displacements ∝ s."""
    types, supports = ["erkm", "mls"], [1.2, 1.6, 2.0]
    axes = ("approximant_type", "approximant_support")
    s = np.array(supports)
    probe = np.empty((2, 3, 2, 2))
    probe[...] = (np.array([1.0, 2.0])[:, None, None, None] * s[None, :, None, None]
                  * np.array([1.0, 10.0])[None, None, :, None] * np.array([1.0, -1.0]))
    status = np.zeros((2, 3), dtype=np.int8)
    status[1, 2] = 1
    probe[1, 2] = np.nan
    ds = xr.Dataset(
        {"probe_displacement": (axes + ("probe", "component"), probe,
                                {"units": "mm", "long_name": "displacement at the probes"}),
         "iterations": (axes, np.array([[3, 4, 5], [4, 5, 0]], dtype=np.int32),
                        {"units": "1", "long_name": "total Newton iterations"}),
         "status": (axes, status, {"long_name": "case status", "flag_values": [0, 1, 2],
                                   "flag_meanings": "done failed not_run"}),
         "error": (axes, np.array([["", "", ""], ["", "", "SolverError: diverged"]]),
                   {"long_name": "error message"})},
        coords={"approximant_type": ("approximant_type", types,
                                     {"config_key": "approximant.type",
                                      "long_name": "approximant", "units": "1"}),
                "approximant_support": ("approximant_support", supports,
                                        {"config_key": "approximant.support",
                                         "long_name": "support size", "units": "1"}),
                "probe": ("probe", ["centre", "tip"], {"long_name": "probe", "units": "1"}),
                "component": ("component", ["x", "y"], {"long_name": "vector component",
                                                        "units": "1"})},
        attrs={"tensionfield_sweep": json.dumps({"axes": {"approximant.type": types}}),
               "tensionfield_base_config": "{}", "Conventions": "CF-1.10"})
    return ds


def test_is_sweep_keys_on_the_sweep_attribute(wrinkled):
    assert is_sweep(synthetic_sweep())
    assert not is_sweep(wrinkled)


def test_sweep_lines_pick_the_axes_and_leave_failed_cases_as_gaps():
    lines = sweep_lines(synthetic_sweep(), "probe_displacement",
                        select={"probe": "tip", "component": "x"})
    # x defaults to the numeric axis, hue to the other one
    assert lines.dims == ("approximant_type", "approximant_support")
    np.testing.assert_allclose(lines.sel(approximant_type="erkm"), [12.0, 16.0, 20.0])
    np.testing.assert_allclose(lines.sel(approximant_type="mls"), [24.0, 32.0, np.nan])
    iterations = sweep_lines(synthetic_sweep(), "iterations")
    assert np.isnan(iterations.sel(approximant_type="mls", approximant_support=2.0))


def test_sweep_plot_writes_a_png(tmp_path):
    ds = synthetic_sweep()
    out = plot_sweep(ds, "probe_displacement", tmp_path / "s.png",
                     select={"probe": "centre", "component": "y"}, **SMALL)
    image(out)
    image(plot_sweep(ds, "iterations", tmp_path / "i.png", x="approximant_type",
                     hue="approximant_support", **SMALL))
    image(plot_sweep(ds.isel(approximant_type=[0]), "iterations", tmp_path / "one.png", **SMALL))


@pytest.mark.parametrize(("kwargs", "fragment"), [
    ({}, r"along probe \(\['centre', 'tip'\]\), component \(\['x', 'y'\]\): fix each"),
    ({"select": {"probe": "centre"}}, r"also varies along component"),
    ({"select": {"probe": "middle", "component": "x"}}, r"probe = 'middle' is not one of"),
    ({"select": {"case": 1}}, r"no dimension 'case'"),
    ({"x": "probe", "select": {"probe": "tip", "component": "x"}}, r"not a free dimension"),
    ({"x": "probe", "hue": "probe", "select": {"component": "x"}}, r"both 'probe'"),
])
def test_sweep_plot_names_what_is_left_unfixed(kwargs, fragment, tmp_path):
    with pytest.raises(ResultError, match=fragment):
        plot_sweep(synthetic_sweep(), "probe_displacement", tmp_path / "s.png", **kwargs)
    assert not any(tmp_path.iterdir())


def test_sweeps_and_runs_are_not_confused(wrinkled, tmp_path):
    with pytest.raises(ResultError, match="use plot_sweep"):
        plot_result(synthetic_sweep(), "state", tmp_path / "f.png")
    with pytest.raises(ResultError, match="not a parameter sweep"):
        plot_sweep(wrinkled, "iterations", tmp_path / "f.png")
    with pytest.raises(ResultError, match="unknown sweep quantity 'error'"):
        plot_sweep(synthetic_sweep(), "error", tmp_path / "f.png")


# --- the commands -----------------------------------------------------------------------------

@pytest.mark.slow
def test_plot_and_export_commands_write_files_that_reopen(wrinkled, tmp_path, capsys):
    result = write_dataset(wrinkled, tmp_path / "run.nc")
    assert main(["plot", str(result), "--field", "state", "-o", str(tmp_path / "s.png")]) == 0
    assert main(["plot", str(result), "--field", "displacement", "--component", "x",
                 "--step", "0", "-o", str(tmp_path / "u.png")]) == 0
    assert main(["export", str(result), "-o", str(tmp_path / "run.vtu")]) == 0
    matplotlib.image.imread(tmp_path / "s.png")
    matplotlib.image.imread(tmp_path / "u.png")
    mesh = meshio.read(tmp_path / "run.vtu")
    assert len(mesh.points) == wrinkled.sizes["node"]
    sweep = write_dataset(synthetic_sweep(), tmp_path / "sweep.nc")
    assert main(["plot", str(sweep), "--field", "probe_displacement", "--select", "probe=tip",
                 "--select", "component=x", "-o", str(tmp_path / "sweep.png")]) == 0
    matplotlib.image.imread(tmp_path / "sweep.png")
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("args, fragment", [
    (["plot", "{missing}", "--field", "state"], "does not exist"),
    (["plot", "{bad}", "--field", "state"], "is not a netCDF dataset"),
    (["plot", "{run}", "--field", "bogus"], "unknown field 'bogus'"),
    (["plot", "{run}", "--field", "state", "--step", "99"], "step"),
    (["plot", "{sweep}", "--field", "probe_displacement"], "fix each"),
    (["plot", "{sweep}", "--field", "probe_displacement", "--select", "probe"], "DIM=VALUE"),
    (["export", "{run}", "--step", "99"], "step"),
])
def test_bad_plot_and_export_requests_exit_2_without_a_traceback(wrinkled, tmp_path, capsys,
                                                                 args, fragment):
    paths = {"missing": tmp_path / "missing.nc", "bad": tmp_path / "bad.nc",
             "run": write_dataset(wrinkled, tmp_path / "run.nc"),
             "sweep": write_dataset(synthetic_sweep(), tmp_path / "sweep.nc")}
    (tmp_path / "bad.nc").write_text("not netCDF")
    out = tmp_path / ("o.vtu" if args[0] == "export" else "o.png")
    argv = [a.format(**paths) for a in args] + ["-o", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err
    assert not out.exists()


def test_panels_put_results_side_by_side(wrinkled, plain, tmp_path):
    from tensionfield.output.plotting import plot_panels

    out = plot_panels([("ERKM", wrinkled), ("again", wrinkled), ("third", wrinkled)], "beta1",
                      tmp_path / "p.png", columns=2, panel_size=(3.0, 2.5), dpi=50)
    picture = matplotlib.image.imread(out)
    assert picture.shape[:2] == (2 * 2.5 * 50, 2 * 3.0 * 50)
    with pytest.raises(ResultError, match="wrinkling"):
        plot_panels([("ERKM", wrinkled), ("plain", plain)], "beta1", tmp_path / "q.png")
    assert not (tmp_path / "q.png").exists()


@pytest.mark.slow
def test_roddeman_beta_is_drawn_per_cell(tmp_path):
    """A Roddeman run's β is uniform per cell by definition: drawn per cell, not projected."""
    from tensionfield.output.plotting import cell_wise

    raw = tomllib.loads(ANNULUS.read_text())
    raw["wrinkling"] = {"type": "roddeman"}
    raw["approximant"] = {"type": "fem", "order": 1}
    ds = tf.run(raw, overrides=COARSE)
    assert cell_wise(ds)
    out = plot_result(ds, "beta1", tmp_path / "b.png", **SMALL)
    image(out)
    assert not cell_wise(annulus({"type": "fem", "order": 1}))


@pytest.mark.slow
def test_the_displacement_map_marks_the_nodes_the_answer_does_not_determine():
    """A sheet pushed down and sideways (exact energy) has slack nodes whose displacement the
    answer does not determine: the displacement map marks exactly those, one cross each, and
    the hub-torsion annulus (every node determined) gets none."""
    from matplotlib.figure import Figure

    from tensionfield.output.plotting import draw_result

    raw = {"geometry": {"kind": "rectangle", "size": [1.0, 1.0]}, "nodes": {"spacing": 0.2},
           "approximant": {"type": "fem"},
           "material": {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3},
           "wrinkling": {"type": "slack-extended", "residual_stiffness": 0.0},
           "analysis": {"kinematics": "finite"},
           "boundary": {"fixed": [{"on": {"edge": "bottom"}}],
                        "displacement": [{"on": {"edge": "top"}, "value": [0.05, -0.05]}]},
           "solver": {"steps": 1}}
    for ds, expected in ((tf.run(raw), True), (annulus(), False)):
        free = np.asarray(ds["displacement_determined"].isel(step=-1)) == 0
        assert free.any() == expected
        fig = Figure()
        ax = fig.add_subplot()
        draw_result(fig, ax, ds, "displacement")
        marks = [c for c in ax.collections
                 if str(c.get_label()).startswith("displacement not determined")]
        assert len(marks) == int(expected)
        if expected:
            reference = np.asarray(ds["reference_position"])
            displacement = np.asarray(ds["displacement"].isel(step=-1))
            scale = magnification(reference, displacement)
            np.testing.assert_allclose(marks[0].get_offsets(),
                                       (reference + scale * displacement)[free])
