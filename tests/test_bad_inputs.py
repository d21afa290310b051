"""A corpus of bad inputs (issue 10): each ends in one message, exit 2, no traceback, no file.

Every case runs the command line in-process (``main([...])``) on a copy of the shipped plate
example made tiny by test_cli's ``SMALL`` overrides, and asserts that the message names the key
(or the file, or the option) and says what to change.  Config cases run both ``check`` and
``run``: ``check`` must refuse whatever ``run`` refuses.  Failures found by the fuzzing of
tests/test_fuzz.py are kept here as regression cases (marked "fuzz").
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import meshio
import numpy as np
import pytest

from tensionfield import example_path
from tensionfield.cli import main
from tensionfield.problem.config import MAX_DEPTH

from test_cli import SMALL

MESH = """
[geometry]
kind = "mesh"
file = "sheet.vtu"
[approximant]
type = "mls"
[material]
type = "linear-elastic"
youngs_modulus = 100.0
poisson_ratio = 0.3
[[boundary.fixed]]
on = {box = [[-0.01, -0.01], [0.01, 2.01]]}
"""

SWEEP = """
base = "plate.toml"
set = ["nodes.spacing=100.0", "approximant.degree=2"]
[axes]
"material.poisson_ratio" = [0.2, 0.3]
"""


def _l_shape_mesh(path: Path, points=None, triangles=None) -> Path:
    """An L-shaped triangle mesh (the unit squares [0,2]x[0,1] and [0,1]x[1,2])."""
    from tensionfield.problem.geometry import build_discretisation

    disc = build_discretisation({"kind": "polygon", "vertices": [[0, 0], [2, 0], [2, 1], [1, 1],
                                                                 [1, 2], [0, 2]]},
                                {"spacing": 0.5})
    nodes = np.c_[disc.nodes, np.zeros(disc.n_nodes)] if points is None else points(disc.nodes)
    cells = disc.triangles if triangles is None else triangles(disc.triangles)
    meshio.write(path, meshio.Mesh(nodes, [("triangle", cells)]))
    return path


def _nan_point(nodes):
    out = np.c_[nodes, np.zeros(len(nodes))]
    out[3, 1] = np.nan
    return out


def _bad_index(triangles):
    out = triangles.copy()
    out[-1, 2] = len(np.unique(triangles)) + 5
    return out


def _negative_index(triangles):
    out = triangles.copy()
    out[0, 0] = -1
    return out


GEOMETRY = 'kind = "rectangle"\nsize = [500.0, 500.0]'
NODES = "spacing = 25.0"


def _polygon(m: int) -> tuple[str, str, str]:
    """An edit of the plate: its square replaced by an m-gon."""
    t = np.linspace(0.0, 2 * np.pi, m, endpoint=False)
    v = 250.0 + 200.0 * np.c_[np.cos(t), np.sin(t)]
    return ("edit", GEOMETRY, f'kind = "polygon"\nvertices = {v.tolist()}')


MATERIAL = 'type = "linear-elastic"\nyoungs_modulus = 100.0\npoisson_ratio = 0.3'


def _orthotropic(shear_modulus: float) -> tuple[str, str, str]:
    """An edit of the plate: its material made orthotropic, of the given shear modulus."""
    return ("edit", MATERIAL, f'type = "orthotropic"\nyoungs_modulus_1 = 120.0\n'
                              f'youngs_modulus_2 = 30.0\nshear_modulus_12 = {shear_modulus!r}\n'
                              f'poisson_ratio_12 = 0.35')


# (id, overrides, fragments the message must hold: the key first, then what to change)
CONFIG_CASES = [
    # --set with a list or table where a name is expected (TypeError: unhashable type)
    ("type-list", ['approximant.type=["erkm"]'], ["approximant.type", "a name", "registered"]),
    ("type-table", ["approximant.type={a = 1}"], ["approximant.type", "a name"]),
    ("material-type-list", ['material.type=["linear-elastic"]'], ["material.type", "a name"]),
    ("integration-type-list", ['integration.type=["gauss"]'], ["integration.type", "a name"]),
    ("section-not-table", ["material.type.x=1"], ["material.type", "not a table"]),
    ("set-without-section", ["spacing=3"], ["spacing=3", "section.key"]),
    ("set-without-equals", ["nodes.spacing"], ["nodes.spacing", "section.key=value"]),
    ("set-deep", ["nodes.spacing=" + "[" * (MAX_DEPTH + 2) + "]" * (MAX_DEPTH + 2)],
     ["nodes.spacing", f"more than {MAX_DEPTH} levels"]),
    # load factors the step loop cannot resolve, steps that size memory
    ("first-increment-tiny", ["solver.load_factors=[1e-12, 1.0]"],
     ["solver.load_factors", "at least 1e-09 of the last", "drop the repeated or tiny step"]),
    ("first-increment-1e-15", ["solver.load_factors=[1e-15, 1.0]"],
     ["solver.load_factors", "at least 1e-09"]),
    ("nearly-equal-factors", ["solver.load_factors=[0.5, 0.50000000001, 1.0]"],
     ["solver.load_factors", "factors 0 and 1 differ by only"]),
    ("equal-factors", ["solver.load_factors=[0.5, 0.5, 1.0]"],
     ["solver.load_factors", "must increase"]),
    ("decreasing-factors", ["solver.load_factors=[1.0, 0.5]"],
     ["solver.load_factors", "must increase"]),
    ("empty-factors", ["solver.load_factors=[]"], ["solver.load_factors", "non-empty list"]),
    ("nan-factor", ["solver.load_factors=[0.5, nan]"],
     ["solver.load_factors", "finite numbers only"]),
    ("inf-factor", ["solver.load_factors=[0.5, inf]"],
     ["solver.load_factors", "finite numbers only"]),
    ("too-many-factors", ["solver.load_factors=" + str((np.arange(1, 10_002) / 10_001).tolist())],
     ["solver.load_factors", "at most 10000 load factors"]),
    ("steps-and-factors", ["solver.steps=3", "solver.load_factors=[0.5, 1.0]"],
     ["solver.steps", "solver.load_factors", "remove one"]),
    ("steps-1e9", ["solver.steps=1000000000"], ["solver.steps", "<= 10000"]),
    ("steps-zero", ["solver.steps=0"], ["solver.steps", ">= 1"]),
    ("steps-float", ["solver.steps=2.5"], ["solver.steps", "an integer"]),
    ("iterations-huge", ["solver.max_iterations=100000000"], ["solver.max_iterations", "<="]),
    # work sized by the nodes and the polygon
    ("million-nodes", ["nodes.spacing=0.5"],
     ["nodes.spacing = 0.5", "about 1e+06 nodes", "use nodes.spacing >="]),
    ("count-huge", [("edit", NODES, "count = 100000000")],
     ["nodes.count = 100000000", "use nodes.count <="]),
    ("polygon-20000", [_polygon(20_000)],
     ["geometry.vertices", "at most 2000 vertices", "simplify the outline"]),
    # non-finite numbers anywhere (check accepted them; run blamed rigid-body motion or Newton)
    ("E-inf", ["material.youngs_modulus=inf"], ["material.youngs_modulus", "finite"]),
    ("E-nan", ["material.youngs_modulus=nan"], ["material.youngs_modulus", "finite"]),
    ("thickness-inf", ["material.thickness=inf"], ["material.thickness", "finite"]),
    ("nu-nan", ["material.poisson_ratio=nan"], ["material.poisson_ratio", "finite"]),
    ("support-inf", ["approximant.support=inf"], ["approximant.support", "finite"]),
    ("support-radius-inf", ["approximant.support_radius=inf"],
     ["approximant.support_radius", "finite"]),
    ("tolerance-inf", ["solver.tolerance=inf"], ["solver.tolerance", "finite"]),
    ("energy-tolerance-nan", ["solver.energy_tolerance=nan"],
     ["solver.energy_tolerance", "finite"]),
    ("relaxation-tolerance-inf", ["solver.relaxation_tolerance=inf"],
     ["solver.relaxation_tolerance", "finite"]),
    ("damping-inf", ["solver.damping=inf"], ["solver.damping", "finite"]),
    ("regularization-nan", ["solver.regularization=nan"], ["solver.regularization", "finite"]),
    ("nitsche-inf", ["boundary.nitsche_parameter=inf"], ["boundary.nitsche_parameter", "finite"]),
    ("penalty-nan", ["boundary.penalty=nan"], ["boundary.penalty", "finite"]),
    ("smoothing-inf", ["wrinkling.type=slack-extended", "wrinkling.smoothing=inf"],
     ["wrinkling.smoothing", "finite"]),
    ("residual-stiffness-nan", ["wrinkling.type=slack-extended",
                                "wrinkling.residual_stiffness=nan"],
     ["wrinkling.residual_stiffness", "finite"]),
    ("body-nan", ["load.body=[nan, 0.0]"], ["load.body", "finite numbers only"]),
    ("traction-vector-inf", ['load.traction=[{on = {edge = "right"}, vector = [inf, 0.0]}]'],
     ["load.traction[0].vector", "finite numbers only"]),
    ("traction-normal-nan", ['load.traction=[{on = {edge = "right"}, normal = nan}]'],
     ["load.traction[0].normal", "finite"]),
    ("point-load-at-inf", ["load.point=[{at = [inf, 1.0], force = [1.0, 0.0]}]"],
     ["load.point[0].at", "finite numbers only"]),
    ("point-load-force-nan", ["load.point=[{at = [250.0, 250.0], force = [nan, 0.0]}]"],
     ["load.point[0].force", "finite numbers only"]),
    ("probe-nan", ['output.probes=[{name = "a", at = [nan, 1.0]}]'],
     ["output.probes[0].at", "finite numbers only"]),
    ("displacement-inf", ['boundary.displacement=[{on = {edge = "right"}, value = [inf, 0.0]}]'],
     ["boundary.displacement[0].value", "finite numbers only"]),
    ("gradient-nan", ['boundary.displacement=[{on = {edge = "right"}, '
                      'gradient = [[nan, 0.0], [0.0, 0.0]]}]'],
     ["boundary.displacement[0].gradient", "finite numbers only"]),
    ("rotation-angle-inf", ['boundary.rotation=[{on = {edge = "right"}, angle_deg = inf}]'],
     ["boundary.rotation[0].angle_deg", "finite"]),
    ("rotation-center-nan", ['boundary.rotation=[{on = {edge = "right"}, angle_deg = 1.0, '
                             'center = [nan, 0.0]}]'],
     ["boundary.rotation[0].center", "finite numbers only"]),
    ("fixed-point-nan", ["boundary.fixed=[{on = {point = [nan, 0.0]}}]"],
     ["boundary.fixed[0].on", "finite numbers only"]),
    ("fixed-box-inf", ["boundary.fixed=[{on = {box = [[0.0, 0.0], [inf, 1.0]]}}]"],
     ["boundary.fixed[0].on", "finite numbers only"]),
    ("size-inf", ["geometry.size=[inf, 500.0]"], ["geometry.size", "finite numbers only"]),
    ("size-negative", ["geometry.size=[-1.0, 500.0]"], ["geometry.size", "two positive numbers"]),
    ("origin-nan", ["geometry.origin=[nan, 0.0]"], ["geometry.origin", "finite numbers only"]),
    ("spacing-nan", ["nodes.spacing=nan"], ["nodes.spacing", "finite"]),
    ("annulus-inf", [("edit", GEOMETRY, 'kind = "annulus"\ninner_radius = 50.0\n'
                                         'outer_radius = inf')],
     ["geometry.outer_radius", "finite"]),
    # point loads and probes outside the domain (MLS extrapolated them silently)
    ("probe-outside", ['output.probes=[{name = "far", at = [600.0, 250.0]}]'],
     ["output.probes[0].at", "outside the rectangle", "give a position in the domain"]),
    ("mls-point-load-outside", ["approximant.type=mls",
                                "load.point=[{at = [250.0, 700.0], force = [1.0, 0.0]}]"],
     ["load.point[0].at", "outside the rectangle", "give a position in the domain"]),
    ("mls-probe-outside", ["approximant.type=mls", 'output.probes=[{name = "p", '
                                                   'at = [-1.0, 250.0]}]'],
     ["output.probes[0].at", "outside the rectangle"]),
    ("probe-in-annulus-hole", [("edit", GEOMETRY, 'kind = "annulus"\ninner_radius = 100.0\n'
                                                   'outer_radius = 250.0'), "approximant.type=mls",
                               "boundary.fixed=[{on = {boundary = \"all\"}}]",
                               "load.traction=[]", 'output.probes=[{name = "c", at = [0.0, 0.0]}]'],
     ["output.probes[0].at", "outside the annulus"]),
    # what run refused and check accepted: constraints and rigid-body motion
    ("rigid-body-free", ['boundary.fixed=[{on = {edge = "left"}, components = ["x"]}]'],
     ["rigid-body motion free", "constrain more components in [boundary]"]),
    ("constraint-name-twice", ['boundary.fixed=[{on = {edge = "left"}, name = "a"}, '
                               '{on = {edge = "top"}, name = "a"}]'],
     ["boundary.fixed[1]", "used twice"]),
    ("nothing-constrained", ["boundary.fixed=[]"], ["[boundary] constrains nothing", "add a"]),
    ("wrinkling-type-list", ["wrinkling.type=[1]"], ["wrinkling.type", "a string or left out"]),
    ("material-section-a-number", ["material=3"], ["material=3", "section.key"]),
    ("size-a-string", ['geometry.size="wide"'], ["geometry.size", "must be an array, got"]),
    # --set with a list or table where a region's name or a gradient's numbers belong
    # (issue 31: TypeError unhashable list, ValueError could not convert string to float)
    ("edge-a-list", ['boundary.fixed=[{on={edge=["left"]}}]'],
     ["boundary.fixed[0].on.edge", "must be one of", "got ['left']"]),
    ("edge-a-table", ["boundary.fixed=[{on={edge={a=1}}}]"],
     ["boundary.fixed[0].on.edge", "must be one of"]),
    ("boundary-a-list", ['boundary.fixed=[{on={boundary=["all"]}}]'],
     ["boundary.fixed[0].on.boundary", "must be one of 'all'"]),
    ("gradient-strings", ['boundary.displacement=[{on={edge="right"},'
                          'gradient=[["a","b"],["c","d"]]}]'],
     ["boundary.displacement[0].gradient", "2x2 array of numbers"]),
    ("gradient-tables", ['boundary.displacement=[{on={edge="right"},gradient=[{a=1},{b=2}]}]'],
     ["boundary.displacement[0].gradient", "2x2 array of numbers"]),
    # names: no control characters (a NUL was cut by netCDF: two probes both called "p")
    ("probe-name-nul", ['output.probes=[{name="p\\u0000a",at=[250.0,250.0]},'
                        '{name="p\\u0000b",at=[500.0,250.0]}]'],
     ["output.probes[0].name", "control characters", "'\\x00'"]),
    ("constraint-name-escape", ['boundary.fixed=[{on={edge="left"},name="c\\u001b[2J"}]'],
     ["boundary.fixed[0].name", "control characters", "'\\x1b'"]),
    ("units-bell", ['units.length="mm\\u0007"'], ["units.length", "control characters"]),
    # no value longer than a line is echoed (a 6 kB value came back whole)
    ("long-type", ['approximant.type="' + "e" * 6000 + '"'],
     ["[approximant] type", "(6000 characters)"]),
    ("long-selector", ['boundary.fixed=[{on={edge="' + "l" * 6000 + '"}}]'],
     ["boundary.fixed[0].on.edge", "(6000 characters)"]),
    ("long-key", ["geometry." + "k" * 6000 + "=1"], ["unknown key", "(6000 characters)"]),
    # numbers bounded by the problem's scale (check accepted them; run overflowed or hung)
    ("E-1e308", ["material.youngs_modulus=1e308"],
     ["material.youngs_modulus = 1e+308", "from 1e-100 to 1e+100"]),
    ("E-1e-308", ["material.youngs_modulus=1e-308"],
     ["material.youngs_modulus = 1e-308", "out of range"]),
    ("thickness-1e308", ["material.thickness=1e308"], ["material.thickness", "out of range"]),
    ("thickness-1e-308", ["material.thickness=1e-308"], ["material.thickness", "out of range"]),
    ("traction-1e308", ['load.traction=[{on={edge="right"},vector=[1e308,0.0]}]'],
     ["load.traction[0].vector", "out of range"]),
    ("traction-1e-308", ['load.traction=[{on={edge="right"},vector=[1e-308,0.0]}]'],
     ["load.traction[0].vector", "out of range"]),
    ("traction-a-huge-strain", ['load.traction=[{on={edge="right"},vector=[1e9,0.0]}]'],
     ["load.traction[0].vector", "strain of about 1e+07", "at most 1000"]),
    ("point-force-a-huge-strain", ["load.point=[{at=[250.0,250.0],force=[1e12,0.0]}]"],
     ["load.point[0].force", "strain of about"]),
    ("body-1e308", ["load.body=[1e308, 0.0]"], ["load.body", "out of range"]),
    ("displacement-a-huge-strain", ['boundary.displacement=[{on={edge="right"},'
                                    'value=[1e7,0.0]}]'],
     ["boundary.displacement[0].value", "displacement / domain size"]),
    ("size-1e308", ["geometry.size=[1e308, 1e308]"], ["geometry.size", "out of range"]),
    ("size-a-line", ["geometry.size=[1e90, 1e-90]"], ["geometry.size", "a line"]),
    ("origin-far", ["geometry.origin=[1e12, 0.0]"], ["geometry.origin", "domain sizes"]),
    ("annulus-1e308", [("edit", GEOMETRY, 'kind = "annulus"\ninner_radius = 50.0\n'
                                          'outer_radius = 1e308')],   # OverflowError in area
     ["geometry.outer_radius = 1e+308", "out of range"]),
    ("orthotropic-shear-1e-308", [_orthotropic(1e-308)],        # a hang
     ["material.shear_modulus_12", "out of range"]),
    ("orthotropic-shear-soft", [_orthotropic(1e-9)],
     ["material.shear_modulus_12 = 1e-09", "at least 1e-08 of the largest"]),
    ("penalty-1e308", ["boundary.penalty=1e308"], ["boundary.penalty", "<= 1e+14"]),
    ("penalty-1e-308", ["boundary.penalty=1e-308"], ["boundary.penalty", ">= 1.0"]),
    ("nitsche-1e308", ["boundary.nitsche_parameter=1e308"], ["boundary.nitsche_parameter", "<="]),
    ("tolerance-1e-308", ["solver.tolerance=1e-308"], ["solver.tolerance", ">= 1e-14"]),
    ("tolerance-1e308", ["solver.tolerance=1e308"], ["solver.tolerance", "<= 0.01"]),
    ("energy-tolerance-1e-308", ["solver.energy_tolerance=1e-308"],
     ["solver.energy_tolerance", ">= 1e-28"]),
    ("relaxation-below-round-off", ["solver.type=dynamic-relaxation",
                                    "solver.relaxation_tolerance=1e-300"],   # a hang
     ["solver.relaxation_tolerance", ">= 1e-14"]),
    ("relaxation-tolerance-1e308", ["solver.type=dynamic-relaxation",
                                    "solver.relaxation_tolerance=1e308"],    # zero "success"
     ["solver.relaxation_tolerance", "<= 0.01"]),
    ("damping-1e308", ["solver.damping=1e308"], ["solver.damping", "<= 1e+08"]),
    ("spacing-gives-inf-nodes", [("edit", GEOMETRY, 'kind = "rectangle"\nsize = [1e90, 1e90]'),
                                 "nodes.spacing=1e-90"],
     ["nodes.spacing = 1e-90", "more than 1e308 nodes", "use nodes.spacing >="]),
    # a key only the relaxing wrinkle models take, with one that does not relax or none
    ("residual-energy-for-the-plain-law", ["wrinkling.type=none",
                                           "wrinkling.residual_energy=neo-hookean"],
     ["[wrinkling] residual_energy is a key of the wrinkle model(s)", "'slack-extended'",
      "type is 'none'", "remove residual_energy"]),
    ("residual-energy-without-a-model", ["wrinkling.residual_energy=taut"],
     ["[wrinkling] residual_energy is a key of", "type is not set"]),
    # a window wider than the node set by far: its moment matrix is singular to round-off, and
    # the message said "use a larger support"
    ("support-far-too-large", ["approximant.support=1e50"],
     ["wider than the whole node set", "far too large", "a support of a few a_min"]),
    # found by the fuzzing (tests/test_fuzz.py)
    ("fuzz-spacing-subnormal", ["nodes.spacing=5e-324"],   # ZeroDivisionError in the estimate
     ["nodes.spacing = 4.94066e-324", "out of range", "from 1e-100 to 1e+100"]),
]


@pytest.fixture
def plate(tmp_path):
    target = tmp_path / "plate.toml"
    shutil.copy(example_path("plate_tension.toml"), target)
    return target


#: longest message a bad input may produce (a line or two of a terminal, a value cut short)
MAX_MESSAGE = 600


def _refused(capsys, tmp_path, argv, fragments):
    """Run the CLI; assert exit 2, one message holding ``fragments``, no traceback, no output
    file (nor a temporary)."""
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(argv)
    captured = capsys.readouterr()
    message = captured.err
    assert code == 2, (argv[:2], captured.out, message)
    assert "Traceback" not in message + captured.out
    assert message.startswith(f"tensionfield {argv[0]}: error: ") and message.count("\n") == 1
    assert len(message) < MAX_MESSAGE and message.isprintable() is False  # only its newline
    assert message[:-1].isprintable(), message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    return message


@pytest.mark.parametrize("command", ["check", "run"])
@pytest.mark.parametrize("overrides,fragments", [c[1:] for c in CONFIG_CASES],
                         ids=[c[0] for c in CONFIG_CASES])
def test_bad_config_is_refused(plate, tmp_path, capsys, command, overrides, fragments):
    """``overrides`` are ``--set`` items, or ``("edit", old, new)`` replacing text of the plate
    (a whole [geometry] or [nodes] table); a [nodes] edit also drops SMALL's spacing."""
    text, small = plate.read_text(), list(SMALL)
    for _, old, new in [o for o in overrides if isinstance(o, tuple)]:
        assert old in text
        text = text.replace(old, new)
        if old == NODES:
            small = small[2:]
    plate.write_text(text)
    sets = [arg for item in overrides if isinstance(item, str) for arg in ("--set", item)]
    argv = [command, str(plate), *small, *sets]
    if command == "run":
        argv += ["-o", str(tmp_path / "out.nc"), "-q"]
    _refused(capsys, tmp_path, argv, fragments)


# (id, bytes of the config file, fragments)
FILE_CASES = [
    ("undecodable-bytes", b"\xff\xfe[geometry]\n", ["bad.toml", "not UTF-8", "save the file as UTF-8"]),
    ("latin-1-comment", b"# caf\xe9\n[geometry]\nkind = \"rectangle\"\n",
     ["bad.toml", "not UTF-8 text (byte 0xe9 on line 1)"]),
    ("deep-nesting", b"a = " + b"[" * 5000 + b"]" * 5000, ["bad.toml", "nested too deeply"]),
    ("nesting-beyond-bound", b"[geometry]\nkind = " + b"[" * 50 + b"]" * 50,
     ["bad.toml", f"more than {MAX_DEPTH} levels"]),
    ("not-toml", b"[geometry\nkind = 1", ["bad.toml", "not valid TOML"]),
    ("bom-then-garbage", b"\xef\xbb\xbf[geometry", ["bad.toml", "not valid TOML"]),
    ("section-a-number", b"geometry = 3\n", ["[geometry] must be a table"]),
    ("unknown-section", b"[geometri]\n", ["unknown key 'geometri'", "did you mean 'geometry'"]),
]


@pytest.mark.parametrize("command", ["check", "run"])
@pytest.mark.parametrize("data,fragments", [c[1:] for c in FILE_CASES],
                         ids=[c[0] for c in FILE_CASES])
def test_bad_config_file_is_refused(tmp_path, capsys, command, data, fragments):
    path = tmp_path / "bad.toml"
    path.write_bytes(data)
    _refused(capsys, tmp_path, [command, str(path)], fragments)


def test_config_that_is_a_directory_is_refused(tmp_path, capsys):
    (tmp_path / "folder.toml").mkdir()
    _refused(capsys, tmp_path, ["check", str(tmp_path / "folder.toml")],
             ["folder.toml", "not a regular file"])


def test_byte_order_mark_is_accepted(plate, tmp_path, capsys):
    """A UTF-8 byte-order mark (Windows editors write one) is not a TOML error."""
    plate.write_bytes(b"\xef\xbb\xbf" + plate.read_bytes())
    assert main(["check", str(plate), *SMALL]) == 0
    assert "valid" in capsys.readouterr().out
    out = tmp_path / "out.nc"
    assert main(["run", str(plate), *SMALL, "-q", "-o", str(out)]) == 0
    assert out.is_file()


@pytest.mark.parametrize("name,points,triangles,fragments", [
    ("nan-point", _nan_point, None, ["geometry.file", "non-finite coordinate (first: point 3",
                                     "repair the mesh"]),
    ("index-beyond", None, _bad_index, ["geometry.file", "refers to points", "repair the mesh"]),
    ("index-negative", None, _negative_index, ["geometry.file", "refers to points [-1",
                                               "repair the mesh"]),
])
@pytest.mark.parametrize("command", ["check", "run"])
def test_bad_mesh_file_is_refused(tmp_path, capsys, command, name, points, triangles, fragments):
    _l_shape_mesh(tmp_path / "sheet.vtu", points, triangles)
    config = tmp_path / "mesh.toml"
    config.write_text(MESH)
    _refused(capsys, tmp_path, [command, str(config)], fragments)


def _two_pieces(nodes):
    """The L-shape and a copy of it moved 5 to the right: two separate pieces."""
    moved = nodes + np.array([5.0, 0.0])
    return np.c_[np.concatenate([nodes, moved]), np.zeros(2 * len(nodes))]


def _second_piece_cells(triangles):
    return np.concatenate([triangles, triangles + triangles.max() + 1])


def _over_itself(nodes):
    """The L-shape and a copy of it shifted by a quarter cell: laid over the first."""
    moved = nodes + np.array([0.125, 0.125])
    return np.c_[np.concatenate([nodes, moved]), np.zeros(2 * len(nodes))]


@pytest.mark.parametrize("command", ["check", "run"])
def test_a_mesh_piece_that_nothing_holds_is_refused(tmp_path, capsys, command):
    """Two separate pieces, the boundary condition on the first only: the second would move as
    a rigid body (a singular system after the assembly); check names it before any work."""
    _l_shape_mesh(tmp_path / "sheet.vtu", _two_pieces, _second_piece_cells)
    config = tmp_path / "mesh.toml"
    config.write_text(MESH)
    _refused(capsys, tmp_path, [command, str(config)],
             ["2 separate pieces", "around (5.", "no boundary condition", "remove it"])
    # held on both, the two pieces are a valid problem
    config.write_text(MESH + "[[boundary.fixed]]\non = {box = [[4.99, -0.01], [5.01, 2.01]]}\n")
    assert main(["check", str(config)]) == 0


@pytest.mark.parametrize("command", ["check", "run"])
def test_a_mesh_laid_over_itself_is_refused(tmp_path, capsys, command):
    _l_shape_mesh(tmp_path / "sheet.vtu", _over_itself, _second_piece_cells)
    config = tmp_path / "mesh.toml"
    config.write_text(MESH)
    _refused(capsys, tmp_path, [command, str(config)],
             ["geometry.file", "overlapping triangles", "repair the mesh"])


def test_the_overlap_test_passes_every_conforming_mesh():
    """A conforming mesh (every generated background mesh here) has no overlap: a centroid on
    no other triangle, shared edges and vertices included."""
    from tensionfield.problem.geometry import build_discretisation
    from tensionfield.problem.meshes import overlapping_triangles

    for geometry in ({"kind": "rectangle", "size": [2.0, 1.0]},
                     {"kind": "annulus", "inner_radius": 1.0, "outer_radius": 3.0},
                     {"kind": "polygon", "vertices": [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2],
                                                      [0, 2]]}):
        for spacing in (0.5, 0.1):
            disc = build_discretisation(geometry, {"spacing": spacing})
            assert overlapping_triangles(disc.nodes, disc.triangles) is None


@pytest.mark.parametrize("command", ["check", "run"])
@pytest.mark.parametrize("kind", ["fifo", "directory"])
def test_a_mesh_that_is_not_a_file_is_named_for_what_it_is(tmp_path, capsys, command, kind):
    """A FIFO or a folder at the mesh path exists: the message says what it is, not "not
    found" (and a FIFO is not opened: reading it would block)."""
    config = tmp_path / "mesh.toml"
    config.write_text(MESH)
    if kind == "fifo":
        os.mkfifo(tmp_path / "sheet.vtu")
    else:
        (tmp_path / "sheet.vtu").mkdir()
    message = _refused(capsys, tmp_path, [command, str(config)],
                       ["geometry.file", "sheet.vtu", "give the path of a mesh file"])
    assert "not found" not in message
    assert ("a directory" if kind == "directory" else "not a regular file") in message


@pytest.mark.parametrize("command", ["check", "run"])
def test_an_unreadable_mesh_is_refused_without_its_content(tmp_path, capsys, command):
    """meshio's message quotes the file: a mesh path linked to another file printed that
    file's first line."""
    secret = tmp_path / "private.txt"
    secret.write_text("root:x:0:0:the first line of somebody's file\n")
    (tmp_path / "sheet.vtu").symlink_to(secret)
    config = tmp_path / "mesh.toml"
    config.write_text(MESH)
    message = _refused(capsys, tmp_path, [command, str(config)],
                       ["geometry.file", "cannot read mesh", "sheet.vtu"])
    assert "root:x" not in message and "first line" not in message


@pytest.mark.parametrize("command", ["check", "run"])
def test_probe_outside_a_mesh_is_refused(tmp_path, capsys, command):
    """The L's missing corner is inside the bounding box: MLS would extrapolate there."""
    _l_shape_mesh(tmp_path / "sheet.vtu")
    config = tmp_path / "mesh.toml"
    config.write_text(MESH)
    probe = ["--set", 'output.probes=[{name = "corner", at = [1.5, 1.5]}]']
    _refused(capsys, tmp_path, [command, str(config), *probe],
             ["output.probes[0].at", "outside the mesh", "give a position in the domain"])
    inside = ["--set", 'output.probes=[{name = "corner", at = [1.0, 1.5]}]']
    assert main(["check", str(config), *inside]) == 0   # on the re-entrant edge: in the domain


@pytest.mark.parametrize("address,fragments", [
    ("foo://bar", ["--scheduler 'foo://bar'", "unknown protocol 'foo'", "tcp://10.0.0.5:8786"]),
    ("tcp://", ["--scheduler 'tcp://'", "no port", "PROTOCOL://HOST:PORT"]),
    (":::", ["--scheduler ':::'", "PROTOCOL://HOST:PORT"]),
    ("tcp://host:notaport", ["--scheduler 'tcp://host:notaport'", "not a host and port"]),
    ("tcp://10.0.0.5:99999", ["--scheduler", "port 99999", "1 to 65535"]),
    ("", ["--scheduler ''", "PROTOCOL://HOST:PORT"]),
])
def test_malformed_scheduler_address_is_refused(plate, tmp_path, capsys, address, fragments):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    _refused(capsys, tmp_path, ["sweep", str(sweep), "--scheduler", address], fragments)


@pytest.mark.parametrize("text,fragments", [
    (b"\xff" + SWEEP.encode(), ["sweep.toml", "not UTF-8"]),
    ((SWEEP + f'"nodes.seed" = {list(range(101))}\n"material.thickness" = '
      f'{[1.0 + k / 10 for k in range(60)]}\n').encode(),
     ["sweep.toml", "12120 cases (at most 10000", "split the sweep"]),
    (SWEEP.replace('"material.poisson_ratio" = [0.2, 0.3]',
                   '"material.poisson_ratio" = [1979-05-27, 1980-01-01]').encode(),
     ["material.poisson_ratio must be a number"]),
])
def test_bad_sweep_file_is_refused(plate, tmp_path, capsys, text, fragments):
    sweep = tmp_path / "sweep.toml"
    sweep.write_bytes(text)
    _refused(capsys, tmp_path, ["sweep", str(sweep), "--workers", "1"], fragments)


def test_workers_below_one_is_refused(plate, tmp_path, capsys):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    _refused(capsys, tmp_path, ["sweep", str(sweep), "--workers", "0"],
             ["--workers must be at least 1"])


@pytest.mark.slow
def test_truncated_case_file_is_moved_aside_and_recomputed(plate, tmp_path, capsys):
    """A case file cut short (a full disk, a copy interrupted) is not a finished case: the
    resumed sweep moves it aside to NAME.unreadable, says so, and runs the case again."""
    from tensionfield.sweeps import case_folder
    from tensionfield.sweeps.combine import index_case_files

    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    output = tmp_path / "sweep.nc"
    assert main(["sweep", str(sweep), "--workers", "1"]) == 0
    capsys.readouterr()
    files = index_case_files(case_folder(output))
    assert len(files) == 2
    victim = sorted(files.values())[0]
    whole = victim.read_bytes()
    victim.write_bytes(whole[: len(whole) // 2])
    untouched = sorted(files.values())[1]
    stamp = untouched.stat().st_mtime_ns

    assert main(["sweep", str(sweep), "--workers", "1"]) == 0
    err = capsys.readouterr().err
    aside = victim.with_name(victim.name + ".unreadable")
    assert f"case file {victim.name} could not be read" in err and aside.name in err
    assert "1 already finished, 1 to run" in err
    assert aside.read_bytes() == whole[: len(whole) // 2]          # kept, not deleted
    import xarray as xr

    with xr.open_dataset(victim) as ds:                              # recomputed whole
        assert ds.attrs["case_status"] == "done"
    assert untouched.stat().st_mtime_ns == stamp                     # the finished one kept
    with xr.open_dataset(output) as combined:
        assert int((combined.status == 0).sum()) == 2


def test_large_job_prints_its_estimate(plate, capsys, monkeypatch):
    """From LARGE_JOB_NODES nodes on, check and run print the nodes and memory they expect
    (from the domain's area and perimeter, before anything is built): at SMALL's spacing the
    estimate is exact for the plate's grid, 6 x 6 nodes."""
    from tensionfield.problem import geometry

    monkeypatch.setattr(geometry, "LARGE_JOB_NODES", 30)
    assert main(["check", str(plate), *SMALL]) == 0
    captured = capsys.readouterr()
    assert "note: a large job: about 36 nodes, needing at least 0.0024 GB" in captured.err
    assert "valid; 36 nodes" in captured.out


def test_node_bound_follows_the_machine_memory(plate, tmp_path, capsys, monkeypatch):
    """The bound on the nodes is the machine's memory over BYTES_PER_NODE: with 1 GB, about
    15 000 nodes; the message gives the estimate and the spacing that fits."""
    from tensionfield.problem import geometry

    monkeypatch.setattr(geometry, "physical_memory", lambda: 10**9)
    plate.write_text(plate.read_text().replace('type = "erkm"\ndegree = 3\nsupport = 2.0',
                                               'type = "fem"'))
    limit = 10**9 // geometry.BYTES_PER_NODE
    assert geometry.node_limit() == limit
    message = _refused(capsys, tmp_path, ["check", str(plate), "--set", "nodes.spacing=2.5"],
                       ["nodes.spacing = 2.5", "about 4.04e+04 nodes", "1 GB of memory",
                        f"enough for {limit} nodes"])
    spacing = float(message.rsplit(">= ", 1)[1])
    # the spacing it proposes passes the node bound, and gives about the bound (the finer
    # estimate of the built problem, which counts stencils and points on top of the nodes, is
    # left out here: the test below checks it)
    from tensionfield.problem import memory
    monkeypatch.setattr(memory, "check_memory", memory.memory_need)
    assert main(["check", str(plate), "--set", f"nodes.spacing={spacing * 1.01}"]) == 0
    nodes = int(capsys.readouterr().out.split("valid; ")[1].split()[0])
    assert 0.9 * limit <= nodes <= limit


def test_memory_counts_stencils_and_points_and_refuses_before_any_work(plate, tmp_path,
                                                                       capsys, monkeypatch):
    """The estimate grows with the stencil (a wider ERKM support: more shape functions non-zero
    at each point, more tangent entries) at the same nodes, and a problem whose estimate exceeds
    the machine's memory is refused by ``check`` with the estimate and what to change, before its
    shape functions or tangent are built (the node bound alone lets it through)."""
    from tensionfield.problem import geometry
    from tensionfield.problem.config import load_config
    from tensionfield.problem.memory import memory_need
    from tensionfield.solution import solver

    def need(support):
        overrides = ["nodes.spacing=40.0", "approximant.degree=2"]
        return memory_need(solver.build_components(load_config(
            plate, overrides=[*overrides, f"approximant.support={support}"])))

    narrow, wide = need(2.0), need(4.0)
    assert narrow.nodes == wide.nodes and narrow.points == wide.points
    assert wide.stencil > narrow.stencil and wide.bytes > narrow.bytes
    # between the two needs: the node bound (BYTES_PER_NODE a node) passes both
    monkeypatch.setattr(geometry, "physical_memory", lambda: (narrow.bytes + wide.bytes) // 2)
    assert narrow.nodes * geometry.BYTES_PER_NODE < geometry.physical_memory()
    fine = ["--set", "nodes.spacing=40.0", "--set", "approximant.degree=2"]
    assert main(["check", str(plate), *fine, "--set", "approximant.support=2.0"]) == 0
    capsys.readouterr()
    _refused(capsys, tmp_path, ["check", str(plate), *fine, "--set", "approximant.support=4.0"],
             ["this problem needs about", f"{wide.stencil} shape functions non-zero",
              "a smaller approximant support"])


def test_an_override_replaces_its_alternative(plate, capsys):
    """``--set`` of one of two alternatives (nodes.spacing / nodes.count, solver.steps /
    solver.load_factors) replaces the other of the file; both in the file is refused."""
    plate.write_text(plate.read_text() + "\n[solver]\nsteps = 3\n")
    assert main(["check", str(plate), "--set", "nodes.count=36", "--set",
                 "approximant.degree=2", "--set", "solver.load_factors=[0.5, 1.0]"]) == 0
    assert "valid; 36 nodes" in capsys.readouterr().out
    plate.write_text(plate.read_text() + "load_factors = [0.5, 1.0]\n")
    assert main(["check", str(plate), *SMALL]) == 2
    assert "give one of solver.steps" in capsys.readouterr().err
