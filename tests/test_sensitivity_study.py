"""The sensitivity study of the sheared Kapton film (``studies/sensitivity/``), run very small
through the real command line: its datasets' structure, and two physical statements that a
wrong derivative or a wrong index would break.

**Reactions scale with E t.**  The film is driven by a prescribed displacement, and its
material is linear (stress ∝ E at a given strain, membrane force ∝ E t): the equilibrium
displacements do not depend on E or t, so every reaction is exactly proportional to E t and
``d ln R / d ln E = d ln R / d ln t = 1`` at every run.  The recorded derivatives are the
adjoint's (``[record] derivatives``): agreeing with whole solves to ~1e-9 relative
(``tests/test_adjoint.py``), their ``∂R/∂p`` a central difference that is exact for a
residual linear in E (round-off ~ ε / h ≈ 1e-11 at the step ε^⅓); the solved state carries
the Newton tolerance, which enters the derivative at second order only.  So 1e-6 is a wide
margin, and an adjoint that dropped ``μᵀ ∂R/∂p`` or mis-scaled the state would miss it by
orders of magnitude (it would give ``∂R/∂E`` alone: off by the change of the state's
residual, which is not zero for t or the shear).

**The ray angle ignores E and t.**  By the same scale invariance the tension field's
directions do not depend on E or t: their total Sobol' indices on the mean ray angle are zero
up to round-off, while the shear's is not (it turns the rays).  This holds for any sample, so
two base samples (20 runs) test it; the indices' values at so few samples are otherwise only
checked for structure.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

STUDY = Path(__file__).resolve().parents[1] / "studies" / "sensitivity"
E, NU, T, SHEAR = ("material.youngs_modulus", "material.poisson_ratio", "material.thickness",
                   "boundary.displacement.0.value.0")


def load_study():
    spec = importlib.util.spec_from_file_location("sensitivity_study", STUDY / "run_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    """The study's sweep at two base samples (20 runs) on a 38 mm mesh, one worker."""
    out = tmp_path_factory.mktemp("sensitivity_study")
    study = load_study()
    assert study.main(["--samples", "2", "--workers", "1", "--resamples", "100",
                       "--set", "nodes.spacing=38.0", "--out", str(out)]) == 0
    with xr.open_dataset(out / "film_sobol.nc") as sweep, \
            xr.open_dataset(out / "film_sobol_indices.nc") as indices:
        yield study, out, sweep.load(), indices.load()


def test_the_study_writes_its_sweep_indices_figure_and_record(small_study):
    study, out, sweep, indices = small_study
    assert sweep.sizes["sample"] == 2 * (2 * 4 + 2)
    assert list(sweep.parameter.values) == [E, NU, T, SHEAR]
    assert (sweep.status == 0).all(), sweep.error.values
    assert {"reaction", "mean_ray_angle", "area_fraction", "derivative"} <= set(sweep)
    assert sweep.mean_ray_angle.attrs["units"] == "rad"
    # the rays of the sheared film lean from x towards the stretched diagonal
    angle = np.degrees(sweep.mean_ray_angle.values)
    assert np.all((angle > 30.0) & (angle < 70.0)), angle
    for name in ("first_order", "first_order_confidence", "total_order",
                 "total_order_confidence", "dgsm", "dgsm_total_bound"):
        assert indices[name].dims == ("output", "parameter"), name
    outputs = list(indices.output.values)
    assert {"reaction.top.x", "reaction.top.y", "mean_ray_angle"} <= set(outputs)
    assert int(indices.sample_count.sel(output="mean_ray_angle")) == 20
    assert (out / "indices.png").stat().st_size > 10_000
    record = json.loads((out / "study.json").read_text())
    assert record["cost"]["runs"] == 20 and record["cost"]["failed"] == []
    assert record["cost"]["newton_solves"] > 20
    assert {"commit", "machine"} <= set(record["provenance"])


def test_reactions_scale_with_modulus_times_thickness(small_study):
    study, _, sweep, _ = small_study
    for output in ("reaction.top.x", "reaction.top.y"):
        ratios = study.elasticities(sweep, output)
        assert ratios[E] == pytest.approx(1.0, abs=1e-6), (output, ratios)
        assert ratios[T] == pytest.approx(1.0, abs=1e-6), (output, ratios)
        # and the shear drives them (the tension field grows with it)
        assert ratios[SHEAR] > 0.1, (output, ratios)


def test_ray_angle_depends_on_the_shear_not_on_modulus_or_thickness(small_study):
    _, _, _, indices = small_study
    angle = indices.sel(output="mean_ray_angle")
    for key in (E, T):
        assert abs(float(angle.total_order.sel(parameter=key))) < 1e-6, key
        assert float(angle.dgsm_total_bound.sel(parameter=key)) < 1e-6, key
    assert float(angle.total_order.sel(parameter=SHEAR)) > 0.1


def test_a_sampled_sweep_is_drawn_against_its_factors(small_study, tmp_path):
    """``tensionfield plot SWEEP.nc --against KEY``: a point per run against that factor; a
    panel per factor without it; an unknown factor and a grid sweep are refused."""
    from tensionfield.cli import main
    from tensionfield.errors import ResultError
    from tensionfield.output.sample_plot import against_dims, plot_samples

    _, out, sweep, _ = small_study
    one, every = tmp_path / "one.png", tmp_path / "every.png"
    assert main(["plot", str(out / "film_sobol.nc"), "--field", "mean_ray_angle",
                 "--against", SHEAR, "-o", str(one)]) == 0
    assert main(["plot", str(out / "film_sobol.nc"), "--field", "reaction",
                 "--select", "constraint=top", "-o", str(every)]) == 0
    from matplotlib.image import imread
    assert imread(every).shape[1] > 3 * imread(one).shape[1]     # four panels against one
    assert [sweep[d].attrs["config_key"] for d in against_dims(sweep, None)] == \
        [E, NU, T, SHEAR]
    assert main(["plot", str(out / "film_sobol.nc"), "--field", "mean_ray_angle",
                 "--against", "material.density", "-o", str(one)]) == 2
    grid = sweep.copy()
    del grid.attrs["tensionfield_design"]
    with pytest.raises(ResultError, match="sampled design"):
        plot_samples(grid, "mean_ray_angle", tmp_path / "grid.png", against=E)
