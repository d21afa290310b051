"""The tangent assembly: the compiled loop into the node-pair pattern is the sparse product
``K = Bᵀ (W A B)`` (the reference), value for value and entry for entry, for every basis, and
it is the derivative of the assembled internal force."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from tensionfield.physics.assembly import Assembler, BlockPattern, displacement_gradient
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
        H = displacement_gradient(problem.rule.shape, c.reshape(-1, 2))
        response = problem.model.evaluate(H, cells=problem.rule.cells,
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


@pytest.mark.parametrize("symmetric", [False, True])
def test_a_pattern_that_misses_a_pair_is_an_error_not_a_wrong_tangent(symmetric):
    """The compiled loop looks each node pair up in its pattern; a pattern without one (a
    defect) raises instead of adding the block elsewhere: for the full fill (an unsymmetric
    tangent, the pattern missing one pair) and for the upper one (a symmetric tangent, the
    pattern missing a pair and its mirror, so that it stays symmetric)."""
    problem = problem_with(APPROXIMANTS["mls"])
    assembler = Assembler(problem.rule.shape, problem.rule.weights, backend="numba")
    tangent = np.random.default_rng(4).standard_normal((len(problem.rule.weights), 2, 2, 2, 2))
    if symmetric:
        tangent = tangent + tangent.transpose(0, 3, 4, 1, 2)
    pattern = assembler._pattern
    n = len(pattern.indptr) - 1
    rows = np.repeat(np.arange(n), np.diff(pattern.indptr))
    # the last pair of the first row, (0, c) with c > 0, and with the symmetric tangent (c, 0)
    last = pattern.indptr[1] - 1
    assert pattern.columns[last] > 0
    drop = [last]
    if symmetric:
        drop.append(int(np.flatnonzero((rows == pattern.columns[last])
                                       & (pattern.columns == 0))[0]))
    keep = np.ones(len(pattern.columns), dtype=bool)
    keep[drop] = False
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows[keep], minlength=n))])
    assembler._pattern = BlockPattern.of(indptr, pattern.columns[keep])
    assert (assembler._pattern.source is not None) == symmetric
    with pytest.raises(RuntimeError, match="missing from the pattern"):
        assembler.tangent(tangent)


def symmetric_part(tangent):
    return 0.5 * (tangent + tangent.transpose(0, 3, 4, 1, 2))


@pytest.mark.parametrize("name", list(APPROXIMANTS))
def test_a_symmetric_tangent_is_filled_from_its_upper_blocks(name):
    """A tangent with the major symmetry up to round-off (1e-15 of its size, as a potential's
    second derivative computed in floating point): the compiled tangent fills the blocks on and
    above the diagonal and mirrors them, so it is exactly symmetric, and it is the reference's
    to round-off; with Roddeman's cell coupling (symmetric moduli) too."""
    rng = np.random.default_rng(7)
    for wrinkling in ("slack-extended", "roddeman"):
        problem = problem_with(APPROXIMANTS[name], wrinkling)
        shape, weights = problem.rule.shape, problem.rule.weights.copy()
        weights[::7] = 0.0
        n = len(weights)
        tangent = symmetric_part(rng.standard_normal((n, 2, 2, 2, 2)))
        tangent += 1e-15 * rng.standard_normal(tangent.shape)
        cell = None
        if wrinkling == "roddeman":
            cells = np.asarray(problem.rule.cells)
            moduli = symmetric_part(rng.standard_normal((int(cells.max()) + 1, 2, 2, 2, 2)))
            moduli[::3] = 0.0
            cell = CellTangent(cells, moduli, np.eye(2) + 0.2 * rng.standard_normal((n, 2, 2)))
        reference = Assembler(shape, weights, backend="numpy").tangent(tangent, cell)
        compiled = Assembler(shape, weights, backend="numba").tangent(tangent, cell)
        assert (compiled != compiled.T).nnz == 0, "not filled from the upper blocks"
        scale = np.abs(reference.data).max()
        assert abs(compiled - reference).max() <= 1e-13 * scale


def test_a_tangent_that_is_not_symmetric_is_not_symmetrised():
    """A major asymmetry of 1e-9 of the tangent's size (above round-off) is assembled as it is:
    the compiled tangent keeps it, as the reference does."""
    problem = problem_with(APPROXIMANTS["mls"])
    shape, weights = problem.rule.shape, problem.rule.weights
    rng = np.random.default_rng(8)
    tangent = symmetric_part(rng.standard_normal((len(weights), 2, 2, 2, 2)))
    tangent += 1e-9 * rng.standard_normal(tangent.shape)
    reference = Assembler(shape, weights, backend="numpy").tangent(tangent)
    compiled = Assembler(shape, weights, backend="numba").tangent(tangent)
    scale = np.abs(reference.data).max()
    assert abs(compiled - reference).max() <= 1e-13 * scale
    assert abs(compiled - compiled.T).max() > 1e-11 * scale


def test_a_block_pattern_knows_whether_it_is_symmetric():
    """The mirror map of a symmetric pattern sends each entry below the diagonal to its
    transpose's place; a pattern without its mirror pairs has none."""
    dense = np.array([[1, 1, 0, 1], [1, 1, 1, 0], [0, 1, 0, 0], [1, 0, 0, 1]])
    csr = sp.csr_array(dense)
    pattern = BlockPattern.of(csr.indptr, csr.indices)
    rows = np.repeat(np.arange(4), np.diff(csr.indptr))
    assert pattern.source is not None
    assert np.array_equal(rows[pattern.source], csr.indices[pattern.lower])
    assert np.array_equal(csr.indices[pattern.source], rows[pattern.lower])
    assert np.array_equal(csr.indices[pattern.upper_start[[0, 1, 3]]], [0, 1, 3])
    dense[2, 1] = 0
    csr = sp.csr_array(dense)
    assert BlockPattern.of(csr.indptr, csr.indices).source is None


@pytest.mark.parametrize("name", ["fem-2", "mls"])
def test_the_strain_operator_of_some_cells_is_their_rows_of_the_whole(name):
    """``cell_strain_operator(cell, only=c)``, built from the points of the cells ``c`` alone
    (Nitsche's boundary hosts), is the rows of those cells in the whole operator."""
    problem = problem_with(APPROXIMANTS[name], "roddeman")
    rng = np.random.default_rng(9)
    n = len(problem.rule.weights)
    cells = np.asarray(problem.rule.cells)
    m = int(cells.max()) + 1
    cell = CellTangent(cells, rng.standard_normal((m, 2, 2, 2, 2)),
                       np.eye(2) + 0.2 * rng.standard_normal((n, 2, 2)))
    assembler = problem.assembler
    whole, area = assembler.cell_strain_operator(cell)
    only = np.array([m - 1, 0, m // 2])
    part, part_area = assembler.cell_strain_operator(cell, only=only)
    rows = (4 * only[:, None] + np.arange(4)).ravel()
    assert part.shape == (4 * len(only), whole.shape[1])
    assert abs(part - whole[rows]).max() <= 1e-14 * abs(whole).max()
    assert np.array_equal(area, part_area)


@pytest.mark.parametrize("name", list(APPROXIMANTS))
def test_the_assembler_s_displacement_gradient_is_the_supports_sum(name):
    """``B c`` (the assembler's operator) is ``Σ_a c_(I_a) ⊗ ∇Ψ_a`` over each point's support."""
    problem = problem_with(APPROXIMANTS[name])
    c = np.random.default_rng(10).standard_normal((problem.rule.shape.n_dofs, 2))
    expected = displacement_gradient(problem.rule.shape, c)
    got = problem.assembler.displacement_gradient(c.ravel())
    assert got.shape == expected.shape
    assert np.abs(got - expected).max() <= 1e-13 * np.abs(expected).max()
