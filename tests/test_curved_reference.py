"""Curved references (3-D triangle meshes) with P1 and P2 finite elements: a pressurised
cylinder against its closed form, rigid motions and a uniform stretch, the tangent with the
pressure's load stiffness, dead load, and the refusals.

The pressurised half cylinder (radius ``R``, length ``L``, ``θ ∈ [0, π]``; :mod:`curved_cases`)
is held by the symmetry planes ``y = 0`` (``u_y = 0`` on θ = 0 and π) and ``x = 0`` (``u_x = 0``
on the crown θ = π/2), and axially at both ends (``u_z = 0``: the axial stretch is 1).  Its
state is homogeneous: the radius ``r = λR``.  With the second Piola–Kirchhoff membrane force
``S_θ = E t/(1 − ν²) E_θ`` of St. Venant–Kirchhoff material (``E_z = 0``, ``E_θ = (λ² − 1)/2``)
the true hoop force per unit deformed length is ``n_θ = λ S_θ`` (``J = λ``), and equilibrium
with the follower pressure ``p`` is ``n_θ = p r`` (Laplace), so

    S_θ = p R,     λ = √(1 + 2 (1 − ν²) p R / (E t)),     w = (λ − 1) R,

exact at any load; at small load ``w → (1 − ν²) p R² / (E t)`` (``N_z = ν N_θ``: plane strain
in the axial direction), the linear-elastic closed form.  The first Piola membrane force's
hoop column has the length ``λ S_θ = p r``.
"""

from __future__ import annotations

import numpy as np
import pytest

from curved_cases import (LENGTH, MODULUS, POISSON, RADIUS, THICKNESS, cylinder_config,
                          half_cylinder, write_msh)
from tensionfield.errors import ConfigError
from tensionfield.problem.config import load_config
from tensionfield.solution.equilibrium import Equilibrium
from tensionfield.solution.solver import build_problem, solve

#: p R / (E t): a finite hoop strain (1e-3), where λ differs from the linear answer by 1e-4
LOAD = 1e-3


def _mesh(tmp_path, n, order, jitter=0.1):
    return write_msh(tmp_path / f"cylinder_{order}_{n}.msh", *half_cylinder(n, order, jitter))


def _cylinder(tmp_path, n, order, load=LOAD, jitter=0.1, **extra):
    pressure = load * MODULUS * THICKNESS / RADIUS
    return build_problem(load_config(cylinder_config(_mesh(tmp_path, n, order, jitter), order,
                                                     pressure, **extra)))


def _errors(problem, load=LOAD):
    """Relative errors of (the largest nodal radial expansion, the nodes' mean expansion, the
    largest hoop force) against the closed form."""
    step = solve(problem).steps[-1]
    lam = np.sqrt(1.0 + 2.0 * (1.0 - POISSON**2) * load)
    w_exact = (lam - 1.0) * RADIUS
    X = problem.discretisation.surface
    u = problem.node_shape.interpolate(step.coefficients)
    radius = np.linalg.norm((X + u)[:, :2], axis=1)
    nodal = np.abs(radius - RADIUS - w_exact).max() / w_exact
    volume = abs(np.mean(radius) - RADIUS - w_exact) / w_exact
    P = step.response.membrane_force[problem.rule.weights > 0]
    p = load * MODULUS * THICKNESS / RADIUS
    hoop = np.abs(np.linalg.norm(P[:, :, 1], axis=1) / (p * lam * RADIUS) - 1.0).max()
    return nodal, volume, hoop


def test_the_closed_form_is_the_linear_one_at_small_load():
    """(Of the closed form itself, no code under test.)"""
    load = 1e-8
    lam = np.sqrt(1.0 + 2.0 * (1.0 - POISSON**2) * load)
    assert (lam - 1.0) / ((1.0 - POISSON**2) * load) == pytest.approx(1.0, abs=1e-7)


def test_pressurised_cylinder_p2_converges_at_third_order(tmp_path):
    """Isoparametric P2 on a jittered mesh, three meshes: the largest nodal error of the
    radial expansion falls at a fitted rate above 2.5 (measured 3.1: 8.4e-3, 1.2e-3, 1.1e-4)
    and the hoop force ``|P e_θ| = p r`` at every point within 0.2 % on the finest (1.6e-4)."""
    sizes = np.array([4, 8, 16])
    found = np.array([_errors(_cylinder(tmp_path, n, 2)) for n in sizes])
    slope = -np.polyfit(np.log(sizes), np.log(found[:, 0]), 1)[0]
    assert slope > 2.5, found
    assert found[-1, 0] < 1e-3 and found[-1, 2] < 2e-3, found


def test_pressurised_cylinder_p1_converges_in_the_mean(tmp_path):
    """P1 flat facets: the nodes' mean expansion converges at second order or faster (a fitted
    rate above 1.6; measured 9.7e-3, 3.2e-3, 6.2e-4); P2 is more accurate on every mesh.  (P1's nodal values carry
    the consistent pressure load's uneven shares of each node, which a membrane cylinder,
    stiff radially by its hoop strain alone, does not smooth along its generators.)"""
    sizes = np.array([4, 8, 16])
    p1 = np.array([_errors(_cylinder(tmp_path, n, 1)) for n in sizes])
    slope = -np.polyfit(np.log(sizes), np.log(p1[:, 1]), 1)[0]
    assert slope > 1.6, p1
    p2 = np.array([_errors(_cylinder(tmp_path, n, 2)) for n in sizes[:2]])
    assert np.all(p2[:, 1] < p1[:2, 1]), (p1, p2)


def _rest(tmp_path, order):
    problem = _cylinder(tmp_path, 4, order, jitter=0.2)
    X = problem.approximant.reference_positions
    return problem, X


def _internal(problem, u):
    a = problem.assembler
    H = a.displacement_gradient(u.reshape(-1))
    response = problem.model.evaluate(H, cells=problem.rule.cells, weights=problem.rule.weights)
    return H, response, a.internal_force(response.membrane_force)


@pytest.mark.parametrize("order", [1, 2])
def test_a_rigid_motion_of_a_curved_mesh_is_free_of_force(tmp_path, order):
    """``u = (Q − I) X + c`` (a finite rotation, a translation): the interpolant is exact for
    both orders (P2 isoparametric: ``X_h`` is interpolated by the same functions), so the
    strain vanishes to round-off and so does the internal force."""
    problem, X = _rest(tmp_path, order)
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    angle = 0.7
    K = np.cross(np.eye(3), axis)
    Q = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    u = X @ (Q - np.eye(3)).T + np.array([0.3, -0.2, 0.5])
    H, response, force = _internal(problem, u)
    assert np.abs(problem.model.strain(H)).max() < 1e-13
    scale = MODULUS * THICKNESS * RADIUS
    assert np.abs(force).max() < 1e-11 * scale


@pytest.mark.parametrize("order", [1, 2])
def test_a_uniform_dilation_is_reproduced(tmp_path, order):
    """``x = λ X`` on a curved (jittered) mesh: ``C = λ² I`` in every tangent frame, so the
    Green strain is ``(λ² − 1)/2 I`` at every point and the second Piola force
    ``E t/(1 − ν) (λ² − 1)/2 I`` (computed here from the closed form of St. Venant–Kirchhoff)."""
    problem, X = _rest(tmp_path, order)
    lam = 1.01
    H, response, _ = _internal(problem, (lam - 1.0) * X)
    strain = problem.model.strain(H)
    expected = 0.5 * (lam**2 - 1.0)
    assert np.abs(strain - expected * np.eye(2)).max() < 1e-13
    # P̃ = F̃ S with F̃ = λ Q̃ (Q̃ orthonormal columns): |P̃ e_J| = λ S
    S = MODULUS * THICKNESS / (1.0 - POISSON) * expected
    P = response.membrane_force
    assert np.allclose(np.linalg.norm(P, axis=1), lam * S, rtol=1e-11)


@pytest.mark.parametrize("order", [1, 2])
def test_the_tangent_with_pressure_matches_finite_differences(tmp_path, order):
    """The residual's Jacobian (membrane in the tangent frames, follower pressure) against
    central differences of the residual, at a perturbed state of a jittered curved mesh."""
    problem = _cylinder(tmp_path, 3, order, load=1e-2, jitter=0.2)
    eq = Equilibrium(problem, {})
    rng = np.random.default_rng(4)
    d = 0.02 * RADIUS * rng.standard_normal(problem.approximant.n_dofs * 3)
    lam = np.zeros(eq.G.shape[0])
    K = eq.tangent(eq.evaluate(d, lam, 1.0)).toarray()
    step = 1e-7
    for j in rng.choice(len(d), 20, replace=False):
        e = np.zeros_like(d)
        e[j] = step
        fd = (eq.evaluate(d + e, lam, 1.0).residual
              - eq.evaluate(d - e, lam, 1.0).residual) / (2 * step)
        assert np.abs(fd - K[:, j]).max() <= 1e-6 * np.abs(K).max()


@pytest.mark.parametrize("order, tolerance", [(1, 2e-2), (2, 1e-4)])
def test_dead_load_is_per_unit_area_of_the_curved_surface(tmp_path, order, tolerance):
    """``[load] body = [0, 0, −q]``: the load vector's resultant is ``−q`` times the surface's
    area ``π R L`` (P1: the facets' area, short by O(h²); P2 the curved elements')."""
    q = 2.0
    config = cylinder_config(_mesh(tmp_path, 8, order), order, 0.0)
    config["load"] = {"body": [0.0, 0.0, -q]}
    problem = build_problem(load_config(config))
    total = problem.external_force.reshape(-1, 3).sum(axis=0)
    area = np.pi * RADIUS * LENGTH
    assert np.abs(total[:2]).max() < 1e-12 * q * area
    assert abs(total[2] / (-q * area) - 1.0) < tolerance


def test_results_hold_positions_in_space(tmp_path):
    from tensionfield.output.results import to_dataset

    problem = _cylinder(tmp_path, 2, 2)
    ds = to_dataset(solve(problem))
    X = ds["reference_position"].values
    assert X.shape[1] == 3
    assert np.allclose(np.linalg.norm(X[:, :2], axis=1), RADIUS)
    points = ds["point_position"].values
    assert np.abs(np.linalg.norm(points[:, :2], axis=1) - RADIUS).max() < 1e-2


@pytest.mark.parametrize("change, message", [
    ({"approximant": {"type": "mls"}},
     r"'mls' works on plane references only .*use a basis that supports a curved reference "
     r"\('fem'\)"),
    ({"approximant": {"type": "erkm"}}, r"'erkm' works on plane references only"),
    ({"approximant": {"type": "rkpm"}}, r"'rkpm' works on plane references only"),
    ({"analysis": {"dimension": 2}}, r"is curved .* set \[analysis\] dimension = 3"),
    ({"boundary": {"method": "nitsche", "fixed": [{"on": {"group": "z0"}}]}},
     "'nitsche' is not offered on a curved reference"),
    ({"output": {"probes": [{"name": "c", "at": [0.0, 1.0]}]}},
     r"output.probes\[0\].at = \[0.0, 1.0\]: give a point of the curved reference surface"),
    ({"output": {"probes": [{"name": "c", "at": [0.0, 2.0 * RADIUS, 0.5 * LENGTH]}]}},
     r"off the membrane's reference surface; give a point on the surface \(the nearest is "),
])
def test_what_a_curved_reference_does_not_support_is_refused(tmp_path, change, message):
    config = cylinder_config(_mesh(tmp_path, 2, 1), 1, 1.0)
    config.update(change)
    if change.get("analysis", {}).get("dimension") == 2:     # a plane config otherwise
        config["load"] = {}
        config["boundary"] = {"fixed": [{"on": {"boundary": "all"}}]}
    with pytest.raises(ConfigError, match=message):
        build_problem(load_config(config))


def test_an_inconsistently_oriented_mesh_is_refused(tmp_path):
    points, tri, lines = half_cylinder(2, 1)
    tri = tri.copy()
    tri[0, [1, 2]] = tri[0, [2, 1]]
    path = write_msh(tmp_path / "flipped.msh", points, tri, lines)
    with pytest.raises(ConfigError, match="not consistently oriented"):
        build_problem(load_config(cylinder_config(path, 1, 1.0)))


def test_a_closed_ring_is_refused(tmp_path):
    """A full cylinder open at both ends has two boundary loops: not a topological disk."""
    n = 6
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.concatenate([np.column_stack([np.cos(t), np.sin(t), np.zeros(n)]),
                           np.column_stack([np.cos(t), np.sin(t), np.ones(n)])])
    a, b = np.arange(n), (np.arange(n) + 1) % n
    tri = np.concatenate([np.column_stack([a, b, b + n]), np.column_stack([a, b + n, a + n])])
    path = write_msh(tmp_path / "ring.msh", ring, tri, {})
    config = cylinder_config(path, 1, 1.0)
    config["boundary"] = {"fixed": [{"on": {"boundary": "all"}}]}
    with pytest.raises(ConfigError, match="more than one boundary loop"):
        build_problem(load_config(config))


@pytest.mark.parametrize("order", [1, 2])
def test_a_probe_on_the_surface_reads_the_expansion(tmp_path, order):
    """A probe at the crown (θ = π/2, mid-length), given in space: it is reported at its foot
    on the mesh and reads the radial expansion along y, with nothing along x.  On this regular
    mesh (no jitter) measured: P1 −0.44 %, P2 −0.033 %."""
    config = cylinder_config(_mesh(tmp_path, 8, order, jitter=0.0), order,
                             LOAD * MODULUS * THICKNESS / RADIUS)
    config["output"] = {"probes": [{"name": "crown", "at": [0.0, RADIUS, 0.5 * LENGTH]}]}
    problem = build_problem(load_config(config))
    foot = problem.probe_positions[0]
    assert abs(np.linalg.norm(foot[:2]) - RADIUS) < 0.01 * RADIUS
    step = solve(problem).steps[-1]
    u = problem.probe_shape.interpolate(step.coefficients)[0]
    w_exact = (np.sqrt(1.0 + 2.0 * (1.0 - POISSON**2) * LOAD) - 1.0) * RADIUS
    assert abs(u[0]) < 1e-6 * w_exact
    assert abs(u[1] / w_exact - 1.0) < (1e-3 if order == 2 else 1e-2)
