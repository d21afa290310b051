"""The paper-example configs of ``studies/paper_examples`` stay valid, and the cheapest of them
still gives a physically sound answer (Shaw & Roy 2007 §6; see that folder's README.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tensionfield as tf
from tensionfield.cli import main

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

    from tensionfield.references import hub_torsion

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
