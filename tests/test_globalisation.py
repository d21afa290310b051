"""Newton globalised by the total potential energy (issue 9): the potential whose gradient the
residual is, the energy line search and trust region, the smoothed relaxed energy with its
continuation, and the consistent residual stiffness."""

from __future__ import annotations

import io
import types

import attrs
import numpy as np
import pytest

from tensionfield.errors import ConfigError
from tensionfield.output.results import area_ratio, folded_points

from tensionfield.solution import newton
from tensionfield.problem.config import STRATEGIES, load_config
from tensionfield.solution.determinacy import determinacy
from tensionfield.solution.equilibrium import Equilibrium
from tensionfield.solution.newton import iterate
from tensionfield.solution.records import IncrementFailed, IterationsFailed, residual_energy_of
from tensionfield.solution.solver import build_problem, solve
from tensionfield_wrinkle_models.relaxed import (SLACK, TAUT, WRINKLED, neo_hookean_energy,
                                                 relaxed_response, smoothed_relaxed)

Y, NU, D0 = 100.0, 0.3, 1.0



def without(*names):
    """``[solver] strategies`` with ``names`` dropped (the canonical order kept)."""
    return [name for name in STRATEGIES if name not in names]


# Forced Newton failures go through ``solve(..., iterate=...)``: the Newton iteration every
# strategy runs, wrapped (tensionfield.solution.solver.solve documents it); the corrections of
# one increment are watched through an evaluator that records what the iteration asks of it.

class Recording(Equilibrium):
    """An evaluator that records, in order, each correction asked of it (the state it starts
    from, the correction, and the unshifted tangent) and each evaluation."""

    def __init__(self, problem):
        super().__init__(problem, {})
        self.events = []

    def direction(self, ev, damping=0.0, forcing=0.0):
        delta = super().direction(ev, damping, forcing)
        self.events.append(("direction", ev, delta, self.hessian, damping))
        return delta

    def evaluate(self, d, lam, s, fit_multipliers=False):
        ev = super().evaluate(d, lam, s, fit_multipliers)
        self.events.append(("evaluate", ev))
        return ev

    def corrections(self, final):
        """Each globalised correction taken from a state: ``(state, correction, tangent,
        trials, state after)``, the trials the evaluations between it and the next correction
        (with multipliers the first correction from a state off the constraints imposes the
        prescribed motion, in full: it is left out)."""
        start = self.events[0][1]
        imposed = start.relative_violation > self.problem.settings.tolerance
        out = []
        for k, event in enumerate(self.events):
            if event[0] != "direction":
                continue
            later = self.events[k + 1:]
            if later and later[0][0] == "direction":
                continue                # solved again with a larger shift: not taken
            trials = [e[1] for e in later[:next((j for j, e in enumerate(later)
                                                 if e[0] == "direction"), len(later))]]
            after = next((e[1] for e in later if e[0] == "direction"), final)
            out.append((event[1], event[2], event[3], trials, after))
        return out[1:] if imposed else out


def one_increment(problem, gain=None):
    """Newton from rest to the whole load on a recording evaluator (the solve's one increment
    where it converges at once): the evaluator and the converged evaluation."""
    eq = Recording(problem)
    if gain is not None:
        eq.gain = gain
    _, _, ev, solves = iterate(eq, np.zeros(eq.n), np.zeros(eq.G.shape[0]), 1.0,
                               problem.settings, [], [])
    return eq, ev, solves


def random_strains(n=3000, scale=0.01, seed=0):
    rng = np.random.default_rng(seed)
    E = rng.normal(scale=scale, size=(n, 2, 2))
    return 0.5 * (E + np.swapaxes(E, 1, 2))


def test_smoothed_energy_of_zero_width_is_the_closed_form():
    """``½ D0 Y [⟨E2⟩² + ⟨E1 + ν E2⟩²/(1 − ν²)]`` in principal strains is the relaxed energy:
    at zero width its stress and tangent equal the state-by-state closed form (Table 1) in all
    three states."""
    E = random_strains()
    exact = relaxed_response(E, Y, NU, D0)
    assert {TAUT, WRINKLED, SLACK} <= set(np.unique(exact.state))
    W, S, C = smoothed_relaxed(E, Y, NU, D0, 0.0)
    assert np.allclose(W, exact.energy, rtol=0, atol=1e-14)
    assert np.allclose(S, exact.second_piola, rtol=0, atol=1e-12)
    assert np.allclose(C, exact.material_tangent, rtol=0, atol=1e-10)


@pytest.mark.parametrize("slack", [True, False], ids=["slack-extended", "beta-continuous"])
@pytest.mark.parametrize("width", [1e-3, 1e-2])
def test_smoothed_energy_derivatives_by_finite_differences(slack, width):
    """S = ∂W/∂E and C = ∂S/∂E by central differences, in and outside the smoothing band."""
    E = random_strains(n=2000, seed=1)
    W, S, C = smoothed_relaxed(E, Y, NU, D0, width, slack)
    h = 1e-7
    for i in range(2):
        for j in range(2):
            dE = np.zeros((2, 2))
            dE[i, j] += h / 2
            dE[j, i] += h / 2
            Wp, Sp, _ = smoothed_relaxed(E + dE, Y, NU, D0, width, slack)
            Wm, Sm, _ = smoothed_relaxed(E - dE, Y, NU, D0, width, slack)
            assert np.abs((Wp - Wm) / (2 * h) - S[:, i, j]).max() < 1e-7
            sym = 0.5 * (C[:, :, :, i, j] + C[:, :, :, j, i])
            # (relative 1e-6: the band's third derivative ~ Y/width² sets the differences' error)
            assert np.abs((Sp - Sm) / (2 * h) - sym).max() < 1e-6 * np.abs(C).max()


def test_smoothed_energy_is_smooth_at_equal_principal_strains():
    """At equibiaxial strain inside the band, the stress does not jump between the two
    orderings of nearly equal principal strains (a kink the first term's scaling removes)."""
    width = 1e-3
    e = np.linspace(-2 * width, 2 * width, 41)
    split = 1e-9
    a = np.zeros((len(e), 2, 2))
    a[:, 0, 0], a[:, 1, 1] = e + split, e - split
    b = np.zeros((len(e), 2, 2))
    b[:, 0, 0], b[:, 1, 1] = e - split, e + split
    _, Sa, _ = smoothed_relaxed(a, Y, NU, D0, width)
    _, Sb, _ = smoothed_relaxed(b, Y, NU, D0, width)
    # the xx stress of the two is the same to O(split): no switch of branch
    assert np.abs(Sa[:, 0, 0] - Sb[:, 0, 0]).max() < 1e3 * split * Y


def test_residual_stiffness_is_consistent_and_keeps_its_energy_in_every_state():
    """W = (1 − ε) W_rel + ε W_res: stress and tangent are its derivatives for both residual
    energies; with the taut share (the default) taut points are unchanged and a slack point
    carries ε times the unrelaxed stress; with the neo-Hookean one a slack point carries ε
    times its stress and a taut point changes by ε (W_res − W_taut); under small kinematics
    the share is the taut law either way."""
    E = random_strains(n=2000, seed=2)
    eps = 1e-3
    exact = relaxed_response(E, Y, NU, D0)
    taut, slack = exact.state == TAUT, exact.state == SLACK
    r = relaxed_response(E, Y, NU, D0, residual_stiffness=eps)
    assert np.allclose(r.second_piola[taut], exact.second_piola[taut], rtol=0, atol=1e-14)
    assert np.allclose(r.second_piola[slack], eps * exact.unrelaxed_second_piola[slack],
                       rtol=0, atol=1e-14)
    nh = relaxed_response(E, Y, NU, D0, residual_stiffness=eps, residual_energy="neo-hookean")
    lam, mu = Y * NU / (1 - NU**2), Y / (2 * (1 + NU))
    _, S_res, _ = neo_hookean_energy(E, lam, mu, D0)
    assert np.allclose(nh.second_piola[taut],
                       (1 - eps) * exact.second_piola[taut] + eps * S_res[taut],
                       rtol=0, atol=1e-14)
    assert np.allclose(nh.second_piola[slack], eps * S_res[slack], rtol=0, atol=1e-14)
    small = relaxed_response(E, Y, NU, D0, residual_stiffness=eps, kinematics="small",
                             residual_energy="neo-hookean")
    assert np.allclose(small.second_piola, r.second_piola, rtol=0, atol=1e-14)
    h = 1e-7
    for energy in ("taut", "neo-hookean"):
        r = relaxed_response(E, Y, NU, D0, residual_stiffness=eps, residual_energy=energy)
        for i, j in [(0, 0), (0, 1), (1, 1)]:
            dE = np.zeros((2, 2))
            dE[i, j] = dE[j, i] = h / 2 if i != j else h
            plus = relaxed_response(E + dE, Y, NU, D0, residual_stiffness=eps,
                                    residual_energy=energy)
            minus = relaxed_response(E - dE, Y, NU, D0, residual_stiffness=eps,
                                     residual_energy=energy)
            slope = np.einsum("nij,ij->n", r.second_piola, dE) / h
            assert np.abs((plus.energy - minus.energy) / (2 * h) - slope).max() < 1e-7
            fd = (plus.second_piola - minus.second_piola) / (2 * h)
            directional = np.einsum("nijkl,kl->nij", r.material_tangent, dE) / h
            assert np.abs(fd - directional).max() < 1e-5


def test_the_residual_energy_is_svk_to_second_order_and_stiffens_under_compression():
    """The neo-Hookean residual energy has St. Venant–Kirchhoff's energy, stress and tangent at
    rest, its stress differs by O(|E|²) (halving the strain quarters the difference), and under
    uniaxial compression towards zero stretch its stiffness grows and its energy diverges,
    where SVK's stiffness changes sign (the non-convexity that let regularised P2 iterates
    fold)."""
    lam, mu = Y * NU / (1 - NU**2), Y / (2 * (1 + NU))
    E = random_strains(n=500, scale=1.0, seed=5)
    E /= np.linalg.norm(E, axis=(1, 2))[:, None, None]
    gaps = []
    for t in (1e-2, 5e-3):
        _, S_res, C_res = neo_hookean_energy(t * E, lam, mu, D0)
        svk = relaxed_response(t * E, Y, NU, D0, relax=False)
        gaps.append(np.abs(S_res - svk.second_piola).max() / (Y * t**2))
    assert 0.2 < gaps[0] < 10.0 and abs(gaps[1] / gaps[0] - 1.0) < 0.02
    W0, S0, C0 = neo_hookean_energy(np.zeros((1, 2, 2)), lam, mu, D0)
    rest = relaxed_response(np.zeros((1, 2, 2)), Y, NU, D0, relax=False)
    assert W0[0] == 0.0 and np.abs(S0).max() < 1e-14
    assert np.allclose(C0, rest.material_tangent, rtol=1e-14, atol=1e-12)
    stretch = np.array([0.5, 0.2, 0.05, 1e-3])
    Eu = np.zeros((len(stretch), 2, 2))
    Eu[:, 0, 0] = 0.5 * (stretch**2 - 1.0)
    W, S, C = neo_hookean_energy(Eu, lam, mu, D0)
    # d²W/dλ² along the stretch: S11 + λ² C1111 (λ the stretch)
    curvature = S[:, 0, 0] + stretch**2 * C[:, 0, 0, 0, 0]
    assert (curvature > 0).all() and (np.diff(curvature) > 0).all()
    assert np.all(np.diff(W) > 0) and W[-1] > 10 * W[0]
    svk = relaxed_response(Eu, Y, NU, D0, relax=False)
    assert (svk.second_piola[:, 0, 0] + stretch**2 * svk.material_tangent[:, 0, 0, 0, 0])[-1] < 0


def test_which_points_may_fold_follows_the_energy():
    """The relaxed St. Venant–Kirchhoff energy is a function of C = FᵀF, finite at
    det F = 0, in every state: any point may fold (the exact energy and the taut share).  The
    neo-Hookean share's ln J barrier is infinite at det F = 0 (a fold has the finite energy of
    its mirror image: J = |det F|, so a discrete step could jump it): no point may, under
    finite kinematics.  Without the relaxation none may either (compression allowed: SVK's
    spurious equilibria past its limit load)."""
    from tensionfield_wrinkle_models.models import Roddeman, SlackExtended, Unrelaxed
    from tensionfield_wrinkle_models.numerical import NumericalSlackExtended, NumericalUnrelaxed

    nh = {"residual_stiffness": 1e-3, "residual_energy": "neo-hookean"}
    assert SlackExtended(Y, NU, D0).fold_rule == "anywhere"
    assert SlackExtended(Y, NU, D0, residual_stiffness=1e-3).fold_rule == "anywhere"   # taut
    assert SlackExtended(Y, NU, D0, **nh).fold_rule == "nowhere"
    assert SlackExtended(Y, NU, D0, kinematics="small", **nh).fold_rule == "anywhere"
    # Roddeman keeps the share on the cell's mean strain, its points the SVK law
    assert Roddeman(Y, NU, D0, **nh).fold_rule == "anywhere"
    assert Unrelaxed(Y, NU, D0).fold_rule == "nowhere"
    assert NumericalUnrelaxed.fold_rule == "nowhere"
    assert NumericalSlackExtended.fold_rule == "relaxed"     # a taut barrier, as neo-Hookean


def test_a_taut_fold_is_admissible_where_the_energy_is_finite_there():
    """u = (−2.2 x, 0.1 y) folds the sheet over and stretches it both ways (F = diag(−1.2,
    1.1), det F = −1.32, E = diag(0.22, 0.105)): taut everywhere, with the energy of its
    mirror image.  With the relaxed SVK energy (exact, taut share) that is a finite
    potential; with the neo-Hookean share, without the relaxation, and for a neo-Hookean
    material (infinite at det F = 0: a taut point may not fold) it is inadmissible."""
    cases = [(sheet({"type": "fem"}, residual_stiffness=0.0), True),
             (sheet({"type": "fem"}, residual_stiffness=1e-3), True),
             (sheet({"type": "fem"}, wrinkling="roddeman", residual_stiffness=0.0), True),
             (sheet({"type": "fem"}, residual_stiffness=1e-3, residual_energy="neo-hookean"),
              False),
             (sheet({"type": "fem"}, wrinkling="none"), False),
             (sheet({"type": "fem"}, material={"type": "neo-hookean", "shear_modulus": 30.0},
                    residual_stiffness=0.0), False)]
    for problem, admissible in cases:
        eq = Equilibrium(problem, {})
        X = problem.approximant.dof_positions
        d = np.column_stack([-2.2 * X[:, 0], 0.1 * X[:, 1]]).ravel()
        ev = eq.evaluate(d, np.zeros(eq.G.shape[0]), 1.0)
        assert np.all(ev.response.fields["state"].values == TAUT)
        assert np.isfinite(ev.potential) == admissible, problem.model
        assert (ev.inverted == 0) == admissible
        folded = types.SimpleNamespace(coefficients=d.reshape(-1, 2))
        assert np.allclose(area_ratio(problem, folded), -1.2 * 1.1, rtol=1e-12)
        assert folded_points(problem, folded) == np.count_nonzero(problem.rule.weights > 0)
        if admissible:
            mirror = eq.evaluate(np.column_stack([0.2 * X[:, 0], 0.1 * X[:, 1]]).ravel(),
                                 np.zeros(eq.G.shape[0]), 1.0)
            stored = problem.rule.weights @ ev.response.energy
            assert stored == pytest.approx(problem.rule.weights @ mirror.response.energy,
                                           rel=1e-12)


def test_a_step_whose_energy_soared_is_a_poor_one_however_large_its_round_off():
    """The trust region's energy ratio (actual over predicted decrease): a step that raised
    the potential by far more than the round-off of the potentials compared is poor (ratio
    < 0, the gain grows) even where that round-off, of the soaring potential, hides the
    predicted decrease; a prediction below the round-off with no measurable change counts as
    good; otherwise the plain ratio."""
    ratio = newton._energy_ratio
    assert ratio(-0.9, 1.0, 1e-12) == pytest.approx(0.9)
    assert ratio(0.5, 1.0, 1e-12) == pytest.approx(-0.5)
    assert ratio(1.6e22, 1.0, 3.6e9) < 0.0                  # the case in point
    assert ratio(1.6e22, -1.0, 3.6e9) == -np.inf             # no decrease was predicted
    assert ratio(1e-13, 1e-13, 1e-12) == 1.0                 # nothing measurable either way
    assert ratio(-1e-11, 1e-13, 1e-12) == 1.0


def test_a_folded_slack_membrane_is_admissible_only_with_the_exact_energy():
    """u = (−1.5 x, 0) folds the sheet over (F = diag(−0.5, 1), det F = −0.5) and leaves it
    slack everywhere (E11 = −0.375, E22 = 0): the exact relaxed energy is zero there, and the
    taut share finite, a finite potential; with the neo-Hookean share every point is inadmissible and the potential infinite."""
    for eps, energy, admissible in ((0.0, "taut", True), (1e-3, "taut", True),
                                    (1e-3, "neo-hookean", False)):
        problem = sheet({"type": "fem"}, residual_stiffness=eps, residual_energy=energy)
        eq = Equilibrium(problem, {})
        X = problem.approximant.dof_positions
        d = np.column_stack([-1.5 * X[:, 0], 0.0 * X[:, 0]]).ravel()
        ev = eq.evaluate(d, np.zeros(eq.G.shape[0]), 1.0)
        assert np.all(ev.response.fields["state"].values == SLACK)
        assert np.isfinite(ev.potential) == admissible
        assert (ev.inverted == 0) == admissible
    # the solver's own regularisation keeps the configured residual energy
    problem = sheet({"type": "fem"})
    assert problem.regularised_model.residual_energy == "taut"
    assert problem.regularised_model.fold_rule == "anywhere"
    problem = sheet({"type": "fem"}, residual_energy="neo-hookean")
    assert problem.regularised_model.residual_energy == "neo-hookean"
    assert problem.regularised_model.fold_rule == "nowhere"


def test_the_residual_energy_derivatives_at_finite_strain():
    """Central differences of W and S of the neo-Hookean share at strains of order 0.3 (stretches
    0.4–1.6) equal S and dS/dE (second order in h)."""
    lam, mu = Y * NU / (1 - NU**2), Y / (2 * (1 + NU))
    rng = np.random.default_rng(9)
    F = np.eye(2) + 0.3 * rng.standard_normal((400, 2, 2))
    F = F[np.linalg.det(F) > 0.2]
    E = 0.5 * (np.einsum("nki,nkj->nij", F, F) - np.eye(2))
    W, S, T = neo_hookean_energy(E, lam, mu, D0)
    h = 1e-6
    for i, j in [(0, 0), (0, 1), (1, 1)]:
        dE = np.zeros((2, 2))
        dE[i, j] = dE[j, i] = h
        Wp, Sp, _ = neo_hookean_energy(E + dE, lam, mu, D0)
        Wm, Sm, _ = neo_hookean_energy(E - dE, lam, mu, D0)
        slope = np.einsum("nij,ij->n", S, dE) / h
        assert np.abs((Wp - Wm) / (2 * h) - slope).max() < 1e-6 * Y
        directional = np.einsum("nijkl,kl->nij", T, dE) / h
        assert np.abs((Sp - Sm) / (2 * h) - directional).max() < 1e-5 * Y
    # the tangent has the major and minor symmetries
    assert np.allclose(T, np.swapaxes(np.swapaxes(T, 1, 3), 2, 4))
    assert np.allclose(T, np.swapaxes(T, 1, 2))

def sheet(approximant, boundary=None, wrinkling="slack-extended", spacing=0.2,
          residual_stiffness=None, residual_energy=None, material=None, **solver):
    """Unit square clamped at the bottom, its top edge moved (0.05, 0.01): sheared, wrinkled.
    ``residual_stiffness`` None: the key left out (the solver's default)."""
    raw = {
        "geometry": {"kind": "rectangle", "size": [1.0, 1.0]},
        "nodes": {"spacing": spacing},
        "approximant": approximant,
        "material": material or {"type": "linear-elastic", "youngs_modulus": 100.0,
                                 "poisson_ratio": 0.3},
        "wrinkling": {"type": wrinkling},
        "analysis": {"kinematics": "finite"},
        "boundary": {"fixed": [{"on": {"edge": "bottom"}}],
                     "displacement": [{"on": {"edge": "top"}, "value": [0.05, 0.01]}]},
        "solver": {"steps": 1, **solver},
    }
    if residual_stiffness is not None:
        raw["wrinkling"]["residual_stiffness"] = residual_stiffness
    if residual_energy is not None:
        raw["wrinkling"]["residual_energy"] = residual_energy
    if boundary is not None:
        raw["boundary"]["method"] = boundary
    return build_problem(load_config(raw))


@pytest.mark.parametrize("approximant, boundary", [
    ({"type": "fem"}, None), ({"type": "fem"}, "penalty"), ({"type": "mls", "degree": 1}, None)],
    ids=["fem-lagrange", "fem-penalty", "mls-nitsche"])
def test_the_residual_is_the_gradient_of_the_potential(approximant, boundary):
    """Central differences of the total potential Π along random directions equal R·v (with
    multipliers, R is the gradient of the Lagrangian Π + λ·(G d − g); Nitsche under finite
    strain: R less its non-gradient part (D − D₀)ᵀ W g, which is not small here)."""
    problem = sheet(approximant, boundary)
    eq = Equilibrium(problem, {})
    rng = np.random.default_rng(4)
    X = problem.approximant.dof_positions
    d = (0.03 * np.column_stack([X[:, 1], 0.2 * X[:, 0] * X[:, 1]])
         + 1e-3 * rng.standard_normal(X.shape)).ravel()
    lam = rng.standard_normal(eq.G.shape[0])
    ev = eq.evaluate(d, lam, 1.0)
    for _ in range(3):
        v = rng.standard_normal(eq.n)
        h = 1e-6
        fd = (eq.evaluate(d + h * v, lam, 1.0).potential
              - eq.evaluate(d - h * v, lam, 1.0).potential) / (2 * h)
        gradient = ev.residual if ev.non_gradient is None else ev.residual - ev.non_gradient
        exact = float(gradient @ v)
        tol = 1e-6
        assert abs(fd - exact) <= tol * np.abs(ev.residual).sum() * np.abs(v).max()


@pytest.mark.parametrize("approximant", [{"type": "fem"}, {"type": "fem", "order": 2}],
                         ids=["P1", "P2"])
def test_globalisation_decreases_the_energy_monotonically(approximant):
    """Every accepted correction after the one that imposes the prescribed motion lowers the
    total potential (up to its round-off), on a wrinkled sheet solved in one step (its one
    increment, from rest, solved by Newton at once: the solve's own)."""
    problem = sheet(approximant, spacing=0.1)
    solution = solve(problem)
    assert solution.steps[-1].load_factor == 1.0
    assert [a.stage for a in solution.steps[-1].attempts] == ["exact"]
    eq, final, solves = one_increment(problem)
    assert solves == solution.steps[-1].iterations
    records = eq.corrections(final)
    assert len(records) >= 2
    for before, delta, _, trials, after in records:
        assert float(delta[:eq.n] @ before.residual) < 0.0    # a descent direction
        assert after.potential <= before.potential + max(before.energy_noise,
                                                         after.energy_noise)
    assert records[-1][4].potential < records[0][0].potential


@pytest.mark.parametrize("approximant", [{"type": "fem"}, {"type": "fem", "order": 2},
                                         {"type": "mls"}], ids=["P1", "P2", "MLS"])
def test_the_trust_region_alone_lowers_the_energy_and_finds_the_same_answer(approximant):
    """``globalisation = "trust-region"`` (Nocedal & Wright's Algorithm 4.1, no line search):
    every step it takes lowers the total potential (to its round-off), a refused one leaves the
    state as it was and is refused exactly where the energy ratio is at most
    ``accept_ratio``, and the answer is the line search's where the displacement is
    determined (the sheared sheet's equilibrium, exact energy)."""
    problem = sheet(approximant, spacing=0.1, globalisation="trust-region")
    trust = solve(problem).steps[-1]
    assert [a.stage for a in trust.attempts] == ["exact"]
    eq, final, _ = one_increment(problem)
    records = eq.corrections(final)
    assert records
    for before, delta, tangent, trials, after in records:
        assert after.potential <= before.potential + max(before.energy_noise,
                                                         after.energy_noise)
        assert len(trials) == 1                 # one trial point, no line search
        trial, step = trials[0], delta[:eq.n]
        slope, curvature = float(step @ before.residual), float(step @ (tangent @ step))
        if not (np.isfinite(trial.merit) and np.isfinite(trial.potential)):
            ratio = -np.inf
        elif not np.isfinite(before.potential):
            ratio = 1.0                         # from an inadmissible state: any decrease
        else:
            ratio = newton._energy_ratio(newton._merit_change(before, trial, step),
                                         -(slope + 0.5 * curvature),
                                         max(before.energy_noise, trial.energy_noise))
        refused = after is before
        assert refused == (ratio <= problem.settings.accept_ratio)
        assert refused or after is trial
    problem = sheet(approximant, spacing=0.1)
    searched = solve(problem).steps[-1]
    determined = determinacy(problem, searched).determined
    u_trust = problem.node_shape.interpolate(trust.coefficients)[determined]
    u_searched = problem.node_shape.interpolate(searched.coefficients)[determined]
    assert np.abs(u_trust - u_searched).max() <= 1e-8 * np.abs(u_searched).max()


# Quadratic final convergence under the globalisation is tests/test_newton.py's
# test_newton_converges_quadratically (hub torsion, default solver).  On the sheared sheet here
# it is linear at the end (rate ~0.45): points at the free corners sit on the wrinkled/slack
# kink (E2 -> 0) at the solution, where the relaxed energy is not twice differentiable.


def test_continuation_converges_to_the_unsmoothed_answer():
    """The smoothed problems' solutions approach the exact tension-field one as the band
    shrinks (the error falls with the width), and the exact one is the continuation's end."""
    problem = sheet({"type": "fem"}, spacing=0.1)
    exact = solve(problem).steps[-1].coefficients
    errors = []
    for width in (1e-2, 1e-3, 1e-4):
        problem.model.smoothing = width
        try:
            smoothed = solve(problem).steps[-1].coefficients
        finally:
            problem.model.smoothing = 0.0
        errors.append(np.abs(smoothed - exact).max() / np.abs(exact).max())
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-2


def reaction_and_energy(problem, step):
    from tensionfield.solution.solver import Solution, constraint_reactions

    force, _ = constraint_reactions(Solution(problem, (step,), {}), step)
    eq = Equilibrium(problem, {})
    d = step.coefficients.ravel()
    # per support (bottom, top): the resultant of each cancels the other's
    return force, eq.evaluate(d, step.multipliers, step.load_factor).potential


def strained_failure(d, lam) -> IterationsFailed:
    """A forced Newton failure whose last iterate is strained: its strain sets the first
    smoothing band of the continuation."""
    return IterationsFailed("forced", (d + 0.01 * np.sin(np.arange(len(d))), lam))


def failing(calls: list, fails, record=lambda eq, d, s, settings: None):
    """A Newton iteration that appends ``record(eq, d, s, settings)`` to ``calls`` and raises
    ``fails(eq, d, lam, s, calls)`` where it gives a failure, else solves."""
    def run(eq, d, lam, s, settings, history, energies):
        calls.append(record(eq, d, s, settings))
        failure = fails(eq, d, lam, s, calls)
        if failure is not None:
            raise failure
        return iterate(eq, d, lam, s, settings, history, energies)

    return run


def first_fails(calls, record, failure=strained_failure):
    """:func:`failing` whose first call fails (``failure(d, λ)``)."""
    return failing(calls, lambda eq, d, lam, s, calls: failure(d, lam) if len(calls) == 1
                   else None, record)


def smoothing(eq, d, s, settings):
    return eq.problem.model.smoothing


def test_continuation_rescues_an_increment_the_exact_energy_fails():
    """When the exact energy's iterations fail, the increment is solved through smoothed
    energies and ends exact: the reactions and the potential equal the plain solve's (the
    displacements of slack points are not unique, the minimum and the forces are).  The
    continuation is tried at once, before any cut-back, and the fallback is not (the step
    records no fallback attempt)."""
    problem = sheet({"type": "fem"}, spacing=0.1)
    plain_force, plain_energy = reaction_and_energy(problem, solve(problem).steps[-1])
    calls = []
    problem = sheet({"type": "fem"}, spacing=0.1, steps=1, residual_stiffness=0.0)
    step = solve(problem, iterate=first_fails(calls, smoothing)).steps[-1]
    print("smoothing of the successive solves:", calls)
    assert calls[0] == 0.0 and calls[1] > 0.0 and calls[-1] == 0.0
    assert all(a > b for a, b in zip(calls[1:-1], calls[2:-1]))     # bands driven down
    assert step.cutbacks == 0 and step.increments == (1.0,)
    assert problem.model.smoothing == 0.0
    # the step records the failed exact attempt and each level, the widths those solved with
    assert [(a.stage, a.converged) for a in step.attempts] == \
        [("exact", False)] + [("continuation", True)] * (len(calls) - 1)
    assert [a.smoothing for a in step.attempts] == calls
    assert step.solves_by_stage()["continuation"] == step.iterations
    force, energy = reaction_and_energy(problem, step)
    assert np.abs(force - plain_force).max() <= 1e-8 * np.abs(plain_force).max()
    assert abs(energy - plain_energy) <= 1e-10 * abs(plain_energy)


def test_looser_intermediate_levels_still_end_at_the_configured_tolerance():
    """The continuation's levels before the last are solved to ``level_tolerance`` (1e-4),
    the last to ``[solver] tolerance``; the answer is the plain solve's all the same."""
    problem = sheet({"type": "fem"}, spacing=0.1)
    plain_force, plain_energy = reaction_and_energy(problem, solve(problem).steps[-1])
    levels = []
    problem = sheet({"type": "fem"}, spacing=0.1, steps=1, residual_stiffness=0.0)
    loose = problem.settings.level_tolerance
    assert loose == 1e-4
    configured = problem.config["solver"]["tolerance"]
    step = solve(problem, iterate=first_fails(levels, lambda eq, d, s, settings: (
        eq.problem.model.smoothing, settings.tolerance, settings.energy_tolerance))).steps[-1]
    assert len(levels) >= 3 and levels[0][0] == 0.0 and levels[-1][0] == 0.0
    assert all(w > 0.0 and tol == loose and energy == loose for w, tol, energy in levels[1:-1])
    assert levels[0][1] == levels[-1][1] == configured
    assert step.residual_history[-1] <= configured
    force, energy = reaction_and_energy(problem, step)
    assert np.abs(force - plain_force).max() <= 1e-8 * np.abs(plain_force).max()
    assert abs(energy - plain_energy) <= 1e-10 * abs(plain_energy)
    # never tighter than configured
    from tensionfield.solution.strategies import _level_settings

    level = _level_settings(attrs.evolve(problem.settings, tolerance=1e-3,
                                         energy_tolerance=1e-10))
    assert level.tolerance == 1e-3 and level.energy_tolerance == 1e-4


@pytest.mark.slow
def test_dynamic_relaxation_fallback_finishes_what_newton_could_not(monkeypatch):
    """Newton's first attempt fails (forced), continuation off, the exact energy insisted on
    (residual_stiffness = 0: no regularisation first): dynamic relaxation relaxes the
    increment, Newton polishes it, and the reactions and the potential are the plain solve's.
    (The relaxation's time steps are read from the public relax_increment, wrapped.)"""
    problem = sheet({"type": "fem"}, spacing=0.1)
    plain_force, plain_energy = reaction_and_energy(problem, solve(problem).steps[-1])
    calls = []
    relaxed = []
    from tensionfield.solution import dynamic_relaxation

    original_relax = dynamic_relaxation.relax_increment

    def recording(*args, **kwargs):
        out = original_relax(*args, **kwargs)
        relaxed.append(out[4]["iterations"])
        return out

    monkeypatch.setattr(dynamic_relaxation, "relax_increment", recording)
    problem = sheet({"type": "fem"}, spacing=0.1, max_cutbacks=0,
                    strategies=without("continuation"),
                    residual_stiffness=0.0)
    moved = lambda eq, d, s, settings: float(np.abs(d).max())  # noqa: E731
    step = solve(problem, iterate=first_fails(calls, moved, lambda d, lam: IterationsFailed(
        "forced", (d, lam)))).steps[-1]
    assert step.residual_stiffness == 0.0 and step.note == ""
    assert len(relaxed) == 1 and relaxed[0] > 10        # the relaxation ran, and moved
    assert len(calls) == 2 and calls[1] > 0.0           # Newton restarted from its state
    # recorded: the failed exact attempt, the relaxation (no solve), Newton's polish
    assert [(a.stage, a.converged) for a in step.attempts] == \
        [("exact", False), ("fallback", True), ("fallback", True)]
    assert step.attempts[1].solves == 0 and step.attempts[2].solves == step.iterations
    force, energy = reaction_and_energy(problem, step)
    assert np.abs(force - plain_force).max() <= 1e-8 * np.abs(plain_force).max()
    assert abs(energy - plain_energy) <= 1e-10 * abs(plain_energy)


def residual_stiffness(eq, d, s, settings):
    return eq.problem.model.residual_stiffness


def forced(d, lam):
    return IterationsFailed("forced", (d, lam))


@pytest.mark.regularises
def test_where_the_exact_energy_fails_the_default_goes_on_regularised_and_says_so(monkeypatch):
    """``residual_stiffness`` left out: an increment the exact energy cannot finish (forced,
    continuation off, no cut-back) is solved again with eps = ``auto_residual_stiffness``
    before the full fallback (a short one, ``exact_fallback_iterations``, is tried); the step
    records eps and says why, and its answer is the one the config with that eps gives
    (W = (1 - eps) W_rel + eps W_res: not the exact one).  (The fallback's budget is read
    from the public relax_increment, replaced by one that fails.)"""
    calls = []
    from tensionfield.solution import dynamic_relaxation
    from tensionfield.solution.progress import StepProgress

    budgets = []

    def short_and_failing(eq, projection, d, lam, s, tolerance, iterations, *args, **kwargs):
        budgets.append(iterations)
        raise ArithmeticError("forced: the relaxation did not converge")

    monkeypatch.setattr(dynamic_relaxation, "relax_increment", short_and_failing)
    problem = sheet({"type": "fem"}, spacing=0.1, max_cutbacks=0,
                    strategies=without("continuation"))
    stream = io.StringIO()
    with StepProgress(problem.rule, enabled=True, stream=stream) as progress:
        step = solve(problem, progress,
                     iterate=first_fails(calls, residual_stiffness, forced)).steps[-1]
    eps = problem.settings.auto_residual_stiffness
    # the exact attempt tried the short fallback only; the regularised run needed none
    assert budgets == [problem.settings.exact_fallback_iterations]
    # (then the estimate of the regularisation's effect: Newton with eps / 10)
    assert calls == [0.0, eps, 0.1 * eps]
    assert "note: the exact relaxed energy" in stream.getvalue()    # said at once, on the terminal
    assert step.residual_stiffness == eps and step.residual_energy == "taut"
    assert "did not converge" in step.note and f"residual_stiffness = {eps:g}" in step.note
    # the problem is left as it was: a second solve starts from the exact energy again
    assert problem.model.residual_stiffness == 0.0
    # the result says so: eps per step, and the note in the attributes
    from tensionfield.output.results import to_dataset
    from tensionfield.solution.solver import Solution

    ds = to_dataset(Solution(problem, (step,), {}))
    assert ds.residual_stiffness.values.tolist() == [eps]
    meanings = ds.residual_energy.attrs["flag_meanings"].split()
    assert [meanings[f] for f in ds.residual_energy.values] == ["taut"]
    assert ds.attrs["solver_notes"].startswith("step 1: the exact relaxed energy (with its "
                                               "continuation) did not converge")
    fixed = sheet({"type": "fem"}, spacing=0.1, residual_stiffness=eps)
    exact = sheet({"type": "fem"}, spacing=0.1, residual_stiffness=0.0)
    fixed_step, exact_step = solve(fixed).steps[-1], solve(exact).steps[-1]
    force, _ = reaction_and_energy(problem, step)
    fixed_force, _ = reaction_and_energy(fixed, fixed_step)
    exact_force, _ = reaction_and_energy(exact, exact_step)
    assert np.abs(force - fixed_force).max() <= 1e-8 * np.abs(fixed_force).max()
    stored = problem.rule.weights @ step.response.energy
    assert abs(stored - fixed.rule.weights @ fixed_step.response.energy) <= 1e-10 * stored
    # and it is not the exact answer: eps shows, at about its own size
    change = np.abs(force - exact_force).max() / np.abs(exact_force).max()
    print(f"reaction change by eps = {eps:g}: {change:.2e}")
    assert 0.1 * eps < change < 10 * eps


def test_only_a_model_that_honours_it_is_regularised():
    """The regularised model is built once with the problem, and only where the key is left out
    and the wrinkle model relaxes: not for ``none`` (nothing relaxed), not for an explicit
    value, and not for a model that refuses the option (its ConfigError means: cannot)."""
    from tensionfield.physics import constitutive

    eps = sheet({"type": "fem"}).settings.auto_residual_stiffness
    assert sheet({"type": "fem"}).regularised_model.residual_stiffness == eps
    assert sheet({"type": "fem"}, wrinkling="roddeman").regularised_model is not None
    assert sheet({"type": "fem"}, wrinkling="none").regularised_model is None
    assert sheet({"type": "fem"}, residual_stiffness=0.0).regularised_model is None
    assert sheet({"type": "fem"}, residual_stiffness=0.01).regularised_model is None
    original = constitutive.build_constitutive_model

    def refusing(material, wrinkling=None, *args, **kwargs):
        if (wrinkling or {}).get("residual_stiffness"):
            raise ConfigError("this model is the exact relaxed energy: remove residual_stiffness")
        return original(material, wrinkling, *args, **kwargs)

    import tensionfield.solution.solver as solver_module

    solver_module.build_constitutive_model = refusing
    try:
        assert sheet({"type": "fem"}).regularised_model is None
    finally:
        solver_module.build_constitutive_model = original


def test_a_residual_stiffness_on_the_plain_law_is_refused():
    with pytest.raises(ConfigError, match="is \"none\" \\(the plain law"):
        sheet({"type": "fem"}, wrinkling="none", residual_stiffness=0.01)


def test_a_neo_hookean_residual_energy_is_refused_where_it_does_not_apply():
    """On the plain law (nothing relaxed) and on a material other than linear-elastic (which
    keeps a share of its own law), with a message naming the key."""
    with pytest.raises(ConfigError, match="residual_energy"):
        sheet({"type": "fem"}, wrinkling="none", residual_energy="neo-hookean")
    from tensionfield.physics.constitutive import build_constitutive_model

    with pytest.raises(ConfigError, match="residual_energy.*linear-elastic"):
        build_constitutive_model({"type": "neo-hookean", "shear_modulus": 1.0},
                                 {"type": "slack-extended", "residual_stiffness": 1e-3,
                                  "residual_energy": "neo-hookean", "smoothing": 0.0},
                                 "finite", 0.0)


@pytest.mark.regularises
def test_the_solvers_regularisation_keeps_the_configured_residual_energy():
    """The exact energy fails (forced): the run is solved again with eps of the residual energy
    the config names (here the neo-Hookean one), whose answer is the config's with that eps;
    where the regularised run fails too the solve fails, saying so, and no other energy is
    tried (docs/decisions.md, "The quick grid side by side": the neo-Hookean last resort never
    produced a step and was dropped)."""
    models = []

    def exact_fails(eq, d, lam, s, calls):
        return None if eq.problem.model.residual_stiffness else forced(d, lam)

    options = dict(spacing=0.1, max_cutbacks=0,
                   strategies=without("continuation", "dynamic-relaxation"))
    problem = sheet({"type": "fem"}, residual_energy="neo-hookean", **options)
    step = solve(problem, iterate=failing(models, exact_fails, lambda eq, d, s, settings: (
        eq.problem.model.residual_stiffness, eq.problem.model.residual_energy))).steps[-1]
    eps = problem.settings.auto_residual_stiffness
    assert models[0] == (0.0, "neo-hookean")
    assert set(models[1:-1]) == {(eps, "neo-hookean")}
    # the last solve, after the answer, estimates the regularisation's effect with eps / 10
    assert models[-1] == (0.1 * eps, "neo-hookean")
    assert step.residual_stiffness == eps and step.residual_energy == "neo-hookean"
    fixed = solve(sheet({"type": "fem"}, residual_stiffness=eps, residual_energy="neo-hookean",
                        **options)).steps[-1]
    assert np.abs(step.coefficients - fixed.coefficients).max() \
        <= 1e-10 * np.abs(fixed.coefficients).max()
    tried = []
    with pytest.raises(IncrementFailed, match="the regularised run failed too") as info:
        solve(sheet({"type": "fem"}, **options), iterate=failing(
            tried, lambda eq, d, lam, s, calls: forced(d, lam),
            lambda eq, d, s, settings: eq.problem.model.residual_energy))
    assert set(tried) == {"taut"} and "neo-Hookean" not in str(info.value)


def test_an_explicit_zero_residual_stiffness_is_never_regularised():
    """``residual_stiffness = 0`` insists on the exact energy: a failure is reported as one."""
    problem = sheet({"type": "fem"}, spacing=0.1, max_cutbacks=0, strategies=without("continuation",
                    "dynamic-relaxation"), max_iterations=3, residual_stiffness=0.0)
    with pytest.raises(IncrementFailed, match="no convergence within 3 iterations"):
        solve(problem)
    assert problem.model.residual_stiffness == 0.0


def test_no_fallback_and_no_continuation_means_the_plain_failure():
    """With both off an increment Newton cannot finish is cut back and reported, and the
    message says what was tried."""
    problem = sheet({"type": "fem"}, spacing=0.1, max_cutbacks=0, strategies=without("continuation",
                    "dynamic-relaxation"), max_iterations=3, residual_stiffness=0.0)
    with pytest.raises(IncrementFailed, match="no convergence within 3 iterations") as info:
        solve(problem)
    assert "dynamic relaxation" not in str(info.value)


def test_a_failure_that_looks_like_a_mechanism_says_so():
    """The note on a failed increment: the potential fell while the membrane moved many times
    its size (no equilibrium), and nothing when it did not move so far."""
    problem = sheet({"type": "fem"})
    eq = Equilibrium(problem, {})
    lam = np.zeros(eq.G.shape[0])
    start = eq.evaluate(np.zeros(eq.n), lam, 1.0)
    far = np.zeros(eq.n)
    far[1::2] = -50.0                  # the whole sheet 50 sizes down: the loads did work
    moved = eq.evaluate(far, lam, 0.0)
    settings = problem.settings
    assert settings.mechanism_span < 50.0
    note = newton._mechanism(eq, far, start.potential + 1.0, moved, settings)
    assert "no equilibrium, a mechanism" in note and "50 times its size" in note
    assert newton._mechanism(eq, 0.1 * far / 50.0, start.potential + 1.0, moved, settings) == ""


@pytest.mark.parametrize("key", ["residual_stiffness", "smoothing"])
def test_wrinkle_options_without_a_wrinkle_model_are_refused(key):
    from tensionfield.errors import ConfigError

    raw = {"geometry": {"kind": "rectangle", "size": [1.0, 1.0]}, "nodes": {"spacing": 0.5},
           "approximant": {"type": "fem"},
           "material": {"type": "linear-elastic", "youngs_modulus": 1.0, "poisson_ratio": 0.3},
           "wrinkling": {key: 1e-3}, "boundary": {"fixed": [{"on": {"edge": "left"}}]}}
    with pytest.raises(ConfigError, match=rf"\[wrinkling\] {key} applies to a wrinkle model"):
        load_config(raw)


@pytest.mark.regularises
def test_an_exact_step_past_its_solve_budget_is_regularised_and_says_so():
    """A load step that has spent more than ``exact_step_solves`` linear solves on the exact
    energy and is not finished is taken to be nearly singular: the run is regularised, and
    the note names the budget.  (Budget set to 0; the first increment forced to fail once,
    so the step is reached in two.)"""
    failed = []

    def once_exact(eq, d, lam, s, calls):
        if eq.problem.model.residual_stiffness == 0.0 and not failed:
            failed.append(s)
            return forced(d, lam)
        return None

    problem = sheet({"type": "fem"}, spacing=0.2, strategies=without("continuation"))
    budget = lambda solves: attrs.evolve(problem, settings=attrs.evolve(  # noqa: E731
        problem.settings, exact_step_solves=solves))
    step = solve(budget(0), iterate=failing([], once_exact)).steps[-1]
    assert step.residual_stiffness == problem.settings.auto_residual_stiffness
    assert "needed more than 0 Newton corrections in step 1" in step.note
    # with the budget as configured the exact energy finishes the same run
    failed.clear()
    assert solve(budget(10_000), iterate=failing([], once_exact)).steps[-1] \
        .residual_stiffness == 0.0


def test_an_attempt_after_a_stalled_one_starts_from_the_configured_gain():
    """A failed attempt that stalled with its gain at ``gain_max`` (its steps shrunk to
    nothing) leaves the next attempt (the continuation's first level) the configured damping,
    not ``gain_max``, which it would need 13 good corrections to come down from: in a run, the
    stalled attempt leaves ``gain_max`` for the continuation, which converges; and an
    iteration started with ``gain_max`` solves its first correction with a shift of at most
    ``damping · min(r, 1)``."""
    problem = sheet({"type": "fem"}, spacing=0.1, steps=1, residual_stiffness=0.0)
    settings = problem.settings
    gains = []

    def stalling_first(eq, d, lam, s, calls):
        if len(calls) == 1:
            eq.gain = settings.gain_max
            return strained_failure(d, lam)
        return None

    step = solve(problem, iterate=failing(gains, stalling_first,
                                          lambda eq, d, s, settings: eq.gain)).steps[-1]
    assert step.load_factor == 1.0
    assert [a.stage for a in step.attempts][:2] == ["exact", "continuation"]
    assert gains[1] == settings.gain_max            # what the continuation started from
    eq, _, _ = one_increment(problem, gain=settings.gain_max)
    _, first, _, _, shift = next(e for e in eq.events if e[0] == "direction")
    assert shift <= max(settings.damping * min(first.merit, 1.0), settings.shift_floor)
    assert shift < settings.gain_max * min(first.merit, 1.0)


def test_a_continuation_that_fails_further_down_keeps_none_of_its_levels():
    """The continuation's last level fails (forced): its levels before it are recorded as not
    kept, their solves among the step's failed ones; the cut-back then converges."""
    at_full = []

    def at_first_and_second_level(eq, d, lam, s, calls):
        if s == 1.0:
            at_full.append(eq.problem.model.smoothing)
            if len(at_full) in (1, 3):
                # the exact attempt, then the second level (after the first converged)
                return strained_failure(d, lam)
        return None

    problem = sheet({"type": "fem"}, spacing=0.2, steps=1, residual_stiffness=0.0)
    step = solve(problem, iterate=failing([], at_first_and_second_level)).steps[-1]
    levels = [a for a in step.attempts if a.stage == "continuation"][:2]
    assert [(a.load_factor, a.converged) for a in levels] == [(1.0, False), (1.0, False)]
    assert levels[0].solves > 0 and levels[0].smoothing == at_full[1] > 0.0
    first_try = step.attempts[:3]              # the exact attempt and the two levels
    assert [a.stage for a in first_try] == ["exact", "continuation", "continuation"]
    assert all(a.converged for a in step.attempts[3:])
    assert step.failed_solves == sum(a.solves for a in first_try)
    assert step.cutbacks == 1 and step.increments[-1] == 1.0


def test_the_fallback_comes_after_the_first_cut_back_and_at_the_last_attempt(monkeypatch):
    """An increment nothing solves (forced), the exact energy insisted on: the first attempt
    tries the continuation and is cut back without the fallback, the second (after the first
    cut-back) tries both, the ones between plain Newton only, the last both again; then the
    failure is reported.  (The relaxations are read from the public relax_increment,
    replaced by one that fails.)"""
    from tensionfield.solution import dynamic_relaxation

    smoothed, relaxed = [], []

    def always(eq, d, lam, s, calls):
        if eq.problem.model.smoothing > 0.0:
            smoothed.append(s)
        # a strained last iterate: its strain sets the first smoothing band
        return strained_failure(d, lam)

    def recording(eq, projection, d, lam, s, *args, **kwargs):
        relaxed.append(s)
        raise ArithmeticError("forced: the relaxation did not converge")

    monkeypatch.setattr(dynamic_relaxation, "relax_increment", recording)
    problem = sheet({"type": "fem"}, spacing=0.2, max_cutbacks=3, residual_stiffness=0.0)
    with pytest.raises(IncrementFailed, match="after 3 cut-backs"):
        solve(problem, iterate=failing([], always))
    assert sorted(set(smoothed), reverse=True) == [1.0, 0.5, 0.125]
    assert relaxed == [0.5, 0.125]


def test_a_relaxation_whose_polish_fails_is_recorded_as_not_kept():
    """The fallback relaxes the increment (for real), then Newton's polish from there fails
    (forced): the relaxation's attempt and the polish are both recorded as not kept, and the
    step goes on by cutting back (its later increments converge)."""
    calls = []
    problem = sheet({"type": "fem"}, spacing=0.2, max_cutbacks=2,
                    strategies=without("continuation"),
                    residual_stiffness=0.0)
    step = solve(problem, iterate=failing(
        calls, lambda eq, d, lam, s, calls: strained_failure(d, lam) if len(calls) <= 3
        else None, lambda eq, d, s, settings: s)).steps[-1]
    assert step.load_factor == 1.0
    # exact at 1 (no fallback at the first attempt), exact at 1/2, its relaxation and the
    # failed polish, then the increments that converged
    assert calls[:3] == [1.0, 0.5, 0.5]
    first = [(a.stage, a.load_factor, a.converged) for a in step.attempts[:4]]
    assert first == [("exact", 1.0, False), ("exact", 0.5, False), ("fallback", 0.5, False),
                     ("fallback", 0.5, False)]
    assert step.attempts[4:] and all(a.converged for a in step.attempts[4:])
    assert step.iterations == sum(a.solves for a in step.attempts)


def test_the_residual_energy_recorded_is_the_one_used():
    """Under small kinematics the share is the linear taut law whatever was asked: the label
    says so; under finite kinematics the neo-Hookean one is recorded as such."""
    from tensionfield.physics.constitutive import build_constitutive_model

    material = {"type": "linear-elastic", "youngs_modulus": 100.0, "poisson_ratio": 0.3}
    options = {"type": "slack-extended", "residual_stiffness": 1e-3,
               "residual_energy": "neo-hookean", "smoothing": 0.0}
    small = build_constitutive_model(material, options, "small", 0.0)
    finite = build_constitutive_model(material, options, "finite", 0.0)
    assert residual_energy_of(small, 1e-3) == "taut"
    assert residual_energy_of(finite, 1e-3) == "neo-hookean"
    assert residual_energy_of(finite, 0.0) == ""


def test_whole_load_first_reaches_every_load_factor_by_unloading():
    """The whole-load-first strategy: the first increment (1/4 of the load) made to fail from
    the unloaded
    state, a run that will not be solved again (residual_stiffness = 0 configured) solves the
    whole load at once and the earlier load factors by unloading from it; each step equals the
    plain run's (a taut-and-wrinkled shear, unique answers) and says how it was reached."""
    problem = sheet({"type": "fem"}, steps=4, residual_stiffness=0.0)
    plain = solve(problem).steps
    calls = []
    steps = solve(problem, iterate=failing_calls(calls, {1})).steps
    assert calls[0] == 0.25 and calls[1] == 1.0
    assert [s.load_factor for s in steps] == [0.25, 0.5, 0.75, 1.0]
    for mine, theirs in zip(steps, plain):
        np.testing.assert_allclose(mine.coefficients, theirs.coefficients, atol=1e-8)
        assert "unloading from the whole load" in mine.note
        assert sum(mine.increment_solves) == mine.iterations
        assert len(mine.increment_solves) == len(mine.increments)
    assert steps[0].increments == (0.25,) and steps[-1].increments == (1.0,)


@pytest.mark.regularises
def test_a_run_reached_through_the_whole_load_keeps_its_note_on_the_first_step():
    """The note a run carries (why it was regularised) stays on its first step's record, as
    in a run without the rule, ahead of how the step was reached: the exact energy fails
    (forced), and in the regularised run, which may go the whole load first, the first
    increment fails once."""
    regularised = []

    def exact_and_first_regularised(eq, d, lam, s, calls):
        if eq.problem.model.residual_stiffness == 0.0:
            return forced(d, lam)
        regularised.append(s)
        return forced(d, lam) if len(regularised) == 1 else None

    problem = sheet({"type": "fem"}, steps=4,
                    strategies=without("continuation", "dynamic-relaxation"))
    steps = solve(problem, iterate=failing([], exact_and_first_regularised)).steps
    assert regularised[:2] == [0.25, 1.0]
    assert [s.residual_stiffness for s in steps] == [problem.settings.auto_residual_stiffness] * 4
    note, _, reached = steps[0].note.partition("; reached by unloading")
    assert note.startswith("the exact relaxed energy") and reached
    assert all(note not in s.note and "reached by unloading" in s.note for s in steps[1:])


def test_whole_load_first_is_not_tried_where_the_run_may_still_be_regularised():
    """The exact attempt of a run that is regularised on failure (residual_stiffness left out)
    cuts back instead (1/8 of the load after 1/4 failed): there the whole load cost time in
    the corpus and rescued nothing."""
    calls = []
    steps = solve(sheet({"type": "fem"}, steps=4), iterate=failing_calls(calls, {1})).steps
    assert calls[:2] == [0.25, 0.125]
    assert not any("whole load" in s.note for s in steps)


def test_where_the_whole_load_fails_too_the_run_cuts_back_and_counts_every_solve():
    """The whole load failing as well, the run goes on as without the rule (1/8 of the load
    next) to the plain answer, and the failed whole-load attempt's solves are in the first
    step's count."""
    problem = sheet({"type": "fem"}, steps=4, residual_stiffness=0.0)
    plain = solve(problem).steps
    calls = []
    steps = solve(problem, iterate=failing_calls(calls, {1, 2})).steps
    assert calls[:3] == [0.25, 1.0, 0.125]
    for mine, theirs in zip(steps, plain):
        np.testing.assert_allclose(mine.coefficients, theirs.coefficients, atol=1e-8)
    whole = [a for a in steps[0].attempts if a.load_factor == 1.0]
    assert whole and not any(a.converged for a in whole)
    assert sum(s.iterations for s in steps) == sum(a.solves for s in steps for a in s.attempts)


def failing_calls(calls: list, fail_at_calls):
    """A Newton iteration whose calls numbered ``fail_at_calls`` (from 1) fail; the load
    factors tried, in order, are recorded in ``calls``."""
    return failing(calls, lambda eq, d, lam, s, calls: forced(d, lam)
                   if len(calls) in fail_at_calls else None,
                   lambda eq, d, s, settings: round(s, 9))
