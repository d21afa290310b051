"""Materials and wrinkle models end to end: config → CLI → result, against pointwise kernels
and closed forms.

A membrane whose whole boundary follows an affine motion ``u = (F − I) X`` has the homogeneous
state ``F`` as its solution (uniform stress is divergence-free), which P1 elements represent
exactly: every integration point must then carry the material kernel's pointwise answer at
that ``F``.  The isotropic path is the closed form (the fast path, bit-identical to before):
the regression tests of ``test_wrinkling.py`` and ``test_tension_field.py`` run it unchanged.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from tensionfield.cli import main
from tensionfield.problem.config import load_config
from tensionfield.physics.constitutive import TAUT, WRINKLED, green_strain
from tensionfield.solution.solver import build_problem
from tensionfield_materials import NeoHookean, Orthotropic, numerical_relaxation
from tensionfield_wrinkle_models import NumericalSlackExtended, SlackExtended

ORTHOTROPIC = {"youngs_modulus_1": 100.0, "youngs_modulus_2": 20.0, "shear_modulus_12": 10.0,
               "poisson_ratio_12": 0.3, "thickness": 0.5}


def write_config(path, material: dict, wrinkling: dict | None, gradient, size=(1.0, 1.0),
                 spacing=0.25, steps=2):
    """A rectangle of P1 elements whose whole boundary moves by ``u = gradient · X``."""
    lines = ["[geometry]", 'kind = "rectangle"', f"size = {list(size)}",
             "[nodes]", f"spacing = {spacing}",
             "[approximant]", 'type = "fem"', "order = 1",
             "[material]", *(f"{k} = {json.dumps(v)}" for k, v in material.items()),
             "[solver]", f"steps = {steps}",
             "[[boundary.displacement]]", 'on = {boundary = "all"}', "value = [0.0, 0.0]",
             f"gradient = {json.dumps(np.asarray(gradient).tolist())}",
             "[output]", 'file = "result.nc"']
    if wrinkling is not None:
        lines += ["[wrinkling]", *(f"{k} = {json.dumps(v)}" for k, v in wrinkling.items())]
    path.write_text("\n".join(lines) + "\n")
    return path


def run(config, capsys=None) -> xr.Dataset:
    out = config.parent / "result.nc"
    assert main(["run", str(config), "-o", str(out), "-q"]) == 0
    return xr.load_dataset(out)


def voigt(tensor: np.ndarray) -> np.ndarray:
    """``(xx, yy, xy)`` of ``(..., 2, 2)``: the result's ``tensor_component`` order."""
    return np.stack([tensor[..., 0, 0], tensor[..., 1, 1], tensor[..., 0, 1]], -1)


@pytest.mark.slow
@pytest.mark.parametrize("angle", [0.0, 30.0, 60.0])
def test_orthotropic_sheared_square_is_the_pointwise_relaxation(tmp_path, angle):
    """Simple shear γ = 0.1 of an orthotropic square (E1/E2 = 5, axis 1 at ``angle``),
    slack-extended: every point wrinkled, with the kernel's stress, β1 and ray at F."""
    gamma = 0.1
    G = np.array([[0.0, gamma], [0.0, 0.0]])
    material = {"type": "orthotropic", **ORTHOTROPIC, "angle_deg": angle}
    config = write_config(tmp_path / "shear.toml", material, {"type": "slack-extended"}, G)
    problem = build_problem(load_config(config))
    assert isinstance(problem.model, NumericalSlackExtended)
    ds = run(config)
    F = np.eye(2) + G
    kernel = numerical_relaxation(
        Orthotropic(**{k: v for k, v in material.items() if k != "type"}),
        green_strain(F[None]))
    assert kernel.state[0] == WRINKLED
    last = ds.isel(step=-1)
    n = last.sizes["point"]
    assert np.all(last["state"].values == WRINKLED)
    np.testing.assert_allclose(last["strain"].values,
                               np.broadcast_to(voigt(green_strain(F[None])[0]), (n, 3)),
                               atol=1e-10)
    stress = voigt(kernel.second_piola[0] / ORTHOTROPIC["thickness"])
    np.testing.assert_allclose(last["stress"].values, np.broadcast_to(stress, (n, 3)),
                               rtol=0, atol=1e-8 * np.abs(stress).max())
    np.testing.assert_allclose(last["beta1"].values, kernel.beta1[0], rtol=1e-7)
    ray = np.arctan2(kernel.major_direction[0, 1], kernel.major_direction[0, 0])
    ray = (ray + np.pi / 2) % np.pi - np.pi / 2
    np.testing.assert_allclose(last["tension_ray_angle"].values, ray, atol=1e-8)


def test_orthotropic_ray_differs_from_the_isotropic_one(tmp_path):
    """The same shear of an isotropic sheet (closed form) puts the ray at 45° of the shear's
    principal axes; the stiff axis along x pulls the orthotropic ray toward x."""
    gamma = 0.1
    G = np.array([[0.0, gamma], [0.0, 0.0]])
    iso = write_config(tmp_path / "iso.toml", {"type": "linear-elastic", "youngs_modulus": 100.0,
                                               "poisson_ratio": 0.3}, {"type": "slack-extended"},
                       G, steps=1)
    assert isinstance(build_problem(load_config(iso)).model, SlackExtended)
    iso_ray = float(run(iso)["tension_ray_angle"].isel(step=-1).mean())
    (tmp_path / "o").mkdir()
    ortho = write_config(tmp_path / "o" / "ortho.toml",
                         {"type": "orthotropic", **ORTHOTROPIC, "angle_deg": 0.0},
                         {"type": "slack-extended"}, G, steps=1)
    ortho_ray = float(run(ortho)["tension_ray_angle"].isel(step=-1).mean())
    assert 0.0 < ortho_ray < iso_ray


@pytest.mark.parametrize("stretch", [1.5, 2.5])
def test_neo_hookean_uniaxial_tension_natural_width(tmp_path, stretch):
    """A strip pulled to λ with its long edges free: width stretch λ^(-1/2), thickness
    H0 λ^(-1/2), end force μ H0 (λ − λ⁻²) per unit reference width (the closed form)."""
    mu, H0, L, W = 2.0, 0.1, 2.0, 1.0
    text = "\n".join([
        "[geometry]", 'kind = "rectangle"', f"size = [{L}, {W}]", "[nodes]", "spacing = 0.25",
        "[approximant]", 'type = "fem"', "order = 1",
        "[material]", 'type = "neo-hookean"', f"shear_modulus = {mu}", f"thickness = {H0}",
        "[solver]", "steps = 4",
        "[[boundary.fixed]]", 'on = {edge = "left"}', 'components = ["x"]', 'name = "left"',
        "[[boundary.fixed]]", "on = {point = [0.0, 0.0]}", 'components = ["y"]',
        "[[boundary.displacement]]", 'on = {edge = "right"}', 'name = "right"',
        f"value = [{(stretch - 1.0) * L}, 0.0]", 'components = ["x"]',
        "[output]", 'file = "result.nc"', f'probes = [{{name = "corner", at = [{L}, {W}]}}]'])
    config = tmp_path / "strip.toml"
    config.write_text(text + "\n")
    ds = run(config)
    last = ds.isel(step=-1)
    corner = last["probe_displacement"].sel(probe="corner").values
    np.testing.assert_allclose(corner, [(stretch - 1) * L, (stretch**-0.5 - 1) * W],
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(last["thickness"].values, H0 * stretch**-0.5, rtol=1e-10)
    # the constraint pulls the right end along +x with the end force, the left one back
    force = mu * H0 * (stretch - stretch**-2) * W
    np.testing.assert_allclose(last["reaction"].sel(constraint="right").values, [force, 0.0],
                               rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(last["reaction"].sel(constraint="left").values, [-force, 0.0],
                               rtol=1e-8, atol=1e-12)


def test_neo_hookean_wrinkled_strip(tmp_path):
    """Stretch λ1 = 1.6 with the width held at λ2 = 0.6 < λ1^(-1/2): wrinkled everywhere,
    (1 + β1) λ2 = λ1^(-1/2), the uniaxial stress of the natural width, S11 = μ (1 − λ1⁻³)."""
    mu, H0 = 1.5, 0.2
    l1, l2 = 1.6, 0.6
    G = np.diag([l1 - 1.0, l2 - 1.0])
    config = write_config(tmp_path / "wrinkled.toml",
                          {"type": "neo-hookean", "shear_modulus": mu, "thickness": H0},
                          {"type": "slack-extended"}, G, size=(2.0, 1.0), steps=3)
    last = run(config).isel(step=-1)
    assert np.all(last["state"].values == WRINKLED)
    np.testing.assert_allclose(last["beta1"].values, l1**-0.5 / l2 - 1.0, rtol=1e-9)
    S = last["stress"].sel(tensor_component=["xx", "yy", "xy"]).values
    np.testing.assert_allclose(S[:, 0], mu * (1.0 - l1**-3), rtol=1e-9)
    np.testing.assert_allclose(S[:, 1:], 0.0, atol=1e-9 * mu)
    np.testing.assert_allclose(last["thickness"].values, H0 * l1**-0.5, rtol=1e-9)
    NeoHookean(mu, H0)          # the record the config built is valid


def test_roddeman_and_beta_continuous_over_neo_hookean(tmp_path):
    """The other two relaxations run over a non-isotropic-SVK material and agree with
    slack-extended on a homogeneous wrinkled state (P1: cell-uniform = pointwise)."""
    G = np.diag([0.4, -0.3])
    results = {}
    for k, name in enumerate(("slack-extended", "roddeman", "beta-continuous")):
        folder = tmp_path / str(k)
        folder.mkdir()
        config = write_config(folder / "c.toml",
                              {"type": "neo-hookean", "shear_modulus": 1.0},
                              {"type": name}, G, steps=1)
        results[name] = run(config).isel(step=-1)
    for name in ("roddeman", "beta-continuous"):
        np.testing.assert_allclose(results[name]["stress"].values,
                                   results["slack-extended"]["stress"].values, atol=1e-10)
        assert np.all(results[name]["state"].values == WRINKLED)


@pytest.mark.parametrize("override, message", [
    (["material.poisson_ratio_12=2.5"], "poisson_ratio_12 must lie in"),
    (["material.youngs_modulus_2=-1.0"], "material.youngs_modulus_2 must be > 0"),
    (["wrinkling.type=slack-extnded"], "did you mean 'slack-extended'"),
    (["wrinkling.smoothing=0.01"], "smoothing = 0.01: the smoothed relaxed energy exists in "
                                   "closed form for [material] type = \"linear-elastic\" only"),
    (["material.type=orthotropc"], "did you mean 'orthotropic'"),
])
def test_bad_material_or_wrinkling_is_refused_before_work(tmp_path, capsys, override, message):
    """check and run refuse with exit 2 and one message naming the key and the value."""
    config = write_config(tmp_path / "c.toml", {"type": "orthotropic", **ORTHOTROPIC},
                          {"type": "slack-extended"}, np.diag([0.1, -0.05]))
    for command in ("check", "run"):
        output = ["-o", str(tmp_path / "x.nc")] if command == "run" else []
        code = main([command, str(config), *output,
                     *(a for item in override for a in ("--set", item))])
        err = capsys.readouterr().err
        assert code == 2 and message in err and "Traceback" not in err, err
        assert not (tmp_path / "x.nc").exists()


def test_neo_hookean_parameters_are_checked(tmp_path, capsys):
    config = write_config(tmp_path / "c.toml", {"type": "neo-hookean", "shear_modulus": 0.0},
                          None, np.diag([0.1, 0.0]))
    assert main(["check", str(config)]) == 2
    assert "material.shear_modulus must be > 0" in capsys.readouterr().err


def test_isotropic_taut_state_is_unchanged_by_the_wrinkle_model(tmp_path):
    """A taut homogeneous state: linear-elastic with and without slack-extended agree exactly
    (the closed-form classes, as before this change)."""
    G = np.diag([0.05, 0.02])
    out = {}
    for k, wrinkling in enumerate((None, {"type": "slack-extended"})):
        folder = tmp_path / str(k)
        folder.mkdir()
        config = write_config(folder / "c.toml", {"type": "linear-elastic",
                                                  "youngs_modulus": 100.0,
                                                  "poisson_ratio": 0.3}, wrinkling, G, steps=1)
        out[k] = run(config).isel(step=-1)
    assert np.all(out[1]["state"].values == TAUT)
    np.testing.assert_allclose(out[1]["stress"].values, out[0]["stress"].values, atol=1e-12)
