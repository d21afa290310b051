"""Membrane material kernels (tensionfield_materials): tangents and stresses against finite
differences, frame indifference, zero stress at rest, the orthotropic stiffness and its
validation, the neo-Hookean closed forms."""

from __future__ import annotations

import attrs
import numpy as np
import pytest
from scipy.optimize import brentq

from tensionfield.physics.constitutive import LinearElastic, gradient_of
from tensionfield_materials import (IsotropicSVK, NeoHookean, Orthotropic, first_piola,
                                    green_strain, isotropic_svk, neo_hookean, orthotropic_svk,
                                    validate_orthotropic)
from tensionfield.testing.membranes import check_material

EPS = np.finfo(float).eps
MATERIALS = {
    "isotropic": IsotropicSVK(youngs_modulus=100.0, poisson_ratio=0.3, thickness=1.0),
    "orthotropic": Orthotropic(youngs_modulus_1=120.0, youngs_modulus_2=30.0,
                               shear_modulus_12=15.0, poisson_ratio_12=0.35, angle_deg=25.0,
                               thickness=0.8),
    "neo-hookean": NeoHookean(shear_modulus=2.0, thickness=1.5),
}


def random_deformation_gradients(n, spread=0.25, seed=0, min_det=0.3):
    rng = np.random.default_rng(seed)
    F = np.eye(2) + spread * rng.standard_normal((4 * n, 2, 2))
    return F[np.linalg.det(F) > min_det][:n]


def rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("name", MATERIALS)
def test_material_contract(name):
    """FD tangent and energy gradient (second-order convergence), tangent symmetries, frame
    indifference, zero stress at rest."""
    check_material(MATERIALS[name], random_deformation_gradients(40))


@pytest.mark.parametrize("name", MATERIALS)
def test_contract_catches_a_wrong_tangent(name):
    """The FD check fails for a tangent off by 1 %."""
    material = MATERIALS[name]

    class Wrong:
        thickness = material.thickness
        name = "wrong"

        def response(self, E):
            r = material.response(E)
            return attrs.evolve(r, material_tangent=1.01 * r.material_tangent)

    with pytest.raises(AssertionError, match="tangent dS/dE"):
        check_material(Wrong(), random_deformation_gradients(10))


@pytest.mark.parametrize("name", MATERIALS)
def test_first_piola_is_frame_indifferent(name):
    """F → QF rotates P = F S with Q."""
    material = MATERIALS[name]
    F = random_deformation_gradients(30)
    Q = np.stack([rotation(a) for a in np.linspace(0.1, 6.0, len(F))])
    plain, turned = material.response(green_strain(F)), material.response(green_strain(Q @ F))
    P, _ = first_piola(F, plain)
    P_turned, _ = first_piola(Q @ F, turned)
    assert np.abs(Q @ P - P_turned).max() <= 100 * EPS * np.abs(P).max()


@pytest.mark.parametrize("name", MATERIALS)
def test_zero_stress_and_energy_at_rest(name):
    material = MATERIALS[name]
    rest = material.response(np.zeros((3, 2, 2)))
    assert np.all(rest.second_piola == 0.0) and np.all(rest.energy == 0.0)
    assert np.allclose(rest.thickness, material.thickness, rtol=0, atol=EPS)


def test_isotropic_kernel_is_the_core_linear_elastic_law():
    """P and A through first_piola equal tensionfield.physics.constitutive.LinearElastic
    (finite)."""
    F = random_deformation_gradients(25)
    core = LinearElastic(100.0, 0.3, 0.7, kinematics="finite").evaluate(gradient_of(F))
    P, A = first_piola(F, isotropic_svk(green_strain(F), 100.0, 0.3, 0.7))
    assert np.abs(P - core.membrane_force).max() <= 100 * EPS * np.abs(P).max()
    assert np.abs(A - core.tangent).max() <= 100 * EPS * np.abs(A).max()
    assert np.abs(core.energy - isotropic_svk(green_strain(F), 100.0, 0.3, 0.7).energy).max() \
        <= 100 * EPS * np.abs(core.energy).max()


# -- orthotropic ----------------------------------------------------------------------------

@pytest.mark.parametrize("angle", [0.0, 37.0, 90.0])
def test_orthotropic_with_isotropic_constants_is_isotropic(angle):
    """E1 = E2 = Y, G12 = Y/(2(1+ν)), ν12 = ν at any axis angle is the isotropic SVK law."""
    Y, nu, H0 = 70.0, 0.28, 1.3
    E = green_strain(random_deformation_gradients(30))
    ortho = orthotropic_svk(E, Y, Y, Y / (2 * (1 + nu)), nu, angle, H0)
    iso = isotropic_svk(E, Y, nu, H0)
    for field in ("energy", "second_piola", "material_tangent"):
        a, b = getattr(ortho, field), getattr(iso, field)
        assert np.abs(a - b).max() <= 100 * EPS * np.abs(b).max(), field


def test_orthotropic_uniaxial_stress_along_each_axis():
    """The compliance: the strain E = s (a1⊗a1 − ν12 a2⊗a2) / E1 carries S = s H0 a1⊗a1, and
    E = s (a2⊗a2 − ν21 a1⊗a1) / E2 with ν21 = ν12 E2/E1 carries s H0 a2⊗a2; pure shear strain
    γ (a1⊗a2 + a2⊗a1) / 2 carries G12 γ H0 (a1⊗a2 + a2⊗a1)."""
    E1, E2, G12, nu12, angle, H0, s = 90.0, 15.0, 6.0, 0.4, 63.0, 0.5, 0.7
    R = np.array([[np.cos(np.radians(angle)), -np.sin(np.radians(angle))],
                  [np.sin(np.radians(angle)), np.cos(np.radians(angle))]])
    a1, a2 = R[:, 0], R[:, 1]
    nu21 = nu12 * E2 / E1
    strains = np.stack([s * (np.outer(a1, a1) - nu12 * np.outer(a2, a2)) / E1,
                        s * (np.outer(a2, a2) - nu21 * np.outer(a1, a1)) / E2,
                        0.5 * s * (np.outer(a1, a2) + np.outer(a2, a1))])
    expected = H0 * np.stack([s * np.outer(a1, a1), s * np.outer(a2, a2),
                              G12 * s * (np.outer(a1, a2) + np.outer(a2, a1))])
    S = orthotropic_svk(strains, E1, E2, G12, nu12, angle, H0).second_piola
    assert np.abs(S - expected).max() <= 100 * EPS * np.abs(expected).max()


def test_orthotropic_material_symmetry():
    """Turning the material axes and the strain together changes nothing; α and α + 180° are
    the same material."""
    params = {"youngs_modulus_1": 80.0, "youngs_modulus_2": 20.0, "shear_modulus_12": 9.0,
                  "poisson_ratio_12": 0.3, "thickness": 1.0}
    E = green_strain(random_deformation_gradients(20))
    R = rotation(np.radians(50.0))
    base = orthotropic_svk(E, angle_deg=10.0, **params)
    turned = orthotropic_svk(R @ E @ R.T, angle_deg=60.0, **params)
    flipped = orthotropic_svk(E, angle_deg=190.0, **params)
    scale = np.abs(base.second_piola).max()
    assert np.abs(base.energy - turned.energy).max() <= 100 * EPS * np.abs(base.energy).max()
    assert np.abs(R @ base.second_piola @ R.T - turned.second_piola).max() <= 100 * EPS * scale
    assert np.abs(base.second_piola - flipped.second_piola).max() <= 100 * EPS * scale


@pytest.mark.parametrize("key,value,named", [
    ("youngs_modulus_1", 0.0, "youngs_modulus_1 must be > 0, got 0.0"),
    ("youngs_modulus_2", -3.0, "youngs_modulus_2 must be > 0, got -3.0"),
    ("shear_modulus_12", 0.0, "shear_modulus_12 must be > 0"),
    ("thickness", -1.0, "thickness must be > 0, got -1.0"),
    ("poisson_ratio_12", 2.1, "poisson_ratio_12 must lie in (-2, 2)"),
    ("poisson_ratio_12", -2.0, "got -2.0"),
    ("angle_deg", float("nan"), "angle_deg must be finite"),
])
def test_orthotropic_validation_names_the_parameter(key, value, named):
    """Positive definiteness: E1, E2, G12 > 0 and ν12² < E1/E2 (here E1/E2 = 4)."""
    params = {"youngs_modulus_1": 80.0, "youngs_modulus_2": 20.0, "shear_modulus_12": 9.0,
                  "poisson_ratio_12": 0.3, "angle_deg": 0.0, "thickness": 1.0}
    params[key] = value
    with pytest.raises(ValueError) as error:
        validate_orthotropic(**params)
    assert named in str(error.value)
    with pytest.raises(ValueError):
        Orthotropic(**params)


def test_orthotropic_validation_bound_is_positive_definiteness():
    """Just inside ν12² < E1/E2 the stiffness is positive definite; at the bound it is not
    allowed (the determinant 1 − ν12 ν21 vanishes)."""
    moduli = Orthotropic(80.0, 20.0, 9.0, 1.999, 0.0).moduli
    # Mandel matrix on symmetric tensors (E11, E22, √2 E12)
    index, weight = [(0, 0), (1, 1), (0, 1)], [1.0, 1.0, np.sqrt(2.0)]
    mandel = np.array([[moduli[i + k] * wa * wb for k, wb in zip(index, weight)]
                       for i, wa in zip(index, weight)])
    assert np.linalg.eigvalsh(mandel).min() > 0.0
    with pytest.raises(ValueError, match="poisson_ratio_12"):
        Orthotropic(80.0, 20.0, 9.0, 2.0, 0.0)


# -- neo-Hookean ----------------------------------------------------------------------------

MU, H0 = 2.0, 1.5


def uniaxial(stretch, width):
    F = np.diag([stretch, width])[None]
    return neo_hookean(green_strain(F), MU, H0), F


@pytest.mark.parametrize("stretch", [1.05, 1.5, 3.0])
def test_neo_hookean_uniaxial_tension(stretch):
    """The free width (S22 = 0, found by a scalar root find) is λ^(−1/2); S11 = μ H0 (1 − λ⁻³),
    P11 = μ H0 (λ − λ⁻²); the thickness follows from incompressibility (H λ1 λ2 = H0)."""
    width = brentq(lambda w: uniaxial(stretch, w)[0].second_piola[0, 1, 1], 0.2, 1.0,
                   xtol=1e-15, rtol=4 * EPS)
    assert width == pytest.approx(stretch**-0.5, rel=1e-13)
    response, F = uniaxial(stretch, stretch**-0.5)
    assert response.second_piola[0, 0, 0] == pytest.approx(MU * H0 * (1 - stretch**-3), rel=1e-13)
    assert abs(response.second_piola[0, 0, 1]) <= EPS
    P, _ = first_piola(F, response)
    assert P[0, 0, 0] == pytest.approx(MU * H0 * (stretch - stretch**-2), rel=1e-13)
    assert response.thickness[0] * stretch * stretch**-0.5 == pytest.approx(H0, rel=1e-14)


def test_neo_hookean_thickness_from_incompressibility():
    """H = H0 / (λ1 λ2) = H0 / det F for any in-plane deformation: the volume is kept."""
    F = random_deformation_gradients(30)
    thickness = neo_hookean(green_strain(F), MU, H0).thickness
    assert np.abs(thickness * np.linalg.det(F) - H0).max() <= 10 * EPS * H0


def test_neo_hookean_small_strain_limit_is_incompressible_plane_stress():
    """At rest the tangent is the plane-stress law of Y = 3μ, ν = 1/2: λ̄ = 2μ, μ."""
    C = neo_hookean(np.zeros((1, 2, 2)), MU, H0).material_tangent[0]
    lam, mu = 2 * MU, MU
    I = np.eye(2)
    expected = H0 * (lam * np.einsum("ij,kl->ijkl", I, I)
                     + mu * (np.einsum("ik,jl->ijkl", I, I) + np.einsum("il,jk->ijkl", I, I)))
    assert np.abs(C - expected).max() <= 10 * EPS * np.abs(expected).max()


@pytest.mark.parametrize("cls,params,message", [
    (NeoHookean, {"shear_modulus": 0.0}, "shear_modulus must be > 0, got 0.0"),
    (NeoHookean, {"shear_modulus": 1.0, "thickness": -2.0}, "thickness must be > 0, got -2.0"),
    (IsotropicSVK, {"youngs_modulus": 1.0, "poisson_ratio": 0.5}, "poisson_ratio must lie in"),
])
def test_parameter_validation(cls, params, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        cls(**params)
