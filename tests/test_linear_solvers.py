"""The linear solvers of tensionfield.solution.linear_solvers: accuracy against a dense solve, the
auto rule's fall-backs (an indefinite matrix, a saddle point), the errors for a missing library,
and the record of which factorisation a run used."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from tensionfield.errors import ConfigError, SolverError
from tensionfield.problem.config import load_config
from tensionfield.solution.linear_solvers import (
    CHOLMOD_MISSING,
    DENSE_MAX_UNKNOWNS,
    KINDS,
    NotPositiveDefinite,
    SolverUnavailable,
    cholmod_available,
    factorise,
    is_dense,
    is_symmetric,
    rigid_body_modes,
)
from tensionfield.solution.solver import build_problem



def laplacian(n: int) -> sp.csr_array:
    """The 5-point Laplacian on an n x n grid with Dirichlet ends (SPD)."""
    T = sp.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(n, n))
    eye = sp.eye_array(n)
    return sp.csr_array(sp.kron(T, eye) + sp.kron(eye, T))


def penalty_stiffness(approximant: dict, spacing: float):
    """``K + α GᵀG`` of a small-strain square clamped on its left edge (SPD), its right-hand
    side and the rigid-body modes of its dofs."""
    raw = {"geometry": {"kind": "rectangle", "size": [1.0, 1.0]},
           "nodes": {"spacing": spacing}, "approximant": approximant,
           "material": {"type": "linear-elastic", "youngs_modulus": 100.0,
                        "poisson_ratio": 0.3},
           "analysis": {"kinematics": "small"},
           "boundary": {"method": "penalty", "penalty": 1e4,
                        "fixed": [{"on": {"edge": "left"}}]},
           "load": {"traction": [{"on": {"edge": "right"}, "vector": [1.0, 0.5]}]}}
    p = build_problem(load_config(raw))
    H = np.zeros((p.rule.n_points, 2, 2))
    response = p.model.evaluate(H, cells=p.rule.cells, weights=p.rule.weights)
    K = p.assembler.tangent(response.tangent, response.cell_tangent)
    alpha = p.config["boundary"]["penalty"] * float(np.mean(np.abs(K.diagonal())))
    G = p.constraints.matrix
    return (sp.csr_array(K + alpha * (G.T @ G)), p.external_force,
            rigid_body_modes(p.approximant.dof_positions))


def available_kinds():
    return list(KINDS)


def test_a_cholmod_binding_comes_with_the_package():
    """cholespy is a dependency (wheels only), so every install has a Cholesky: CI runs the
    Cholesky tests instead of skipping them."""
    from tensionfield.solution import cholmod

    assert cholmod_available() and cholmod.binding() in cholmod.BINDINGS


def dense_error(A, x, rhs) -> float:
    exact = np.linalg.solve(A.toarray(), rhs)
    return float(np.linalg.norm(x - exact) / np.linalg.norm(exact))


@pytest.mark.parametrize("kind", available_kinds())
def test_kinds_solve_a_laplacian(kind):
    """κ(A) ~ 400 here: a direct solve is exact to ~κ·eps, CG to its tolerance times κ."""
    A = laplacian(24)
    rhs = np.random.default_rng(1).standard_normal(A.shape[0])
    solver = factorise(A, kind)
    assert solver.name == ("cholesky" if kind == "auto" else kind)
    bound = 1e-12 if solver.name != "amg" else 400 * 1e-10
    assert dense_error(A, solver.solve(rhs), rhs) < bound
    assert solver.fill >= A.nnz // 2 and solver.setup_time >= 0.0


@pytest.mark.slow
@pytest.mark.parametrize("kind", available_kinds())
@pytest.mark.parametrize("approximant, spacing", [({"type": "fem", "order": 1}, 1 / 16),
                                                  ({"type": "fem", "order": 2}, 1 / 8),
                                                  ({"type": "mls", "degree": 1}, 1 / 12)],
                         ids=["P1", "P2", "MLS1"])
def test_kinds_solve_an_elastic_stiffness(kind, approximant, spacing):
    """The penalty stiffness of the project's own discretisations (κ ~ 1e7–1e8) solved as a
    dense LU does: residual and difference from the dense solution at round-off times κ for the
    direct kinds (measured 1e-13 and 1e-12), at the tolerance for AMG."""
    A, rhs, modes = penalty_stiffness(approximant, spacing)
    assert is_symmetric(A)
    options = {"near_nullspace": modes, "tolerance": 1e-12} if kind == "amg" else {}
    solver = factorise(A, kind, **options)
    x = solver.solve(rhs)
    assert np.linalg.norm(A @ x - rhs) / np.linalg.norm(rhs) < 1e-10
    assert dense_error(A, x, rhs) < 1e-9


def test_auto_takes_cholesky_for_spd():
    A = laplacian(10)
    assert factorise(A).name == "cholesky"
    assert factorise(A, symmetric=False).name == "lu"         # the caller's word is taken


def test_auto_falls_back_to_lu_on_indefinite_symmetric():
    """A shifted Laplacian (eigenvalues of both signs) is symmetric but not positive definite:
    CHOLMOD refuses it and LU solves it."""
    A = sp.csr_array(laplacian(12) - 1.0 * sp.eye_array(144))
    eigenvalues = np.linalg.eigvalsh(A.toarray())
    assert eigenvalues.min() < 0 < eigenvalues.max() and is_symmetric(A)
    rhs = np.linspace(-1.0, 1.0, 144)
    solver = factorise(A)
    assert solver.name == "lu"
    assert dense_error(A, solver.solve(rhs), rhs) < 1e-12


@pytest.mark.parametrize("shift", [1.0, 0.75], ids=["zero-pivot", "negative-pivot"])
def test_cholesky_refuses_indefinite(shift):
    """Either kind of failed pivot (exactly zero, or negative, which a simplicial LDLᵀ would
    pass silently) is reported, with what to use instead."""
    A = sp.csr_array(laplacian(12) - shift * sp.eye_array(144))
    with pytest.raises(NotPositiveDefinite, match="linear_solver = 'lu'"):
        factorise(A, "cholesky")
    small = sp.csr_array([[2.0, 1.0], [1.0, -3.0]])
    with pytest.raises(NotPositiveDefinite):
        factorise(small, "cholesky")


def test_auto_takes_lu_for_non_symmetric():
    rng = np.random.default_rng(2)
    A = sp.csr_array(laplacian(10) + sp.random_array((100, 100), density=0.02, rng=rng))
    assert not is_symmetric(A)
    rhs = rng.standard_normal(100)
    solver = factorise(A)
    assert solver.name == "lu"
    assert dense_error(A, solver.solve(rhs), rhs) < 1e-12
    for kind in ("cholesky", "amg"):
        with pytest.raises(ConfigError, match="needs a symmetric matrix"):
            factorise(A, kind)


def test_unknown_kind():
    with pytest.raises(ConfigError, match="one of auto, lu, dense, cholesky, amg, got 'qr'"):
        factorise(laplacian(3), "qr")


@pytest.mark.parametrize("kind", ["lu", "dense"])
def test_lu_singular_matrix_message(kind):
    A = sp.csr_array(np.diag([1.0, 2.0, 0.0]))
    with pytest.raises(SolverError, match="the linear system is singular .*regularization"):
        factorise(A, kind)


def test_auto_takes_dense_lu_for_a_small_matrix_that_is_mostly_non_zeros():
    """Half the entries of a 300 x 300 matrix stored (a wide mesh-free stencil on few nodes):
    LAPACK's LU, exact to round-off; the Laplacian's 1 % stays with SuperLU; beyond
    DENSE_MAX_UNKNOWNS rows even a full matrix is not copied dense."""
    rng = np.random.default_rng(5)
    A = sp.csr_array(sp.random_array((300, 300), density=0.5, rng=rng) + 40.0 * sp.eye_array(300))
    assert is_dense(A) and not is_symmetric(A)
    rhs = rng.standard_normal(300)
    solver = factorise(A)
    assert solver.name == "dense" and solver.fill == 300**2
    assert dense_error(A, solver.solve(rhs), rhs) < 1e-13
    assert factorise(laplacian(12)).name == "cholesky"         # (sparse)
    wide = sp.csr_array(np.ones((1, DENSE_MAX_UNKNOWNS + 1)))
    assert not is_dense(sp.block_array([[wide]] * (DENSE_MAX_UNKNOWNS + 1)))


def test_cholesky_without_a_binding_says_what_to_install(monkeypatch):
    """Neither binding importable (both hidden): asked for explicitly, the message says what to
    install; auto falls back to LU silently."""
    import sys

    from tensionfield.solution import cholmod

    for name in ("sksparse", "sksparse.cholmod", "cholespy"):
        monkeypatch.setitem(sys.modules, name, None)
    cholmod.binding.cache_clear()
    try:
        assert not cholmod_available()
        with pytest.raises(SolverUnavailable) as info:
            factorise(laplacian(4), "cholesky")
        assert CHOLMOD_MISSING in str(info.value) and isinstance(info.value, ImportError)
        assert "pip install cholespy" in CHOLMOD_MISSING
        assert factorise(laplacian(6)).name == "lu"      # (16 x 16 would be dense)
    finally:
        cholmod.binding.cache_clear()


@pytest.mark.parametrize("kind", ["lu", "dense"])
def test_lu_apply_is_one_substitution_and_solve_refines(kind):
    """``apply`` is the plain LU solve (the GMRES preconditioner of newton.py), ``solve`` adds a
    refinement step: on a badly scaled matrix the refined residual is no larger."""
    rng = np.random.default_rng(4)
    scale = sp.diags_array(10.0 ** rng.uniform(-4, 4, 144))
    A = sp.csr_array(scale @ laplacian(12) @ scale + sp.random_array((144, 144), density=0.05,
                                                                     rng=rng))
    rhs = rng.standard_normal(144)
    solver = factorise(A, kind)
    once, refined = solver.apply(rhs), solver.solve(rhs)
    assert np.linalg.norm(A @ refined - rhs) <= np.linalg.norm(A @ once - rhs) * (1 + 1e-12)
    assert np.allclose(refined, once + solver.apply(rhs - A @ once), rtol=0, atol=0)


@pytest.mark.slow
def test_amg_reports_non_convergence():
    A = laplacian(16)
    solver = factorise(A, "amg", tolerance=1e-14, max_iterations=2)
    with pytest.raises(NotPositiveDefinite, match="did not reach the relative residual"):
        solver.solve(np.ones(A.shape[0]))


def test_rigid_body_modes_are_the_null_space_of_an_unconstrained_stiffness():
    raw = {"geometry": {"kind": "rectangle", "size": [2.0, 1.0]}, "nodes": {"spacing": 0.25},
           "approximant": {"type": "fem", "order": 2},
           "material": {"type": "linear-elastic", "youngs_modulus": 10.0,
                        "poisson_ratio": 0.25},
           "analysis": {"kinematics": "small"},
           "boundary": {"method": "penalty", "fixed": [{"on": {"edge": "left"}}]}}
    p = build_problem(load_config(raw))
    H = np.zeros((p.rule.n_points, 2, 2))
    K = p.assembler.tangent(p.model.evaluate(H, cells=p.rule.cells,
                                             weights=p.rule.weights).tangent)
    modes = rigid_body_modes(p.approximant.dof_positions)
    assert modes.shape == (K.shape[0], 3)
    assert np.abs(K @ modes).max() < 1e-10 * abs(K).max() * np.abs(modes).max()


def test_cholesky_in_a_given_order_and_in_its_own():
    """A banded order (the mesh-free choice: kept by scikit-sparse, ignored by cholespy, which
    orders by itself) and CHOLMOD's own order (the FEM choice) give the same solution;
    where the factor is exposed the band of the RCM order fills more on a 2D grid."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    A = laplacian(20)
    rhs = np.random.default_rng(5).standard_normal(A.shape[0])
    banded = factorise(A, "cholesky", order=reverse_cuthill_mckee(A, symmetric_mode=True))
    own = factorise(A, "cholesky", order=None)
    for solver in (banded, own):
        assert dense_error(A, solver.solve(rhs), rhs) < 1e-12
    if not own.fill_estimated:
        assert banded.fill > own.fill


def test_envelope_fill_bounds_the_banded_cholesky_factor():
    """A Cholesky factor without pivoting lies inside the envelope of its matrix (George & Liu
    1981, ch. 4): the nnz(L) of a dense Cholesky in the RCM order is at most
    :func:`envelope_fill`, with equality for a band that fills completely (a tridiagonal
    matrix); the estimate a hidden factor reports is that bound."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    from tensionfield.solution.linear_solvers import envelope_fill

    A, _, _ = penalty_stiffness({"type": "fem", "order": 1}, 1 / 6)
    order = reverse_cuthill_mckee(A, symmetric_mode=True)
    L = np.linalg.cholesky(A[order][:, order].toarray())
    assert np.count_nonzero(L) <= envelope_fill(A)
    T = sp.csr_array(sp.diags_array([-1.0, 2.0, -1.0], offsets=[-1, 0, 1], shape=(30, 30)))
    assert np.count_nonzero(np.linalg.cholesky(T.toarray())) == envelope_fill(T) == 59
    solver = factorise(A, "cholesky")
    assert solver.fill == envelope_fill(A) if solver.fill_estimated else solver.fill > 0


def test_cholesky_solves_a_stiffness_to_round_off():
    """Cholesky is backward stable (Higham 2002, Theorem 10.3): on the SPD penalty stiffness of
    a P1 square (κ ~ 1e7) one solve, no refinement, leaves a relative residual below 1e-12,
    and the answer is the dense solve's to κ·eps."""
    A, rhs, _ = penalty_stiffness({"type": "fem", "order": 1}, 1 / 12)
    solver = factorise(A, "cholesky")
    x = solver.solve(rhs)
    assert np.linalg.norm(A @ x - rhs) / np.linalg.norm(rhs) < 1e-12
    assert dense_error(A, x, rhs) < 1e-9


def test_a_failed_cholesky_prints_nothing(capfd):
    """CHOLMOD reports a failed pivot on the C library's standard output; the fall-back to LU
    under auto is silent (the run's summary is not interleaved with it)."""
    A = sp.csr_array(laplacian(12) - 0.75 * sp.eye_array(144))
    assert factorise(A).name == "lu"
    out, err = capfd.readouterr()
    assert "CHOLMOD" not in out + err


def saddle_point(spacing: float = 1 / 8):
    """The Newton system of multipliers: the small-strain stiffness of a P1 square bordered by
    the constraint rows of its clamped left edge, ``[[K, Gᵀ], [G, 0]]`` (symmetric, indefinite:
    as many negative eigenvalues as rows of G), and a right-hand side."""
    raw = {"geometry": {"kind": "rectangle", "size": [1.0, 1.0]},
           "nodes": {"spacing": spacing}, "approximant": {"type": "fem", "order": 1},
           "material": {"type": "linear-elastic", "youngs_modulus": 100.0,
                        "poisson_ratio": 0.3},
           "analysis": {"kinematics": "small"},
           "boundary": {"method": "lagrange", "fixed": [{"on": {"edge": "left"}}]},
           "load": {"traction": [{"on": {"edge": "right"}, "vector": [1.0, 0.5]}]}}
    p = build_problem(load_config(raw))
    H = np.zeros((p.rule.n_points, 2, 2))
    response = p.model.evaluate(H, cells=p.rule.cells, weights=p.rule.weights)
    K = p.assembler.tangent(response.tangent, response.cell_tangent)
    G = p.constraints.matrix
    A = sp.csr_array(sp.block_array([[K, G.T], [G, None]]))
    return A, np.concatenate([p.external_force, np.zeros(G.shape[0])]), G.shape[0]


def test_a_saddle_point_is_solved_by_lu_under_auto():
    """Multipliers make the system indefinite: Cholesky refuses it, auto solves it by LU,
    after a failed Cholesky where it is not told, at once where the caller says so
    (``definite=False``, as the Newton solver does for multiplier rows)."""
    import tensionfield.solution.linear_solvers as ls

    A, rhs, rows = saddle_point()
    eigenvalues = np.linalg.eigvalsh(A.toarray())
    assert is_symmetric(A) and int(np.sum(eigenvalues < 0)) == rows
    with pytest.raises(NotPositiveDefinite):
        factorise(A, "cholesky")
    for definite in (None, False):
        solver = factorise(A, "auto", definite=definite)
        assert solver.name == "lu"
        assert dense_error(A, solver.solve(rhs), rhs) < 1e-12

    def refuse(*args, **kwargs):
        raise AssertionError("a Cholesky was attempted")

    original = ls.CholeskyFactorisation
    ls.CholeskyFactorisation = refuse
    try:
        assert factorise(A, "auto", definite=False).name == "lu"
    finally:
        ls.CholeskyFactorisation = original


def uniaxial_patch(method: str, kind: str, strain: float = 1e-6) -> dict:
    """The linear patch (a 2 x 1 rectangle pulled by a uniform traction, ``x`` held on the left
    edge, ``y`` on the bottom one) with the given boundary method and linear solver: the exact
    answer is ``u = ε (x, −ν y)``, which P1 reproduces."""
    youngs = 1e6
    return {"geometry": {"kind": "rectangle", "size": [2.0, 1.0]}, "nodes": {"spacing": 0.25},
            "approximant": {"type": "fem", "order": 1},
            "material": {"type": "linear-elastic", "youngs_modulus": youngs,
                         "poisson_ratio": 0.3},
            "analysis": {"kinematics": "small"},
            "boundary": {"method": method,
                         "fixed": [{"on": {"edge": "left"}, "components": ["x"]},
                                   {"on": {"edge": "bottom"}, "components": ["y"]}]},
            "load": {"traction": [{"on": {"edge": "right"}, "vector": [strain * youngs, 0.0]}]},
            "solver": {"linear_solver": kind}}


@pytest.mark.parametrize("kind", KINDS)
def test_every_linear_solver_solves_a_problem_end_to_end(kind):
    """Each ``[solver] linear_solver`` value runs a whole solve (``amg`` and ``cholesky`` with a
    symmetric positive definite system: Nitsche's conditions) and reproduces the exact linear
    field."""
    from tensionfield.solution.solver import solve

    method = "nitsche" if kind in ("amg", "cholesky") else "lagrange"
    config = load_config(uniaxial_patch(method, kind))
    solution = solve(build_problem(config))
    step = solution.steps[-1]
    nodes = solution.problem.discretisation.nodes
    u = solution.problem.node_shape.interpolate(step.coefficients)
    exact = 1e-6 * np.stack([nodes[:, 0], -0.3 * nodes[:, 1]], axis=1)
    # AMG-preconditioned CG stops at its relative residual of 1e-10, the factorisations at
    # round-off
    tolerance = 1e-9 if kind == "amg" else 1e-12
    assert np.abs(u - exact).max() <= tolerance * 2e-6
    assert step.iterations == 1


@pytest.mark.parametrize("kind", ["amg", "cholesky"])
def test_spd_solvers_are_refused_for_a_saddle_point_before_any_work(kind):
    """Multipliers make the Newton system indefinite, which neither conjugate gradients nor a
    Cholesky factorisation solves: the config is refused when the problem is built
    (``tensionfield check`` stops there)."""
    with pytest.raises(ConfigError, match="saddle point"):
        build_problem(load_config(uniaxial_patch("lagrange", kind)))


def stretched_sheet(kind: str, method: str = "penalty") -> dict:
    """A finite-strain P1 sheet, clamped on the left and pulled 20 % on the right,
    neo-Hookean: several Newton corrections in two load steps."""
    return {"geometry": {"kind": "rectangle", "size": [2.0, 1.0]}, "nodes": {"spacing": 0.2},
            "approximant": {"type": "fem", "order": 1},
            "material": {"type": "neo-hookean", "shear_modulus": 400.0},
            "boundary": {"method": method,
                         "fixed": [{"on": {"edge": "left"}}],
                         "displacement": [{"on": {"edge": "right"}, "value": [0.4, 0.1]}]},
            "solver": {"linear_solver": kind, "steps": 2}}


def test_cholesky_and_lu_give_one_answer_and_the_record_names_the_factorisation():
    """A finite-strain solve with penalty conditions (symmetric positive definite tangents; at
    finite strain Nitsche's Jacobian is not symmetric, 1 % of its size here, and goes to LU)
    with ``linear_solver = "cholesky"`` ends where the one with ``"lu"``
    does, to 1e-10 of the largest displacement (both are exact solves of the same systems;
    Newton's iterates differ by round-off); each step's record and the result file say which
    factorisation made every factor."""
    from tensionfield.output.results import to_dataset
    from tensionfield.solution.solver import solve

    answers = {}
    for kind in ("cholesky", "lu"):
        solution = solve(build_problem(load_config(stretched_sheet(kind))))
        answers[kind] = np.stack([s.coefficients for s in solution.steps])
        for step in solution.steps:
            (label, count), = step.factorised_by
            assert label.split(" (")[0] == kind and count == step.factorisations > 0
        summary = to_dataset(solution).attrs["factorisations"]
        assert summary.startswith(f"factorised by {solution.steps[0].factorised_by[0][0]} ")
    scale = np.abs(answers["lu"]).max()
    assert scale > 0.1 and np.abs(answers["cholesky"] - answers["lu"]).max() <= 1e-10 * scale


def test_auto_names_cholesky_and_takes_lu_at_once_for_multipliers(monkeypatch):
    """Under ``auto`` the penalty sheet is factorised by Cholesky (and the result file and
    summary say so, with the LU it would fall back to at 0); with multipliers by LU with no
    Cholesky attempted (the Newton solver knows the saddle point)."""
    from tensionfield.output.results import to_dataset
    from tensionfield.solution import cholmod
    from tensionfield.solution.solver import solve

    penalty = solve(build_problem(load_config(stretched_sheet("auto"))))
    ds = to_dataset(penalty)
    label = f"cholesky ({cholmod.binding()})"
    assert list(ds.linear_solver.values) == [label]
    assert int(ds.factorisations.sum()) == sum(s.factorisations for s in penalty.steps)
    total = int(ds.factorisations.sum())
    assert ds.attrs["factorisations"] == f"factorised by {label} {total} times, lu 0 times"
    import tensionfield.solution.linear_solvers as ls

    def refuse(*args, **kwargs):
        raise AssertionError("a Cholesky was attempted on a saddle point")

    monkeypatch.setattr(ls, "CholeskyFactorisation", refuse)
    lagrange = solve(build_problem(load_config(stretched_sheet("auto", "lagrange"))))
    assert {label for s in lagrange.steps for label, _ in s.factorised_by} == {"lu"}
