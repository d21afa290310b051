"""Tension-field relaxation of any membrane material by the fictive deformation of Roddeman et al.
(1987), solved numerically (PAPER_NOTES §2–3).

It needs nothing of a material but the protocol
(:class:`~tensionfield.physics.material_protocol.MembraneMaterial`), so it lives in the core: a
wrinkle model of any plugin relaxes any registered material with it.

The fictive deformation ``F̄ = (I + β1 n1⊗n1) F`` stretches the membrane across its wrinkles,
``n1`` the unit wrinkle normal in the current configuration.  Then
``C̄ = C + ((1+β1)² − 1) a⊗a`` with ``a = Fᵀ n1``, and ``a ⊥ M``, the reference direction of the
tension ray (``F M ∥ n2``); with ``|F⁻ᵀ a| = 1``, ``a⊗a = (det C / M·CM) M⊥⊗M⊥``.  So, with the
two unknowns ``x = (θ, t)``, ``M = (cos θ, sin θ)``, ``M⊥ = (−sin θ, cos θ)``,

    Ē = E + t Q,   Q = M⊥⊗M⊥,   (1 + β1)² = 1 + 2 t M·CM / det C,

and the fictive stress ``S̄ = S(Ē)`` must carry nothing across the wrinkles: the Cauchy traction
on ``n1`` vanishes, ``F̄ S̄ F̄ᵀ n1 = 0`` ⇔ ``S̄ a = 0``, two equations

    r1 = M⊥·S̄ M⊥ = Q : S̄ = 0,     r2 = M·S̄ M⊥ = ½ K : S̄ = 0,     K = M⊗M⊥ + M⊥⊗M.

Then ``S̄ = s M⊗M`` is uniaxial along the ray (``s = M·S̄ M``), ``F̄ S̄ = F S̄`` (``(I + β1 n1⊗n1)``
leaves ``F M`` alone), so the relaxed second Piola force is ``S̄`` itself and the relaxed energy
``W(Ē)``, stationary in ``x`` (``∂W(Ē)/∂t = r1``, ``∂W(Ē)/∂θ = −2 t r2``: Pipkin's relaxed
energy).  ``t`` (a fictive Green strain across the ray) is in one-to-one correspondence with
``β1 ≥ 0`` at fixed ``C``; solving for it keeps ``∂Ē/∂E = I`` and the equations free of ``F``.

The Jacobian (``P = M⊗M``, ``𝒞̄ = ∂S/∂E`` at ``Ē``; ``∂Q/∂θ = −K``, ``∂K/∂θ = 2 (Q − P)``):

    ∂r1/∂θ = −2 r2 − t Q:𝒞̄:K,        ∂r1/∂t = Q:𝒞̄:Q,
    ∂r2/∂θ = r1 − P:S̄ − ½ t K:𝒞̄:K,   ∂r2/∂t = ½ K:𝒞̄:Q,

and the consistent tangent by implicit differentiation, ``∂Ē/∂x = [−t K, Q]``,
``∂r/∂E = [Q:𝒞̄, ½ K:𝒞̄]``:

    dS/dE = 𝒞̄ − Σ_ab (𝒞̄ : ∂Ē/∂x_a) (∂r/∂x)⁻¹_ab (∂r_b/∂E).

For the isotropic law ``θ`` is the major principal strain direction and ``∂r2/∂θ =
−2 μ H0 (E2 − E1)``: the direction is undetermined at equal principal strains.  Where the
θ-stiffness (the Schur complement ``∂r2/∂θ − ∂r2/∂t ∂r1/∂θ / ∂r1/∂t``) vanishes to
``direction_tolerance`` relative to the stresses, the ray is kept at its start (the major
principal direction of the unrelaxed stress), only ``r1 = 0`` is solved and the tangent omits
the ray's rotation (it is unbounded there); those points are flagged ``direction_fixed``.

States (Table 1, undeformed taut), for any material: taut where the minor principal stress of
the plain law is ``>= 0``; otherwise slack where the major principal strain is ``<= 0`` (then
``F̄`` is a rotation: ``(1 + βa) λa = 1``, ``S = 0``); otherwise wrinkled.  For an anisotropic
law these mixed criteria need not agree with the existence of a tension field; a wrinkled
point where the Newton finds none (``β1 < 0`` or no tension along the ray) is reported.

Solution: one batched Newton over all relaxed points at once, started from the best of the
principal directions and a grid of angles under the quadratic model of the relaxed energy
(:func:`_start_angle`; a far better start than the principal directions for a strongly
orthotropic law), with the turn of the ray limited and the step halved until ``|r|`` decreases;
a trial that does not decrease it gets ``t`` re-solved from ``r1 = 0`` at its angle first
(where the ray is nearly undetermined the curve ``r1 = 0`` bends sharply and the linear step
leaves it).  Measured over 36 000 random F (|F − I| up to ~1.5, det F > 0.1): 2–6 iterations
for orthotropic SVK up to E1/E2 = 100, up to 17 for the incompressible
membrane law at 10× contractions (the
fictive strain ``t`` grows geometrically from its linear estimate there).  The ray is
accurate to about ``tolerance`` over the relative θ-stiffness, as an eigenvector is to ``eps``
over the relative gap of its eigenvalues.  Each iteration evaluates
the material on the points still active, in numpy; a compiled (numba) kernel fusing the
material, the residual and the 2×2 solve would remove the temporaries of the ``(m, 2, 2, 2, 2)``
contractions, but it is material-specific and not worth it now: ~1e5 points/s (36 000 points
in 0.2–0.5 s for SVK, 0.7–0.9 s for the incompressible law).
"""

from __future__ import annotations

import attrs
import numpy as np

from .constitutive import IDENTITY, SLACK, TAUT, WRINKLED, symmetric_eigen
from .material_protocol import MembraneMaterial


__all__ = ["SLACK", "TAUT", "WRINKLED", "RelaxationError", "RelaxationResult", "classify_states",
           "numerical_relaxation", "unrelaxed_response"]

_TINY = 1e-300


class RelaxationError(ArithmeticError):
    """The batched Newton did not find an admissible tension field at some points."""


@attrs.frozen(eq=False)
class RelaxationResult:
    """Per point: the relaxed response and the wrinkling fields (the fields of
    closed-form relaxation of a wrinkle model, plus the solver's report).

    ``minor_direction``/``major_direction`` (reference frame) are the principal directions of
    the stress where taut, ``M⊥``/``M`` (the tension ray) where relaxed to uniaxial, and the
    principal strain directions where slack.  ``principal_stress`` is per unit reference volume
    (``S / H0``): the eigenvalues where taut, ``(M⊥·S M⊥, M·S M)`` where uniaxial, zero where
    slack.  ``thickness`` is that of the fictive taut surface (the material's at ``Ē``).
    """

    second_piola: np.ndarray        # (n, 2, 2) relaxed membrane force
    material_tangent: np.ndarray    # (n, 2, 2, 2, 2) dS/dE
    state: np.ndarray               # (n,) int8 TAUT / WRINKLED / SLACK
    beta1: np.ndarray               # (n,)
    beta2: np.ndarray               # (n,)
    minor_direction: np.ndarray     # (n, 2)
    major_direction: np.ndarray     # (n, 2) the tension ray M where wrinkled
    principal_strain: np.ndarray    # (n, 2) E1 <= E2
    principal_stress: np.ndarray    # (n, 2)
    thickness: np.ndarray           # (n,)
    energy: np.ndarray              # (n,) relaxed energy per reference area
    unrelaxed_second_piola: np.ndarray  # (n, 2, 2)
    converged: np.ndarray           # (n,) bool; True where no Newton was needed
    iterations: np.ndarray          # (n,) Newton iterations
    direction_fixed: np.ndarray     # (n,) bool: ray undetermined, kept at its start


def classify_states(green_strain: np.ndarray, unrelaxed_second_piola: np.ndarray) -> np.ndarray:
    """Table 1 states: taut (minor principal stress ``>= 0``), else slack (major principal
    strain ``<= 0``), else wrinkled; the sign of a principal stress is that of ``S``'s
    eigenvalue whatever the stress measure (``σ = F S Fᵀ / J`` is congruent to ``S``)."""
    minor_stress = symmetric_eigen(unrelaxed_second_piola)[0]
    major_strain = symmetric_eigen(green_strain)[1]
    taut = minor_stress >= 0.0
    return np.where(taut, TAUT, np.where(major_strain > 0.0, WRINKLED, SLACK)).astype(np.int8)


def _contract(A, C, B):
    """``A_IJ C_IJKL B_KL`` per point."""
    return np.einsum("nIJ,nIJKL,nKL->n", A, C, B, optimize=True)


def _frames(theta):
    M = np.stack([np.cos(theta), np.sin(theta)], -1)
    Mp = np.stack([-np.sin(theta), np.cos(theta)], -1)
    outer = lambda a, b: a[:, :, None] * b[:, None, :]
    return M, Mp, outer(M, M), outer(Mp, Mp), outer(M, Mp) + outer(Mp, M)


def _system(material, E, theta, t):
    """Residuals ``r (m, 2)``, Jacobian ``∂r/∂(θ, t) (m, 2, 2)`` and what the tangent needs."""
    M, Mp, P, Q, K = _frames(theta)
    law = material.response(E + t[:, None, None] * Q)
    S, C = law.second_piola, law.material_tangent
    r1 = np.einsum("nIJ,nIJ->n", Q, S)
    r2 = 0.5 * np.einsum("nIJ,nIJ->n", K, S)
    J = np.empty((len(t), 2, 2))
    J[:, 0, 0] = -2.0 * r2 - t * _contract(Q, C, K)
    J[:, 0, 1] = _contract(Q, C, Q)
    J[:, 1, 0] = r1 - np.einsum("nIJ,nIJ->n", P, S) - 0.5 * t * _contract(K, C, K)
    J[:, 1, 1] = 0.5 * _contract(K, C, Q)
    schur = J[:, 1, 0] - J[:, 1, 1] * J[:, 0, 0] / np.where(J[:, 0, 1] != 0, J[:, 0, 1], _TINY)
    schur_scale = np.linalg.norm(S, axis=(1, 2)) + np.abs(t * J[:, 0, 1]) + _TINY
    return np.stack([r1, r2], -1), J, schur / schur_scale, law, (P, Q, K, M, Mp)


def _uniaxial_estimate(theta, S, C):
    """``t`` from ``r1(θ, t) = 0`` linearised at ``t = 0``, clipped at 0:
    ``⟨−Q:S⟩ / Q:𝒞:Q`` (exact for St. Venant–Kirchhoff); broadcasts over trailing angles."""
    Mp = np.stack([-np.sin(theta), np.cos(theta)], -1)
    across = np.einsum("n...I,nIJ,n...J->n...", Mp, S, Mp)
    stiffness = np.einsum("n...I,n...J,nIJKL,n...K,n...L->n...", Mp, Mp, C, Mp, Mp,
                          optimize=True)
    return np.maximum(-across, 0.0) / np.maximum(stiffness, _TINY)


def _start_angle(E, S, C, candidates: int = 36):
    """The start ray angle: of the major principal directions of the strain and the plain
    stress and ``candidates`` angles in ``[0, π)``, the one that minimises the quadratic model
    of the relaxed energy ``Φ(θ) = min_(t>=0) W(E + t Q(θ)) ≈ W(E) − ⟨−Q:S⟩² / (2 Q:𝒞:Q)`` (exact
    for St. Venant–Kirchhoff up to the grid).  Uses only the plain response at ``E``; for a
    strongly orthotropic law the ray may be far from both principal directions.
    """
    stress_angle = 0.5 * np.arctan2(2.0 * S[:, 0, 1], S[:, 0, 0] - S[:, 1, 1])
    strain_angle = 0.5 * np.arctan2(2.0 * E[:, 0, 1], E[:, 0, 0] - E[:, 1, 1])
    grid = np.broadcast_to(np.linspace(0.0, np.pi, candidates, endpoint=False),
                           (len(E), candidates))
    angles = np.concatenate([strain_angle[:, None], stress_angle[:, None], grid], axis=1)
    Mp = np.stack([-np.sin(angles), np.cos(angles)], -1)
    across = np.einsum("nkI,nIJ,nkJ->nk", Mp, S, Mp)
    drop = np.maximum(-across, 0.0) * _uniaxial_estimate(angles, S, C)
    # the first candidate within round-off of the best: the principal directions win ties,
    # the strain's first (it is exact data: in a nearly equibiaxial state, where every
    # direction is nearly a ray, the stress's is round-off)
    best = drop.max(axis=1, keepdims=True)
    return angles[np.arange(len(E)), np.argmax(drop >= best * (1.0 - 1e-10), axis=1)]


def _newton_step(r, J, fixed):
    """``−J⁻¹ r``; at fixed-direction points ``(0, −r1 / ∂r1/∂t)``."""
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    safe = np.where(fixed | (det == 0.0), 1.0, det)
    d_theta = -(J[:, 1, 1] * r[:, 0] - J[:, 0, 1] * r[:, 1]) / safe
    d_t = -(-J[:, 1, 0] * r[:, 0] + J[:, 0, 0] * r[:, 1]) / safe
    one_d = -r[:, 0] / np.where(J[:, 0, 1] != 0.0, J[:, 0, 1], _TINY)
    return np.where(fixed, 0.0, d_theta), np.where(fixed, one_d, d_t)


def _trial(material, E, C, det_C, theta, t, fallback_t, target):
    """Evaluate a trial ``(θ, t)``: ``(r, J, θ-stiffness, admissible, decreased)``, where
    admissible means ``C̄`` positive definite (``1 + 2 t M·CM / det C > 0``; otherwise the
    system is evaluated at ``fallback_t``) and decreased ``|r| < target``."""
    cos, sin = np.cos(theta), np.sin(theta)
    ray_stretch = (cos * (C[:, 0, 0] * cos + C[:, 0, 1] * sin)
                   + sin * (C[:, 1, 0] * cos + C[:, 1, 1] * sin))
    admissible = 1.0 + 2.0 * t * ray_stretch / det_C > 0.0
    with np.errstate(all="ignore"):
        r, J, schur, _, _ = _system(material, E, theta, np.where(admissible, t, fallback_t))
    ok = admissible & np.all(np.isfinite(J.reshape(-1, 4)), axis=1) & (
        np.linalg.norm(r, axis=1) < target)
    return r, J, schur, admissible, ok


def _solve(material, E, theta, t, scale, tolerance, direction_tolerance, max_iterations,
           max_turn=np.pi / 8, halvings=12):
    """Batched, safeguarded Newton on ``r(θ, t) = 0`` over all points at once.

    The step turns the ray by at most ``max_turn`` and is halved until ``|r|`` decreases and
    ``C̄ = C + 2 t Q`` stays positive definite (``1 + 2 t M·CM / det C > 0``).
    """
    m = len(t)
    C = IDENTITY + 2.0 * E
    det_C = np.linalg.det(C)
    converged = np.zeros(m, bool)
    iterations = np.zeros(m, int)
    r, J, schur, _, _ = _system(material, E, theta, t)
    active = np.arange(m)
    for _ in range(max_iterations):
        norm = np.linalg.norm(r, axis=1)
        done = norm <= tolerance * scale[active]
        converged[active[done]] = True
        keep = ~done
        active, r, J, schur = active[keep], r[keep], J[keep], schur[keep]
        if not len(active):
            break
        iterations[active] += 1
        fixed = np.abs(schur) <= direction_tolerance
        d_theta, d_t = _newton_step(r, J, fixed)
        shrink = np.minimum(1.0, max_turn / np.maximum(np.abs(d_theta), _TINY))
        d_theta, d_t = d_theta * shrink, d_t * shrink
        alpha = np.ones(len(active))
        trial = np.arange(len(active))
        new_r, new_J, new_schur = r.copy(), J.copy(), schur.copy()
        for _ in range(halvings + 1):
            i = active[trial]
            th = theta[i] + alpha[trial] * d_theta[trial]
            tt = t[i] + alpha[trial] * d_t[trial]
            target = (1.0 - 1e-4 * alpha[trial]) * np.linalg.norm(r[trial], axis=1)
            rr, jj, ss, admissible, ok = _trial(material, E[i], C[i], det_C[i], th, tt, t[i],
                                                target)
            # second chance at the same angle: t re-solved from r1 = 0 (the step follows the
            # curve r1 = 0 only to first order, which fails where the ray is nearly undetermined)
            redo = np.flatnonzero(~ok & admissible)
            if len(redo):
                tc = tt[redo] - rr[redo, 0] / np.where(jj[redo, 0, 1] != 0, jj[redo, 0, 1], _TINY)
                rc, jc, sc, _, okc = _trial(material, E[i[redo]], C[i[redo]], det_C[i[redo]],
                                            th[redo], tc, tt[redo], target[redo])
                better = redo[okc]
                tt[better], rr[better], jj[better], ss[better] = tc[okc], rc[okc], jc[okc], \
                    sc[okc]
                ok[better] = True
            last = alpha[trial] <= 2.0**-halvings
            accept = ok | (last & admissible)
            a = trial[accept]
            theta[active[a]], t[active[a]] = th[accept], tt[accept]
            new_r[a], new_J[a], new_schur[a] = rr[accept], jj[accept], ss[accept]
            trial = trial[~accept & ~last]
            if not len(trial):
                break
            alpha[trial] *= 0.5
        r, J, schur = new_r, new_J, new_schur
    else:
        norm = np.linalg.norm(r, axis=1)
        converged[active[norm <= tolerance * scale[active]]] = True
    r, J, schur, law, frames = _system(material, E, theta, t)
    return theta, t, converged, iterations, r, J, np.abs(schur) <= direction_tolerance, \
        law, frames


def _relaxed_tangent(law, frames, t, J, fixed):
    """``dS/dE = 𝒞̄ − (𝒞̄:∂Ē/∂x) (∂r/∂x)⁻¹ ∂r/∂E`` (1-D where the direction is fixed)."""
    _, Q, K, _, _ = frames
    C = law.material_tangent
    CQ = np.einsum("nIJKL,nKL->nIJ", C, Q)
    CK = np.einsum("nIJKL,nKL->nIJ", C, K)
    dS = np.stack([-t[:, None, None] * CK, CQ], 1)                       # (m, 2: θ t, 2, 2)
    dr = np.stack([np.einsum("nIJ,nIJKL->nKL", Q, C),
                   0.5 * np.einsum("nIJ,nIJKL->nKL", K, C)], 1)          # (m, 2: r1 r2, 2, 2)
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    inverse = np.stack([np.stack([J[:, 1, 1], -J[:, 0, 1]], -1),
                        np.stack([-J[:, 1, 0], J[:, 0, 0]], -1)], -2)
    inverse = inverse / np.where(fixed | (det == 0.0), 1.0, det)[:, None, None]
    one_d = np.zeros_like(J)
    one_d[:, 1, 0] = 1.0 / np.where(J[:, 0, 1] != 0.0, J[:, 0, 1], _TINY)
    inverse = np.where(fixed[:, None, None], one_d, inverse)
    return C - np.einsum("naIJ,nab,nbKL->nIJKL", dS, inverse, dr, optimize=True)


def numerical_relaxation(material: MembraneMaterial, green_strain: np.ndarray, *,
                         slack: bool = True, tolerance: float = 1e-13,
                         direction_tolerance: float = 1e-10, max_iterations: int = 40,
                         on_failure: str = "raise",
                         initial_ray_angle: np.ndarray | None = None) -> RelaxationResult:
    """Relaxed response of ``material`` at Green strains ``E (n, 2, 2)``.

    Parameters
    ----------
    material : anything with ``thickness`` and a vectorised ``response(E)``
        (:class:`~tensionfield.physics.material_protocol.MembraneMaterial`)
    slack : True: slack points carry nothing (``β2 > 0``, the slack extension); False: the
        β-continuous relaxation without its slack extension, slack points keep the uniaxial
        fictive state (``β2 = 0``), whose stress along the ray may be compressive
    tolerance : Newton stops where ``|r| <= tolerance |S(E)|``
    direction_tolerance : relative θ-stiffness below which the ray direction counts as
        undetermined (see the module docstring)
    on_failure : ``"raise"`` a :class:`RelaxationError` where the Newton does not converge or
        ends on an inadmissible root (``β1 < 0``, or no tension along the ray at a wrinkled
        point); ``"flag"`` returns with ``converged`` False there
    initial_ray_angle : (n,) optional start for the reference ray angle ``θ`` (a warm start,
        e.g. the previous global iteration's ray); by default the major principal direction
        of the plain stress
    """
    if on_failure not in ("raise", "flag"):
        raise ValueError(f"on_failure must be 'raise' or 'flag', got {on_failure!r}")
    E = np.asarray(green_strain, dtype=float)
    n = len(E)
    H0 = float(material.thickness)
    plain = material.response(E)
    S0 = plain.second_piola
    state = classify_states(E, S0)
    e1, e2, N1, N2 = symmetric_eigen(E)
    s1, s2, sN1, sN2 = symmetric_eigen(S0)

    S = S0.copy()
    C = np.array(plain.material_tangent, copy=True)
    W = plain.energy.copy()
    thickness = plain.thickness.copy()
    beta1, beta2 = np.zeros(n), np.zeros(n)
    minor, major = sN1.copy(), sN2.copy()
    principal_stress = np.stack([s1, s2], -1) / H0
    converged = np.ones(n, bool)
    iterations = np.zeros(n, int)
    fixed_direction = np.zeros(n, bool)

    zero = (state == SLACK) & slack
    S[zero], C[zero], W[zero], thickness[zero] = 0.0, 0.0, 0.0, H0
    beta1[zero] = 1.0 / np.sqrt(1.0 + 2.0 * e1[zero]) - 1.0
    beta2[zero] = 1.0 / np.sqrt(1.0 + 2.0 * e2[zero]) - 1.0
    minor[zero], major[zero], principal_stress[zero] = N1[zero], N2[zero], 0.0

    uni = np.flatnonzero((state == WRINKLED) | ((state == SLACK) & ~slack))
    if len(uni):
        Eu, Su = E[uni], S0[uni]
        if initial_ray_angle is None:
            theta = _start_angle(Eu, Su, np.asarray(plain.material_tangent)[uni])
        else:
            theta = np.asarray(initial_ray_angle, dtype=float)[uni].copy()
        t = _uniaxial_estimate(theta, Su, np.asarray(plain.material_tangent)[uni])
        theta, t, ok, its, r, J, fixed, law, frames = _solve(
            material, Eu, theta, t, np.linalg.norm(Su, axis=(1, 2)) + _TINY, tolerance,
            direction_tolerance, max_iterations)
        P, _, _, M, Mp = frames
        along = np.einsum("nIJ,nIJ->n", P, law.second_piola)
        ray_stretch = np.einsum("ni,nij,nj->n", M, IDENTITY + 2.0 * Eu, M)
        det_C = np.linalg.det(IDENTITY + 2.0 * Eu)
        beta1_u = np.sqrt(1.0 + 2.0 * t * ray_stretch / det_C) - 1.0
        strain_scale = np.linalg.norm(Eu, axis=(1, 2)) + _TINY
        wrinkled = state[uni] == WRINKLED
        ok &= (t >= -1e3 * tolerance * strain_scale) & ~(wrinkled & (along <= 0.0))
        S[uni], W[uni], thickness[uni] = law.second_piola, law.energy, law.thickness
        C[uni] = _relaxed_tangent(law, frames, t, J, fixed)
        beta1[uni], minor[uni], major[uni] = beta1_u, Mp, M
        principal_stress[uni] = np.stack([r[:, 0], along], -1) / H0
        converged[uni], iterations[uni], fixed_direction[uni] = ok, its, fixed
        if on_failure == "raise" and not ok.all():
            bad = uni[~ok]
            raise RelaxationError(
                f"the tension-field relaxation of {getattr(material, 'name', material)!r} "
                f"found no admissible tension field at {len(bad)} of {len(uni)} relaxed points "
                f"(first: point {bad[0]}, relative residual "
                f"{np.linalg.norm(r[~ok][0]) / (np.linalg.norm(S0[bad[0]]) + _TINY):.2e}, "
                f"beta1 {beta1_u[~ok][0]:.3e}); pass on_failure='flag' to inspect them")
    return RelaxationResult(S, C, state, beta1, beta2, minor, major, np.stack([e1, e2], -1),
                            principal_stress, thickness, W, S0, converged, iterations,
                            fixed_direction)


def unrelaxed_response(material: MembraneMaterial, green_strain: np.ndarray) -> RelaxationResult:
    """The plain response of ``material`` at ``E (n, 2, 2)`` with the states only classified
    (compression allowed), in the fields of :func:`numerical_relaxation`: ``β1 = β2 = 0``, the
    directions and principal values those of the stress."""
    E = np.asarray(green_strain, dtype=float)
    n = len(E)
    plain = material.response(E)
    S = plain.second_piola
    e1, e2, _, _ = symmetric_eigen(E)
    s1, s2, sN1, sN2 = symmetric_eigen(S)
    return RelaxationResult(S, plain.material_tangent, classify_states(E, S), np.zeros(n),
                            np.zeros(n), sN1, sN2, np.stack([e1, e2], -1),
                            np.stack([s1, s2], -1) / float(material.thickness),
                            np.asarray(plain.thickness, float), plain.energy, S,
                            np.ones(n, bool), np.zeros(n, int), np.zeros(n, bool))
