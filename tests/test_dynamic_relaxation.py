"""Dynamic relaxation with kinetic damping (tensionfield.solution.dynamic_relaxation) against
Newton: the same equilibrium (displacements and reactions) on a linear problem and on three
wrinkling ones, with kinetic-energy resets and a falling residual."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import check_equilibrium
from test_newton import annulus_torsion

from tensionfield.errors import ConfigError
from tensionfield.problem.config import load_config
from tensionfield.solution.dynamic_relaxation import relax_steps
from tensionfield.solution.newton import IncrementFailed
from tensionfield.solution.solver import Solution, build_problem, constraint_reactions, solve

MATERIAL = {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3}


def cantilever(approximant, spacing, method="auto"):
    """A 2:1 small-strain cantilever clamped on the left, shear traction on the right."""
    return {"geometry": {"kind": "rectangle", "size": [2.0, 1.0]},
            "nodes": {"spacing": spacing}, "approximant": approximant,
            "analysis": {"kinematics": "small"}, "material": MATERIAL,
            "boundary": {"method": method, "fixed": [{"on": {"edge": "left"}}]},
            "load": {"traction": [{"on": {"edge": "right"}, "vector": [0.0, -0.1]}]},
            "solver": {"tolerance": 1e-12}}


def sheared_square():
    """The unit square of test_newton's small_problem (MLS, Nitsche edges), clamped on the left
    and its right edge moved up and out: wrinkled almost everywhere, taut near the corners."""
    return {"geometry": {"kind": "rectangle", "size": [1.0, 1.0]},
            "nodes": {"spacing": 0.25, "layout": "scattered", "seed": 1},
            "approximant": {"type": "mls", "degree": 1}, "material": MATERIAL,
            "wrinkling": {"type": "slack-extended"},
            "boundary": {"fixed": [{"on": {"edge": "left"}}],
                         "displacement": [{"on": {"edge": "right"}, "value": [0.02, 0.05]}]},
            "solver": {"tolerance": 1e-12}}


def stretched_sheet():
    """A 2:1 sheet (FEM P1) clamped at both ends and stretched by 2 %: the Poisson contraction
    the clamps prevent wrinkles the middle along the load."""
    return {"geometry": {"kind": "rectangle", "size": [2.0, 1.0]},
            "nodes": {"spacing": 0.1}, "approximant": {"type": "fem"}, "material": MATERIAL,
            "wrinkling": {"type": "slack-extended"},
            "boundary": {"fixed": [{"on": {"edge": "left"}}],
                         "displacement": [{"on": {"edge": "right"}, "value": [0.04, 0.0]}]},
            "solver": {"tolerance": 1e-12}}


def relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def both(raw, **options):
    """The problem, Newton's solution and the relaxation's steps."""
    problem = build_problem(load_config(raw))
    newton = solve(problem)
    steps = relax_steps(problem, {}, **options)
    check_equilibrium(problem, steps)
    return problem, newton, steps


@pytest.mark.slow
@pytest.mark.parametrize("approximant, spacing, method",
                         [({"type": "fem"}, 0.1, "auto"),
                          ({"type": "mls", "degree": 1}, 0.125, "weak-lagrange")],
                         ids=["fem-lagrange", "mls-weak-lagrange"])
def test_linear_problem_relaxes_to_the_direct_solution(approximant, spacing, method):
    """Small strain: the rest point of the damped motion is the solution of K d = f, on
    collocated rows (FEM, rows selecting dofs) and on a multiplier field (MLS, rows mixing
    many dofs: the M-orthogonal projection keeps the rest point that of equilibrium)."""
    problem, newton, steps = both(cantilever(approximant, spacing, method))
    assert problem.constraints.n_rows > 0
    assert len(steps) == 1 and steps[0].cutbacks == 0 and steps[0].factorisations == 0
    direct = newton.steps[-1]
    assert relative_difference(steps[0].coefficients, direct.coefficients) < 1e-6
    assert relative_difference(steps[0].multipliers, direct.multipliers) < 1e-6


WRINKLING = {"hub-torsion": lambda: annulus_torsion({"type": "fem"}, steps=2, spacing=40.0),
             "sheared-square": sheared_square, "stretched-sheet": stretched_sheet}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(WRINKLING))
def test_wrinkled_equilibrium_agrees_with_newton(case):
    """Finite deformation with slack-extended tension fields: at every load step the relaxed
    displacements, wrinkle states and reactions are Newton's."""
    problem, newton, steps = both(WRINKLING[case]())
    assert [s.load_factor for s in steps] == [s.load_factor for s in newton.steps]
    state = newton.steps[-1].response.fields["state"].values
    assert np.mean(state == 1) > 0.3                      # wrinkled over a good part
    relaxed = Solution(problem, steps, {})
    for ours, theirs in zip(steps, newton.steps):
        assert relative_difference(ours.coefficients, theirs.coefficients) < 1e-5
        np.testing.assert_array_equal(ours.response.fields["state"].values,
                                      theirs.response.fields["state"].values)
        force, _ = constraint_reactions(relaxed, ours)
        reference, _ = constraint_reactions(newton, theirs)
        assert relative_difference(force, reference) < 1e-5


def test_kinetic_energy_resets_and_the_residual_falls():
    """Kinetic damping at work: the energy peaks and is reset, and the residual falls by many
    decades over the run (kinetic energy recorded along with it)."""
    problem = build_problem(load_config(annulus_torsion({"type": "fem"}, spacing=40.0)))
    (step,) = relax_steps(problem, {})
    assert step.resets > 0
    assert step.mass_updates == step.resets + 1           # mass_update="reset"
    history = np.array(step.residual_history)
    assert np.all(np.isfinite(history))
    assert history[-1] <= 1e-8 < history[0]
    assert history[-1] < 1e-3 * history[0]
    assert len(step.energy_history) == len(history) and max(step.energy_history) > 0


def test_failures_say_what_to_change():
    """Too few iterations raise IncrementFailed naming max_iterations; penalty conditions and
    unknown mass updates are refused before any work."""
    problem = build_problem(load_config(annulus_torsion({"type": "fem"}, spacing=40.0)))
    with pytest.raises(IncrementFailed, match="max_iterations") as info:
        relax_steps(problem, {}, max_iterations=20)
    assert info.value.steps == ()
    with pytest.raises(ConfigError, match="mass_update"):
        relax_steps(problem, {}, mass_update="sometimes")
    raw = annulus_torsion({"type": "fem"}, spacing=40.0)
    raw["boundary"]["method"] = "penalty"
    with pytest.raises(ConfigError, match="penalty"):
        relax_steps(build_problem(load_config(raw)), {})


@pytest.mark.slow
def test_selected_by_solver_type_and_agrees_with_newton():
    """``[solver] type = "dynamic-relaxation"`` runs it through the ordinary solve: the same
    equilibrium as Newton's on a wrinkled hub torsion (FEM P1, coarse)."""
    from tensionfield.problem.config import load_config
    from tensionfield.solution.solver import build_problem, solve

    raw = {"geometry": {"kind": "annulus", "inner_radius": 50.0, "outer_radius": 300.0},
           "nodes": {"spacing": 40.0}, "approximant": {"type": "fem", "order": 1},
           "material": {"type": "linear-elastic", "youngs_modulus": 1002.6,
                        "poisson_ratio": 0.267},
           "wrinkling": {"type": "slack-extended"},
           "boundary": {"fixed": [{"on": {"boundary": "outer"}}],
                        "rotation": [{"on": {"boundary": "inner"}, "angle_deg": 0.92}]}}
    newton = solve(build_problem(load_config(raw)))
    raw["solver"] = {"type": "dynamic-relaxation"}
    relaxed = solve(build_problem(load_config(raw)))
    a, b = newton.steps[-1].coefficients, relaxed.steps[-1].coefficients
    assert np.abs(a - b).max() < 1e-5 * np.abs(a).max()
    assert relaxed.steps[-1].iterations > 10 * newton.steps[-1].iterations
