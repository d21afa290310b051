"""studies/orthotropic: the sheared rectangle of coated fabric, run coarsely at one axis angle
(~3 s): the tension rays turn from the isotropic film's direction toward the fabric's stiff
axis, and the reactions balance."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow        # the study run end to end

STUDY = Path(__file__).resolve().parents[1] / "studies" / "orthotropic" / "run_study.py"
COARSE = 22.0  # mm, twice the study's spacing


def _study():
    spec = importlib.util.spec_from_file_location("orthotropic_study", STUDY)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_fabric_rays_turn_toward_the_stiff_axis():
    study = _study()
    film = study.summary(study.run_case(None, COARSE))
    fabric = study.summary(study.run_case(30.0, COARSE))
    for row in (film, fabric):
        # the top edge's reaction is carried by the bottom edge; the membrane is loaded
        np.testing.assert_allclose(row["bottom"] + row["top"], 0.0, atol=1e-8)
        assert np.linalg.norm(row["top"]) > 1.0
        assert row["wrinkled"] > 0.5
    # the film's rays: diagonal, steeper than 45° from the 0.1 mm vertical stretch
    assert 45.0 < film["ray"] < 60.0
    # stiff axis at 30°: the rays leave the film's direction, toward 30° without passing it
    assert film["ray"] - fabric["ray"] > 5.0
    assert 30.0 < fabric["ray"] < film["ray"]
    # and a stiff axis off the ray direction carries tension in taut bands the film lacks
    assert fabric["taut"] > film["taut"] + 0.05
