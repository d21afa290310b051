"""The paper-example configs of ``studies/paper_examples`` stay valid, and the cheapest of them
still gives a physically sound answer (Shaw & Roy 2007 §6; see that folder's README.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tensionfield as tf
from tensionfield.cli import main

pytestmark = pytest.mark.slow        # studies run end to end: minutes in all

EXAMPLES = Path(__file__).resolve().parents[1] / "studies" / "paper_examples"
CONFIGS = ("triangle_apex_load", "triangle_apex_displacement", "square_corner_loads",
           "annulus_hub_torsion")


@pytest.mark.parametrize("name", CONFIGS)
def test_paper_example_config_checks(name, capsys):
    path = EXAMPLES / f"{name}.toml"
    assert path.is_file()
    assert main(["check", str(path)]) == 0
    assert "valid" in capsys.readouterr().out


def test_triangle_apex_load_coarse_run():
    """Example 1 at its coarse spacing (~5 s): the base carries exactly the apex load
    P = 2 N/mm x 50 mm = 100 N, the membrane is mostly wrinkled (rays fanning from the apex), the
    field is symmetric, and the mid-height displacement is within 25 % of the P2 finite-element
    value on a fine mesh (0.821 mm, studies/paper_examples/README.md; the coarse ERKM gives 0.68)."""
    ds = tf.run(EXAMPLES / "triangle_apex_load.toml")
    last = ds.isel(step=-1)
    assert np.all(ds.cutbacks.values == 0)
    reaction = last.reaction.sel(constraint="base").values
    np.testing.assert_allclose(reaction, [0.0, -100.0], atol=1e-8)
    fractions = last.area_fraction
    assert float(fractions.sel(membrane_state="wrinkled")) > 0.5
    assert float(fractions.sel(membrane_state="slack")) < 0.01
    u = {p: last.probe_displacement.sel(probe=p).values
         for p in ("apex", "mid_height", "quarter_height")}
    assert u["apex"][1] > u["mid_height"][1] > u["quarter_height"][1] > 0
    assert all(abs(v[0]) < 0.01 * v[1] for v in u.values())
    assert abs(u["mid_height"][1] / 0.821 - 1) < 0.25


# -- the study of studies/README.md: sweep files and a coarse run of its pipeline ---------------

def _reproduce():
    import importlib.util

    spec = importlib.util.spec_from_file_location("reproduce", EXAMPLES / "reproduce.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", _reproduce().SWEEPS)
def test_study_sweep_files_are_valid_in_every_case(name):
    from tensionfield.sweeps import load_sweep
    from tensionfield.sweeps.spec import check_cases

    sweep = load_sweep(EXAMPLES / "sweeps" / f"{name}.toml")
    assert check_cases(sweep) == {}
    coarse = load_sweep(EXAMPLES / "sweeps" / f"{name}.toml", _reproduce().COARSE[name])
    assert check_cases(coarse) == {}


def test_hub_torsion_study_coarse(tmp_path):
    """Example 4's sweep (ERKM and FEM P2, three wrinkle models) at a coarse spacing through the
    study's own pipeline: every case converges, the hub torque is within the discretisation
    error of Mansfield's tension-field torque, the rays are tangent to its circle, Roddeman
    and the pointwise models agree, and every figure is drawn."""
    import matplotlib.image

    from tensionfield.physics.references import hub_torsion

    study = _reproduce()
    study.run_sweeps(["ex4_models"], tmp_path, workers=2, coarse=True)
    numbers = study.example_numbers(tmp_path, "ex4_models")
    _, mansfield = hub_torsion(**study.ANNULUS)
    # measured at h = 25 (2 steps): hub torque +2.7 % (ERKM), +0.8 % (P2) over Mansfield's,
    # whose small-rotation solution has no taut layer at the rim; Roddeman's relaxation,
    # uniform per cell, cannot follow the strain varying across a cell near the hub and is
    # stiffer at this spacing (+14 % ERKM, +7.6 % P2); ray errors 0.021 / 0.006 (pointwise)
    assert len(numbers) == 6
    for key, row in numbers.items():
        torque = row["moments"]["hub"]
        pointwise = "roddeman" not in key
        assert abs(torque / mansfield - 1) < (0.05 if pointwise else 0.2), (key, torque)
        assert abs(row["moments"]["rim"] + torque) < 1e-6 * torque
        assert row["area_fraction"]["wrinkled"] > 0.5
        assert row["ray_tangency_error"] < (0.03 if pointwise else 0.08), key
    for approximant in ("ERKM p=3", "FEM P2"):
        moments = {m: numbers[f"{approximant} / {m}"]["moments"]["hub"]
                   for m in ("slack-extended", "beta-continuous", "roddeman")}
        assert moments["beta-continuous"] == pytest.approx(moments["slack-extended"], rel=1e-9)
        assert 1.0 < moments["roddeman"] / moments["slack-extended"] < 1.2
    figures = tmp_path / "figures"
    figures.mkdir()
    written = study.example_figures(tmp_path, figures, "ex4_models")
    assert len(written) == 6
    for path in written:
        assert matplotlib.image.imread(path).ndim == 3


def test_square_corner_loads_coarse_run():
    """Example 3 at its coarse spacing: the held corners carry the two diagonal loads, the
    field is symmetric about the horizontal mid-line, and the centre displacement is within
    the coarse ERKM's discretisation error of the converged P2 value (2.104 mm, Richardson
    extrapolation of h = 25, 16.7, 11.1; measured here +9.6 %)."""
    ds = tf.run(EXAMPLES / "square_corner_loads.toml")
    last = ds.isel(step=-1)
    total = last.reaction.sum("constraint").values
    np.testing.assert_allclose(total, [-2 * 100.0 / np.sqrt(2), 0.0], atol=1e-6)
    ux, uy = last.probe_displacement.sel(probe="centre").values
    assert abs(uy) < 1e-2 * ux
    assert abs(ux / 2.104 - 1) < 0.12
    top, bottom = (last.probe_displacement.sel(probe=p).values
                   for p in ("corner_top_right", "corner_bottom_right"))
    np.testing.assert_allclose([top[0], top[1]], [bottom[0], -bottom[1]], rtol=1e-2)
    assert float(last.area_fraction.sel(membrane_state="wrinkled")) > 0.2


def test_triangle_apex_displacement_coarse_run():
    """Example 2 at its coarse spacing: base and apex reactions balance, the membrane goes slack
    on the side the apex moves towards (right of the mid-line) more than on the other, and β2
    is never negative at the points (its definition)."""
    ds = tf.run(EXAMPLES / "triangle_apex_displacement.toml")
    last = ds.isel(step=-1)
    np.testing.assert_allclose(last.reaction.sum("constraint").values, 0.0, atol=1e-8)
    X = last.point_position.values
    w = last.point_weight.values
    slack = last.state.values == 2
    right, left = np.sum(w[slack & (X[:, 0] > 500)]), np.sum(w[slack & (X[:, 0] < 500)])
    assert right > 2 * left and right > 0
    assert float(last.beta2.min()) >= 0.0
    apex = last.probe_displacement.sel(probe="apex").values
    assert abs(apex[0] - 2.0) < 0.1        # prescribed weakly on the patch edge below it


def test_support_sensitivity_study_coarse(tmp_path):
    """Table 2's sweep, two supports and two bases at the study's spacing (50 mm) with two load
    steps: every case converges, MLS moves little with the support, and ERKM at 2 a_min is
    within 3 % of the converged P2 centre displacement (2.104 mm; measured +1.1 %) while at
    1 a_min it overestimates it (2.73 mm): the study's headline numbers."""
    from tensionfield.sweeps import load_sweep, run_sweep

    sweep_file = tmp_path / "table2.toml"
    sweep_file.write_text(
        f'base = "{(EXAMPLES / "square_corner_loads.toml").as_posix()}"\n'
        'set = ["nodes.spacing=50.0", "solver.steps=2"]\n[axes]\n'
        '"approximant.type" = ["erkm", "mls"]\n"approximant.support" = [1.0, 2.0]\n')
    ds = run_sweep(load_sweep(sweep_file), tmp_path / "table2.nc", workers=2)
    assert (ds.status == 0).all()
    ux = ds.probe_displacement.sel(probe="centre", component="x")
    mls = ux.sel(approximant_type="mls").values
    assert abs(mls[1] / mls[0] - 1) < 0.1
    erkm = ux.sel(approximant_type="erkm").values
    assert abs(erkm[1] / 2.104 - 1) < 0.03
    assert erkm[0] > 1.2 * 2.104
