"""A clamped, initially flat circular membrane of incompressible neo-Hookean material inflated
past its pressure maximum (issue 29, "Limit points"), at the defaults, by arc-length control
(:mod:`tensionfield.solution.arc_length`), against the axisymmetric membrane equations of
Adkins & Rivlin (1952) integrated by shooting in the test (:mod:`inflation_cases`, never the
code under test).

The pressure is ``2 μ H0 / a`` in ten steps: beyond the maximum of the load path
(``p a / (μ H0) = 1.879`` at the pole stretch ``λ0 = 2.2``, from the shooting), so load control
stops at the limit point; the arc-length path passes it and ends when the pole has risen
``1.5 a``.  Each converged point ``(p, λ0, w0)`` is compared with the shooting solution of
the same pole stretch: its pressure and its pole height.  The pole stretch of the code is the
mean of ``sqrt(tr C / 2)`` on a ring of radius ``1e-3 a`` round the pole (the elements'
gradients there, averaged; at the pole ``C`` is equibiaxial).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from inflation_cases import inflation
from tensionfield.problem.config import load_config
from tensionfield.solution.solver import build_problem, solve

SHEAR_MODULUS, THICKNESS, RADIUS = 1.0, 0.01, 1.0
#: the pressure configured, over μ H0 / a (beyond the maximum, 1.879)
PRESSURE = 2.0
#: the largest relative difference of a point's pressure and pole height from the shooting
#: solution of its pole stretch at h = a/10 (P2).  It is the discretisation's: measured
#: 4.7e-3 (pressure, at λ0 = 3.9, the last point) and 8.5e-3 (height), against 1.65e-2 and
#: 2.6e-2 at h = a/5 and 1.2e-3 and 2.2e-3 at a/20, falling like h² (the polygon of
#: straight-sided triangles misses the circle by O(h²));
#: test_the_difference_shrinks_under_refinement checks the rate
TOLERANCE = 1.2e-2


def disk_config(spacing: float) -> dict:
    return {
        "geometry": {"kind": "disk", "radius": RADIUS, "center": [0.0, 0.0]},
        "nodes": {"spacing": spacing},
        "approximant": {"type": "fem", "order": 2},
        "material": {"type": "neo-hookean", "shear_modulus": SHEAR_MODULUS,
                     "thickness": THICKNESS},
        "analysis": {"dimension": 3, "kinematics": "finite"},
        "boundary": {"fixed": [{"on": {"boundary": "all"}}]},
        "load": {"pressure": [{"value": PRESSURE * SHEAR_MODULUS * THICKNESS / RADIUS}]},
        "solver": {"control": "arc-length", "steps": 10,
                   "arc_length": {"max_displacement": 1.5 * RADIUS}},
        "output": {"probes": [{"name": "pole", "at": [0.0, 0.0]}]},
    }


def pole_stretch(problem, coefficients: np.ndarray) -> float:
    """``sqrt(tr C / 2)`` averaged on a ring of radius 1e-3 a round the pole."""
    angle = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
    ring = 1e-3 * RADIUS * np.column_stack([np.cos(angle), np.sin(angle)])
    shape = problem.approximant.evaluate(ring, derivatives=1)
    H = np.einsum("nkJ,nki->niJ", shape.gradients, coefficients[shape.indices])
    F = H + np.eye(3, 2)
    C = np.einsum("niI,niJ->nIJ", F, F)
    return float(np.sqrt(0.5 * np.trace(C, axis1=1, axis2=2)).mean())


def inflated_path(spacing: float) -> np.ndarray:
    """``(p a / μH0, λ0, w0 / a)`` of every converged point of the path."""
    problem = build_problem(load_config(disk_config(spacing)))
    solution = solve(problem)
    rows = []
    for step in solution.steps:
        w = problem.probe_shape.interpolate(step.coefficients)[0]
        # the pole stays on the axis (to the asymmetry of the mesh: 3e-4 w0 at h = a/5)
        assert np.abs(w[:2]).max() < 1e-3 * w[2]
        rows.append((step.load_factor * PRESSURE, pole_stretch(problem, step.coefficients),
                     w[2] / RADIUS))
    assert "max_displacement" in solution.steps[-1].note
    return np.array(rows)


def differences(path: np.ndarray) -> np.ndarray:
    """Per point, the relative differences of its pressure and pole height from the shooting
    solution of its pole stretch."""
    reference = np.array([inflation(stretch) for stretch in path[:, 1]])
    return path[:, [0, 2]] / reference - 1.0


@pytest.fixture(scope="module")
def path() -> np.ndarray:
    return inflated_path(0.1)


def test_the_pressure_follows_the_shooting_curve(path):
    error = differences(path)
    assert np.abs(error).max() < TOLERANCE, f"pressure, height off by {error}"


def test_the_path_passes_the_pressure_maximum(path):
    """The pressure rises to a maximum at an interior point and falls at the points after it
    while the pole stretch and height keep growing; the largest pressure is the reference
    maximum (within the tolerance and the sampling of the path near it), and the path ends
    past the reference's pole stretch at the maximum."""
    pressure, stretch, height = path.T
    top = int(np.argmax(pressure))
    assert 0 < top <= len(pressure) - 3
    assert np.all(np.diff(pressure[:top + 1]) > 0.0)
    assert np.all(np.diff(pressure[top:]) < 0.0)
    assert np.all(np.diff(stretch) > 0.0) and np.all(np.diff(height) > 0.0)
    peak = minimize_scalar(lambda s: -inflation(s)[0], bounds=(1.5, 3.0), method="bounded",
                           options={"xatol": 1e-4})
    assert abs(pressure[top] / -peak.fun - 1.0) < TOLERANCE
    assert stretch[top] < peak.x + 0.5 < stretch[-1]
    assert pressure[-1] < PRESSURE                     # load control's target is never reached


def test_the_difference_shrinks_under_refinement(path):
    """h = a/5, a/10, a/20: the largest difference falls at the rate of the polygonal
    boundary's, O(h²) (fitted slopes above 1.6; measured 1.89 for the pressure and 1.79 for
    the height)."""
    spacings = np.array([0.2, 0.1, 0.05])
    largest = np.array([np.abs(differences(path if h == 0.1 else inflated_path(h))).max(axis=0)
                        for h in spacings])
    slopes = np.polyfit(np.log(spacings), np.log(largest), 1)[0]
    assert np.all(slopes > 1.6), f"{largest} converge at the rates {slopes}"
