"""The tangent assembly: the compiled loop into the node-pair pattern is the sparse product
``K = Bᵀ (W A B)`` (the reference), value for value and entry for entry, for every basis, and
it is the derivative of the assembled internal force."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from tensionfield.physics.assembly import Assembler, displacement_gradient
from tensionfield.physics.constitutive import CellTangent
from tensionfield.problem.config import load_config
from tensionfield.solution.solver import build_problem

pytest.importorskip("numba")

APPROXIMANTS = {
    "fem-1": {"type": "fem", "order": 1},
    "fem-2": {"type": "fem", "order": 2},
    "mls": {"type": "mls"},
    "rkpm": {"type": "rkpm"},
    "erkm": {"type": "erkm"},
}


def problem_with(approximant: dict, wrinkling: str = "slack-extended"):
    return build_problem(load_config({
        "geometry": {"kind": "polygon", "vertices": [[0, 0], [2, 0], [2, 1], [1, 0.6], [0, 1]]},
        "nodes": {"spacing": 0.2, "layout": "scattered", "seed": 5},
        "approximant": approximant,
        "material": {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3},
        "wrinkling": {"type": wrinkling},
        "analysis": {"kinematics": "finite"},
        "boundary": {"fixed": [{"on": {"edge": 0}}]},
    }))


@pytest.mark.parametrize("name", list(APPROXIMANTS))
def test_compiled_tangent_is_the_sparse_product(name):
    """A random, unsymmetric pointwise tangent (and some points of zero weight): the same
    entries, the same pattern, values to round-off."""
    problem = problem_with(APPROXIMANTS[name])
    shape, weights = problem.rule.shape, problem.rule.weights.copy()
    weights[::7] = 0.0
    tangent = np.random.default_rng(1).standard_normal((len(weights), 2, 2, 2, 2))
    reference = Assembler(shape, weights, backend="numpy").tangent(tangent)
    compiled = Assembler(shape, weights, backend="numba").tangent(tangent)
    assert compiled.has_sorted_indices
    reference.sort_indices()
    assert np.array_equal(compiled.indptr, reference.indptr)
    assert np.array_equal(compiled.indices, reference.indices)
    scale = np.abs(reference.data).max()
    assert np.abs(compiled.data - reference.data).max() <= 1e-13 * scale


@pytest.mark.parametrize("name", list(APPROXIMANTS))
def test_compiled_cell_tangent_is_the_sparse_product(name):
    """Roddeman's cell coupling ``Σ_c W_c Ḡ_cᵀ ΔC_c Ḡ_c`` with random moduli (a third of the
    cells taut: none), deformation gradients and zero-weight points, plus a pointwise part:
    the reference's entries to round-off, in a pattern that holds them all."""
    problem = problem_with(APPROXIMANTS[name], "roddeman")
    shape, weights = problem.rule.shape, problem.rule.weights.copy()
    weights[::7] = 0.0
    rng = np.random.default_rng(3)
    n = len(weights)
    cells = np.asarray(problem.rule.cells)
    m = int(cells.max()) + 1
    moduli = rng.standard_normal((m, 2, 2, 2, 2))
    moduli[::3] = 0.0
    cell = CellTangent(cells, moduli, np.eye(2) + 0.2 * rng.standard_normal((n, 2, 2)))
    tangent = rng.standard_normal((n, 2, 2, 2, 2))
    reference = Assembler(shape, weights, backend="numpy").tangent(tangent, cell)
    compiled = Assembler(shape, weights, backend="numba").tangent(tangent, cell)
    assert compiled.has_sorted_indices
    scale = np.abs(reference.data).max()
    assert abs(compiled - reference).max() <= 1e-13 * scale
    # every entry of the reference is in the compiled pattern
    structural = sp.csr_array((np.ones(compiled.nnz), compiled.indices, compiled.indptr),
                              shape=compiled.shape)
    assert (abs(reference) > 0).multiply(structural).nnz == (abs(reference) > 0).nnz


@pytest.mark.parametrize("name", ["fem-2", "erkm"])
@pytest.mark.parametrize("wrinkling", ["slack-extended", "roddeman"])
def test_compiled_tangent_is_the_derivative_of_the_internal_force(name, wrinkling):
    """``K v = d/dt f_int(d + t v)`` at a random strained, partly wrinkled state (central
    differences; the relaxed law is smooth away from its state boundaries)."""
    problem = problem_with(APPROXIMANTS[name], wrinkling)
    assert problem.assembler.backend == "numba"
    rng = np.random.default_rng(2)
    # random coefficients: strains of either sign, taut and wrinkled points
    coefficients = 0.02 * rng.standard_normal(2 * problem.approximant.n_dofs)
    v = rng.standard_normal(coefficients.shape)

    def force(c):
        F = np.eye(2) + displacement_gradient(problem.rule.shape, c.reshape(-1, 2))
        response = problem.model.evaluate(F, cells=problem.rule.cells,
                                          weights=problem.rule.weights)
        return problem.assembler.internal_force(response.membrane_force), response

    _, response = force(coefficients)
    states = np.bincount(np.asarray(response.fields["state"].values).ravel(), minlength=3)
    assert states[0] > 0 and states[1] > 0, states
    K = problem.assembler.tangent(response.tangent, response.cell_tangent)
    h = 1e-6
    difference = (force(coefficients + h * v)[0] - force(coefficients - h * v)[0]) / (2 * h)
    assert np.linalg.norm(K @ v - difference) <= 1e-6 * np.linalg.norm(difference)


def test_an_unknown_backend_is_refused():
    problem = problem_with(APPROXIMANTS["fem-1"])
    with pytest.raises(ValueError, match="backend must be one of"):
        Assembler(problem.rule.shape, problem.rule.weights, backend="cuda")


def test_a_pattern_that_misses_a_pair_is_an_error_not_a_wrong_tangent():
    """The compiled loop looks each node pair up in its pattern; a pattern without one (a
    defect) raises instead of adding the block elsewhere."""
    problem = problem_with(APPROXIMANTS["mls"])
    assembler = Assembler(problem.rule.shape, problem.rule.weights, backend="numba")
    tangent = np.random.default_rng(4).standard_normal((len(problem.rule.weights), 2, 2, 2, 2))
    indptr, columns = assembler._block_indptr, assembler._block_columns
    # drop the last pair of the first row
    assembler._block_columns = np.delete(columns, indptr[1] - 1)
    assembler._block_indptr = np.concatenate([indptr[:1], indptr[1:] - 1])
    with pytest.raises(RuntimeError, match="missing from the pattern"):
        assembler.tangent(tangent)
