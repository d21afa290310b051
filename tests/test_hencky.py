"""Hencky's clamped circular membrane under uniform pressure (issue 29's acceptance): the centre
deflection ``w0 = c(ν) a (p a / E t)^(1/3)``, ``c(ν)`` from Föppl's equations
(:mod:`hencky_cases`, never from the code under test), at the defaults: a spatial membrane of
St. Venant–Kirchhoff material, started flat by the geometric stiffness of a prestress in the
Newton metric (:mod:`tensionfield.solution.flat_start`).

Hencky's solution is that of Föppl's moderate-rotation membrane of linear material; the
finite-strain law here differs from it by terms of the order of the strain, about
``(p a / E t)^(2/3)`` (at most 2e-3 at the largest load tested), well inside the tolerance.
The disk is meshed by straight-sided triangles, whose polygon misses the circle by O(h²):
P2 converges at that rate too.
"""

from __future__ import annotations

import numpy as np
import pytest

from hencky_cases import by_collocation
from tensionfield.problem.config import load_config
from tensionfield.solution.solver import build_problem, solve

RADIUS, MODULUS, THICKNESS, POISSON = 1.0, 1000.0, 0.01, 0.3
#: the issue's tolerance on the centre deflection
TOLERANCE = 5e-3


@pytest.fixture(scope="module")
def hencky_c() -> float:
    return by_collocation(POISSON)["c"]


def disk_config(load: float, spacing: float, approximant: dict) -> dict:
    """The clamped disk under the pressure of ``load = p a / (E t)``, at the defaults."""
    return {
        "geometry": {"kind": "disk", "radius": RADIUS, "center": [0.0, 0.0]},
        "nodes": {"spacing": spacing},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": MODULUS,
                     "poisson_ratio": POISSON, "thickness": THICKNESS},
        "analysis": {"dimension": 3},
        "boundary": {"fixed": [{"on": {"boundary": "all"}}]},
        "load": {"pressure": [{"value": load * MODULUS * THICKNESS / RADIUS}]},
        "output": {"probes": [{"name": "centre", "at": [0.0, 0.0]}]},
    }


def centre_deflection(load: float, spacing: float, approximant: dict) -> tuple[np.ndarray, object]:
    problem = build_problem(load_config(disk_config(load, spacing, approximant)))
    solution = solve(problem)
    return problem.probe_shape.interpolate(solution.steps[-1].coefficients)[0], solution


def relative_error(load, spacing, approximant, c) -> float:
    w, _ = centre_deflection(load, spacing, approximant)
    exact = c * RADIUS * load ** (1.0 / 3.0)
    # the centre stays on the axis
    assert np.abs(w[:2]).max() < 1e-4 * exact
    return float((w[2] - exact) / exact)


@pytest.mark.parametrize("load", [1e-6, 1e-5, 1e-4])
@pytest.mark.parametrize("approximant, spacing", [({"type": "fem", "order": 1}, 0.1),
                                                  ({"type": "fem", "order": 2}, 0.1)],
                         ids=["P1", "P2"])
def test_centre_deflection_within_half_a_percent(load, approximant, spacing, hencky_c):
    error = relative_error(load, spacing, approximant, hencky_c)
    assert abs(error) < TOLERANCE, f"centre deflection off by {error:+.3%}"


@pytest.mark.parametrize("approximant", [
    {"type": "fem", "order": 1},
    pytest.param({"type": "fem", "order": 2}, marks=pytest.mark.slow)], ids=["P1", "P2"])
def test_the_deflection_converges_under_refinement(approximant, hencky_c):
    """Three spacings halved in turn: the error falls at least at the rate of the polygonal
    boundary's, O(h²) (a fitted slope above 1.7), and is below the tolerance at every one but
    P1's coarsest."""
    spacings = np.array([0.2, 0.1, 0.05])
    errors = np.array([relative_error(1e-5, h, approximant, hencky_c) for h in spacings])
    slope = np.polyfit(np.log(spacings), np.log(np.abs(errors)), 1)[0]
    assert slope > 1.7, f"errors {errors} converge at the rate {slope:.2f}"
    assert np.all(np.abs(errors[1:]) < TOLERANCE)


@pytest.mark.parametrize("approximant", [{"type": "mls"}, {"type": "rkpm"}],
                         ids=["mls", "rkpm"])
def test_mesh_free_bases_at_their_defaults(approximant, hencky_c):
    """Nodal integration and Nitsche conditions, spatial: within the tolerance at h = a/10."""
    error = relative_error(1e-5, 0.1, approximant, hencky_c)
    assert abs(error) < TOLERANCE, f"centre deflection off by {error:+.3%}"


@pytest.mark.slow
def test_erkm_at_its_defaults(hencky_c):
    """ERKM of degree 3 at its defaults (consistent Gauss cells, Nitsche conditions)."""
    error = relative_error(1e-5, 0.1, {"type": "erkm"}, hencky_c)
    assert abs(error) < TOLERANCE, f"centre deflection off by {error:+.3%}"


@pytest.mark.parametrize("start", ["auto", "prestressed"])
def test_either_flat_start_leaves_no_prestress_in_the_answer(start, hencky_c):
    """Both starts (the geometric stiffness of n0 in the Newton metric; the first step solved
    prestressed first) end at the membrane without prestress: the centre deflection and
    Hencky's membrane force at the centre, ``N_r(0) = E t q^(2/3) g(0)``."""
    load = 1e-5
    config = disk_config(load, 0.1, {"type": "fem", "order": 2})
    config["prestress"] = {"start": start}
    solution = solve(build_problem(load_config(config)))
    step = solution.steps[-1]
    assert ("flat start" in step.note) == (start == "prestressed")
    problem = solution.problem
    w = problem.probe_shape.interpolate(step.coefficients)[0]
    assert abs(w[2] / (hencky_c * load ** (1.0 / 3.0)) - 1.0) < TOLERANCE
    centre = np.argmin(np.linalg.norm(problem.rule.points, axis=1))
    S = step.response.fields["stress"].values[centre] * THICKNESS
    expected = MODULUS * THICKNESS * load ** (2.0 / 3.0) * by_collocation(POISSON)["g0"]
    assert abs(S[0, 0] - expected) < 0.02 * expected
    assert abs(S[1, 1] - expected) < 0.02 * expected


def test_a_flat_membrane_does_not_start_from_rest():
    """Without a start (``[prestress] start = "none"``) the first Newton solve meets a
    tangent without out-of-plane stiffness: the solve needs the strategies' rescues (many
    more solves), where the default start needs a few."""
    config = disk_config(1e-5, 0.2, {"type": "fem", "order": 1})
    solved = solve(build_problem(load_config(config)))
    assert solved.steps[-1].iterations <= 12
    config["prestress"] = {"start": "none"}
    config["solver"] = {"strategies": ["newton"]}
    from tensionfield.solution.records import IncrementFailed
    with pytest.raises(IncrementFailed):
        solve(build_problem(load_config(config)))
