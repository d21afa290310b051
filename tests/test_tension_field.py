"""Tension-field solutions with known answers: the Lamé annulus and hub torsion
(VERIFICATION.md D and E)."""

from __future__ import annotations

import numpy as np
import pytest

import tensionfield as tf
from tensionfield.physics import references

# -- D. Lamé annulus: radial wrinkles around a hole pulled inwards ----------------------------
R_IN, R_OUT, T_OUT, T_IN = 0.2, 1.0, 1.0, 4.0       # q = T_out R_out² / (T_in R_in) = 1.25


def lame_config(approximant, spacing, extra=None):
    return {
        "geometry": {"kind": "annulus", "inner_radius": R_IN, "outer_radius": R_OUT},
        "nodes": {"spacing": spacing},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": 1000.0, "poisson_ratio": 0.3},
        "wrinkling": {"type": "slack-extended"},
        "analysis": {"kinematics": "small"},
        **({} if extra is None else {"integration": {"type": "gauss", "points": 3, **extra}}),
        # symmetry lines remove the rigid-body modes without disturbing the axisymmetric field
        "boundary": {"fixed": [
            {"name": "x-axis", "on": {"box": [[R_IN * 0.9, -1e-9], [R_OUT * 1.1, 1e-9]]},
             "components": ["y"]},
            {"name": "y-axis", "on": {"box": [[-1e-9, R_IN * 0.9], [1e-9, R_OUT * 1.1]]},
             "components": ["x"]}]},
        "load": {"traction": [{"on": {"boundary": "inner"}, "normal": T_IN},
                              {"on": {"boundary": "outer"}, "normal": T_OUT}]},
        "solver": {"steps": 1},
    }


def lame_wrinkle_radius():
    return references.lame_wrinkle_radius(R_IN, R_OUT, T_IN, T_OUT)


# stress tolerance: P1 stresses are constant per cell while σ_r ∝ 1/r, a relative error
# ~ h / (2 r) ≈ 0.1 at the hole; the higher-order bases resolve the gradient
@pytest.mark.slow
@pytest.mark.parametrize("approximant,extra,stress_tol",
                         [({"type": "fem"}, {}, 0.08),
                          ({"type": "fem", "order": 2}, {}, 0.02),
                          ({"type": "erkm", "degree": 2}, None, 0.02)],
                         ids=["fem1", "fem2", "erkm2"])
def test_lame_wrinkled_zone_radius(approximant, extra, stress_tol, capsys):
    """The wrinkled zone is the annulus R_in < r < L with L = q - sqrt(q² - R_out²); its radius,
    read from the wrinkled area, and σ_r = T_in R_in / r there match the closed form to within
    the cell size."""
    spacing = 0.04
    ds = tf.run(lame_config(approximant, spacing, extra))
    last = ds.isel(step=-1)
    w = last.point_weight.values
    wrinkled = last.state.values == 1
    radius = np.sqrt(np.sum(w[wrinkled]) / np.pi + R_IN**2)
    exact = lame_wrinkle_radius()
    X = last.point_position.values
    r = np.hypot(X[:, 0], X[:, 1])
    inner = (r > R_IN + 2 * spacing) & (r < exact - 2 * spacing)
    n = X[inner] / r[inner, None]
    s = last.stress.values[inner]
    sigma_rr = s[:, 0] * n[:, 0] ** 2 + s[:, 1] * n[:, 1] ** 2 + 2 * s[:, 2] * n[:, 0] * n[:, 1]
    sigma_exact = T_IN * R_IN / r[inner]            # thickness 1
    err = float(np.sqrt(np.mean((sigma_rr / sigma_exact - 1) ** 2)))
    with capsys.disabled():
        print(f"\n  Lamé annulus {approximant}: wrinkled radius {radius:.4f} vs {exact:.4f}; "
              f"rms relative σ_r error in the wrinkled zone {err:.2e}")
    assert abs(radius - exact) < 0.5 * spacing
    assert err < stress_tol
    assert np.all(last.state.values[r > exact + 2 * spacing] == 0)     # taut outside


# -- E. Annulus under hub torsion: rays tangent to a circle -----------------------------------
A, B, E_T, THETA_DEG = 50.0, 125.0, 1002.6, 0.5


def torsion_solution():
    return references.hub_torsion(A, B, THETA_DEG, E_T)


def torsion_config(approximant, spacing, extra=None):
    return {
        "geometry": {"kind": "annulus", "inner_radius": A, "outer_radius": B},
        "nodes": {"spacing": spacing},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": E_T, "poisson_ratio": 0.267},
        "wrinkling": {"type": "slack-extended"},
        "analysis": {"kinematics": "small"},
        **({} if extra is None else {"integration": {"type": "gauss", "points": 3, **extra}}),
        "boundary": {"fixed": [{"name": "rim", "on": {"boundary": "outer"}}],
                     "rotation": [{"name": "hub", "on": {"boundary": "inner"},
                                   "angle_deg": THETA_DEG}]},
    }


def torsion_errors(ds, c, torque):
    last = ds.isel(step=-1)
    moment = float(last.reaction_moment.sel(constraint="hub"))
    X = last.point_position.values
    r = np.hypot(X[:, 0], X[:, 1])
    psi = np.arctan2(X[:, 1], X[:, 0])
    zone = (r > 1.2 * A) & (r < 0.9 * B)
    sin_phi = np.abs(np.sin(last.tension_ray_angle.values[zone] - psi[zone]))
    return moment / torque - 1, float(np.mean(np.abs(sin_phi - c / r[zone]))), last


@pytest.mark.slow
def test_hub_torsion_fem_converges_to_the_tension_field_torque(capsys):
    """P1 torque error falls like h toward the fully wrinkled estimate; the converged solution
    is slightly stiffer (the taut layer at the clamp), so the error stays positive."""
    c, torque = torsion_solution()
    errs = []
    for spacing in (10.0, 5.0):
        err, ray, last = torsion_errors(tf.run(torsion_config({"type": "fem"}, spacing)), c,
                                        torque)
        errs.append(err)
        with capsys.disabled():
            print(f"\n  hub torsion FEM P1 h={spacing}: torque error {err:+.4f}, mean |sin φ - "
                  f"c/r| {ray:.4f}, iterations {int(last.iterations)}")
    assert 0 < errs[1] < errs[0] < 0.04
    assert errs[1] < 0.6 * errs[0]
    assert ray < 0.02


@pytest.mark.slow
def test_hub_torsion_erkm(capsys):
    c, torque = torsion_solution()
    err, ray, last = torsion_errors(
        tf.run(torsion_config({"type": "erkm", "degree": 2}, 10.0)), c,
        torque)
    with capsys.disabled():
        print(f"\n  hub torsion ERKM degree 2 h=10: torque error {err:+.4f}, mean |sin φ - c/r| "
              f"{ray:.4f}, iterations {int(last.iterations)}")
    assert abs(err) < 0.015
    assert ray < 0.02
    assert float(last.area_fraction.sel(membrane_state="wrinkled")) > 0.6
