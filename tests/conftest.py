"""Suite-wide checks.

Every solve in the suite (in this process) is checked for global equilibrium: the reactions of
all essential conditions plus the applied loads sum to zero at every converged load step, to
1e-8 of the forces that cancel (penalty: its round-off floor ~ α eps).  A boundary treatment or an integrator that loses equilibrium
(as the removed vci correction did, by up to 9 %) fails whichever test happens to solve with it.
"""

from __future__ import annotations

import numpy as np
import pytest

EQUILIBRIUM_TOLERANCE = 1e-8


def check_equilibrium(problem, steps) -> None:
    from tensionfield.solver import Solution, constraint_reactions

    solution = Solution(problem, tuple(steps), {})
    tolerance = EQUILIBRIUM_TOLERANCE
    boundary = problem.config["boundary"]
    if boundary["method"] == "penalty":
        # penalty residuals carry round-off ~ α eps (the Newton floor, tensionfield.newton)
        tolerance = max(tolerance, 100 * np.finfo(float).eps * boundary["penalty"])
    for step in steps:
        force, _ = constraint_reactions(solution, step)
        load = step.load_factor * problem.external_force.reshape(-1, 2).sum(axis=0)
        internal = problem.assembler.internal_force_magnitude(step.response.membrane_force)
        if step.response.reference_force is not None:
            # a slack membrane carries nothing: measure against the unrelaxed force, as the
            # Newton test does
            internal = max(internal, problem.assembler.internal_force_magnitude(
                step.response.reference_force))
        scale = max(np.abs(force).sum(), np.abs(load).sum(), internal, 1e-300)
        imbalance = np.abs(force.sum(axis=0) + load).max()
        assert imbalance <= tolerance * scale, (
            f"reactions {force.sum(axis=0)} do not balance the loads {load} at load factor "
            f"{step.load_factor} (imbalance {imbalance:.3e} of {scale:.3e})")


@pytest.fixture(autouse=True)
def every_solve_balances(monkeypatch):
    """Wrap the load-step loop so that each converged solution is checked."""
    import tensionfield.solver as solver

    original = solver.solve_steps

    def checked(problem, timings, progress=None):
        steps = original(problem, timings, progress)
        check_equilibrium(problem, steps)
        return steps

    monkeypatch.setattr(solver, "solve_steps", checked)
    yield
