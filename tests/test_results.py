"""The result dataset: contract names, CF attributes, atomic writes, probes and reactions."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

import tensionfield as tf
from tensionfield.output.results import write_dataset

CONTRACT = ["reference_position", "displacement", "point_position", "point_weight", "stress",
            "strain", "reaction", "reaction_moment", "probe_displacement", "iterations",
            "residual_norm"]


def uniaxial(approximant, **kw):
    """A 4 x 2 panel stretched by 1e-3 along x with lateral freedom: σ_xx = E ε, exactly."""
    raw = {
        "geometry": {"kind": "rectangle", "size": [4.0, 2.0]},
        "nodes": {"spacing": 0.5},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": 200.0, "poisson_ratio": 0.25,
                     "thickness": 0.5},
        "analysis": {"kinematics": "small"},
        "boundary": {"method": kw.get("method", "auto"),
                     "fixed": [{"name": "left", "on": {"edge": "left"}, "components": ["x"]},
                               {"name": "pin", "on": {"point": [0.0, 0.0]},
                                "components": ["y"]}],
                     "displacement": [{"name": "right", "on": {"edge": "right"},
                                       "value": [4e-3, 0.0], "components": ["x"]}]},
        "output": {"probes": [{"name": "mid", "at": [2.0, 1.0]},
                              {"name": "corner", "at": [4.0, 2.0]}]},
        "units": {"length": "mm", "force": "N"},
    }
    return tf.run(raw)


@pytest.fixture(scope="module")
def dataset():
    return uniaxial({"type": "fem", "order": 1})


def test_contract_variables_and_cf_attributes(dataset):
    for name in CONTRACT:
        assert name in dataset, name
    for name, var in dataset.variables.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    assert dataset.attrs["Conventions"].startswith("CF-")
    assert dataset.displacement.attrs["units"] == "mm"
    assert dataset.stress.attrs["units"] == "N mm-2"
    assert dataset.reaction_moment.attrs["units"] == "N mm"
    config = json.loads(dataset.attrs["tensionfield_config"])
    assert config["approximant"]["type"] == "fem"
    assert dataset.attrs["software_version"] == tf.__version__


@pytest.mark.parametrize("approximant,options", [
    ({"type": "fem"}, {}),
    ({"type": "mls", "degree": 1}, {}),
    ({"type": "erkm", "degree": 1}, {}),
    ({"type": "erkm", "degree": 3}, {}),
])
def test_uniaxial_state_is_exact(approximant, options):
    """A homogeneous state lies in every basis: stresses, reactions and probes are exact (for
    mesh-free bases at their defaults: nodal integration and Nitsche)."""
    ds = uniaxial(approximant, **options)
    E, nu, t = 200.0, 0.25, 0.5
    eps = 1e-3
    sxx = ds.stress.isel(step=-1).sel(tensor_component="xx").values
    np.testing.assert_allclose(sxx, E * eps, rtol=1e-8)
    np.testing.assert_allclose(ds.stress.sel(tensor_component="yy").values, 0.0, atol=1e-9)
    right = ds.reaction.isel(step=-1).sel(constraint="right").values
    np.testing.assert_allclose(right, [E * eps * t * 2.0, 0.0], atol=1e-9)
    left = ds.reaction.isel(step=-1).sel(constraint="left").values
    np.testing.assert_allclose(left, [-E * eps * t * 2.0, 0.0], atol=1e-9)
    # moment about the origin of the right-edge reaction: M = -F_x y with the resultant at the
    # deformed mid-height y = 1 (1 - ν ε) (the deformed configuration, not the reference one)
    moment = float(ds.reaction_moment.isel(step=-1).sel(constraint="right"))
    assert moment == pytest.approx(-E * eps * t * 2.0 * (1.0 - nu * eps), rel=1e-8)
    corner = ds.probe_displacement.isel(step=-1).sel(probe="corner").values
    np.testing.assert_allclose(corner, [4 * eps, -nu * eps * 2.0], atol=1e-10)
    # the displacement variable holds field values at the nodes, not coefficients
    X = ds.reference_position.values
    np.testing.assert_allclose(ds.displacement.isel(step=-1).values[:, 0], eps * X[:, 0],
                               atol=1e-10)


def test_write_is_atomic(dataset, tmp_path, monkeypatch):
    target = tmp_path / "r.nc"
    write_dataset(dataset, target)
    before = target.read_bytes()

    def broken(self, *a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", broken)
    with pytest.raises(OSError):
        write_dataset(dataset, target)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["r.nc"]


def test_roundtrip_reads_back(dataset, tmp_path):
    target = write_dataset(dataset, tmp_path / "r.nc")
    with xr.open_dataset(target) as back:
        np.testing.assert_allclose(back.displacement.values, dataset.displacement.values)
        assert list(back.probe.values) == ["mid", "corner"]
        assert list(back.constraint.values) == ["left", "pin", "right"]


def test_body_force_callable_and_constant():
    """A body force b(X) = (ρ g x, 0) on a 4 x 2 panel: the clamp reacts with −∫ b dA exactly
    (quadrature of a linear field), given as a callable of the positions or as a constant."""
    def raw(body):
        return {
            "geometry": {"kind": "rectangle", "size": [4.0, 2.0]},
            "nodes": {"spacing": 0.5},
            "approximant": {"type": "fem"},
            "material": {"type": "linear-elastic", "youngs_modulus": 200.0,
                         "poisson_ratio": 0.25},
            "analysis": {"kinematics": "small"},
            "boundary": {"fixed": [{"name": "clamp", "on": {"edge": "left"}}]},
            "load": {"body": body},
        }

    linear = tf.run(raw(lambda X: np.column_stack([0.3 * X[:, 0], 0 * X[:, 0]])))
    assert float(linear.reaction.isel(step=-1).sel(constraint="clamp", component="x")) == \
        pytest.approx(-0.3 * 8.0 * 2.0, rel=1e-12)          # ∫ 0.3 x dA = 0.3 · 8 · 2
    constant = tf.run(raw([0.0, -1.5]))
    assert float(constant.reaction.isel(step=-1).sel(constraint="clamp", component="y")) == \
        pytest.approx(1.5 * 8.0, rel=1e-12)
