"""Arc-length control (:mod:`tensionfield.solution.arc_length`): the root of its constraint, a
path through a known limit point of a function of one unknown, and the coarse inflated disk of
:mod:`test_inflation`, where load control stops at the limit point and the arc-length path
passes it; its config, its output and its failure."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tensionfield.errors import ConfigError
from tensionfield.problem.config import load_config
from tensionfield.solution.arc_length import PathPoint, arc_increment, load_step
from tensionfield.solution.records import IncrementFailed, IterationsFailed, StepLog
from tensionfield.solution.scales import ProblemScales
from tensionfield.solution.settings import NewtonSettings
from tensionfield.solution.solver import build_problem, solve
from test_inflation import disk_config


@pytest.mark.parametrize("seed", range(5))
def test_the_load_step_keeps_the_arc_and_the_smaller_angle(seed):
    """Both roots of the quadratic keep ``‖Δd + δ_R + δs δ_F‖ = Δl``; the one chosen makes the
    larger cosine with the reference (Crisfield's criterion)."""
    rng = np.random.default_rng(seed)
    increment, residual, load, reference = rng.normal(size=(4, 6))
    arc = 2.0 * np.linalg.norm(increment + residual)       # a real pair of roots
    chosen = load_step(increment, residual, load, arc, reference)
    a, b = load @ load, 2.0 * load @ (increment + residual)
    c = (increment + residual) @ (increment + residual) - arc**2
    roots = np.roots([a, b, c])
    assert np.isclose(np.linalg.norm(increment + residual + chosen * load), arc, rtol=1e-12)
    cosines = [(increment + residual + r * load) @ reference for r in roots]
    assert np.isclose(chosen, roots[int(np.argmax(cosines))], rtol=1e-12)


def test_no_real_root_fails_the_increment():
    from tensionfield.solution.records import IterationsFailed
    with pytest.raises(IterationsFailed, match="no real root"):
        load_step(np.zeros(2), np.array([0.0, 3.0]), np.array([1.0, 0.0]), 1.0,
                  np.array([1.0, 0.0]))     # the residual alone ends off the arc, sideways


class OneUnknown:
    """The equilibrium ``f(u) = u e^(−u) = s`` of one unknown (a unit load): the load factor
    has its maximum 1/e at u = 1, a limit point beyond which load control has no solution.
    The evaluator's interface as the arc-length increment uses it."""

    n, method, G = 1, "lagrange", np.zeros((0, 1))
    problem = SimpleNamespace(scales=ProblemScales(1.0, 1.0), external_force=np.ones(1),
                              pressure=None, nitsche=None,
                              constraints=SimpleNamespace(values=lambda s: np.zeros(0)))

    def evaluate(self, d, lam, s):
        u = float(d[0])
        residual = np.array([u * np.exp(-u) - s])
        relative = abs(residual[0]) / abs(s)
        return SimpleNamespace(residual=residual, violation=np.zeros(0), merit=relative,
                               relative_residual=relative, relative_violation=0.0,
                               floor=1e-15, response=None, inverted=0, state=u)

    def direction(self, ev, damping, forcing):
        self.stiffness = (1.0 - ev.state) * np.exp(-ev.state)
        return -ev.residual / self.stiffness

    def solve_again(self, force, violation):
        return force / self.stiffness


def test_a_path_of_one_unknown_passes_its_limit_point():
    """From u = 0.5, increments of arc length 0.3: every point on ``s = u e^(−u)`` to the
    tolerance, the load factor up to below 1/e and down again while u grows through 1."""
    eq, settings = OneUnknown(), NewtonSettings.from_config()
    u0 = 0.5
    point = PathPoint(np.array([u0]), np.zeros(0), u0 * np.exp(-u0),
                      eq.evaluate(np.array([u0]), None, u0 * np.exp(-u0)))
    previous, points = np.array([u0]), [point]
    for _ in range(12):
        point, solves = arc_increment(eq, points[-1], previous, 0.3, settings, StepLog())
        previous = point.d - points[-1].d
        points.append(point)
    u = np.array([p.d[0] for p in points])
    s = np.array([p.s for p in points])
    assert np.allclose(s, u * np.exp(-u), rtol=1e-9, atol=0.0)
    assert np.allclose(np.diff(u), 0.3)                      # the arc, in the one unknown
    top = int(np.argmax(s))
    assert u[top - 1] < 1.0 < u[top + 1] and s.max() <= np.exp(-1.0)
    assert np.all(np.diff(s[:top + 1]) > 0) and np.all(np.diff(s[top:]) < 0)


def coarse(control: str, **solver) -> dict:
    config = disk_config(0.4)
    config["solver"] = {"control": control, "steps": 4, **solver}
    if control == "load":
        # Newton alone, few cut-backs: the failure in seconds (the strategies fail too, in
        # minutes: there is no equilibrium beyond the limit point)
        config["solver"].update(strategies=["newton"], max_cutbacks=4)
    else:
        config["solver"]["arc_length"] = {"max_displacement": 1.5}
    return config


def test_load_control_stops_at_the_limit_point_and_says_what_passes_it():
    with pytest.raises(IncrementFailed, match="arc-length") as failure:
        solve(build_problem(load_config(coarse("load"))))
    reached = [s.load_factor for s in failure.value.steps]
    assert reached and max(reached) < 1.0


def test_the_arc_length_path_passes_it_and_is_written(tmp_path):
    """The same coarse disk by arc-length: its load factor rises past load control's last
    step and falls again; the result file holds the path, its load factor not monotone."""
    import xarray as xr
    from tensionfield.api import run

    ds = run(coarse("arc-length"), output=tmp_path / "path.nc")
    written = xr.open_dataset(tmp_path / "path.nc")
    factors = np.asarray(written["load_factor"])
    assert np.array_equal(factors, np.asarray(ds["load_factor"]))
    top = int(np.argmax(factors))
    assert 0 < top < len(factors) - 1 and factors[-1] < factors[top]
    height = np.asarray(written["probe_displacement"])[:, 0, 2]
    assert np.all(np.diff(height) > 0) and height[-1] > 1.5
    written.close()


def test_the_path_is_free_of_units_and_load_size():
    """The disk four times larger, its modulus a thousand times: the same dimensionless path
    (load factors, pole heights over the radius) to round-off."""
    def path(scale_length, scale_modulus):
        config = coarse("arc-length")
        config["geometry"]["radius"] *= scale_length
        config["nodes"]["spacing"] *= scale_length
        config["material"]["shear_modulus"] *= scale_modulus
        config["load"]["pressure"][0]["value"] *= scale_modulus / scale_length
        config["solver"]["arc_length"]["max_displacement"] *= scale_length
        problem = build_problem(load_config(config))
        steps = solve(problem).steps
        heights = [problem.probe_shape.interpolate(s.coefficients)[0, 2] / scale_length
                   for s in steps]
        return np.array([s.load_factor for s in steps]), np.array(heights)
    factors, heights = path(1.0, 1.0)
    other_factors, other_heights = path(4.0, 1000.0)
    assert np.allclose(factors, other_factors, rtol=1e-9)
    assert np.allclose(heights, other_heights, rtol=1e-9)


def test_the_path_ends_at_the_last_load_factor():
    """Two load factors below the maximum: the path is landed on the last one."""
    config = coarse("arc-length")
    config["solver"] = {"control": "arc-length", "load_factors": [0.1, 0.6]}
    steps = solve(build_problem(load_config(config))).steps
    assert steps[-1].load_factor == 0.6
    assert all(s.load_factor < 0.6 for s in steps[:-1])
    assert "reached the last of load_factors" in steps[-1].note


def test_a_failing_path_reports_the_points_converged(monkeypatch):
    """Every arc-length increment made to fail (its constraint without a real root): the
    run fails after the cut-backs, saying where, with the first point converged."""
    from tensionfield.solution import arc_length

    def no_root(*args):
        raise IterationsFailed("no real root (made to fail)")

    monkeypatch.setattr(arc_length, "load_step", no_root)
    with pytest.raises(IncrementFailed, match=r"arc-length increment 1 from load factor 0.25 "
                       r"failed after 8 cut-backs .*1 points converged") as failure:
        solve(build_problem(load_config(coarse("arc-length"))))
    assert len(failure.value.steps) == 1 and failure.value.solution is not None


@pytest.mark.parametrize("solver, message", [
    ({"arc_length": {"increments": 3}}, "applies to solver.control"),
    ({"control": "arc-length", "arc_length": {"incremnts": 3}}, "did you mean 'increments'"),
    ({"control": "arc-length", "arc_length": {"max_displacement": -1.0}}, "must be > 0"),
    ({"control": "arc-length", "load_factors": [0.1, 0.5, 1.0]}, "give one or two"),
    ({"control": "arc-length", "type": "dynamic-relaxation"}, "needs solver.type"),
    ({"control": "arc-lenght"}, "did you mean 'arc-length'"),
])
def test_bad_arc_length_tables_are_refused(solver, message):
    config = disk_config(0.4)
    config["solver"] = solver
    with pytest.raises(ConfigError, match=message):
        load_config(config)


def test_a_prescribed_rotation_is_refused():
    config = disk_config(0.4)
    config["solver"] = {"control": "arc-length"}
    config["boundary"]["rotation"] = [{"on": {"boundary": "all"}, "angle_deg": 1.0}]
    with pytest.raises(ConfigError, match="not proportional"):
        load_config(config)


@pytest.mark.parametrize("method", ["penalty", "nitsche"])
def test_every_boundary_method_passes_the_maximum(method):
    """The load's share of the penalty and of Nitsche's terms (``load_vector``; the clamp
    prescribes zeros, so the share is zero, and the pressure's rate is what moves the path):
    at h = a/5 each point within 3e-2 of the shooting curve (the Lagrange P2 run's largest
    difference there is 1.65e-2, test_inflation), the pressure falling after its maximum."""
    from inflation_cases import inflation
    from test_inflation import PRESSURE, pole_stretch

    config = coarse("arc-length")
    config["nodes"]["spacing"] = 0.2
    config["boundary"]["method"] = method
    problem = build_problem(load_config(config))
    steps = solve(problem).steps
    pressure = np.array([s.load_factor * PRESSURE for s in steps])
    reference = np.array([inflation(pole_stretch(problem, s.coefficients))[0] for s in steps])
    assert np.abs(pressure / reference - 1.0).max() < 3e-2
    top = int(np.argmax(pressure))
    assert 0 < top < len(pressure) - 1
