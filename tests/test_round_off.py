"""The residual's round-off floor is the textbook bound, not a constant.

Newton stops where the residual can shrink no further in floating point: at the round-off of
the computed internal force.  That floor is ``γ_m`` (Higham 2002, Lemma 3.1: ``γ_m = m u /
(1 − m u)``, ``u`` the unit round-off, ``m`` the terms summed) times the sizes of the terms,
``‖ |Bᵀ| w (|P| + |A| : |B| |d|) ‖``: the points' terms of ``Bᵀ w P``, and the round-off of
``H = B d`` carried through the tangent ``A``.  The second term is what a rigid motion far larger
than the deformation makes large (``|B||d| ≫ |H|``); a floor without it, or at a fixed multiple
of ``eps``, stops a linear problem with such a motion short of convergence.
"""

from __future__ import annotations

import numpy as np
import pytest

from tensionfield.problem.config import load_config
from tensionfield.solution.equilibrium import EPS, LAW_OPERATIONS, gamma
from tensionfield.solution.solver import build_problem, solve

from test_scale_invariance import BASES, NU, membrane


def test_gamma_is_highams_bound():
    u = EPS / 2
    for m in (1, 10, 1000, 10**6):
        assert gamma(m) == pytest.approx(m * u / (1 - m * u), rel=1e-15)
        assert m * u <= gamma(m) <= 1.01 * m * u
    assert gamma(int(2 / EPS)) == np.inf


def translated_patch(basis: str, translation: float, strain: float = 1e-6,
                     spacing: float = 0.25) -> dict:
    """The linear patch stretched by ``strain`` with both ends moved: the left one by
    ``translation`` times ε (the sheet is 2 long), the right one by that plus the
    stretch.  The answer is that rigid translation plus ``ε (x, −ν y)``."""
    raw = membrane("linear-displacement", strain=strain, approximant=BASES[basis],
                   spacing=spacing)
    shift = translation * strain
    raw["boundary"] = {"fixed": [{"on": {"edge": "bottom"}, "components": ["y"]}],
                       "displacement": [
        {"on": {"edge": "left"}, "value": [shift, 0.0], "components": ["x"]},
        {"on": {"edge": "right"}, "value": [shift + 2.0 * strain, 0.0], "components": ["x"]}]}
    return raw


@pytest.mark.parametrize("basis", ("P1", "MLS"))
def test_the_floor_bounds_the_round_off_of_the_internal_force(basis):
    """The float64 internal force of a state with a large rigid translation, against the same
    sums in extended precision (``np.longdouble``) of the same inputs (``B``, ``w``, the
    tangent, ``d``): the difference lies within ``γ_m`` times the terms' sizes, and the bound is
    not vacuous (within a factor 1e5 of the difference: a worst case, it exceeds the typical
    round-off by about √m and more where the absolute values do not cancel, and below the terms' sizes alone)."""
    if np.finfo(np.longdouble).eps >= EPS:
        pytest.skip("np.longdouble is no wider than float64 on this platform")
    # a spacing whose shape-function gradients are not powers of two (with 0.25, P1's are
    # ±4 and every product and difference is exact)
    problem = build_problem(load_config(translated_patch(basis, 1e6, spacing=0.23)))
    assembler = problem.assembler
    rng = np.random.default_rng(7)
    nodes = problem.discretisation.nodes
    d = np.column_stack([1.0 + 1e-6 * nodes[:, 0] + 1e-7 * rng.standard_normal(len(nodes)),
                         -1e-6 * NU * nodes[:, 1]])
    d = d.reshape(-1)           # any coefficients are a state: a translation of 1, a stretch
    H = assembler.displacement_gradient(d)
    response = problem.model.evaluate(H, cells=problem.rule.cells,
                                      weights=problem.rule.weights)
    computed = assembler.internal_force(response.membrane_force)
    # the same operations in extended precision, from the same float64 inputs
    Bt = assembler.gradient_operator_t.toarray().astype(np.longdouble)
    A = response.tangent.astype(np.longdouble)
    H_exact = (Bt.T @ d.astype(np.longdouble)).reshape(-1, 2, 2)
    P_exact = np.einsum("nijkl,nkl->nij", A, H_exact)
    w = problem.rule.weights.astype(np.longdouble)
    exact = Bt @ (P_exact * w[:, None, None]).reshape(-1)
    error = float(np.linalg.norm((computed - exact).astype(float)))
    terms = assembler.force_round_off(response.membrane_force, response.tangent,
                                      assembler.spread(d))
    bound = gamma(assembler.summands + LAW_OPERATIONS) * terms
    print(f"{basis}: round-off {error:.2e}, bound {bound:.2e}")
    assert 0.0 < error <= bound
    assert bound <= 1e5 * error
    # the rigid motion is what sets the round-off: the force's own terms are far smaller
    assert assembler.internal_force_magnitude(response.membrane_force) < 1e-3 * terms


@pytest.mark.parametrize("translation", (0.0, 1e3, 1e4, 1e5))
@pytest.mark.parametrize("basis", BASES)
def test_a_linear_problem_with_a_large_rigid_motion_takes_one_correction(basis, translation):
    """The answer ``T + ε (x, −ν y)`` in one correction, whatever the translation ``T``: to the
    round-off the translation itself sets (``u T`` over the stretch), every basis.  The floor
    of a fixed multiple of ``eps`` (1e3 eps ‖|Bᵀ||wP|‖, the earlier rule) took two corrections at
    ``T`` = 1e4 and failed from 1e5 on, every basis (Newton stalled at relative residuals of
    1e-9 against its 1e-10).  From about 1e6 on the suite's balance check (1e-8 of the forces
    that cancel) no longer holds: the reactions carry the translation's round-off too."""
    strain = 1e-6
    solution = solve(build_problem(load_config(translated_patch(basis, translation, strain))))
    step = solution.steps[-1]
    nodes = solution.problem.discretisation.nodes
    u = solution.problem.node_shape.interpolate(step.coefficients)
    exact = np.column_stack([translation * strain + strain * nodes[:, 0],
                             -NU * strain * nodes[:, 1]])
    error = np.abs(u - exact).max() / (2.0 * strain)
    assert error <= 1e-8 + 100 * EPS * translation
    assert step.iterations <= 2
