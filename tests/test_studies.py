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
