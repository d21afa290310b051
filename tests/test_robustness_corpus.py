"""A coarse subset of the robustness corpus (studies/robustness, issue 9) at the solver
defaults, and dynamic relaxation against Newton on three of its problems.

The cases run in this process on the corpus runner's configs with ``--quick`` spacing (a third
of the node spacing per direction).  Every one must converge with the default solver with the
outcome recorded for it (exact or regularised), its reactions balancing the loads (also
checked for every solve by tests/conftest.py).  The full grid is the study's
(studies/robustness/README.md), too long for CI.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from tensionfield.problem.config import load_config
from tensionfield.solution.dynamic_relaxation import relax_steps
from tensionfield.solution.solver import Solution, build_problem, constraint_reactions, solve

from conftest import check_equilibrium

pytestmark = pytest.mark.slow        # the corpus cases solved end to end: minutes in all

ROOT = Path(__file__).resolve().parents[1]
RUNNER = ROOT / "studies" / "robustness" / "run_corpus.py"


def study_script(name: str):
    """The study script ``studies/robustness/<name>.py`` as a module (the runner registered
    under its name, which the other scripts import)."""
    spec = importlib.util.spec_from_file_location(name, RUNNER.with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    if name == "run_corpus":
        sys.modules.setdefault(name, module)
    spec.loader.exec_module(module)
    return module


RUNNER_MODULE = study_script("run_corpus")


def problem_path(prefix: str) -> Path:
    return next(RUNNER_MODULE.PROBLEMS_DIR.glob(f"{prefix}_*.toml"))


#: (problem, basis, wrinkle model, outcome): coarse, one of each kind of load (a corner point
#: force, a prescribed edge motion, loads on chamfers, hub rotation, radial traction, in-plane
#: bending, a point force on a free edge, pure slack), chosen among the cases that were hardest
#: for the solver (docs/decisions.md, "The corpus subset of the tests").  The outcome is the one
#: recorded for the case at the quick spacing: "exact" (the exact relaxed energy converged) or
#: "regularised" (the exact energy failed and the solver's default regularisation,
#: residual_stiffness = auto_residual_stiffness with the taut residual energy, finished the run).
#: Recorded in results/quick/ of the grid run of 2026-12-23 on b18573e (history: commit 0418f1c)
#: and confirmed case by case on 0418f1c (with the records' solve counts).
SUBSET = [
    ("11", "P2", "slack-extended", "exact"),
    ("01", "P1", "slack-extended", "exact"),
    ("01", "MLS", "slack-extended", "exact"),
    ("07", "MLS", "slack-extended", "exact"),
    ("12", "MLS", "slack-extended", "exact"),
    ("04", "P1", "slack-extended", "exact"),
    ("05", "MLS", "slack-extended", "exact"),
    ("07", "P2", "roddeman", "exact"),
    ("09", "RKPM", "slack-extended", "exact"),
    ("10", "MLS", "slack-extended", "exact"),
    ("11", "P1", "slack-extended", "exact"),
    ("12", "P2", "slack-extended", "exact"),
    ("10", "P2", "slack-extended", "regularised"),
]


@pytest.mark.regularises
@pytest.mark.parametrize("prefix, basis, wrinkling, outcome", SUBSET,
                         ids=["-".join(case[:3]) for case in SUBSET])
def test_corpus_case_converges_at_the_defaults(prefix, basis, wrinkling, outcome):
    """At the defaults, with the recorded outcome: exact, or regularised with one eps in every
    step, the taut residual energy and a note saying why (a solver change that changes an
    outcome changes this list, with the new records)."""
    from tensionfield.solution.settings import NewtonSettings

    chosen = NewtonSettings.from_config().auto_residual_stiffness
    record = RUNNER_MODULE.run_case(problem_path(prefix), basis, wrinkling, quick=True)
    assert record["status"] == "converged", record["message"]
    assert record["load_factor"] == 1.0
    assert record["balance"] <= 1e-8
    eps = set(record["residual_stiffness"])
    if outcome == "exact":
        assert eps == {0.0}
        assert not record["notes"]
        assert set(record["residual_energy"]) == {""}
    else:
        assert eps == {chosen}
        assert set(record["residual_energy"]) == {"taut"}
        assert "did not converge" in record["notes"][0]
        # a regularised energy keeps a stiffness everywhere: it determines every node
        assert record["undetermined_nodes"] == 0
    # where each step's solves went accounts for all of them
    assert [sum(step.values()) for step in record["solves_by_stage"]] == record["iterations"]
    assert 0 <= record["undetermined_nodes"] < record["nodes"]
    assert 0.0 < record["max_determined_displacement"] <= record["max_displacement"]


#: three corpus problems, P1 at the quick spacing, for the two solver families
AGREEMENT = ["05", "07", "09"]


@pytest.mark.parametrize("prefix", AGREEMENT)
def test_dynamic_relaxation_and_newton_agree_on_corpus_problems(prefix):
    """The kinetic-damping relaxation and Newton reach the same equilibrium: displacements and
    reactions to 1e-5, wrinkle states point by point (these three have no slack zone, where
    displacements would not be unique)."""
    raw = RUNNER_MODULE.case_config(problem_path(prefix), "P1", "slack-extended", quick=True)
    problem = build_problem(load_config(raw, base_dir=RUNNER_MODULE.PROBLEMS_DIR))
    newton = solve(problem)
    steps = relax_steps(problem, {}, tolerance=1e-9)
    check_equilibrium(problem, steps)
    theirs, ours = newton.steps[-1], steps[-1]
    assert ours.load_factor == theirs.load_factor == 1.0
    state = theirs.response.fields["state"].values
    assert np.mean(state == 2) < 0.01
    scale = np.abs(theirs.coefficients).max()
    assert np.abs(ours.coefficients - theirs.coefficients).max() <= 1e-5 * scale
    force, _ = constraint_reactions(Solution(problem, steps, {}), ours)
    reference, _ = constraint_reactions(newton, theirs)
    loads = np.abs(problem.external_force).sum() + np.abs(reference).sum()
    assert np.abs(force - reference).max() <= 1e-5 * loads
    agree = np.mean(ours.response.fields["state"].values == state)
    assert agree >= 0.99


@pytest.mark.regularises
@pytest.mark.parametrize("residual_stiffness", (None, 1e-3))
def test_a_run_repeats_exactly_whatever_the_clock(monkeypatch, residual_stiffness):
    """Whether a Newton system is solved by GMRES on an earlier LU or factorised afresh does
    not depend on timings: under two clocks that disagree wildly the pure-slack problem (12,
    P1, Roddeman: nearly singular, where a 1e-10 difference in a solve changes the path) takes
    the same solves and factorisations and reaches the same answer, bit for bit.  (With the
    budget timed, two runs in one process went different ways, one exact, one regularised.)
    At the defaults it is solved with the exact energy in some 950 solves, each factorised
    afresh; with a residual stiffness of 1e-3 (the regularised run) GMRES reuses earlier
    factorisations."""
    import time as clock

    rng = np.random.default_rng(7)
    path = problem_path("12")
    raw = RUNNER_MODULE.case_config(path, "P1", "roddeman", True)
    if residual_stiffness is not None:
        raw["wrinkling"]["residual_stiffness"] = residual_stiffness
    runs = []
    for jumps in (lambda: 1e-6, lambda: float(rng.uniform(0.0, 1e3))):
        now = [0.0]

        def fake(jumps=jumps, now=now):
            now[0] += jumps()
            return now[0]

        monkeypatch.setattr(clock, "perf_counter", fake)
        runs.append(solve(build_problem(load_config(raw, base_dir=path.parent))).steps)
        monkeypatch.undo()
    first, second = runs
    if residual_stiffness is not None:
        assert any(s.factorisations < s.iterations for s in first)      # GMRES reuse ran
    assert [(s.iterations, s.factorisations, s.residual_stiffness) for s in first] == \
        [(s.iterations, s.factorisations, s.residual_stiffness) for s in second]
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a.coefficients, b.coefficients)


def test_solver_variants_run_side_by_side(capsys):
    """Two variants of one coarse case in one process, each config overrides only (fewer
    steps, a smaller initial Levenberg-Marquardt gain): the counts differ where the setting
    matters.  (A variant is a config of its own: no module state is set, none restored.)"""
    script = study_script("compare_variants")
    script.main(["--quick", "--problems", "04", "--bases", "P1", "--wrinkling",
                 "slack-extended", "--variant", "default:",
                 "--variant", "two:solver.steps=2,solver.damping=0.05"])
    out = capsys.readouterr().out
    line = next(row for row in out.splitlines() if row.startswith("04_"))
    default, two = line.split(" | ")[1:]
    assert default.startswith("default: exact") and two.startswith("two: exact")
    assert "default: 1/1 converged, 1 exact" in out and "two: 1/1 converged, 1 exact" in out
    # five steps against two: different solve counts
    assert default.split()[2] != two.split()[2]


def test_a_variant_that_names_no_config_key_is_refused():
    """A variant sets config keys only: a module's constant (the earlier way) or a key the
    config does not have is refused before any case runs, naming the nearest key."""
    script = study_script("compare_variants")
    with pytest.raises(SystemExit, match="'newton.GAIN_DOWN' in variant 'bad' is not a config"):
        script.main(["--quick", "--problems", "04", "--bases", "P1", "--wrinkling",
                     "slack-extended", "--variant", "bad:newton.GAIN_DOWN=0.5"])
    with pytest.raises(SystemExit, match=r"unknown key 'dampng' in \[solver\]; did you mean "
                                         r"'damping'"):
        script.parse_variant("bad:solver.dampng=0.5")
    with pytest.raises(SystemExit, match="is not KEY=VALUE"):
        script.parse_variant("bad:solver.steps")
    assert script.parse_variant("good:solver.steps=2, nodes.spacing=0.1") == \
        ("good", ["solver.steps=2", "nodes.spacing=0.1"])


def test_the_reference_minimiser_finds_the_first_increment_this_solver_finds():
    """SciPy's trust-region Newton on the same potential, gradient and tangent (constraints
    eliminated) reaches the corpus tolerance and the potential of this solver's first step:
    the comparison of their iteration counts is of one problem."""
    script = study_script("reference_minimiser")
    path = problem_path("11")
    config = load_config(RUNNER_MODULE.case_config(path, "P1", "slack-extended", True),
                         base_dir=path.parent)
    problem = build_problem(config)
    assert script.skip_reason(problem) is None
    first = solve(problem).steps[0]
    ours = script.first_potential(problem, first)
    found = script.reference(problem, first.load_factor, "trust-exact", 200)
    assert found["relative_gradient"] <= script.TOLERANCE
    assert abs(found["potential"] - ours) <= 1e-12 * abs(ours)


@pytest.mark.parametrize("prefix, basis, reason", [("01", "MLS", "needs lagrange"),
                                                   ("04", "P1", "nonzero displacements")])
def test_the_reference_minimiser_names_the_cases_it_cannot_reduce(prefix, basis, reason):
    script = study_script("reference_minimiser")
    path = problem_path(prefix)
    problem = build_problem(load_config(RUNNER_MODULE.case_config(path, basis, "slack-extended",
                                                                  True), base_dir=path.parent))
    assert reason in script.skip_reason(problem)


def test_a_case_record_is_stamped_with_its_provenance(tmp_path):
    """The record the runner writes for a case (in the case's own process) names the commit
    of the code that ran, the date, the machine and the versions (studies/provenance.py)."""
    import json
    import os
    import subprocess

    import tensionfield

    out = tmp_path / "case.json"
    subprocess.run([sys.executable, str(RUNNER), "--case", problem_path("05").stem, "P1",
                    "slack-extended", "--json", str(out), "--quick"], check=True, timeout=300)
    record = json.loads(out.read_text())
    assert record["status"] == "converged"
    stamp = record["provenance"]
    assert stamp["source"] == str(Path(tensionfield.__file__).resolve().parent)
    assert stamp["commit"] == RUNNER_MODULE.provenance()["commit"]
    assert stamp["machine"]["cores"] == os.cpu_count()
    assert set(stamp["versions"]) == {"python", "numpy", "scipy", "tensionfield"}


def test_the_table_says_which_code_made_its_records():
    """The corpus table's summary counts the records per stamped commit (a modified tree said
    so) and those without a stamp."""
    def stamp(commit, tree="clean", date="2026-12-24T10:00:00+00:00"):
        return {"commit": commit, "working_tree": tree, "date": date,
                "machine": {"cores": 2, "memory_bytes": 24 * 2**30}}

    records = [{"provenance": stamp("a" * 40)}, {"provenance": stamp("a" * 40, date="2026-12-26")},
               {"provenance": stamp("b" * 40, "modified")}, {}]
    note = RUNNER_MODULE.provenance_note(records)
    assert f"commit {'a' * 12}: 2 records, 2026-12-24 to 2026-12-26, 2 cores, 24 GiB" in note
    assert f"commit {'b' * 12} (modified): 1 record," in note
    assert "1 record without a stamp" in note
    assert RUNNER_MODULE.provenance_note([]) == ""
