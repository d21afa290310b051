"""Spatial membranes: a plane model evaluated for a 3 × 2 deformation gradient.

Over a plane reference (``Z = 0``) with a displacement of three components, the deformation
gradient ``F = I₃₂ + H`` (``I₃₂`` the first two columns of the identity, ``H = ∂u/∂X`` of shape
``(n, 3, 2)``) is 3 × 2, and ``C = FᵀF`` stays 2 × 2.  Every membrane model here depends on
``F`` through ``C`` alone (frame indifference), so it is reused unchanged: with the QR
factorisation ``F = Q R`` (``Q`` 3 × 2 with orthonormal columns, ``R`` 2 × 2 upper triangular
with a positive diagonal, ``RᵀR = C``) the model is evaluated at the plane gradient
``H̃ = R − I`` and

* the membrane force is ``P = Q P̃`` (3 × 2);
* the tangent follows from the plane one ``Ã_aJbL = δ_ab S_JL + R_aI ℂ_IJKL R_bK``
  (``S = R⁻¹ P̃``, ``ℂ`` the material tangent) and ``A_iJkL = δ_ik S_JL + F_iI ℂ_IJKL F_kK``:
  as ``F_iI = Q_ia R_aI``, ``A_iJkL = Q_ia Ã_aJbL Q_kb + n_i n_k S_JL`` with ``n = q₁ × q₂``
  the unit normal of the deformed surface (the part of ``δ_ik`` that ``Q Qᵀ`` leaves);
* the cell coupling of a cell-wise relaxation keeps its moduli (functions of ``C``) and takes
  the spatial ``F`` in its strain map ``δE = sym(Fᵀ δH)``;
* every output field (stresses and strains as 2 × 2 reference quantities, states, ray angles
  in the reference plane, thickness) is that of the plane state, unchanged.

``R − I`` is formed from ``H`` without forming ``F`` (Gram–Schmidt on the two columns with
``r₁₁ − 1 = (2h₁₁ + |h₁|²)/(r₁₁ + 1)`` and alike), so the strain keeps the accuracy of
:func:`~tensionfield.physics.constitutive.strain_of_gradient` at small strain.

Folding: ``det F`` has no meaning for a 3 × 2 ``F``; ``J = r₁₁ r₂₂ = √det C`` is positive
wherever the two columns are independent, and a membrane turned over (the 2-D fold) is a
rigid rotation in space.  The spatial model therefore reports ``fold_rule = "anywhere"``: no
point is inadmissible by its orientation.  Where the columns are parallel (``r₂₂ = 0``: a
membrane crushed to a line) the second column of ``Q`` is any unit vector normal to the
first.

Only ``finite`` kinematics: the small-strain law is not frame indifferent.

A curved reference (:mod:`tensionfield.problem.surfaces`) has at each point an orthonormal
tangent frame ``T`` (3 × 2) and normal ``n``, and ``H = ∂u/∂ξ`` in the frame's coordinates, so
``F = T + H``.  With the orthogonal basis ``B = [T, n]`` (3 × 3), ``BᵀF = I₃₂ + BᵀH``: the
reduction above applies unchanged to the local gradient ``H̃ = BᵀH`` (:func:`local_gradient`,
formed from ``H`` itself, so that ``R − I`` keeps its accuracy at small strain: no ``T + H`` is
formed and subtracted), and its membrane force and tangent turn back by ``P = B P̃``,
``A_iJkL = B_ia Ã_aJbL B_kb`` (:func:`global_force`, :func:`global_tangent`).  A plane reference
is ``B = I``.  The assembler does the turning (:class:`tensionfield.physics.assembly.Assembler`
with shape functions that carry frames): the models see ``H̃`` only, and every output field is a
component in the local frame ``(T₁, T₂)``.
"""

from __future__ import annotations

import attrs
import numpy as np

from .constitutive import ConstitutiveModel, MaterialResponse, WrappedModel

#: the first two columns of the 3 × 3 identity: ``F = PLANE + H`` over a plane reference
PLANE = np.eye(3, 2)


def stretch_factor(displacement_gradient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, R − I)`` of ``F = I₃₂ + H`` for ``H`` of shape ``(n, 3, 2)``: ``Q (n, 3, 2)``
    with orthonormal columns, ``R (n, 2, 2)`` upper triangular with a positive diagonal.

    >>> H = np.zeros((1, 3, 2)); H[0, 2, 0] = 1.0          # the first column turned up 45°
    >>> Q, Rm = stretch_factor(H)
    >>> (Rm[0] + np.eye(2)).round(12).tolist(), Q[0, :, 0].round(12).tolist()
    ([[1.414213562373, 0.0], [0.0, 1.0]], [0.707106781187, 0.0, 0.707106781187])
    """
    H = np.asarray(displacement_gradient, dtype=float)
    h1, h2 = H[:, :, 0], H[:, :, 1]
    f1, f2 = PLANE[:, 0] + h1, PLANE[:, 1] + h2
    a = 2.0 * h1[:, 0] + np.einsum("ni,ni->n", h1, h1)          # |f1|² − 1
    r11 = np.sqrt(np.maximum(1.0 + a, 0.0))
    r11_1 = a / (r11 + 1.0)
    tiny = np.finfo(float).tiny
    q1 = f1 / np.maximum(r11, tiny)[:, None]
    dot = h2[:, 0] + h1[:, 1] + np.einsum("ni,ni->n", h1, h2)   # f1·f2
    r12 = dot / np.maximum(r11, tiny)
    b = 2.0 * h2[:, 1] + np.einsum("ni,ni->n", h2, h2) - r12**2  # |f2|² − r12² − 1
    r22 = np.sqrt(np.maximum(1.0 + b, 0.0))
    r22_1 = np.where(1.0 + b > 0.0, b / (r22 + 1.0), -1.0)
    rest = f2 - r12[:, None] * q1
    with np.errstate(over="ignore", invalid="ignore"):
        q2 = rest / np.maximum(r22, tiny)[:, None]
    parallel = r22 <= 1e-14 * np.maximum(np.linalg.norm(f2, axis=1), tiny)
    if parallel.any():
        # any unit vector normal to q1: e3 × q1, or e1 × q1 where q1 is along e3
        other = np.where(np.abs(q1[parallel, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
        normal = np.cross(other, q1[parallel])
        q2[parallel] = normal / np.linalg.norm(normal, axis=1)[:, None]
    Q = np.stack([q1, q2], axis=-1)
    R_I = np.zeros((len(H), 2, 2))
    R_I[:, 0, 0], R_I[:, 0, 1], R_I[:, 1, 1] = r11_1, r12, r22_1
    return Q, R_I


def local_gradient(frames: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``H̃ = BᵀH`` ``(n, 3, 2)``: the displacement gradient in the local bases ``B = [T, n]``
    ``(n, 3, 3)`` of a curved reference (``F = B (I₃₂ + H̃)``)."""
    return np.einsum("nia,niJ->naJ", frames, H)


def global_force(frames: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``P = B P̃`` ``(n, 3, 2)``: a membrane force of local components turned to global ones."""
    return np.einsum("nia,naJ->niJ", frames, P)


def global_tangent(frames: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``A_iJkL = B_ia Ã_aJbL B_kb`` ``(n, 3, 2, 3, 2)``: a tangent of local components turned
    to global ones."""
    return np.einsum("nia,naJbL,nkb->niJkL", frames, A, frames, optimize=True)


def unit_normal(Q: np.ndarray) -> np.ndarray:
    """``n = q₁ × q₂`` ``(n, 3)``: the unit normal of the deformed surface."""
    return np.cross(Q[:, :, 0], Q[:, :, 1])


def spatial_response(plane: MaterialResponse, Q: np.ndarray, R_I: np.ndarray,
                     H: np.ndarray) -> MaterialResponse:
    """The spatial response of a plane one evaluated at ``R − I`` (see the module note)."""
    P_plane = plane.membrane_force
    R = R_I + np.eye(2)
    # S = R⁻¹ P̃ (R upper triangular)
    r11, r12, r22 = R[:, 0, 0], R[:, 0, 1], R[:, 1, 1]
    S = np.empty_like(P_plane)
    with np.errstate(divide="ignore", invalid="ignore"):   # a crushed point: S is undefined
        S[:, 1] = P_plane[:, 1] / r22[:, None]
        S[:, 0] = (P_plane[:, 0] - r12[:, None] * S[:, 1]) / r11[:, None]
    normal = unit_normal(Q)
    P = np.einsum("nia,naJ->niJ", Q, P_plane)
    A = (np.einsum("nia,naJbL,nkb->niJkL", Q, plane.tangent, Q, optimize=True)
         + np.einsum("ni,nk,nJL->niJkL", normal, normal, S))
    reference = (None if plane.reference_force is None
                 else np.einsum("nia,naJ->niJ", Q, plane.reference_force))
    cell = plane.cell_tangent
    if cell is not None:
        cell = attrs.evolve(cell, deformation_gradient=PLANE + H)
    return attrs.evolve(plane, membrane_force=P, tangent=A, reference_force=reference,
                        cell_tangent=cell)


class SpatialModel(WrappedModel):
    """A plane model (``H`` of shape ``(n, 2, 2)``) as a model of spatial displacement
    gradients ``(n, 3, 2)``: ``P (n, 3, 2)``, ``A (n, 3, 2, 3, 2)``.  Every other member
    (smoothing, residual stiffness, ...) is the plane model's."""

    fold_rule = "anywhere"

    def __init__(self, plane: ConstitutiveModel):
        if plane.kinematics != "finite":
            raise ValueError("a spatial membrane needs finite kinematics (the small-strain "
                             "law is not frame indifferent): set [analysis] kinematics = "
                             "\"finite\"")
        super().__init__(plane)

    @property
    def plane(self) -> ConstitutiveModel:
        """The plane model turned into space."""
        return self.inner

    def evaluate(self, displacement_gradient, state=None, cells=None, weights=None):
        H = np.asarray(displacement_gradient, dtype=float)
        Q, R_I = stretch_factor(H)
        plane = self.plane.evaluate(R_I, state, cells, weights)
        return spatial_response(plane, Q, R_I, H)

    def strain(self, displacement_gradient):
        return self.plane.strain(stretch_factor(displacement_gradient)[1])

    def energy_density(self, displacement_gradient, cells=None, weights=None):
        return self.plane.energy_density(stretch_factor(displacement_gradient)[1], cells,
                                         weights)


def spatial_model(model: ConstitutiveModel, dimension: int) -> ConstitutiveModel:
    """``model`` for displacements of ``dimension`` components (2: itself)."""
    return model if dimension == 2 else SpatialModel(model)
