"""Derivatives at a solution (issue 30, item 3): the adjoint's ``dJ/dp`` against central
differences of whole solves, on a taut finite-strain sheet, the sheared (wrinkled) film and
Lamé's annulus, for every basis and wrinkle model, by moduli, thickness, loads and prescribed
displacements; refused paths and flagged outputs.

**The reference.**  Each parameter is moved by ``±δ|p|`` and the problem solved again, to a
relative residual of ``τ = 1e-13`` (energy ``1e-26``).  The central difference then errs by its
truncation, ``~ δ² |J'''/J'|``, and by the solves' error carried through the quotient,
``~ τ / δ``.  Their balance is at ``δ = τ^{1/3} ≈ 5e-5``; we take ``δ = 1e-5``, where both
terms are below 1e-8 (truncation 1e-10, solver 1e-8, Newton in fact reaching round-off), so
that a disagreement above 1e-6 is the adjoint's; a smaller step also keeps every point further
from a state switch than the step moves it.

**The measure.**  A derivative that vanishes (the displacements of a displacement-driven
sheet do not depend on its modulus) has no relative error; each difference is taken relative
to the larger of the reference derivative and the output's own scale per unit parameter,
``J_scale / |p|`` (``J_scale`` the largest output of its kind: probe displacements, reactions,
moments, these at least the strain energy over the unit length of these sheets, for a
reaction no load reaches; at least 1e-3 for the dimensionless ones, and 1 for the mean ray
angle: a mean of angles of order one radian, which may nearly cancel, errs by their round-off,
not by the mean's).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from tensionfield.errors import ConfigError
from tensionfield.output.results import to_dataset
from tensionfield.problem.config import load_config
from tensionfield.problem.parameters import derivative_parameters
from tensionfield.solution.records import DERIVATIVE_FLAGS, mean_ray_angle
from tensionfield.solution.solver import build_problem, solve
from tensionfield.sweeps.sensitivity import scalar_outputs

#: the reference's relative step and its Newton tolerances (see the module)
DELTA, TOLERANCE = 1e-5, 1e-13
AGREEMENT = 1e-6

BASES = {"p1": {"type": "fem"}, "p2": {"type": "fem", "order": 2},
         "mls": {"type": "mls", "degree": 1}, "rkpm": {"type": "rkpm", "degree": 1},
         "erkm": {"type": "erkm", "degree": 2}}
WRINKLE_MODELS = ("slack-extended", "beta-continuous", "roddeman")
MATERIAL = {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3,
            "thickness": 0.5}


def run(raw: dict):
    return to_dataset(solve(build_problem(load_config(raw))))


def recorded_outputs(ds) -> dict[str, float]:
    """The recorded scalar outputs of a result's last step, by the sweep's definition (the
    largest β1 as a sweep records it)."""
    last = ds.isel(step=-1)
    if "beta1" in last:
        last = last.assign(beta1_max=last.beta1.max())
    if "tension_ray_angle" in last:
        wrinkled = np.asarray(last.state) == 1
        last = last.assign(mean_ray_angle=mean_ray_angle(ds.point_weight.values, wrinkled,
                                                         last.tension_ray_angle.values))
    return {label: float(values) for label, values in scalar_outputs(last)}


def whole_solve_differences(raw: dict) -> dict[str, dict[str, float]]:
    """``{parameter: {output: (J(p + δ|p|) − J(p − δ|p|)) / 2δ|p|}}`` of whole solves."""
    config = load_config(raw)
    found = {}
    plain = {k: v for k, v in raw.items() if k != "record"}
    for parameter in derivative_parameters(config.tables, raw["record"]["derivatives"]):
        h = DELTA * abs(parameter.value)
        sides = []
        for value in (parameter.value + h, parameter.value - h):
            moved = copy.deepcopy(plain)
            holder = moved
            for part in parameter.path[:-1]:
                holder = holder[part]
            holder[parameter.path[-1]] = value
            sides.append(recorded_outputs(run(moved)))
        found[parameter.name] = {o: (sides[0][o] - sides[1][o]) / (2 * h) for o in sides[0]}
    return found


def largest_relative_difference(raw: dict) -> float:
    """Solve with ``[record] derivatives`` and compare every derivative with the whole-solve
    reference (see the module's measure); returns the largest relative difference."""
    raw = copy.deepcopy(raw)
    raw.setdefault("solver", {}).update(tolerance=TOLERANCE, energy_tolerance=TOLERANCE ** 2)
    ds = run(raw)
    reference = whole_solve_differences(raw)
    derivative = ds.derivative
    outputs = list(np.asarray(derivative.output))
    # one definition of the recorded outputs: the adjoint's are the sweep's
    assert outputs == list(recorded_outputs(ds))
    flags = dict(zip(outputs, np.asarray(ds.derivative_flag)))
    values = recorded_outputs(ds)
    kinds = {o: o.split(".")[0] for o in outputs}
    floor = {"area_fraction": 1e-3, "beta1_max": 1e-3, "mean_ray_angle": 1.0, "reaction": values["strain_energy"],
             "reaction_moment": values["strain_energy"]}
    scale = {o: max([abs(values[q]) for q in outputs if kinds[q] == kinds[o]]
                    + [floor.get(kinds[o], 0.0)]) for o in outputs}
    parameters = {p.name: p for p in derivative_parameters(load_config(raw).tables,
                                                           raw["record"]["derivatives"])}
    worst = 0.0
    for name, by_output in reference.items():
        for output, expected in by_output.items():
            flag = DERIVATIVE_FLAGS[flags[output]]
            assert flag in ("differentiable", "piecewise_constant"), (output, flag)
            got = float(derivative.sel(output=output, parameter=name))
            size = max(abs(expected), scale[output] / abs(parameters[name].value))
            worst = max(worst, abs(got - expected) / size)
            assert abs(got - expected) <= AGREEMENT * size, (
                f"d {output} / d {name}: adjoint {got:.10e}, whole solves {expected:.10e}")
    return worst


def film(basis: str, wrinkling: str) -> dict:
    """The sheared film: a 2 x 1 sheet clamped at the bottom, its top edge moved along and
    up (0.05, 0.01), its sides free: wrinkled over most of it, taut and slack elsewhere."""
    return {
        "geometry": {"kind": "rectangle", "size": [2.0, 1.0]},
        "nodes": {"spacing": 0.25}, "approximant": BASES[basis], "material": dict(MATERIAL),
        "wrinkling": {"type": wrinkling}, "analysis": {"kinematics": "finite"},
        "boundary": {"fixed": [{"name": "clamp", "on": {"edge": "bottom"}}],
                     "displacement": [{"name": "shear", "on": {"edge": "top"},
                                       "value": [0.05, 0.01]}]},
        "output": {"probes": [{"name": "middle", "at": [1.0, 0.5]}]},
        "record": {"derivatives": ["material.youngs_modulus", "material.poisson_ratio",
                                   "material.thickness", "boundary.displacement.0.value"]},
    }


def taut_sheet(basis: str) -> dict:
    """A square clamped at the bottom, its top pulled up 10 % and along, a traction on its
    right edge: taut, finite strain, the plain law."""
    return {
        "geometry": {"kind": "rectangle", "size": [1.0, 1.0]},
        "nodes": {"spacing": 0.25}, "approximant": BASES[basis], "material": dict(MATERIAL),
        "analysis": {"kinematics": "finite"},
        "boundary": {"fixed": [{"name": "clamp", "on": {"edge": "bottom"}}],
                     "displacement": [{"name": "pull", "on": {"edge": "top"},
                                       "value": [0.05, 0.1]}]},
        "load": {"traction": [{"on": {"edge": "right"}, "vector": [2.0, 1.0]}]},
        "output": {"probes": [{"name": "middle", "at": [0.5, 0.5]}]},
        "record": {"derivatives": ["material.youngs_modulus", "material.thickness",
                                   "load.traction.0.vector", "boundary.displacement.0.value"]},
    }


def lame_annulus(basis: str, wrinkling: str = "slack-extended") -> dict:
    """Lamé's annulus (tests/test_tension_field.py): the hole pulled in by a normal traction
    4, the rim out by 1; radial wrinkles round the hole; small strain."""
    r_in, r_out = 0.2, 1.0
    return {
        "geometry": {"kind": "annulus", "inner_radius": r_in, "outer_radius": r_out},
        "nodes": {"spacing": 0.15}, "approximant": BASES[basis],
        "material": {"type": "linear-elastic", "youngs_modulus": 1000.0, "poisson_ratio": 0.3},
        "wrinkling": {"type": wrinkling}, "analysis": {"kinematics": "small"},
        "boundary": {"fixed": [
            {"name": "x-axis", "on": {"box": [[r_in * 0.9, -1e-9], [r_out * 1.1, 1e-9]]},
             "components": ["y"]},
            {"name": "y-axis", "on": {"box": [[-1e-9, r_in * 0.9], [1e-9, r_out * 1.1]]},
             "components": ["x"]}]},
        "load": {"traction": [{"on": {"boundary": "inner"}, "normal": 4.0},
                              {"on": {"boundary": "outer"}, "normal": 1.0}]},
        "output": {"probes": [{"name": "rim", "at": [0.0, 0.6]}]},
        "record": {"derivatives": ["material.youngs_modulus", "material.poisson_ratio",
                                   "load.traction.0.normal", "load.traction.1.normal"]},
    }


FAST_FILMS = [("p1", "slack-extended"), ("mls", "slack-extended"), ("p2", "beta-continuous"),
              ("rkpm", "roddeman"), ("erkm", "slack-extended")]
SLOW_FILMS = [(b, w) for b in BASES for w in WRINKLE_MODELS if (b, w) not in FAST_FILMS]


@pytest.mark.parametrize("basis, wrinkling", FAST_FILMS + [
    pytest.param(b, w, marks=pytest.mark.slow) for b, w in SLOW_FILMS])
def test_the_wrinkled_film_agrees_with_whole_solves(basis, wrinkling):
    """The sheared film, by E, ν, t and the prescribed shear: the adjoint's derivatives are
    those of whole solves, to 1e-6 relative, every output differentiable (the area
    fractions piecewise constant)."""
    assert largest_relative_difference(film(basis, wrinkling)) <= AGREEMENT


@pytest.mark.parametrize("basis", ["p1", "mls", pytest.param("p2", marks=pytest.mark.slow),
                                   pytest.param("rkpm", marks=pytest.mark.slow),
                                   pytest.param("erkm", marks=pytest.mark.slow)])
def test_a_taut_finite_strain_sheet_agrees_with_whole_solves(basis):
    """A taut sheet under finite strain, by E, t, a traction and a prescribed displacement
    (multipliers for the elements, Nitsche for the mesh-free bases, whose Jacobian is not
    symmetric: the transpose is solved)."""
    assert largest_relative_difference(taut_sheet(basis)) <= AGREEMENT


@pytest.mark.parametrize("basis, wrinkling", [("p2", "slack-extended")] + [
    pytest.param(b, w, marks=pytest.mark.slow)
    for b, w in [("p1", "slack-extended"), ("mls", "slack-extended"), ("rkpm", "slack-extended"),
                 ("erkm", "slack-extended"), ("p2", "beta-continuous"), ("p2", "roddeman")]])
def test_lame_annulus_agrees_with_whole_solves(basis, wrinkling):
    """Lamé's annulus, by E, ν and both pressures (radial wrinkles round the hole)."""
    assert largest_relative_difference(lame_annulus(basis, wrinkling)) <= AGREEMENT


def test_the_penalty_method_agrees_with_whole_solves():
    """With penalty conditions the reactions are ``α (G d − g)``, ``α`` of the tangent at
    rest (moving with E): the derivatives still agree.  (A small penalty factor: the
    residual's round-off floor is ``100 ε α`` (README, Solver), and the reference's error
    ``floor / δ`` must stay below 1e-6.)"""
    raw = taut_sheet("p1")
    raw["boundary"]["method"] = "penalty"
    raw["boundary"]["penalty"] = 100.0
    assert largest_relative_difference(raw) <= AGREEMENT


@pytest.mark.parametrize("path, named", [
    ("material.young", "material.youngs_modulus"),
    ("geometry.size", "boundary.displacement.0.value"),
    ("load.traction.3.vector", "material.thickness"),
    ("material.type", "material.poisson_ratio")])
def test_a_bad_derivative_path_is_refused_with_the_valid_ones(path, named):
    """A path that names no differentiable number is refused when the config is read,
    before any work, by a message naming it and the valid paths."""
    raw = film("p1", "slack-extended")
    raw["record"]["derivatives"] = ["material.thickness", path]
    with pytest.raises(ConfigError) as caught:
        load_config(raw)
    assert repr(path) in str(caught.value) and named in str(caught.value)


def test_a_vector_parameter_gives_one_derivative_per_component():
    config = load_config(taut_sheet("p1"))
    names = [p.name for p in derivative_parameters(config.tables, ["load.traction.0.vector",
                                                                    "load.traction.0.vector.1"])]
    assert names == ["load.traction.0.vector.0", "load.traction.0.vector.1"]


def test_an_output_at_a_state_switch_is_flagged():
    """A strip pulled along under small strain with free sides carries no stress across:
    its minor principal stress is zero, every point lies on the switch between taut and
    wrinkled, and every output's derivative is flagged ``near_state_switch`` (the area
    fractions NaN), not silently differenced."""
    raw = {
        "geometry": {"kind": "rectangle", "size": [2.0, 1.0]}, "nodes": {"spacing": 0.5},
        "approximant": {"type": "fem"}, "material": dict(MATERIAL),
        "wrinkling": {"type": "slack-extended"}, "analysis": {"kinematics": "small"},
        "boundary": {"fixed": [{"on": {"edge": "left"}, "components": ["x"]},
                               {"on": {"point": [0.0, 0.0]}, "components": ["y"]}],
                     "displacement": [{"on": {"edge": "right"}, "value": [0.01, 0.0],
                                       "components": ["x"]}]},
        "record": {"derivatives": ["material.youngs_modulus"]},
    }
    ds = run(raw)
    flags = [DERIVATIVE_FLAGS[f] for f in np.asarray(ds.derivative_flag)]
    assert ds.derivative.attrs["points_near_state_switch"] > 0
    # the strip carries no transverse stiffness: where an output's adjoint solve meets that
    # undetermined direction the tangent is singular to working precision, flagged, and NaN
    assert "near_state_switch" in flags and set(flags) <= {"near_state_switch",
                                                           "singular_tangent"}
    singular = np.array([f == "singular_tangent" for f in flags])
    assert np.isnan(np.asarray(ds.derivative)[singular]).all()
    fractions = ds.derivative.sel(output=["area_fraction.wrinkled", "area_fraction.slack"])
    assert np.isnan(fractions).all()


def test_the_area_fractions_are_flagged_piecewise_constant_and_units_are_given():
    """Away from a switch the area fractions' derivatives are zero and flagged piecewise
    constant; every derivative's units are the output's over the parameter's."""
    ds = run(film("p2", "slack-extended"))
    flag = ds.derivative_flag.sel(output="area_fraction.wrinkled")
    assert DERIVATIVE_FLAGS[int(flag)] == "piecewise_constant"
    assert float(ds.derivative.sel(output="area_fraction.wrinkled",
                                   parameter="material.thickness")) == 0.0
    units = ds.derivative_units
    assert units.sel(output="reaction.clamp.x", parameter="material.thickness").item() == "N/m"
    assert units.sel(output="probe_displacement.middle.x",
                     parameter="material.youngs_modulus").item() == "m/(N m-2)"
    assert units.sel(output="strain_energy", parameter="material.poisson_ratio").item() == "N m"
    assert ds.derivative_flag.attrs["flag_meanings"].split() == list(DERIVATIVE_FLAGS)


# -- derivative-based global sensitivity measures of a sweep ------------------------------------

def test_a_sweep_recording_derivatives_gives_the_derivative_based_measures(tmp_path):
    """The strip of tests/test_sensitivity.py, u = s L / (E t) with s, E, t uniform, swept by
    a Sobol' design recording the adjoint derivatives: ``ν_i = E[(∂u/∂p_i)²]`` is the sample
    mean of the closed-form derivatives ``L/(E t)``, ``−u/E``, ``−u/t``, and the bound
    ``(b − a)²/π² ν_i / Var u`` (Sobol' & Kucherenko 2009) lies above the closed-form total
    index of each factor."""
    from sensitivity_cases import LENGTH, RANGES, TRACTION, sobol_sweep, strip_tip_indices
    from sensitivity_cases import write_sweep

    from tensionfield.sweeps import load_sweep, run_sweep
    from tensionfield.sweeps.sensitivity import (poincare_constant, sensitivity_indices,
                                                 summary_lines)

    keys = list(RANGES)
    text = sobol_sweep(4).replace("[record]\n", f"[record]\nderivatives = {keys!r}\n".replace(
        "'", '"'))
    ds = run_sweep(load_sweep(write_sweep(tmp_path, text)), tmp_path / "sobol.nc", workers=1,
                   progress=lambda line: None)
    assert int((ds.status == 0).sum()) == ds.sizes["sample"] == 32
    s, modulus, thickness = (ds[k.replace(".", "_")].values for k in keys)
    u = s * LENGTH / (modulus * thickness)
    slopes = {TRACTION: LENGTH / (modulus * thickness), keys[1]: -u / modulus,
              keys[2]: -u / thickness}
    tip = ds.derivative.sel(output="probe_displacement.tip.x")
    for key, slope in slopes.items():
        np.testing.assert_allclose(tip.sel(derivative_parameter=key), slope, rtol=1e-6)
    indices = sensitivity_indices(ds).sel(output="probe_displacement.tip.x")
    for key in keys:
        nu = float(np.mean(slopes[key] ** 2))
        assert float(indices.dgsm.sel(parameter=key)) == pytest.approx(nu, rel=1e-6)
        a, b = RANGES[key]
        constant = poincare_constant({"distribution": "uniform", "min": a, "max": b})
        assert constant == pytest.approx((b - a) ** 2 / np.pi ** 2)
        bound = float(indices.dgsm_total_bound.sel(parameter=key))
        assert bound == pytest.approx(constant * nu / np.var(u, ddof=1), rel=1e-6)
    assert int(indices.dgsm_sample_count) == 32
    whole = sensitivity_indices(ds)
    assert any("DGSM" in line for line in summary_lines(whole))
    from tensionfield.output.index_plot import plot_indices

    assert plot_indices(whole, tmp_path / "indices.png").stat().st_size > 0
    # the bound of the exact measures (32 Saltelli runs estimate them roughly only)
    # above the exact total indices: E[X^k] of a uniform X on [a, b], k = 2, -2, -4
    def moment(key, k):
        a, b = RANGES[key]
        return (b ** (k + 1) - a ** (k + 1)) / ((k + 1) * (b - a))

    m = {key: moment(key, 1) if key == TRACTION else np.log(RANGES[key][1] / RANGES[key][0])
         / (RANGES[key][1] - RANGES[key][0]) for key in keys}
    q = {key: moment(key, 2 if key == TRACTION else -2) for key in keys}
    variance = np.prod(list(q.values())) - np.prod([v ** 2 for v in m.values()])
    exact_nu = {TRACTION: q[keys[1]] * q[keys[2]],
                keys[1]: q[TRACTION] * moment(keys[1], -4) * q[keys[2]],
                keys[2]: q[TRACTION] * q[keys[1]] * moment(keys[2], -4)}
    _, total, _ = strip_tip_indices()
    for j, key in enumerate(keys):
        a, b = RANGES[key]
        assert (b - a) ** 2 / np.pi ** 2 * exact_nu[key] / variance >= total[j]
