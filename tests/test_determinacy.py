"""Where an equilibrium does not determine the displacements (tensionfield.solution.determinacy).

The exact relaxed energy is flat along some directions (slack zones, wrinkles that follow
them): there, to second order, the admissible variations ``v`` (``G v = 0``) with ``K v = 0``.
The filter must find exactly the nodes such a ``v`` moves: compared with a dense generalised
eigen-decomposition of the tangent on the admissible variations, with two equilibria of one
problem that differ there, and with states that have no flat direction (taut, regularised).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from tensionfield.output.results import to_dataset
from tensionfield.problem.config import load_config
from tensionfield.solution.determinacy import Determinacy, determinacy
from tensionfield.solution.equilibrium import Equilibrium
from tensionfield.solution.solver import Solution, build_problem, solve

from test_robustness_corpus import RUNNER_MODULE


def sheet(top, approximant=None, boundary=None, residual_stiffness=None, wrinkling="slack-extended"):
    """Unit square (h = 0.2) clamped at the bottom, its top edge moved by ``top``."""
    raw = {
        "geometry": {"kind": "rectangle", "size": [1.0, 1.0]},
        "nodes": {"spacing": 0.2},
        "approximant": approximant or {"type": "fem"},
        "material": {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3},
        "wrinkling": {"type": wrinkling},
        "analysis": {"kinematics": "finite"},
        "boundary": {"fixed": [{"on": {"edge": "bottom"}}],
                     "displacement": [{"on": {"edge": "top"}, "value": list(top)}]},
        "solver": {"steps": 1},
    }
    if residual_stiffness is not None:
        raw["wrinkling"]["residual_stiffness"] = residual_stiffness
    if boundary is not None:
        raw["boundary"]["method"] = boundary
    return build_problem(load_config(raw))


def dense_free_nodes(problem, step, kappa=5.6e-8):
    """The nodes a null mode of ``K v = κ K0 v`` (``κ < kappa``) on the admissible variations
    moves, by a dense eigen-decomposition, and the spectrum (its gap shows the split is
    clear)."""
    eq = Equilibrium(problem, {})
    ev = eq.evaluate(step.coefficients.ravel(), np.asarray(step.multipliers), step.load_factor)
    K = eq.tangent(ev).toarray()
    K0 = eq.initial_tangent().toarray()
    G = eq.G.toarray()
    _, sv, vt = np.linalg.svd(G, full_matrices=True)
    Z = vt[int((sv > 1e-12 * sv.max()).sum()):].T
    kappas, V = sla.eigh(Z.T @ (0.5 * (K + K.T)) @ Z, Z.T @ K0 @ Z)
    null = Z @ V[:, kappas < kappa]
    if null.shape[1] == 0:
        return np.zeros(problem.discretisation.n_nodes, dtype=bool), kappas
    null, _ = np.linalg.qr(null)
    amplitude = np.zeros(problem.discretisation.n_nodes)
    for k in range(null.shape[1]):
        nodal = problem.node_shape.interpolate(null[:, k].reshape(-1, 2))
        amplitude = np.maximum(amplitude, np.linalg.norm(nodal, axis=1))
    # a null mode's amplitude is O(1) where it moves a node, and elsewhere at the level to
    # which the answer is converged: round-off, or with a penalty its floor (2e-6 here, and
    # amplitudes up to 3e-7 elsewhere)
    return amplitude > 1e-4, kappas


@pytest.mark.slow
@pytest.mark.parametrize("top, degree, boundary", [
    ((0.0, -0.05), 1, None), ((0.05, -0.05), 1, None), ((0.05, -0.05), 1, "penalty"),
    ((0.05, -0.05), 2, None)],
    ids=["compressed-P1", "sheared-compressed-P1", "sheared-compressed-P1-penalty",
         "sheared-compressed-P2"])
def test_the_undetermined_nodes_are_those_a_null_mode_of_the_tangent_moves(top, degree,
                                                                            boundary):
    """Exact energy, slack zones: the filter flags exactly the nodes the dense null space
    (κ < 1e-10 of K0) moves, some but not all where the sheet is sheared, and the spectrum has
    a gap of many decades between the null modes and the next.

    The purely compressed sheet has many equilibria of zero energy (the shortening may gather
    in any band of slack points while the rest moves rigidly, at zero strain, hence taut and
    stiff): which one Newton reaches depends on round-off along a path of hundreds of
    corrections, and with it whether any node is left undetermined.  There the filter must
    agree with the dense null space, whatever it holds."""
    problem = sheet(top, {"type": "fem", "degree": degree}, boundary, residual_stiffness=0.0)
    step = solve(problem).steps[-1]
    det = determinacy(problem, step)
    free, kappas = dense_free_nodes(problem, step)
    soft = kappas < 5.6e-8
    print(f"{det.undetermined} of {len(free)} nodes undetermined; {soft.sum()} modes softer "
          f"than 5.6e-8 of K0, the next {kappas[~soft].min():.2e}")
    np.testing.assert_array_equal(~det.determined, free)
    assert det.undetermined < len(free)
    if top[0] != 0.0:
        assert det.undetermined > 0
    # no mode near the threshold: the split is clear
    assert kappas[~soft].min() > 1e-6
    if soft.any():
        assert kappas[soft].max() < 1e-8
        # the flagged amplitudes are O(1), the others at round-off
        assert det.amplitude[~det.determined].min() > 1e-2
    # the others at the level the answer is converged to (a penalty's floor: 2e-6)
    assert det.amplitude[det.determined].max() < (1e-5 if boundary == "penalty" else 1e-7)


@pytest.mark.slow
def test_two_equilibria_of_one_problem_differ_only_where_the_displacement_is_undetermined(
        monkeypatch):
    """Corpus problem 03 (the swinging sheet, P1, quick spacing, exact energy) solved twice, with
    tangents equal to round-off (filled from their upper blocks, and whole): the two equilibria
    have the same potential, and their displacements agree at every node that either answer
    flags determined... except where the two answers' state patterns differ at the border of
    slack: the filter linearises each answer's energy on the state its points are in, and a
    wrinkled point whose ray strain is zero (on the slack border) has a stiffness along the ray
    on one side only; the flat side is missed there (measured: a node next to 11 wrinkled points
    in one answer and 8 in the other, equal potentials to 1e-16, flagged by the second answer
    only; docs/decisions.md, "Determinacy at the slack border").  So: where the answers differ,
    at least one of them flags the node, and at the nodes both flag determined they agree
    (studies/robustness/non_unique.py)."""
    import tensionfield.physics.assembly as assembly

    runner = RUNNER_MODULE
    path = next(runner.PROBLEMS_DIR.glob("03_*.toml"))
    runs = []
    for tolerance in (assembly.SYMMETRY_TOLERANCE, -1.0):
        monkeypatch.setattr(assembly, "SYMMETRY_TOLERANCE", tolerance)
        problem = build_problem(load_config(runner.case_config(path, "P1", "slack-extended",
                                                               True), base_dir=path.parent))
        runs.append((problem, solve(problem).steps[-1]))
    (problem, a), (_, b) = runs
    assert a.residual_stiffness == b.residual_stiffness == 0.0
    ua, ub = (problem.node_shape.interpolate(s.coefficients) for s in (a, b))
    difference = np.linalg.norm(ua - ub, axis=1) / np.abs(ua).max()
    dets = [determinacy(problem, step) for step in (a, b)]
    for det in dets:
        print(f"{det.undetermined} of {len(difference)} nodes undetermined; largest difference "
              f"{difference.max():.2e} of the largest displacement, at determined nodes "
              f"{difference[det.determined].max():.2e}")
        assert 0 < det.undetermined < len(difference) // 2
    both = dets[0].determined & dets[1].determined
    assert difference[both].max() < 1e-7
    amplitude = np.maximum(dets[0].amplitude, dets[1].amplitude)
    assert (amplitude[difference > 1e-7] > 1e-2).all()
    eq = Equilibrium(problem, {})
    pa, pb = (eq.evaluate(s.coefficients.ravel(), np.asarray(s.multipliers), 1.0).potential
              for s in (a, b))
    assert abs(pa - pb) <= 1e-12 * abs(pa)


@pytest.mark.parametrize("top, residual_stiffness", [((0.0, 0.05), 0.0), ((0.05, 0.01), 0.0),
                                                     ((0.05, -0.05), 1e-3)],
                         ids=["stretched-taut", "sheared-wrinkled", "regularised"])
def test_states_without_a_flat_direction_determine_every_node(top, residual_stiffness):
    """A taut sheet, a wrinkled one whose rays all carry tension, and a slack one regularised
    (its residual stiffness keeps 1e-3 of the taut energy everywhere): every node determined,
    as the dense spectrum says (no mode below 1e-10 of K0)."""
    problem = sheet(top, residual_stiffness=residual_stiffness)
    step = solve(problem).steps[-1]
    det = determinacy(problem, step)
    free, kappas = dense_free_nodes(problem, step)
    assert det.undetermined == 0 and not free.any()
    assert kappas.min() > 1e-9


@pytest.mark.slow
@pytest.mark.regularises
def test_a_run_the_solver_regularised_is_judged_by_the_energy_it_was_solved_with():
    """Corpus problem 12 (pure slack) with MLS at quick spacing, its exact energy made to fail
    (every Newton attempt with ``residual_stiffness = 0`` raises, so the continuation and the
    fallback fail too; forced through ``solve(..., iterate=...)``): the solver regularises the
    run (residual_stiffness left out).  Its steps are judged with the regularised tangent,
    which determines every node; the exact model's tangent at the same state leaves many
    undetermined (41 of 49 measured)."""
    import attrs

    from tensionfield.solution.newton import iterate
    from tensionfield.solution.records import IterationsFailed

    def exact_fails(eq, d, lam, s, settings, history, energies):
        if not eq.problem.model.residual_stiffness:
            raise IterationsFailed("forced", (d, lam))
        return iterate(eq, d, lam, s, settings, history, energies)

    path = next(RUNNER_MODULE.PROBLEMS_DIR.glob("12_*.toml"))
    problem = build_problem(load_config(RUNNER_MODULE.case_config(
        path, "MLS", "slack-extended", True), base_dir=path.parent))
    step = solve(problem, iterate=exact_fails).steps[-1]
    assert step.residual_stiffness > 0.0
    assert determinacy(problem, step).undetermined == 0
    exact = attrs.evolve(problem, regularised_model=None)
    assert determinacy(exact, step).undetermined > problem.discretisation.n_nodes // 2


@pytest.mark.parametrize("wrinkling", ["none", "slack-extended"])
def test_a_membrane_taut_everywhere_determines_every_node_without_a_solve(wrinkling):
    problem = sheet((0.0, 0.05), wrinkling=wrinkling)
    step = solve(problem).steps[-1]
    det = determinacy(problem, step)
    assert isinstance(det, Determinacy) and det.directions is None
    assert det.determined.all() and det.undetermined == 0


def test_the_result_marks_the_undetermined_nodes():
    """The dataset's ``displacement_determined`` is the filter's answer per step, a CF flag."""
    problem = sheet((0.05, -0.05), residual_stiffness=0.0)
    solution = solve(problem)
    ds = to_dataset(Solution(problem, solution.steps, {}))
    flag = ds["displacement_determined"]
    assert flag.dims == ("step", "node")
    assert list(flag.attrs["flag_values"]) == [-1, 0, 1]
    assert flag.attrs["flag_meanings"] == "unknown undetermined determined"
    expected = determinacy(problem, solution.steps[-1]).determined
    np.testing.assert_array_equal(flag.isel(step=-1).values.astype(bool), expected)
    assert 0 < int((flag.isel(step=-1) == 0).sum()) < ds.sizes["node"]


def test_a_filter_that_cannot_be_computed_says_unknown_not_determined(monkeypatch):
    """A system the filter cannot factorise: no node is called determined, the result's flag is
    -1 and the run still writes its answer."""
    import tensionfield.solution.determinacy as module
    from tensionfield.errors import SolverError

    problem = sheet((0.05, -0.05), residual_stiffness=0.0)
    solution = solve(problem)

    def singular(*args, **kwargs):
        raise SolverError("singular")

    monkeypatch.setattr(module, "factorise", singular)
    det = determinacy(problem, solution.steps[-1])
    assert not det.known and not det.determined.any() and det.undetermined == 0
    ds = to_dataset(Solution(problem, solution.steps, {}))
    assert (ds["displacement_determined"].values == -1).all()
