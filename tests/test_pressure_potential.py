"""The variational form of a pressure on the whole membrane.

The volume ``V = ⅓ ∫ x · (x,₁ × x,₂) dA`` has the variation ``δV = ∫ δx · (x,₁ × x,₂) dA +
⅓ ∮ δx · (x,s × x) ds`` (integration by parts, ``x,s`` along the boundary): the follower load
plus a boundary term that vanishes for the motions the conditions allow where ``−pV`` is the
load's potential.  Discretised, the load is taken as ``∂V_h/∂d − B_h`` (``V_h`` by the domain's
rule, ``B_h`` by its boundary rule): exactly the gradient of the energy the globalisation
minimises on those motions, and the follower load wherever the rule integrates by parts
exactly (P1).  With the follower form a mesh-free rule's integration defect made the energy
disagree with the residual, and the energy line search stalled."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from tensionfield import example_path
from tensionfield.problem.config import load_config
from tensionfield.solution.solver import build_problem, solve

BASES = {"P1": {"type": "fem"}, "P2": {"type": "fem", "order": 2}, "MLS": {"type": "mls"},
         "RKPM": {"type": "rkpm"}, "ERKM": {"type": "erkm"}}


def airbag(basis: str, spacing: float = 60.0):
    with open(example_path("airbag.toml"), "rb") as f:
        config = tomllib.load(f)
    config["nodes"]["spacing"] = spacing
    config["approximant"] = BASES[basis]
    del config["output"]["file"]
    return config


def bulged(problem) -> np.ndarray:
    """A curved state: the centre risen, the seam held, a shear in the plane."""
    pos = np.asarray(problem.approximant.dof_positions)
    d = np.zeros((len(pos), 3))
    d[:, 2] = 200.0 * np.sqrt(np.clip(1.0 - (pos[:, 0] + pos[:, 1]) / 600.0, 0.0, None))
    d[:, 0] = 5.0 * np.sin(pos[:, 1] / 100.0)
    return d.ravel()


@pytest.mark.parametrize("basis", list(BASES))
def test_the_load_is_the_volume_gradient_less_its_boundary_term(basis):
    problem = build_problem(load_config(airbag(basis)))
    pressure, d = problem.pressure, bulged(problem)
    assert pressure.boundary is not None
    np.testing.assert_allclose(pressure.force(d, 2.0), 2.0 * (
        pressure.volume_gradient(d) - pressure.boundary.force(d)), rtol=0, atol=1e-12 * np.abs(
            pressure.volume_gradient(d)).max())
    e = np.random.default_rng(1).standard_normal(len(d))
    h = 1e-3   # V_h is cubic in d: the central difference errs by h² V'''/6, below the check
    fd = (pressure.volume(d + h * e) - pressure.volume(d - h * e)) / (2 * h)
    terms = np.abs(pressure.volume_gradient(d) * e).sum()
    assert abs(fd - pressure.volume_gradient(d) @ e) < 1e-9 * terms
    H = pressure.volume_hessian(d)
    assert abs(H - H.T).max() <= 1e-14 * abs(H).max()
    h = 1e-5
    fd = (pressure.force(d + h * e, 1.0) - pressure.force(d - h * e, 1.0)) / (2 * h)
    assert np.abs(pressure.stiffness(d, 1.0) @ e - fd).max() < 1e-7 * np.abs(fd).max()


def test_on_p1_the_variational_load_is_the_follower_load():
    """P1 integrates by parts exactly (the gradients are constant per triangle, the boundary
    rule exact for the edge's quadratic), so the two forms agree to round-off."""
    problem = build_problem(load_config(airbag("P1")))
    d = bulged(problem)
    follower = problem.pressure.follower_force(d, 1.0)
    assert np.abs(problem.pressure.force(d, 1.0) - follower).max() < 1e-13 * np.abs(
        follower).max()


def test_a_pressure_on_a_part_keeps_the_follower_form():
    config = airbag("P1")
    config["load"]["pressure"][0]["on"] = {"box": [[0.0, 0.0], [200.0, 200.0]]}
    assert build_problem(load_config(config)).pressure.boundary is None


def test_the_mesh_free_airbag_solves_the_exact_energy():
    """MLS at 30 mm: the exact relaxed energy converges without the regularised rerun (with
    the follower form it stalled and the run was regularised), the centre within 1 % of the
    published 217 mm."""
    solution = solve(build_problem(load_config(airbag("MLS", 30.0))))
    assert all(float(step.residual_stiffness or 0.0) == 0.0 for step in solution.steps)
    w = solution.problem.probe_shape.interpolate(solution.steps[-1].coefficients)[0, 2]
    assert abs(w / 217.0 - 1.0) < 0.01, w
