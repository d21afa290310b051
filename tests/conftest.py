"""Suite-wide checks.

Every solve in the suite (in this process) is checked for global equilibrium: the reactions of
all essential conditions plus the applied loads sum to zero at every converged load step, to
1e-8 of the forces that cancel (penalty: its round-off floor ~ α eps).  A boundary treatment or an integrator that loses equilibrium
(as the removed vci correction did, by up to 9 %) fails whichever test happens to solve with it.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from tensionfield import example_path

EQUILIBRIUM_TOLERANCE = 1e-8


def check_equilibrium(problem, steps) -> None:
    from tensionfield.solution.solver import Solution, equilibrium_balance

    solution = Solution(problem, tuple(steps), {})
    tolerance = EQUILIBRIUM_TOLERANCE
    boundary = problem.config["boundary"]
    if boundary["method"] == "penalty":
        # penalty residuals carry round-off ~ α eps (the Newton floor, tensionfield.solution.equilibrium)
        tolerance = max(tolerance, 100 * np.finfo(float).eps * boundary["penalty"])
    for step in steps:
        imbalance, scale = equilibrium_balance(solution, step)
        assert imbalance <= tolerance * scale, (
            f"reactions do not balance the loads at load factor {step.load_factor} "
            f"(imbalance {imbalance:.3e} of {scale:.3e})")


@pytest.fixture(autouse=True)
def every_solve_balances(monkeypatch, request):
    """Wrap the load-step loop so that each converged solution is checked: its reactions
    balance the loads, and it was solved with the energy configured: no test's answer is
    regularised behind its back (the solver's default where the exact energy fails, README,
    Solver), unless the test is marked ``regularises``."""
    import tensionfield.solution.solver as solver
    from tensionfield.solution.records import configured_residual_stiffness

    original = solver.solve_steps
    allowed = request.node.get_closest_marker("regularises") is not None

    def checked(problem, timings, progress=None, **options):
        steps = original(problem, timings, progress, **options)
        check_equilibrium(problem, steps)
        if not allowed:
            configured = configured_residual_stiffness(problem)
            assert all(s.residual_stiffness == configured for s in steps), (
                f"the solver regularised this run: {steps[0].note}")
        return steps

    monkeypatch.setattr(solver, "solve_steps", checked)
    yield


@pytest.fixture
def example(tmp_path):
    """The shipped plate example (``tensionfield run`` 's README example), copied to a
    temporary directory (tests/test_cli.py, tests/test_output_safety.py)."""
    target = tmp_path / "plate.toml"
    shutil.copy(example_path("plate_tension.toml"), target)
    return target
