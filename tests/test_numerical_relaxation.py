"""The numerical tension-field relaxation (tensionfield_materials.numerical_relaxation): the
isotropic closed form reproduced, consistent tangents, no compression and nothing across the
wrinkles, orthotropic wrinkled states against an independent construction, neo-Hookean closed
forms, nearly undetermined rays, and non-convergence reported."""

from __future__ import annotations

import attrs
import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from tensionfield_materials import (SLACK, TAUT, WRINKLED, IsotropicSVK, NeoHookean,
                                    Orthotropic, RelaxationError, green_strain,
                                    numerical_relaxation)
from tensionfield.testing.membranes import (check_relaxed, check_second_order,
                                             finite_difference_stress,
                                             finite_difference_tangent)
from tensionfield_wrinkle_models import relaxed

Y, NU, D0 = 100.0, 0.3, 1.0
ISOTROPIC = IsotropicSVK(Y, NU, D0)
# the Newton stops at |r| <= 1e-13 |S|; the errors it leaves are that times the conditioning
# of the ray, |E2| / (E2 - E1) <= 50 for the samples below: 1e-10 of the moduli is a bound
# with a margin of 20
CLOSED_FORM_TOLERANCE = 1e-10


def rotation(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def gradients_with_principal_strains(E1, E2, rng):
    """``F = R V diag(λ1, λ2) Vᵀ`` with random rotations ``R``, ``V``: principal Green strains
    ``E1, E2`` along ``V e1, V e2`` (reference)."""
    stretches = np.sqrt(1.0 + 2.0 * np.stack([E1, E2], -1))
    V = np.stack([rotation(a) for a in rng.uniform(-np.pi, np.pi, len(E1))])
    R = np.stack([rotation(a) for a in rng.uniform(-np.pi, np.pi, len(E1))])
    return R @ V @ (stretches[:, :, None] * np.swapaxes(V, 1, 2))


def isotropic_samples(m, seed=0):
    """``m`` deformation gradients in each of the three states of the isotropic SVK law (Table
    1: taut E1 + ν E2 >= 0; wrinkled E2 > 0 > E1 + ν E2; slack E2 <= 0), kept 2 % of E2 away
    from the boundaries and with E2 − E1 >= |E2| / 50."""
    rng = np.random.default_rng(seed)
    E2 = rng.uniform(0.005, 0.3, m)
    taut = rng.uniform(-NU * E2 + 0.02 * E2, E2)
    wrinkled = rng.uniform(-0.45, -NU * E2 - 0.02 * E2)
    E2_slack = rng.uniform(-0.3, -0.005, m)
    slack = rng.uniform(-0.45, E2_slack * 1.02)
    return gradients_with_principal_strains(
        np.concatenate([taut, wrinkled, slack]), np.concatenate([E2, E2, E2_slack]), rng)


def angle_of(direction):
    return np.arctan2(direction[..., 1], direction[..., 0])


def line_angle_difference(a, b):
    """``a − b`` for line directions, wrapped to (−π/2, π/2]."""
    return (a - b + np.pi / 2) % np.pi - np.pi / 2


# -- the isotropic closed form ----------------------------------------------------------------

@pytest.mark.parametrize("slack", [True, False], ids=["slack-extended", "beta-continuous"])
@pytest.mark.parametrize("start", ["default", "perturbed"])
def test_reproduces_the_isotropic_closed_form(slack, start):
    """State, β1, β2, ray, stresses, tangent, energy and thickness of the closed form of
    tensionfield_wrinkle_models.relaxed over random F in all three states; the perturbed start
    (the ray off by up to 0.6 rad) makes the Newton do the work."""
    F = isotropic_samples(60)
    E = green_strain(F)
    exact = relaxed.relaxed_response(E, Y, NU, D0, slack=slack)
    assert np.array_equal(np.bincount(exact.state), [60, 60, 60])
    initial = None
    if start == "perturbed":
        rng = np.random.default_rng(5)
        initial = angle_of(exact.major_direction) + rng.uniform(-0.6, 0.6, len(E))
    result = numerical_relaxation(ISOTROPIC, E, slack=slack, initial_ray_angle=initial)
    if start == "perturbed":
        assert result.iterations[exact.state == WRINKLED].min() >= 2
    tol = CLOSED_FORM_TOLERANCE
    assert np.array_equal(result.state, exact.state)
    assert result.converged.all() and not result.direction_fixed.any()
    assert np.abs(result.beta1 - exact.beta1).max() <= tol
    assert np.abs(result.beta2 - exact.beta2).max() <= tol
    ray_error = np.abs(np.cross(np.c_[result.major_direction, np.zeros(len(E))],
                                np.c_[exact.major_direction, np.zeros(len(E))])[:, 2])
    assert ray_error.max() <= tol
    assert np.abs(result.second_piola - exact.second_piola).max() <= tol * Y * D0
    assert np.abs(result.material_tangent - exact.material_tangent).max() <= tol * Y * D0
    assert np.abs(result.principal_stress - exact.principal_stress).max() <= tol * Y
    assert np.abs(result.principal_strain - exact.principal_strain).max() <= tol
    assert np.abs(result.energy - exact.energy).max() <= tol * Y * D0
    assert np.abs(result.thickness - exact.thickness).max() <= tol * D0
    assert np.abs(result.unrelaxed_second_piola - exact.unrelaxed_second_piola).max() \
        <= 100 * np.finfo(float).eps * Y * D0


def test_state_codes_are_the_wrinkle_models_codes():
    assert (TAUT, WRINKLED, SLACK) == (relaxed.TAUT, relaxed.WRINKLED, relaxed.SLACK)


def test_undeformed_membrane_is_taut():
    result = numerical_relaxation(ISOTROPIC, np.zeros((2, 2, 2)))
    assert np.all(result.state == TAUT) and np.all(result.second_piola == 0.0)
    assert np.allclose(result.material_tangent, ISOTROPIC.response(np.zeros((1, 2, 2)))
                       .material_tangent, rtol=0, atol=0)


# -- every material: tangents, energy, no compression, nothing across the wrinkles ----------

MATERIALS = {
    "isotropic": ISOTROPIC,
    "orthotropic": Orthotropic(youngs_modulus_1=120.0, youngs_modulus_2=30.0,
                               shear_modulus_12=15.0, poisson_ratio_12=0.35, angle_deg=25.0,
                               thickness=0.8),
    "strongly-orthotropic": Orthotropic(100.0, 5.0, 2.0, 1.5, angle_deg=-70.0),
    "extremely-orthotropic": Orthotropic(100.0, 1.0, 0.5, 0.9, angle_deg=-70.0),
    "neo-hookean": NeoHookean(shear_modulus=2.0, thickness=1.5),
}


def random_deformation_gradients(n, seed=1, spread=0.3):
    rng = np.random.default_rng(seed)
    F = np.eye(2) + spread * rng.standard_normal((4 * n, 2, 2))
    return F[np.linalg.det(F) > 0.3][:n]


H = 1e-4


def away_from_state_boundaries(material, E, slack, h):
    """The points whose state is the same at every E ± h sym(e_K⊗e_L) (the relaxed law has
    kinks at the state boundaries, where central differences do not apply)."""
    state = numerical_relaxation(material, E, slack=slack).state
    keep = np.ones(len(E), bool)
    for K, L in ((0, 0), (1, 1), (0, 1)):
        D = np.zeros((2, 2))
        D[K, L] = D[L, K] = h
        for sign in (1.0, -1.0):
            keep &= numerical_relaxation(material, E + sign * D, slack=slack).state == state
    return E[keep]


@pytest.mark.slow
@pytest.mark.parametrize("slack", [True, False], ids=["slack-extended", "beta-continuous"])
@pytest.mark.parametrize("name", MATERIALS)
def test_relaxed_tangent_and_stress_are_consistent(name, slack):
    """dS/dE by implicit differentiation and S = dW/dE of the relaxed energy, against central
    differences of the relaxation itself (second-order convergence)."""
    material = MATERIALS[name]
    E = away_from_state_boundaries(material, green_strain(random_deformation_gradients(60)),
                                   slack, H)
    result = numerical_relaxation(material, E, slack=slack)
    assert np.count_nonzero(result.state == WRINKLED) >= 10

    def relax(strain):
        return numerical_relaxation(material, strain, slack=slack)

    check_second_order(result.material_tangent,
                       lambda h: finite_difference_tangent(relax, E, h), H, "relaxed tangent")
    check_second_order(result.second_piola,
                       lambda h: finite_difference_stress(relax, E, h), H, "relaxed stress")


@pytest.mark.parametrize("name", MATERIALS)
def test_no_compression_and_nothing_across_the_wrinkles(name):
    material = MATERIALS[name]
    F = random_deformation_gradients(300, seed=2)
    result = numerical_relaxation(material, green_strain(F))
    assert {TAUT, WRINKLED, SLACK} <= set(result.state.tolist())
    assert np.all(result.beta1 >= 0.0) and np.all(result.beta2 >= 0.0)
    check_relaxed(result, F, scale=np.abs(result.unrelaxed_second_piola).max())
    beta_continuous = numerical_relaxation(material, green_strain(F), slack=False)
    check_relaxed(beta_continuous, F, scale=np.abs(result.unrelaxed_second_piola).max(),
                  slack=False)


def test_contract_catches_stress_across_the_wrinkles():
    F = random_deformation_gradients(50, seed=2)
    plain = numerical_relaxation(ISOTROPIC, green_strain(F))
    wrong = attrs.evolve(plain, second_piola=plain.unrelaxed_second_piola)
    with pytest.raises(AssertionError, match="across its wrinkles"):
        check_relaxed(wrong, F, scale=Y)


# -- orthotropic: simple shear against an independent construction ---------------------------

ORTHO = dict(youngs_modulus_1=100.0, youngs_modulus_2=20.0, shear_modulus_12=10.0,
             poisson_ratio_12=0.3, thickness=1.0)
SHEAR = 0.1


def uniaxial_fictive_state(material, E):
    """Brute force, by the compliance: a uniaxial membrane force ``s M⊗M`` has the strain
    ``s 𝒮:(M⊗M)``, ``𝒮 = 𝒞⁻¹``; it is a fictive state of E iff it differs from E only across
    M: ``M·Ē M = M·E M`` fixes ``s`` and ``g(θ) = M·(Ē − E) M⊥ = 0`` is a scalar root found by
    scanning θ and bisecting (brentq).  Of the roots, the one with tension, ``t >= 0`` and the
    least energy.  Returns ``(θ, s, t, W)``."""
    mandel_index, w = [(0, 0), (1, 1), (0, 1)], [1.0, 1.0, np.sqrt(2.0)]
    stiffness = np.array([[material.moduli[i + k] * a * b for k, b in zip(mandel_index, w)]
                          for i, a in zip(mandel_index, w)])
    compliance = np.linalg.inv(stiffness)

    def strain_of(stress):
        v = compliance @ np.array([stress[0, 0], stress[1, 1], np.sqrt(2) * stress[0, 1]])
        return np.array([[v[0], v[2] / np.sqrt(2)], [v[2] / np.sqrt(2), v[1]]])

    def state(theta):
        M, Mp = np.array([np.cos(theta), np.sin(theta)]), np.array([-np.sin(theta), np.cos(theta)])
        unit = strain_of(np.outer(M, M))
        s = (M @ E @ M) / (M @ unit @ M)
        Ebar = s * unit
        return M @ (Ebar - E) @ Mp, s, Mp @ (Ebar - E) @ Mp, 0.5 * s * (M @ Ebar @ M)

    grid = np.linspace(-np.pi / 2, np.pi / 2, 721)
    g = np.array([state(a)[0] for a in grid])
    roots = [brentq(lambda a: state(a)[0], grid[i], grid[i + 1], xtol=1e-15)
             for i in np.flatnonzero(np.sign(g[:-1]) != np.sign(g[1:]))]
    admissible = [(state(a)[3], a) for a in roots if state(a)[1] > 0 and state(a)[2] >= 0]
    theta = min(admissible)[1]
    return theta, state(theta)[1], state(theta)[2], state(theta)[3]


def simple_shear():
    return np.array([[[1.0, SHEAR], [0.0, 1.0]]])


@pytest.mark.parametrize("axis", [0.0, 30.0, 60.0])
def test_orthotropic_simple_shear_matches_the_uniaxial_construction(axis):
    material = Orthotropic(angle_deg=axis, **ORTHO)
    F = simple_shear()
    E = green_strain(F)
    result = numerical_relaxation(material, E)
    assert result.state[0] == WRINKLED
    theta, s, t, W = uniaxial_fictive_state(material, E[0])
    M = np.array([np.cos(theta), np.sin(theta)])
    # brentq's θ to 1e-15 rad, the Newton's to 1e-13 |S| / (θ-stiffness): both far inside 1e-10
    assert abs(line_angle_difference(angle_of(result.major_direction[0]), theta)) <= 1e-10
    assert np.abs(result.second_piola[0] - s * np.outer(M, M)).max() <= 1e-10 * abs(s)
    C = F[0].T @ F[0]
    beta1 = np.sqrt(1 + 2 * t * (M @ C @ M) / np.linalg.det(C)) - 1
    assert result.beta1[0] == pytest.approx(beta1, rel=1e-9)
    assert result.energy[0] == pytest.approx(W, rel=1e-9)


@pytest.mark.parametrize("axis", [0.0, 30.0, 60.0])
def test_orthotropic_relaxed_energy_is_pipkins_minimum(axis):
    """The relaxed energy is the least energy of the fictive states E + t M⊥⊗M⊥, t >= 0,
    over all directions (minimised here over θ by scipy, t in closed form for the quadratic
    energy): W_rel = min_θ min_(t>=0) W(E + t Q(θ)).  The minimiser's θ is known to
    ~ sqrt(eps) only (the energy is flat to second order there); the energy to ~ eps."""
    material = Orthotropic(angle_deg=axis, **ORTHO)
    E = green_strain(simple_shear())[0]

    def least_energy(theta):
        Mp = np.array([-np.sin(theta), np.cos(theta)])
        Q = np.outer(Mp, Mp)
        S = np.einsum("ijkl,kl->ij", material.moduli, E)
        t = max(0.0, -np.sum(Q * S) / np.einsum("ij,ijkl,kl->", Q, material.moduli, Q))
        Ebar = E + t * Q
        return 0.5 * np.einsum("ij,ijkl,kl->", Ebar, material.moduli, Ebar)

    grid = np.linspace(-np.pi / 2, np.pi / 2, 361)
    start = grid[np.argmin([least_energy(a) for a in grid])]
    best = minimize_scalar(least_energy, bounds=(start - 0.01, start + 0.01), method="bounded",
                           options={"xatol": 1e-12})
    result = numerical_relaxation(material, E[None])
    assert result.energy[0] == pytest.approx(best.fun, rel=1e-9)
    assert abs(line_angle_difference(angle_of(result.major_direction[0]), best.x)) <= 1e-5


def test_orthotropic_ray_turns_toward_the_stiff_axis():
    """In simple shear the isotropic ray is the major principal strain direction; with the
    stiff axis at 0°, 30° or 60° the orthotropic ray turns toward that axis, not past it."""
    E = green_strain(simple_shear())
    isotropic_ray = angle_of(numerical_relaxation(ISOTROPIC, E).major_direction[0])
    assert isotropic_ray == pytest.approx(0.5 * np.arctan2(SHEAR, -SHEAR**2 / 2), rel=1e-12)
    for axis in (0.0, 30.0, 60.0):
        ray = angle_of(numerical_relaxation(Orthotropic(angle_deg=axis, **ORTHO),
                                            E).major_direction[0])
        turn = line_angle_difference(ray, isotropic_ray)
        toward = line_angle_difference(np.radians(axis), isotropic_ray)
        assert np.sign(turn) == np.sign(toward) and abs(turn) < abs(toward), axis


def test_orthotropic_with_isotropic_constants_relaxes_as_isotropic():
    F = isotropic_samples(20, seed=3)
    E = green_strain(F)
    ortho = Orthotropic(Y, Y, Y / (2 * (1 + NU)), NU, angle_deg=33.0, thickness=D0)
    exact = relaxed.relaxed_response(E, Y, NU, D0)
    result = numerical_relaxation(ortho, E)
    assert np.array_equal(result.state, exact.state)
    assert np.abs(result.second_piola - exact.second_piola).max() <= CLOSED_FORM_TOLERANCE * Y
    assert np.abs(result.material_tangent - exact.material_tangent).max() \
        <= CLOSED_FORM_TOLERANCE * Y


def test_orthotropic_taut_and_slack_limits():
    """Biaxial stretch: taut, the plain law.  Contraction in every direction: slack, S = 0 and
    (1 + βa) λa = 1.  Across the taut/wrinkled boundary (a width contraction κ*, where the
    plain law's minor principal stress vanishes) the relaxed stress is continuous and β1
    grows from 0 like the relative contraction δ (β1 ≈ δ, within a factor 2)."""
    material = Orthotropic(angle_deg=30.0, **ORTHO)
    R = rotation(0.4)
    taut = numerical_relaxation(material, green_strain((R @ np.diag([1.05, 1.03]))[None]))
    assert taut.state[0] == TAUT and taut.beta1[0] == 0.0
    assert np.array_equal(taut.second_piola, taut.unrelaxed_second_piola)
    stretches = np.array([0.9, 0.95])
    slack = numerical_relaxation(material, green_strain((R @ np.diag(stretches))[None]))
    assert slack.state[0] == SLACK and np.all(slack.second_piola == 0.0)
    assert np.sort([slack.beta1[0], slack.beta2[0]]) == pytest.approx(np.sort(1 / stretches - 1),
                                                                       rel=1e-14)

    def gradient(width):
        return (R @ np.diag([1.04, width]))[None]

    def minor_stress(width):
        return np.linalg.eigvalsh(material.response(green_strain(gradient(width)))
                                  .second_piola)[0, 0]

    boundary = brentq(minor_stress, 0.9, 1.04, xtol=1e-15)
    for delta in (1e-3, 1e-5):
        inside = numerical_relaxation(material, green_strain(gradient(boundary * (1 - delta))))
        outside = numerical_relaxation(material, green_strain(gradient(boundary * (1 + delta))))
        assert inside.state[0] == WRINKLED and outside.state[0] == TAUT
        assert 0.5 * delta < inside.beta1[0] < 2 * delta
        jump = np.abs(inside.second_piola - outside.second_piola).max()
        assert jump <= 4 * delta * np.abs(material.moduli).max()


# -- neo-Hookean closed forms -------------------------------------------------------------------

MU, H0 = 2.0, 1.5
RUBBER = NeoHookean(MU, H0)


@pytest.mark.parametrize("ray_stretch,width", [(1.1, 0.9), (1.5, 0.6), (2.5, 0.3)])
def test_neo_hookean_wrinkled_closed_form(ray_stretch, width):
    """Stretch λ1 along V e1 and a width λ2 < λ1^(−1/2): wrinkled, (1 + β1) λ2 = λ1^(−1/2),
    the ray along V e1, S = μ H0 (1 − λ1⁻³) M⊗M, W = μ H0 / 2 (λ1² + 2/λ1 − 3), the fictive
    thickness H0 λ1^(−1/2) (incompressible uniaxial tension)."""
    rng = np.random.default_rng(7)
    F = gradients_with_principal_strains(np.full(5, 0.5 * (ray_stretch**2 - 1)),
                                         np.full(5, 0.5 * (width**2 - 1)), rng)
    E = green_strain(F)
    result = numerical_relaxation(RUBBER, E)
    assert np.all(result.state == WRINKLED)
    exact_ray = symmetric_major_direction(E)
    assert np.abs(np.cross(np.c_[result.major_direction, np.zeros(5)],
                           np.c_[exact_ray, np.zeros(5)])[:, 2]).max() <= 1e-10
    assert np.abs((1 + result.beta1) * width - ray_stretch**-0.5).max() <= 1e-12
    S = MU * H0 * (1 - ray_stretch**-3) * np.einsum("ni,nj->nij", exact_ray, exact_ray)
    assert np.abs(result.second_piola - S).max() <= 1e-11 * MU * H0
    assert np.abs(result.energy - 0.5 * MU * H0 * (ray_stretch**2 + 2 / ray_stretch - 3)).max() \
        <= 1e-11 * MU * H0
    assert np.abs(result.thickness - H0 * ray_stretch**-0.5).max() <= 1e-12 * H0


def symmetric_major_direction(E):
    angle = 0.5 * np.arctan2(2 * E[:, 0, 1], E[:, 0, 0] - E[:, 1, 1])
    return np.stack([np.cos(angle), np.sin(angle)], -1)


def test_neo_hookean_taut_and_slack():
    """λ2 > λ1^(−1/2) stays taut; both stretches below 1 is slack."""
    taut = numerical_relaxation(RUBBER, green_strain(np.diag([1.5, 0.9])[None]))
    assert taut.state[0] == TAUT and np.linalg.eigvalsh(taut.second_piola)[0, 0] > 0
    slack = numerical_relaxation(RUBBER, green_strain(np.diag([0.8, 0.95])[None]))
    assert slack.state[0] == SLACK and np.all(slack.second_piola == 0)
    assert slack.beta1[0] == pytest.approx(1 / 0.8 - 1) and slack.beta2[0] == pytest.approx(
        1 / 0.95 - 1)


# -- nearly undetermined rays and non-convergence ---------------------------------------------

@pytest.mark.parametrize("spread", [0.0, 1e-14, 1e-10, 1e-6])
def test_nearly_equibiaxial_compression_beta_continuous(spread):
    """β-continuous keeps the uniaxial state in equibiaxial compression, where every direction
    is a ray: the relaxation converges, flags the undetermined ray where the θ-stiffness is
    below direction_tolerance, carries nothing across M and the uniaxial force
    s = Y H0 M·E M along it.  It agrees with the closed form (which takes the principal strain
    direction, as the start does) to the accuracy of that direction itself, an eigenvector's
    ~ eps / spread, or 1e-10."""
    rng = np.random.default_rng(11)
    e = -0.05
    A = rng.standard_normal((8, 2, 2))
    E = e * np.eye(2) + spread * abs(e) * 0.5 * (A + np.swapaxes(A, 1, 2))
    exact = relaxed.relaxed_response(E, Y, NU, D0, slack=False)
    result = numerical_relaxation(ISOTROPIC, E, slack=False)
    assert result.converged.all() and np.all(result.state == SLACK)
    if spread <= 1e-14:
        assert result.direction_fixed.all()
    M = result.major_direction
    uniaxial = Y * D0 * np.einsum("ni,nij,nj->n", M, E, M)[:, None, None] * np.einsum(
        "ni,nj->nij", M, M)
    assert np.abs(result.second_piola - uniaxial).max() <= 1e-12 * Y * abs(e)
    accuracy = max(1e-10, 100 * np.finfo(float).eps / max(spread, 1e-300))
    assert np.abs(result.second_piola - exact.second_piola).max() <= accuracy * Y * abs(e)


def test_nearly_equibiaxial_ray_found_from_a_wrong_start():
    """With principal strains 1e-6 apart (relative) the ray is still determined: from a start
    0.5 rad off the Newton finds it, to the accuracy the residual allows, 1e-13 |S| over the
    θ-stiffness 2 μ H0 (E2 − E1)."""
    e, gap = -0.05, 1e-6 * 0.05
    F = gradients_with_principal_strains(np.full(6, e - gap), np.full(6, e),
                                         np.random.default_rng(3))
    E = green_strain(F)
    exact = relaxed.relaxed_response(E, Y, NU, D0, slack=False)
    start = angle_of(exact.major_direction) + 0.5
    result = numerical_relaxation(ISOTROPIC, E, slack=False, initial_ray_angle=start)
    assert result.converged.all() and not result.direction_fixed.any()
    bound = 10 * 1e-13 * Y * abs(e) / (2 * Y / (2 * (1 + NU)) * gap)
    error = line_angle_difference(angle_of(result.major_direction), angle_of(exact.major_direction))
    assert np.abs(error).max() <= bound


def test_non_convergence_is_reported():
    material = MATERIALS["strongly-orthotropic"]
    E = green_strain(random_deformation_gradients(200, seed=4))
    start = np.zeros(len(E))
    with pytest.raises(RelaxationError, match="no admissible tension field"):
        numerical_relaxation(material, E, max_iterations=1, initial_ray_angle=start)
    flagged = numerical_relaxation(material, E, max_iterations=1, initial_ray_angle=start,
                                   on_failure="flag")
    assert not flagged.converged.all()
    assert flagged.converged[flagged.state == TAUT].all()
    assert numerical_relaxation(material, E).converged.all()
    with pytest.raises(ValueError, match="on_failure"):
        numerical_relaxation(material, E, on_failure="ignore")


def test_nearly_undetermined_ray_in_an_extremely_orthotropic_sheet():
    """E1/E2 = 100 in nearly equibiaxial compression, β-continuous: the ray is only weakly
    determined (the θ-stiffness ~ 1e-4 of the stresses) and the residual curve r1 = 0 bends
    sharply, where a plain Newton step on (θ, t) crawls; the step's re-solve of t at the trial
    angle converges."""
    material = MATERIALS["extremely-orthotropic"]
    rng = np.random.default_rng(8)
    m = 40
    e = rng.uniform(-0.4, -0.2, m)
    F = gradients_with_principal_strains(e * (1 + rng.uniform(0.0, 0.02, m)), e, rng)
    result = numerical_relaxation(material, green_strain(F), slack=False)
    assert result.converged.all() and np.all(result.state == SLACK)
    check_relaxed(result, F, scale=np.abs(result.unrelaxed_second_piola).max(), slack=False)
