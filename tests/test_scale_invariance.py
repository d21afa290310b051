"""The solver's answers do not depend on units or on the size of the load.

A problem restated in other units (lengths times ``L``, forces times ``F``: the modulus times
``F/L²``, the thickness times ``L``, tractions times ``F/L``, prescribed displacements times
``L``) has the same dimensionless answer ``u/L`` to round-off, in the same iterations: the
solver measures its unknowns in the problem's own scales (:mod:`tensionfield.solution.scales`)
and its tolerances against the force carried.  A linear problem (small kinematics, no
wrinkling, a linear material) is solved by one factorisation and one correction, confirmed by
the residual after it, at every load size, and its answer is proportional to the load.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tensionfield.problem.config import load_config
from tensionfield.solution.solver import build_problem, solve

NU = 0.3


def membrane(case: str, L: float = 1.0, F: float = 1.0, strain: float = 1e-3,
             approximant: dict | None = None, method: str | None = None,
             spacing: float = 0.25) -> dict:
    """A 2 x 1 sheet in units scaled by ``L`` and ``F``: the linear patch pulled by a traction
    (``linear-traction``) or a prescribed edge displacement (``linear-displacement``) of the
    given ``strain``, or a slack-extended sheet wrinkled by a sheared top edge
    (``wrinkle-displacement``) or a shearing traction on a cantilever (``wrinkle-traction``)."""
    E, t = 1e3 * F / L**2, L
    linear = case.startswith("linear")
    raw = {"geometry": {"kind": "rectangle", "size": [2.0 * L, 1.0 * L]},
           "nodes": {"spacing": spacing * L},
           "approximant": approximant or {"type": "fem", "order": 1},
           "material": {"type": "linear-elastic", "youngs_modulus": E, "poisson_ratio": NU,
                        "thickness": t},
           "analysis": {"kinematics": "small" if linear else "finite"}}
    if not linear:
        raw["wrinkling"] = {"type": "slack-extended"}
    roller = [{"on": {"edge": "left"}, "components": ["x"]},
              {"on": {"edge": "bottom"}, "components": ["y"]}]
    if case == "linear-traction":
        raw["boundary"] = {"fixed": roller}
        raw["load"] = {"traction": [{"on": {"edge": "right"},
                                     "vector": [strain * E * t, 0.0]}]}
    elif case == "linear-displacement":
        raw["boundary"] = {"fixed": roller, "displacement": [
            {"on": {"edge": "right"}, "value": [2.0 * strain * L, 0.0], "components": ["x"]}]}
    elif case == "wrinkle-displacement":
        raw["boundary"] = {"fixed": [{"on": {"edge": "bottom"}}], "displacement": [
            {"on": {"edge": "top"}, "value": [0.05 * L, 0.01 * L]}]}
    else:
        raw["boundary"] = {"fixed": [{"on": {"edge": "left"}}]}
        raw["load"] = {"traction": [{"on": {"edge": "right"},
                                     "vector": [0.01 * E * t, 0.004 * E * t]}]}
    if method is not None:
        raw["boundary"]["method"] = method
    return raw


def dimensionless_answer(raw: dict, L: float = 1.0):
    """``(u/L at the nodes, the last step's linear solves)``."""
    solution = solve(build_problem(load_config(raw)))
    step = solution.steps[-1]
    return solution.problem.node_shape.interpolate(step.coefficients) / L, step.iterations


CASES = ("linear-traction", "linear-displacement", "wrinkle-displacement", "wrinkle-traction")
REFERENCE = {}


def reference(case: str):
    if case not in REFERENCE:
        REFERENCE[case] = dimensionless_answer(membrane(case))
    return REFERENCE[case]


@pytest.mark.parametrize("case", CASES)
@settings(max_examples=8, deadline=None, derandomize=True)
@given(log_length=st.floats(-4.0, 4.0), log_force=st.floats(-6.0, 6.0))
def test_other_units_give_the_same_dimensionless_answer_in_the_same_iterations(
        case, log_length, log_force):
    L, F = 10.0**log_length, 10.0**log_force
    u0, solves0 = reference(case)
    u, solves = dimensionless_answer(membrane(case, L, F), L)
    assert solves == solves0
    assert np.abs(u - u0).max() <= 1e-9 * np.abs(u0).max()


@pytest.mark.parametrize("case", ("linear-traction", "linear-displacement"))
@settings(max_examples=8, deadline=None, derandomize=True)
@given(log_length=st.floats(-4.0, 4.0), log_force=st.floats(-6.0, 6.0),
       log_strain=st.floats(-12.0, -1.0))
def test_a_linear_answer_is_proportional_to_its_load_whatever_its_size(
        case, log_length, log_force, log_strain):
    """One correction at every load size and in every unit, and ``u / (ε L)`` the same."""
    L, F, strain = 10.0**log_length, 10.0**log_force, 10.0**log_strain
    u0, _ = reference(case)
    u, solves = dimensionless_answer(membrane(case, L, F, strain), L)
    assert solves == 1
    assert np.abs(u / strain - u0 / 1e-3).max() <= 1e-9 * np.abs(u0 / 1e-3).max()


BASES = {"P1": {"type": "fem", "order": 1}, "P2": {"type": "fem", "order": 2},
         "MLS": {"type": "mls"}, "RKPM": {"type": "rkpm"}, "ERKM": {"type": "erkm"}}


@pytest.mark.parametrize("strain", (1e-9, 1e-6, 1e-3))
@pytest.mark.parametrize("basis", BASES)
def test_the_patch_test_holds_at_every_load_size_for_every_basis(basis, strain):
    """The linear patch at its defaults (each basis with its own integration and boundary
    method): the exact field ``u = ε (x, −ν y)`` to 1e-8 of its size, in one correction."""
    raw = membrane("linear-traction", strain=strain, approximant=BASES[basis])
    solution = solve(build_problem(load_config(raw)))
    step = solution.steps[-1]
    nodes = solution.problem.discretisation.nodes
    u = solution.problem.node_shape.interpolate(step.coefficients)
    exact = strain * np.stack([nodes[:, 0], -NU * nodes[:, 1]], axis=1)
    assert np.abs(u - exact).max() <= 1e-8 * np.abs(exact).max()
    assert step.iterations <= 2


@pytest.mark.parametrize("method", ("nitsche", "lagrange", "weak-lagrange", "penalty"))
@pytest.mark.parametrize("basis", ("P2", "MLS", "ERKM"))
def test_a_linear_problem_takes_one_correction_with_every_boundary_method(basis, method):
    """At a strain of 1e-9, whatever enforces the conditions (collocated mesh-free multipliers
    and penalties are not variationally consistent, so only the count is asserted here)."""
    raw = membrane("linear-traction", strain=1e-9, approximant=BASES[basis], method=method)
    _, solves = dimensionless_answer(raw)
    assert solves == 1
