"""The paper-example configs of ``studies/paper_examples`` stay valid, the cheapest of them
still give a physically sound answer (Shaw & Roy 2007 §6; see that folder's README.md) and the
regression baselines below, and what the studies commit is stamped and within its budget."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tensionfield as tf
from tensionfield.cli import main

pytestmark = pytest.mark.slow        # studies run end to end: minutes in all

EXAMPLES = Path(__file__).resolve().parents[1] / "studies" / "paper_examples"
CONFIGS = ("triangle_apex_load", "triangle_apex_displacement", "square_corner_loads",
           "annulus_hub_torsion")


@pytest.mark.parametrize("name", CONFIGS)
def test_paper_example_config_checks(name, capsys):
    path = EXAMPLES / f"{name}.toml"
    assert path.is_file()
    assert main(["check", str(path)]) == 0
    assert "valid" in capsys.readouterr().out


#: Regression baselines: values this code gives for the committed configs, not independent
#: references (the paper gives neither example 1's displacement nor example 3's load).  Measured
#: on commit 0418f1c, and again where the background mesh's Delaunay diagonals were made
#: independent of the coordinates' round-off (after f36f2fa: they moved by 0.1 %), with each
#: config as committed (ERKM degree 3, recipe shaw-roy-2007, its own
#: spacing, 5 steps, tolerance 1e-6).  Solved again to tolerance 1e-9 they change by 3e-14
#: (relative), so the solver's convergence leaves them determined to round-off; BASELINE_RTOL
#: leaves room for another path to the same discrete equilibrium, while a change of the
#: discretisation or of the equilibrium (the spacing moves them by 10-15 %) fails it.  A change
#: that moves them on purpose updates them here, with its commit.
BASELINE_RTOL = 1e-6
#: triangle_apex_load.toml (h = 50 mm, 225 nodes): mid-height u_y, mm
EX1_MID_HEIGHT_UY = 0.6836261489
#: square_corner_loads.toml (h = 25 mm, 437 nodes, P = 100 N): centre u_x, mm
EX3_CENTRE_UX = 2.3050971173


def test_triangle_apex_load_coarse_run():
    """Example 1 at its coarse spacing (~5 s): the base carries exactly the apex load
    P = 2 N/mm x 50 mm = 100 N (statics, independent of the discretisation), the membrane is
    mostly wrinkled (rays fanning from the apex), the field is symmetric, and the mid-height
    displacement is the regression baseline."""
    ds = tf.run(EXAMPLES / "triangle_apex_load.toml")
    last = ds.isel(step=-1)
    assert np.all(ds.cutbacks.values == 0)
    reaction = last.reaction.sel(constraint="base").values
    np.testing.assert_allclose(reaction, [0.0, -100.0], atol=1e-8)
    fractions = last.area_fraction
    assert float(fractions.sel(membrane_state="wrinkled")) > 0.5
    assert float(fractions.sel(membrane_state="slack")) < 0.01
    u = {p: last.probe_displacement.sel(probe=p).values
         for p in ("apex", "mid_height", "quarter_height")}
    assert u["apex"][1] > u["mid_height"][1] > u["quarter_height"][1] > 0
    assert all(abs(v[0]) < 0.01 * v[1] for v in u.values())
    assert u["mid_height"][1] == pytest.approx(EX1_MID_HEIGHT_UY, rel=BASELINE_RTOL)


# -- the study of studies/README.md: sweep files and a coarse run of its pipeline ---------------

def _reproduce():
    import importlib.util

    spec = importlib.util.spec_from_file_location("reproduce", EXAMPLES / "reproduce.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", _reproduce().SWEEPS)
def test_study_sweep_files_are_valid_in_every_case(name):
    from tensionfield.sweeps import load_sweep
    from tensionfield.sweeps.spec import check_cases

    sweep = load_sweep(EXAMPLES / "sweeps" / f"{name}.toml")
    assert check_cases(sweep) == {}
    coarse = load_sweep(EXAMPLES / "sweeps" / f"{name}.toml", _reproduce().COARSE[name])
    assert check_cases(coarse) == {}


def test_hub_torsion_study_coarse(tmp_path):
    """Example 4's sweep (ERKM and FEM P2, three wrinkle models) at a coarse spacing through the
    study's own pipeline: every case converges, the hub torque is within the discretisation
    error of Mansfield's tension-field torque, the rays are tangent to its circle, Roddeman
    and the pointwise models agree, and every figure is drawn."""
    import matplotlib.image

    from tensionfield.physics.references import hub_torsion

    study = _reproduce()
    study.run_sweeps(["ex4_models"], tmp_path, workers=2, coarse=True)
    numbers = study.example_numbers(tmp_path, "ex4_models")
    _, mansfield = hub_torsion(**study.ANNULUS)
    # measured at h = 25 (2 steps): hub torque +2.7 % (ERKM), +0.8 % (P2) over Mansfield's,
    # whose small-rotation solution has no taut layer at the rim; Roddeman's relaxation,
    # uniform per cell, cannot follow the strain varying across a cell near the hub and is
    # stiffer at this spacing (+14 % ERKM, +7.6 % P2); ray errors 0.021 / 0.006 (pointwise)
    assert len(numbers) == 6
    for key, row in numbers.items():
        torque = row["moments"]["hub"]
        pointwise = "roddeman" not in key
        assert abs(torque / mansfield - 1) < (0.05 if pointwise else 0.2), (key, torque)
        assert abs(row["moments"]["rim"] + torque) < 1e-6 * torque
        assert row["area_fraction"]["wrinkled"] > 0.5
        assert row["ray_tangency_error"] < (0.03 if pointwise else 0.08), key
    for approximant in ("ERKM p=3", "FEM P2"):
        moments = {m: numbers[f"{approximant} / {m}"]["moments"]["hub"]
                   for m in ("slack-extended", "beta-continuous", "roddeman")}
        assert moments["beta-continuous"] == pytest.approx(moments["slack-extended"], rel=1e-9)
        assert 1.0 < moments["roddeman"] / moments["slack-extended"] < 1.2
    figures = tmp_path / "figures"
    figures.mkdir()
    written = study.example_figures(tmp_path, figures, "ex4_models")
    assert len(written) == 6
    for path in written:
        assert matplotlib.image.imread(path).ndim == 3


def test_square_corner_loads_coarse_run():
    """Example 3 at its coarse spacing: the held corners carry the two diagonal loads
    (statics), the field is symmetric about the horizontal mid-line, and the centre
    displacement is the regression baseline."""
    ds = tf.run(EXAMPLES / "square_corner_loads.toml")
    last = ds.isel(step=-1)
    total = last.reaction.sum("constraint").values
    np.testing.assert_allclose(total, [-2 * 100.0 / np.sqrt(2), 0.0], atol=1e-6)
    ux, uy = last.probe_displacement.sel(probe="centre").values
    assert abs(uy) < 1e-2 * ux
    assert ux == pytest.approx(EX3_CENTRE_UX, rel=BASELINE_RTOL)
    top, bottom = (last.probe_displacement.sel(probe=p).values
                   for p in ("corner_top_right", "corner_bottom_right"))
    np.testing.assert_allclose([top[0], top[1]], [bottom[0], -bottom[1]], rtol=1e-2)
    assert float(last.area_fraction.sel(membrane_state="wrinkled")) > 0.2


def test_triangle_apex_displacement_coarse_run():
    """Example 2 at its coarse spacing: base and apex reactions balance, the membrane goes slack
    on the side the apex moves towards (right of the mid-line) more than on the other, and β2
    is never negative at the points (its definition)."""
    ds = tf.run(EXAMPLES / "triangle_apex_displacement.toml")
    last = ds.isel(step=-1)
    np.testing.assert_allclose(last.reaction.sum("constraint").values, 0.0, atol=1e-8)
    X = last.point_position.values
    w = last.point_weight.values
    slack = last.state.values == 2
    right, left = np.sum(w[slack & (X[:, 0] > 500)]), np.sum(w[slack & (X[:, 0] < 500)])
    assert right > 2 * left and right > 0
    assert float(last.beta2.min()) >= 0.0
    apex = last.probe_displacement.sel(probe="apex").values
    assert abs(apex[0] - 2.0) < 0.1        # prescribed weakly on the patch edge below it


#: Table 2's square at 50 mm (121 nodes), centre u_x in mm, by (basis, support in a_min):
#: regression baselines of commit 0418f1c (square_corner_loads.toml, the paper's recipe, 2
#: load steps); with 5 steps they agreed to 5e-9, and they were the 5-step study's Table 2
#: (studies/README.md, 2.726, 2.127, 2.084, 2.174 mm, run on b743239).  Measured again after
#: f36f2fa, where the background mesh's Delaunay diagonals stopped following round-off (they
#: moved by less than 0.1 %)
TABLE2_CENTRE_UX = {("erkm", 1.0): 2.7270484148, ("erkm", 2.0): 2.1259892825,
                    ("mls", 1.0): 2.0836948902, ("mls", 2.0): 2.1763249735}


def test_support_sensitivity_study_coarse(tmp_path):
    """Table 2's sweep, two supports and two bases at the study's spacing (50 mm) with two load
    steps: every case converges, and each centre displacement is its regression baseline (the
    paper's load is unknown, so there is no independent value to compare with; ERKM's 22 %
    drop from 1 to 2 a_min against MLS's 4 % rise is the study's finding, not the paper's)."""
    from tensionfield.sweeps import load_sweep, run_sweep

    sweep_file = tmp_path / "table2.toml"
    sweep_file.write_text(
        f'base = "{(EXAMPLES / "square_corner_loads.toml").as_posix()}"\n'
        'set = ["nodes.spacing=50.0", "solver.steps=2"]\n[axes]\n'
        '"approximant.type" = ["erkm", "mls"]\n"approximant.support" = [1.0, 2.0]\n')
    ds = run_sweep(load_sweep(sweep_file), tmp_path / "table2.nc", workers=2)
    assert (ds.status == 0).all()
    ux = ds.probe_displacement.sel(probe="centre", component="x")
    for (basis, support), expected in TABLE2_CENTRE_UX.items():
        value = float(ux.sel(approximant_type=basis, approximant_support=support))
        assert value == pytest.approx(expected, rel=BASELINE_RTOL), (basis, support)


# -- what the studies commit: stamped records, figures the READMEs show -------------------------

STUDIES = EXAMPLES.parent


def _provenance_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("provenance", STUDIES / "provenance.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_record_stamp_names_the_commit_machine_and_versions():
    """The stamp of the code imported: this checkout's commit (as git says it), the cores and
    memory of this machine, and the versions imported."""
    import os
    import platform
    import subprocess

    import numpy
    import scipy

    stamp = _provenance_module().provenance()
    code = Path(tf.__file__).resolve().parent
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=code, capture_output=True,
                          text=True)
    if head.returncode == 0:
        assert stamp["commit"] == head.stdout.strip()
        assert stamp["working_tree"] in ("clean", "modified")
    else:
        assert stamp["commit"] == "unknown"
    assert stamp["source"] == str(code)
    assert stamp["machine"]["cores"] == os.cpu_count()
    assert stamp["machine"]["memory_bytes"] > 2**26
    assert stamp["versions"] == {"python": platform.python_version(),
                                 "numpy": numpy.__version__, "scipy": scipy.__version__,
                                 "tensionfield": tf.__version__}
    assert stamp["date"].endswith("+00:00")


def test_a_stamp_outside_a_checkout_says_unknown(tmp_path):
    """A tree that is no git checkout (a ``git archive`` copy run with ``--source``)."""
    import subprocess

    inside = subprocess.run(["git", "rev-parse", "--git-dir"], cwd=tmp_path,
                            capture_output=True)
    if inside.returncode == 0:
        pytest.skip("the temporary folder lies inside a git checkout")
    stamp = _provenance_module().provenance(tmp_path)
    assert (stamp["commit"], stamp["working_tree"]) == ("unknown", "unknown")
    assert stamp["source"] == str(tmp_path.resolve())


def _readme_images():
    import re

    for readme in sorted(STUDIES.rglob("README.md")):
        for target in re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", readme.read_text()):
            yield readme, (readme.parent / target).resolve()


def test_every_study_readme_image_exists_and_the_shown_figures_fit_2_mb():
    """Every image a study README shows is there, and together they stay under 2 MB (the
    other figures are redrawn by the scripts and kept out of git)."""
    shown = list(_readme_images())
    assert shown
    missing = [f"{readme.relative_to(STUDIES)}: {path}" for readme, path in shown
               if not path.is_file()]
    assert not missing
    assert sum(path.stat().st_size for path in {p for _, p in shown}) <= 2_000_000


@pytest.mark.parametrize("path, ignored", [
    ("paper_examples/figures/ex2_state_compare.png", True),      # redrawn by reproduce.py
    ("paper_examples/figures/table2_support.png", False),        # shown by studies/README.md
    ("paper_examples/results/s_ex3_P15.json", True),             # run_all.sh's single runs
    ("paper_examples/results/study.json", False),
    ("robustness/results/quick/01_square_corner_up__P1__roddeman.json", True),
    ("robustness/results/full-tagged/01_square_corner_up__P1__roddeman.json", True),
    ("robustness/results/full/01_square_corner_up__P1__roddeman.json", False),
    ("orthotropic/results/film.nc", True),
    ("orthotropic/results/study.json", False),
    ("benchmarks/results/linear_solvers.png", True),
])
def test_regenerated_records_and_figures_stay_out_of_git(path, ignored):
    """Only the committed baseline and the figures the READMEs show escape .gitignore."""
    import subprocess

    done = subprocess.run(["git", "check-ignore", "-q", str(STUDIES / path)], cwd=STUDIES,
                          capture_output=True)
    if done.returncode == 128:
        pytest.skip("not a git checkout")
    assert (done.returncode == 0) == ignored
