"""Pointwise tension-field relaxation of the isotropic St. Venant–Kirchhoff membrane.

Pure, vectorised kernels: arrays of deformation gradients in, relaxed stresses, consistent
material tangents and the wrinkling fields out.  Notation of PAPER_NOTES §1–3: principal Green
strains ``E1 <= E2`` with reference directions ``N1, N2``, stretches ``λa = sqrt(1 + 2 Ea)``,
plane-stress moduli ``λ̄ = Yν/(1-ν²)``, ``μ = Y/(2(1+ν))``, thickness ``D0``.

States (Table 1, with the undeformed state taut):

* taut, ``E1 + ν E2 >= 0`` (minor principal stress ``>= 0``): ``S = D0 [λ̄ tr E I + 2 μ E]``;
* wrinkled, ``E2 > 0`` and ``E1 + ν E2 < 0``: the fictive gradient
  ``F̄ = (I + β1 n̄1⊗n̄1) F`` with ``(1 + β1) λ1 = sqrt(1 - 2 ν E2)`` makes the stress across the
  wrinkles vanish; ``S = D0 Y E2 N2⊗N2`` (uniaxial along the tension ray ``N2``);
* slack, ``E2 <= 0`` (and not taut): ``(1 + βa) λa = 1``, ``S = 0``.

For the isotropic law the principal directions of ``C̄`` and ``C`` coincide, so ``β`` follows in
closed form and ``P = F̄ S̄ = F S`` (the stress across ``n̄1`` vanishes): the response equals the
derivative of Pipkin's relaxed energy, ``W = D0 Y E2²/2`` when wrinkled, ``0`` when slack.  The
material tangent includes the rotation of the tension ray with the strain,
``d(N2⊗N2)/dE = M⊗M / (2 (E2 - E1))``, ``M = N1⊗N2 + N2⊗N1``.
"""

from __future__ import annotations

import attrs
import numpy as np

from tensionfield.physics.constitutive import SLACK, STATE_MEANINGS, TAUT, WRINKLED, symmetric_eigen

# the state codes and the closed-form eigen-decomposition are shared by every wrinkle model
__all__ = ["SLACK", "STATE_MEANINGS", "TAUT", "WRINKLED", "RelaxedResponse", "relaxed_response",
           "smoothed_relaxed", "smoothed_square", "symmetric_eigen"]


@attrs.frozen(eq=False)
class RelaxedResponse:
    """Per point: relaxed second Piola membrane force ``S``, material tangent ``dS/dE``, and the
    wrinkling fields."""

    second_piola: np.ndarray        # (n, 2, 2) membrane force (stress x D0)
    material_tangent: np.ndarray    # (n, 2, 2, 2, 2)
    state: np.ndarray               # (n,) TAUT / WRINKLED / SLACK
    beta1: np.ndarray
    beta2: np.ndarray
    minor_direction: np.ndarray     # N1 (n, 2), reference frame
    major_direction: np.ndarray     # N2: the tension ray
    principal_strain: np.ndarray    # (n, 2): E1, E2
    principal_stress: np.ndarray    # (n, 2): minor, major (stress, per unit volume)
    thickness: np.ndarray           # (n,)
    energy: np.ndarray              # (n,) relaxed energy per reference area
    unrelaxed_second_piola: np.ndarray  # (n, 2, 2) the plain law's S (a force scale)


def _outer(a, b):
    return a[:, :, None] * b[:, None, :]


def smoothed_square(x: np.ndarray, width: float):
    """``φ(x) ≈ ⟨x⟩²`` blended over ``|x| < width`` so that ``φ''`` is continuous, and its
    first two derivatives.

    ``φ'' = 2 h(t)``, ``h = 3t² − 2t³`` the smoothstep of ``t = (x + width)/(2 width)``, so
    ``φ = 0`` for ``x <= −width`` and ``φ = x² + width²/5`` for ``x >= width`` (the constant is
    the blend's: forces only see ``φ'``, which is ``2x`` there).  ``width = 0``: ``⟨x⟩²``.
    """
    if width <= 0.0:
        positive = np.maximum(x, 0.0)
        return positive**2, 2.0 * positive, 2.0 * (x > 0.0)
    t = np.clip((x + width) / (2.0 * width), 0.0, 1.0)
    inside = (t > 0.0) & (t < 1.0)
    above = t >= 1.0
    value = np.where(above, x**2 + 0.2 * width**2,
                     np.where(inside, 8.0 * width**2 * (t**4 / 4 - t**5 / 10), 0.0))
    slope = np.where(above, 2.0 * x, np.where(inside, 4.0 * width * (t**3 - t**4 / 2), 0.0))
    curvature = np.where(above, 2.0, np.where(inside, 2.0 * (3 * t**2 - 2 * t**3), 0.0))
    return value, slope, curvature


def smoothed_relaxed(E: np.ndarray, youngs_modulus: float, poisson_ratio: float,
                     thickness: float, width: float, slack: bool = True):
    """The relaxed energy with its kinks smoothed: ``(W, S, C)`` at Green strains ``E``.

    In principal strains the relaxed SVK energy is exactly
    ``W = ½ D0 Y [⟨E2⟩² + ⟨E1 + ν E2⟩² / (1 − ν²)]`` (taut: both terms, the plane-stress
    energy; wrinkled: the first; slack: neither); ``⟨x⟩²`` is replaced by
    :func:`smoothed_square` of ``width`` (a strain), ``φ(x)``, in the second term and by
    ``φ((1 + ν) x) / (1 + ν)²`` in the first, which makes ``W`` twice continuously
    differentiable across the taut/wrinkled/slack transitions (and at equal principal strains)
    and equal to the exact energy's derivatives outside a band of that width.
    ``slack=False`` (β-continuous): ``E2²`` in the first term.
    ``S = Σ ∂W/∂Ea Na⊗Na`` and ``C = Σ ∂²W/∂Ea∂Eb (Na⊗Na)⊗(Nb⊗Nb)
    + (∂W/∂E2 − ∂W/∂E1)/(2 (E2 − E1)) M⊗M``.
    """
    Y, nu, D0 = float(youngs_modulus), float(poisson_ratio), float(thickness)
    c = 1.0 / (1.0 - nu**2)
    e1, e2, N1, N2 = symmetric_eigen(E)
    q = e1 + nu * e2
    fq, dq, ddq = smoothed_square(q, width)
    if slack:
        # ψ(x) = φ((1 + ν) x) / (1 + ν)²: with it ∂W/∂E1 = ∂W/∂E2 where E1 = E2, so the
        # smoothed energy stays differentiable at equibiaxial strain (a plain φ(E2) would put
        # a kink there, inside the band)
        a = 1.0 + nu
        f2, d2, dd2 = smoothed_square(a * e2, width)
        f2, d2 = f2 / a**2, d2 / a
    else:
        f2, d2, dd2 = e2**2, 2.0 * e2, np.full_like(e2, 2.0)
    k = 0.5 * D0 * Y
    W = k * (f2 + c * fq)
    W1, W2 = k * c * dq, k * (d2 + c * nu * dq)
    W11, W12, W22 = k * c * ddq, k * c * nu * ddq, k * (dd2 + c * nu**2 * ddq)
    P11, P22 = _outer(N1, N1), _outer(N2, N2)
    M = _outer(N1, N2) + _outer(N2, N1)
    gap = e2 - e1
    close = gap <= 1e-12 * np.maximum(np.abs(e2), 1.0)
    spin = np.where(close, W22 - W12, (W2 - W1) / np.where(close, 1.0, gap))
    S = W1[:, None, None] * P11 + W2[:, None, None] * P22
    outer = lambda a, b: np.einsum("nij,nkl->nijkl", a, b)          # noqa: E731
    C = (W11[:, None, None, None, None] * outer(P11, P11)
         + W12[:, None, None, None, None] * (outer(P11, P22) + outer(P22, P11))
         + W22[:, None, None, None, None] * outer(P22, P22)
         + (0.5 * spin)[:, None, None, None, None] * outer(M, M))
    return W, S, C


def neo_hookean_energy(E: np.ndarray, lam: float, mu: float, thickness: float):
    """The neo-Hookean residual energy (``[wrinkling] residual_energy = "neo-hookean"``), with
    stress and tangent, at Green strains ``E``: the compressible neo-Hookean membrane with the
    taut law's small-strain moduli,

        W = D0 [μ/2 (tr C − 2 − 2 ln J) + λ/2 (ln J)²],   C = I + 2E,  J = √det C,
        S = D0 [μ (I − C⁻¹) + λ ln J C⁻¹],
        dS/dE = D0 [λ C⁻¹ ⊗ C⁻¹ + (μ − λ ln J)(C⁻¹_ik C⁻¹_jl + C⁻¹_il C⁻¹_jk)].

    It equals St. Venant–Kirchhoff to second order in E (same energy, stress and tangent at
    rest), but where SVK softens under strong compression (its energy is bounded as a stretch
    goes to zero, its tangent indefinite) this one stiffens and is infinite at J = 0, so the
    solver keeps the iterates from folding (``fold_rule``).  Measured on the
    robustness corpus: with ε = 1e-3 of the SVK energy FEM P2 on the point-loaded sheets 02, 03
    and 11 (slack-extended) and ERKM on 11 did not converge (an indefinite tangent, wrinkled
    points folded to det F ≈ −0.4); with this energy they do.  Its price: where the exact
    solution crushes a zone (J → 0: hub torsion to 60°) the barrier changes the answer by far
    more than ε (there the reactions grew 13-fold), so the solver tries it only after the taut
    share failed.  ``J`` where det C ≤ 0 (round-off only) is clipped to the smallest positive
    float.
    """
    I = np.eye(2)
    C = I + 2.0 * E
    det = np.maximum(C[:, 0, 0] * C[:, 1, 1] - C[:, 0, 1] * C[:, 1, 0], np.finfo(float).tiny)
    log_j = 0.5 * np.log(det)
    inverse = np.stack([np.stack([C[:, 1, 1], -C[:, 0, 1]], -1),
                        np.stack([-C[:, 1, 0], C[:, 0, 0]], -1)], -2) / det[:, None, None]
    D0 = float(thickness)
    W = D0 * (0.5 * mu * (C[:, 0, 0] + C[:, 1, 1] - 2.0 - 2.0 * log_j) + 0.5 * lam * log_j**2)
    S = D0 * (mu * (I - inverse) + (lam * log_j)[:, None, None] * inverse)
    T = D0 * (lam * np.einsum("nij,nkl->nijkl", inverse, inverse)
              + (mu - lam * log_j)[:, None, None, None, None]
              * (np.einsum("nik,njl->nijkl", inverse, inverse)
                 + np.einsum("nil,njk->nijkl", inverse, inverse)))
    return W, S, T


def relaxed_response(E: np.ndarray, youngs_modulus: float, poisson_ratio: float,
                     thickness: float, slack: bool = True, relax: bool = True,
                     regularization: float = 0.0, smoothing: float = 0.0,
                     residual_stiffness: float = 0.0, kinematics: str = "finite",
                     residual_energy: str = "taut") -> RelaxedResponse:
    """Relaxed response at Green strains ``E (n, 2, 2)``.

    ``slack=False`` keeps the wrinkled (uniaxial, ``β2 = 0``) response where the membrane is
    slack (the β-continuous model without its slack extension): the stress along the tension ray
    may then be compressive.  ``relax=False`` returns the plain law with the states only
    classified.  ``regularization`` adds ``ε`` times the taut tangent where the state carries no
    stiffness (slack, and across the wrinkles), leaving the stress unchanged.
    ``residual_stiffness`` ε keeps that fraction of an elastic energy in every state,
    ``W = (1 − ε) W_rel + ε W_res``: ``residual_energy = "taut"`` the taut law itself, and
    ``"neo-hookean"`` under ``finite`` kinematics :func:`neo_hookean_energy` (under ``small`` ones,
    ``E`` the linear strain, the taut law, convex there).
    """
    Y, nu, D0 = float(youngs_modulus), float(poisson_ratio), float(thickness)
    lam = Y * nu / (1.0 - nu**2)
    mu = Y / (2.0 * (1.0 + nu))
    n = len(E)
    I = np.eye(2)
    e1, e2, N1, N2 = symmetric_eigen(E)
    taut = e1 + nu * e2 >= 0.0
    wrinkled = ~taut & (e2 > 0.0)
    is_slack = ~taut & ~wrinkled
    state = np.where(taut, TAUT, np.where(wrinkled, WRINKLED, SLACK)).astype(np.int8)

    trace = E[:, 0, 0] + E[:, 1, 1]
    C_taut = D0 * (lam * np.einsum("ij,kl->ijkl", I, I)
                   + mu * (np.einsum("ik,jl->ijkl", I, I) + np.einsum("il,jk->ijkl", I, I)))
    S_taut = D0 * (lam * trace[:, None, None] * I + 2.0 * mu * E)
    W_taut = 0.5 * np.einsum("nij,nij->n", S_taut, E)

    stretch1, stretch2 = np.sqrt(1.0 + 2.0 * e1), np.sqrt(1.0 + 2.0 * e2)
    P22 = _outer(N2, N2)
    M = _outer(N1, N2) + _outer(N2, N1)
    gap = np.where(e2 - e1 > 0.0, e2 - e1, 1.0)
    S_uni = (D0 * Y * e2)[:, None, None] * P22
    C_uni = D0 * Y * (np.einsum("nij,nkl->nijkl", P22, P22)
                      + (e2 / (2.0 * gap))[:, None, None, None, None]
                      * np.einsum("nij,nkl->nijkl", M, M))
    W_uni = 0.5 * D0 * Y * e2**2

    use_uniaxial = (wrinkled | (is_slack & ~slack)) & relax
    use_zero = is_slack & slack & relax
    if relax and smoothing > 0.0:
        W, S, C = smoothed_relaxed(E, Y, nu, D0, smoothing, slack)
    else:
        S = np.where(use_uniaxial[:, None, None], S_uni, S_taut)
        S = np.where(use_zero[:, None, None], 0.0, S)
        C = np.where(use_uniaxial[:, None, None, None, None], C_uni,
                     np.broadcast_to(C_taut, (n, 2, 2, 2, 2)))
        C = np.where(use_zero[:, None, None, None, None], 0.0, C)
        W = np.where(use_uniaxial, W_uni, np.where(use_zero, 0.0, W_taut))
    if regularization > 0.0:
        soft = (use_uniaxial | use_zero)[:, None, None, None, None]
        C = C + regularization * np.where(soft, C_taut, 0.0)
    if relax and residual_stiffness > 0.0:
        # a fraction ε of an elastic energy kept everywhere, in energy, stress and tangent
        # alike: W = (1 − ε) W_rel + ε W_res (taut points change by ε (W_res − W_taut): zero
        # for the taut share, O(ε |E|³) for the neo-Hookean one)
        eps = float(residual_stiffness)
        if kinematics == "finite" and residual_energy == "neo-hookean":
            W_res, S_res, C_res = neo_hookean_energy(E, lam, mu, D0)
        else:
            W_res, S_res, C_res = W_taut, S_taut, C_taut
        W = (1.0 - eps) * W + eps * W_res
        S = (1.0 - eps) * S + eps * S_res
        C = (1.0 - eps) * C + eps * C_res

    beta1 = np.zeros(n)
    beta2 = np.zeros(n)
    if relax:
        with np.errstate(invalid="ignore"):
            b1_w = np.sqrt(np.maximum(1.0 - 2.0 * nu * e2, 0.0)) / stretch1 - 1.0
        beta1 = np.where(use_uniaxial, b1_w, beta1)
        beta1 = np.where(use_zero, 1.0 / stretch1 - 1.0, beta1)
        beta2 = np.where(use_zero, 1.0 / stretch2 - 1.0, beta2)
    # principal stresses (per unit volume) and thickness of the fictive taut surface
    s_minor = np.einsum("ni,nij,nj->n", N1, S, N1) / D0
    s_major = np.einsum("ni,nij,nj->n", N2, S, N2) / D0
    fictive_trace = np.where(use_uniaxial, (1.0 - nu) * e2, np.where(use_zero, 0.0, trace))
    e33 = -nu / (1.0 - nu) * fictive_trace
    return RelaxedResponse(S, C, state, beta1, beta2, N1, N2, np.stack([e1, e2], -1),
                           np.stack([s_minor, s_major], -1),
                           D0 * np.sqrt(np.maximum(1.0 + 2.0 * e33, 0.0)), W, S_taut)
