"""The TOML config: parsing, ``--set`` overrides, and validation of every section.

A config is data: it is read with :mod:`tomllib` and never executed.  The Python API may put
callables where the file holds numbers (prescribed displacements, tractions, body forces).
Validation resolves every component table against its registered schema and fills defaults, so
the resolved config written to each result states everything the run used.
"""

from __future__ import annotations

import copy
import datetime
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import attrs

from ..errors import ConfigError, PluginError
from ..physics.constitutive import build_constitutive_model
from ..plugin_framework.registry import get_registry
from .bounds import check_scales
from .parameters import derivative_parameters
from .schema import Param, Schema, shown, unknown_key_message

SECTIONS = ("geometry", "nodes", "approximant", "material", "wrinkling", "integration",
            "boundary", "load", "output", "units", "analysis", "solver", "record", "prestress")
REQUIRED_SECTIONS = ("geometry", "approximant", "material")
#: displacement components by ``[analysis] dimension`` (z for a spatial membrane only)
COMPONENTS = ("x", "y", "z")


def _components_check(value) -> str | None:
    if not value or any(c not in COMPONENTS for c in value) or len(set(value)) != len(value):
        return 'must be a non-empty list of distinct "x", "y" (and "z" in 3-D)'
    return None


def _vector_check(length: int, spatial: bool = False):
    """A list of ``length`` numbers (``spatial``: or of 3, for ``[analysis] dimension = 3``,
    checked against the dimension by :func:`_check_dimension`)."""
    lengths = (length, 3) if spatial else (length,)

    def check(value):
        if callable(value):
            return None
        if len(value) not in lengths or not all(isinstance(v, (int, float))
                                                and not isinstance(v, bool) for v in value):
            return f"must be a list of {' or '.join(map(str, lengths))} numbers"
        return None
    return check


def _matrix_check(value):
    if len(value) not in (2, 3) or any(
            not isinstance(r, list) or len(r) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in r)
            for r in value):
        return ("must be a 2x2 array of numbers [[a, b], [c, d]] (3x2 for [analysis] "
                "dimension = 3)")
    return None


_REGION = Param("on", dict, doc="the region: {edge=...}, {boundary=...}, {point=[x,y]}, "
                                "{box=[[x0,y0],[x1,y1]]} or {group=...}")
_NAME = Param("name", (str, type(None)), None, "a name for this constraint or load")

FIXED_SCHEMA = Schema((_REGION, Param("components", list, ["x", "y"], "constrained components",
                                      check=_components_check), _NAME))
DISPLACEMENT_SCHEMA = Schema((
    _REGION,
    Param("value", list, [0.0, 0.0], "prescribed displacement [ux, uy] ([ux, uy, uz] in 3-D; "
          "or a callable X -> u)", check=_vector_check(2, spatial=True), allow_callable=True),
    Param("gradient", (list, type(None)), None,
          "optional [[a, b], [c, d]]: u = value + gradient·X", check=_matrix_check),
    Param("components", list, ["x", "y"], "constrained components", check=_components_check),
    _NAME))
ROTATION_SCHEMA = Schema((
    _REGION,
    Param("angle_deg", float, doc="rigid rotation of the region (degrees, anticlockwise)"),
    Param("center", list, [0.0, 0.0], "centre of the rotation [x, y]", check=_vector_check(2)),
    _NAME))
BOUNDARY_METHODS = ("auto", "nitsche", "lagrange", "weak-lagrange", "penalty")
BOUNDARY_SCHEMA = Schema((
    Param("method", str, "auto", "essential-condition enforcement: nitsche (weak, consistent; "
          "points are collocated), lagrange (multipliers at the nodes), weak-lagrange "
          "(multiplier field on the edges), penalty; auto: the approximant's default (nitsche "
          "for mesh-free bases, lagrange for finite elements)",
          choices=BOUNDARY_METHODS),
    Param("nitsche_parameter", float, 20.0, "γ of the Nitsche stabilisation β = γ c0 / h (c0 "
          "the largest modulus of the membrane, h the boundary edge length)", minimum=0.0,
          exclusive_minimum=True, maximum=1e8),
    Param("penalty", float, 1e8, "penalty factor relative to the mean stiffness diagonal (at "
          "least 1, or it does not enforce; at most 1e14, or the system is singular to "
          "round-off)", minimum=1.0, maximum=1e14),
    Param("fixed", list, [], "fixed regions"),
    Param("displacement", list, [], "prescribed displacements"),
    Param("rotation", list, [], "prescribed rigid rotations (exact for large angles)"),
))
POINT_LOAD_SCHEMA = Schema((
    Param("at", list, doc="position [x, y]", check=_vector_check(2)),
    Param("force", list, doc="force [fx, fy] ([fx, fy, fz] in 3-D)",
          check=_vector_check(2, spatial=True)), _NAME))
TRACTION_SCHEMA = Schema((
    _REGION,
    Param("vector", (list, type(None)), None, "traction [tx, ty] ([tx, ty, tz] in 3-D) per "
          "unit reference length (or callable)", check=_vector_check(2, spatial=True),
          allow_callable=True),
    Param("normal", (float, type(None)), None,
          "normal traction p per unit length; p > 0 pulls along the outward normal",
          allow_callable=True),
    Param("quadrature", (int, type(None)), None, "Gauss points per boundary edge (Gauss "
          "integration; default 4); nodal integration integrates on the points that close its "
          "cells", minimum=1, maximum=10),
    _NAME))
PRESSURE_SCHEMA = Schema((
    Param("value", float, doc="pressure p (force per unit deformed area): a follower load "
          "normal to the deformed surface, positive along the reference normal (+z)"),
    Param("on", (dict, type(None)), None, "the part of the membrane loaded: absent, the whole "
          "membrane; or {box=[[x0,y0],[x1,y1]]}, {polygon=[[x,y], ...]}, {group=\"name\"} (a mesh's "
          "surface group)"),
    _NAME))
LOAD_SCHEMA = Schema((
    Param("point", list, [], "point loads"),
    Param("traction", list, [], "edge tractions"),
    Param("body", (list, type(None)), None, "body force [bx, by] ([bx, by, bz] in 3-D: a dead "
          "load such as self-weight) per unit reference area (or callable)",
          check=_vector_check(2, spatial=True), allow_callable=True),
    Param("pressure", list, [], "pressures ([analysis] dimension = 3)"),
))
PRESTRESS_SCHEMA = Schema((
    Param("force", (float, type(None)), None, "an isotropic membrane force n0 (force per "
          "length) added to the second Piola membrane force in every state, S = S(E) + n0 I "
          "(a prestressed membrane); absent: none"),
    Param("start", str, "auto", "the start of a flat spatial membrane, which has no "
          "out-of-plane stiffness at rest: auto, the geometric stiffness of the start "
          "prestress (start_force) in the metric of the Newton shift K + mu K0 (the residual "
          "exact); prestressed, the first load step solved first with the start prestress "
          "added to S, then without it from there (for membranes held in their plane all "
          "round); dynamic-relaxation, the first step relaxed from rest by kinetic damping, "
          "Newton from there; none: from rest",
          choices=("auto", "prestressed", "dynamic-relaxation", "none")),
    Param("start_force", (float, type(None)), None, "the start prestress (force per length); "
          "absent: the membrane force of Hencky's pressurised disk, E t (p a / E t)^(2/3) (p "
          "the largest pressure plus the dead loads' resultant over the area, a the "
          "half-width of the membrane, E t its membrane stiffness at rest)",
          minimum=0.0, exclusive_minimum=True),
))
PROBE_SCHEMA = Schema((Param("name", str, doc="probe name"),
                       Param("at", list, doc="position [x, y] ([x, y, z] on a curved "
                             "reference: a point of the surface)",
                             check=_vector_check(2, spatial=True))))
OUTPUT_SCHEMA = Schema((
    Param("file", str, "result.nc", "result file (netCDF), relative to the config"),
    Param("probes", list, [], "points where the displacement is reported"),
))
def _paths_check(value):
    if not all(isinstance(v, str) and v for v in value):
        return "must be a list of dotted config paths, e.g. [\"material.youngs_modulus\"]"
    return None


RECORD_SCHEMA = Schema((
    Param("derivatives", list, [], "config paths (material constants, loads, prescribed "
          "displacements and rotations; a list of numbers gives one parameter per entry, "
          "path.0, path.1) by which every recorded scalar output is differentiated at the last "
          "step, one adjoint solve per output: derivative(output, parameter) in the result",
          check=_paths_check),
))
UNITS_SCHEMA = Schema((
    Param("length", str, "m", "length unit of coordinates and displacements (UDUNITS)"),
    Param("force", str, "N", "force unit (UDUNITS)"),
))
ANALYSIS_SCHEMA = Schema((
    Param("kinematics", str, "finite", "finite (total Lagrangian, Green strain) or small "
          "(linear)", choices=("small", "finite")),
    Param("dimension", int, 2, "components of the displacement over the plane reference: 2 "
          "(in-plane) or 3 (a spatial membrane: x, y and z; finite kinematics)",
          choices=(2, 3)),
))
WRINKLING_SCHEMA = Schema((
    Param("type", (str, type(None)), None, "wrinkle model: a registered name (tensionfield "
          "plugins lists them; one that does not relax classifies the states only); absent: "
          "the plain law"),
    Param("residual_stiffness", (float, type(None)), None, "fraction eps of an elastic energy "
          "kept in every state, W = (1 - eps) W_relaxed + eps W_res, in stress and tangent "
          "alike (W_res: by default the material's own taut law; a wrinkle model may offer "
          "others, its own residual_energy key): slack and wrinkled zones then carry eps times "
          "the unrelaxed stress (compression): the answer changes by about eps times the "
          "unrelaxed over the carried stress; 0: the exact tension-field energy, always; "
          "absent: the exact energy, and where an increment fails twice in a load step (both "
          "times with the continuation, the second at half size and with a short fallback) the "
          "run is solved again with eps = 1e-3 (the regularisation strategy), which every "
          "step records, the first with a note, and whose effect on the reactions is "
          "estimated (README, Solver)",
          minimum=0.0, maximum=0.5),
    Param("smoothing", float, 0.0, "width (a strain) over which the relaxed energy's kinks "
          "at the taut/wrinkled/slack transitions are smoothed (C2); changes the answer by "
          "O(width); 0 is exact (the solver's continuation smooths only on the way)",
          minimum=0.0),
))


#: the range of a relative tolerance: above round-off (about 50 times float64's), below 1
#: (a relative residual of 1 is that of the undeformed state: it would be accepted at once)
MIN_TOLERANCE, MAX_TOLERANCE = 1e-14, 1e-2
#: most load steps a run may take (each is a full nonlinear solve; their results are stored)
MAX_STEPS = 10_000
#: smallest load increment relative to the last (target) load factor that the step loop can
#: resolve: below it an increment is lost in the round-off of the load factor
MIN_RELATIVE_INCREMENT = 1e-9


def _load_factors_check(value):
    if value is None:
        return None
    if not value or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                            for v in value):
        return "must be a non-empty list of numbers"
    if len(value) > MAX_STEPS:
        return f"must list at most {MAX_STEPS} load factors, {len(value)} given"
    increments = [b - a for a, b in zip([0.0] + list(value), value)]
    if any(d <= 0 for d in increments):
        return "must increase from above 0 (each step's load factor, the last usually 1.0)"
    target = float(value[-1])
    k = min(range(len(increments)), key=increments.__getitem__)
    if increments[k] < MIN_RELATIVE_INCREMENT * target:
        where = (f"the first is only {increments[k]:.3g}" if k == 0 else
                 f"factors {k - 1} and {k} differ by only {increments[k]:.3g}")
        return (f"must increase in steps of at least {MIN_RELATIVE_INCREMENT:g} of the last "
                f"({target:g}), but {where}: drop the repeated or tiny step")
    return None


#: the solver's strategies in their canonical order (``[solver] strategies``; README, Solver)
STRATEGIES = ("newton", "continuation", "dynamic-relaxation", "whole-load-first",
              "jump-to-step-end", "regularisation")


def _strategies_check(value):
    if not all(isinstance(v, str) for v in value):
        return "must be a list of strategy names"
    unknown = [v for v in value if v not in STRATEGIES]
    if unknown:
        return f"names {unknown[0]!r}, which is none of {', '.join(STRATEGIES)}"
    if not value or value[0] != "newton":
        return "must begin with \"newton\" (every increment is first tried by Newton)"
    if len(set(value)) != len(value) or \
            [STRATEGIES.index(v) for v in value] != sorted(STRATEGIES.index(v) for v in value):
        return (f"must list each strategy once, in the canonical order "
                f"{', '.join(STRATEGIES)} (drop names to switch them off)")
    return None


SOLVER_SCHEMA = Schema((
    Param("type", str, "newton", "newton: Newton-Raphson with adaptive increments; "
          "dynamic-relaxation: explicit fictitious dynamics with kinetic damping (Barnes), no "
          "tangent solve (slower, but needs no invertible tangent)",
          choices=("newton", "dynamic-relaxation")),
    Param("relaxation_tolerance", float, 1e-8, "dynamic relaxation: relative residual at "
          "which a load step has converged (it converges linearly)",
          minimum=MIN_TOLERANCE, maximum=MAX_TOLERANCE),
    Param("relaxation_iterations", int, 200_000, "dynamic relaxation: time steps per load "
          "step before giving up", minimum=1, maximum=100_000_000),
    Param("steps", int, 1, "number of equal load steps", minimum=1, maximum=MAX_STEPS),
    Param("load_factors", (list, type(None)), None, "explicit increasing load factors "
          "(instead of steps)", check=_load_factors_check),
    Param("tolerance", float, 1e-10, "relative residual tolerance (‖R‖ over the largest of "
          "the external, internal and reaction force norms; constraint violation alike)",
          minimum=MIN_TOLERANCE, maximum=MAX_TOLERANCE),
    Param("energy_tolerance", float, 1e-10, "energy-norm tolerance: an increment has converged "
          "when the relative residual <= tolerance AND the energy |Δd·R| of the last Newton "
          "correction, relative to the first of the increment, <= energy_tolerance (so at least "
          "two corrections; the energy falls like the square of the residual, and the default "
          "binds only where a small residual still moves the membrane far: near-free wrinkled "
          "or slack directions; its least value is the square of the residual tolerance's, "
          "1e-28)", minimum=MIN_TOLERANCE ** 2, maximum=MAX_TOLERANCE),
    Param("max_iterations", int, 50, "Newton iterations (linear solves) per increment and "
          "continuation level", minimum=1, maximum=10_000),
    Param("line_search", bool, True, "globalisation by the total potential energy: a "
          "Newton correction must decrease it (energy line search, Armijo), and the ratio of "
          "the actual to the predicted decrease adapts the Levenberg-Marquardt shift (a trust "
          "region); false: full Newton steps"),
    Param("globalisation", str, "line-search", "how a Newton correction is globalised by the "
          "total potential: line-search, the energy line search along each correction with "
          "the Levenberg-Marquardt gain adapted by the energy ratio of the full step; "
          "trust-region, Nocedal & Wright's Algorithm 4.1 alone (the full correction taken "
          "where the actual decrease exceeds 1e-4 of the predicted one, else refused and the "
          "shift increased; no line search)", choices=("line-search", "trust-region")),
    Param("damping", float, 0.1, "initial Levenberg-Marquardt gain theta: the system is "
          "K + mu K0, mu = theta * min(r, 1) (r the relative residual, K0 the undeformed "
          "tangent), theta adapted by the energy ratio and carried between increments; "
          "mu vanishes with r, so the final convergence stays quadratic", minimum=0.0,
          maximum=1e8),
    Param("fallback_iterations", int, 20_000, "time steps the dynamic-relaxation fallback "
          "may take per increment", minimum=1, maximum=100_000_000),
    Param("predictor", bool, True, "newton: from the second converged increment on, start "
          "an increment from the last two converged states extrapolated in the load factor "
          "(a secant predictor, at most twice the last increment), where that state is "
          "admissible and, under loads only, lowers the potential; if Newton fails from "
          "there, or after a cut-back, the increment starts from the last state"),
    Param("strategies", list, list(STRATEGIES), "what an increment may try when Newton "
          "fails, a subsequence of the canonical order: newton (Newton on the exact "
          "energy, always first), continuation (solved again through smoothed energies driven "
          "to the exact one), dynamic-relaxation (relaxed by kinetic damping, then Newton; not "
          "with penalty conditions), whole-load-first (where the first increment fails from "
          "the unloaded state: the whole load first, the earlier steps by unloading), "
          "jump-to-step-end (one increment past a stall), regularisation (the run solved again "
          "with residual_stiffness = 1e-3, where [wrinkling] residual_stiffness is left out); "
          "drop a name to switch it off (README, Solver)",
          check=_strategies_check),
    Param("linear_solver", str, "auto", "auto: dense LU (LAPACK) for a small system that is "
          "mostly non-zeros (wide mesh-free supports on a coarse node set), else sparse "
          "Cholesky (CHOLMOD through cholespy, or scikit-sparse where installed) for symmetric "
          "Newton systems without multipliers, LU where CHOLMOD finds one not positive "
          "definite, else LU; lu: SuperLU; dense: LAPACK's LU; cholesky: CHOLMOD (symmetric "
          "positive definite only: not with multipliers); amg: pyamg preconditioned CG "
          "(symmetric positive definite only)",
          choices=("auto", "lu", "dense", "cholesky", "amg")),
    Param("max_cutbacks", int, 8, "halvings of a failing increment before giving up",
          minimum=0, maximum=40),
    Param("control", str, "load", "load: the load factor prescribed, in adaptive increments "
          "to each of load_factors; arc-length: Crisfield's cylindrical arc-length method, the "
          "load factor an unknown, so the path passes limit points of the load (the first of "
          "load_factors reached by load control, the path ended at the last, if there are two, "
          "or by [solver.arc_length] increments or max_displacement)",
          choices=("load", "arc-length")),
    Param("arc_length", (dict, type(None)), None, "control = \"arc-length\": its table (increments, "
          "max_displacement, solves; README, Solver)"),
    Param("regularization", float, 0.0, "fraction of the taut tangent added where a wrinkled "
          "or slack state carries no stiffness (tangent only, stresses unchanged: an "
          "inconsistent tangent, Newton then converges linearly; the shift of the "
          "Levenberg-Marquardt globalisation already keeps the systems regular)",
          minimum=0.0, maximum=1.0),
))


#: ``[solver.arc_length]``, read where ``[solver] control = "arc-length"``
ARC_LENGTH_SCHEMA = Schema((
    Param("increments", int, 50, "the most arc-length increments after the first point: the "
          "path ends after them", minimum=1, maximum=MAX_STEPS),
    Param("max_displacement", (float, type(None)), None, "the path ends at the first point "
          "whose largest nodal displacement exceeds this length (none: no such limit)",
          minimum=0.0, exclusive_minimum=True),
    Param("solves", int, 5, "the Newton solves an increment aims at: the arc length is "
          "scaled by sqrt(solves / solves taken) after each (Crisfield 1991, eq. 9.40), within the step "
          "rule's shrink and growth (0.5 to 1.5)", minimum=1, maximum=1000),
))


def _check_control(raw: Mapping, solver: dict, boundary: Mapping) -> None:
    """``[solver] control`` and its ``arc_length`` table (validated in place)."""
    given = raw.get("solver", {}).get("arc_length")
    if solver["control"] == "load":
        if given is not None:
            raise ConfigError("solver.arc_length applies to solver.control = \"arc-length\"; "
                              "set control = \"arc-length\" or remove the table")
        return
    solver["arc_length"] = ARC_LENGTH_SCHEMA.validate(solver["arc_length"] or {},
                                                     "solver.arc_length")
    if solver["type"] != "newton":
        raise ConfigError(f"solver.control = \"arc-length\" needs solver.type = \"newton\" "
                          f"(got {solver['type']!r}): dynamic relaxation prescribes the load")
    factors = solver["load_factors"]
    if factors is not None and len(factors) > 2:
        raise ConfigError(f"with solver.control = \"arc-length\", solver.load_factors gives "
                          f"the first point (reached by load control) and, optionally, the "
                          f"load factor at which the path ends: give one or two, got "
                          f"{len(factors)}")
    if boundary["rotation"]:
        raise ConfigError("solver.control = \"arc-length\" scales every load and prescribed "
                          "value by the load factor, and a [[boundary.rotation]] is not "
                          "proportional to it (the angle is): use control = \"load\", or "
                          "prescribe the motion by [[boundary.displacement]]")


@attrs.frozen
class Config:
    """A validated config: every section resolved, defaults filled in.

    ``tables`` maps section name to its resolved table; ``base_dir`` resolves relative paths.
    """

    tables: Mapping[str, Any]
    base_dir: Path = Path(".")
    source: str = "<dict>"

    def __getitem__(self, section: str) -> Any:
        return self.tables[section]

    def output_path(self) -> Path:
        return self.base_dir / self.tables["output"]["file"]


#: deepest nesting of arrays and tables a config may hold (the deepest valid one is 4: a box
#: region of a traction in an array of tables)
MAX_DEPTH = 32
#: largest config or sweep file read (a 2000-vertex polygon is about 100 kB)
MAX_FILE_BYTES = 16 * 2**20
_BOM = b"\xef\xbb\xbf"


def nesting_depth(value: Any) -> int:
    """Depth of nested arrays and tables (a scalar is 0, ``[1, [2]]`` is 2); iterative, so a
    hostile document cannot exhaust the interpreter's stack.

    >>> nesting_depth(3.0), nesting_depth([1.0, [2.0]]), nesting_depth({"a": {"b": []}})
    (0, 2, 3)
    """
    depth, level = 0, [value]
    while True:
        containers = [v for v in level if isinstance(v, (list, tuple, Mapping))]
        if not containers:
            return depth
        depth += 1
        level = [v for item in containers
                 for v in (item.values() if isinstance(item, Mapping) else item)]


def parse_toml(text: str, where: str) -> dict:
    """Parse TOML text; every fault is a :class:`ConfigError` naming ``where``."""
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{where}: arrays or tables nested too deeply to parse; a config "
                          f"nests at most {MAX_DEPTH} levels") from None
    if nesting_depth(document) > MAX_DEPTH:
        raise ConfigError(f"{where}: arrays or tables nested more than {MAX_DEPTH} levels deep; "
                          f"no config key takes that: flatten the value")
    return document


def read_toml(path: str | Path) -> dict:
    """Read a TOML file (UTF-8, a leading byte-order mark allowed)."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    if not path.is_file():
        raise ConfigError(f"{str(path)!r} is not a regular file; give the path of a TOML file")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ConfigError(f"{path}: {size / 2**20:.0f} MiB is too large for a config (at most "
                          f"{MAX_FILE_BYTES // 2**20} MiB); put large data in a mesh file "
                          f"(geometry.kind = \"mesh\")")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if data.startswith(_BOM):
        data = data[len(_BOM):]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ConfigError(f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} on line "
                          f"{line}); save the file as UTF-8") from None
    return parse_toml(text, str(path))


#: keys that are alternatives to each other: an override of one replaces the other
ALTERNATIVES = {("solver", "load_factors"): ("solver", "steps"),
                ("solver", "steps"): ("solver", "load_factors"),
                ("nodes", "spacing"): ("nodes", "count"), ("nodes", "count"): ("nodes", "spacing")}


def apply_overrides(raw: dict, overrides: list[str] | tuple[str, ...]) -> dict:
    """Apply ``section.key=value`` overrides (value in TOML syntax, bare words as strings).

    An override of one of two alternative keys (:data:`ALTERNATIVES`: ``solver.steps`` or
    ``solver.load_factors``, ``nodes.spacing`` or ``nodes.count``) replaces the other one of
    the file; both given in one place is an error of validation.

    >>> apply_overrides({"solver": {"steps": 5}}, ["solver.load_factors=[0.5, 1.0]"])
    {'solver': {'load_factors': [0.5, 1.0]}}
    """
    out = copy.deepcopy(raw)
    overridden = {tuple(part.strip() for part in item.split("=", 1)[0].split("."))
                  for item in overrides if isinstance(item, str)}
    for key in overridden:
        other = ALTERNATIVES.get(key)
        if other is not None and other not in overridden and isinstance(out.get(other[0]), dict):
            out[other[0]].pop(other[1], None)
    for item in overrides:
        if not isinstance(item, str) or "=" not in item:
            raise ConfigError(f"--set {shown(item)}: use section.key=value")
        key, text = item.split("=", 1)
        path = [part.strip() for part in key.split(".")]
        if len(path) < 2 or not all(path):
            raise ConfigError(f"--set {shown(item)}: the key must be section.key, e.g. approximant.type")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        except RecursionError:
            raise ConfigError(f"--set {shown(item)}: the value nests arrays or tables too deeply "
                              f"(at most {MAX_DEPTH} levels)") from None
        if nesting_depth(value) > MAX_DEPTH:
            raise ConfigError(f"--set {shown(item)}: the value nests arrays or tables more than "
                              f"{MAX_DEPTH} levels deep")
        table = out
        for part in path[:-1]:
            table = table.setdefault(part, {})
            if not isinstance(table, dict):
                raise ConfigError(f"--set {shown(item)}: {shown(part, 60)} is not a table")
        table[path[-1]] = value
    return out


def load_config(source: str | Path | Mapping, overrides: list[str] | tuple[str, ...] = (),
                base_dir: str | Path | None = None) -> Config:
    """Read (if a path), override and validate a config."""
    if isinstance(source, Mapping):
        raw, where = dict(source), "<dict>"
        root = Path(base_dir) if base_dir is not None else Path(".")
    else:
        raw, where = read_toml(source), str(source)
        root = Path(base_dir) if base_dir is not None else Path(source).resolve().parent
    raw = apply_overrides(raw, overrides)
    return Config(validate(raw), root, where)


def _component_table(raw: Mapping, section: str, kind: str, default_type: str | None = None
                     ) -> dict:
    table = _table(raw, section)
    name = table.pop("type", default_type)
    if name is None:
        raise ConfigError(f"[{section}] needs a type (registered: "
                          f"{', '.join(get_registry().names(kind))})")
    if not isinstance(name, str):
        raise ConfigError(f"{section}.type must be a name (a string), got {shown(name)}; registered: "
                          f"{', '.join(get_registry().names(kind))}")
    try:
        spec = get_registry().get(kind, name)
    except PluginError as exc:
        raise ConfigError(f"[{section}] type: {_quoted_short(exc, name)}") from None
    resolved = spec.schema.validate(table, section)
    return {"type": name, **resolved}


def _quoted_short(exc: Exception, name: str) -> str:
    """The registry's message with the name it quotes cut to a line (:func:`shown`)."""
    return str(exc).replace(repr(name), shown(name, 60))


def _material_table(raw: Mapping) -> dict:
    """``[material]``: a registered material, its keys validated by its schema."""
    return _component_table(raw, "material", "material")


def _wrinkling_table(raw: Mapping) -> dict:
    """``[wrinkling]``: the common keys, then the wrinkle model's own (its schema)."""
    table = _table(raw, "wrinkling")
    name = table.get("type")
    spec = None
    if isinstance(name, str):
        try:
            spec = get_registry().get("wrinkle_model", name)
        except PluginError as exc:
            raise ConfigError(f"[wrinkling] type: {_quoted_short(exc, name)}") from None
    own = tuple(spec.schema.names()) if spec is not None else ()
    # a key of other wrinkle models' own schemas, not of this one: say which models take it
    for key in table:
        if key in own or key in WRINKLING_SCHEMA.names():
            continue
        takers = [e.spec.name for e in get_registry().entries("wrinkle_model")
                  if key in e.spec.schema.names()]
        if takers:
            what = "not set" if name is None else shown(name, 60)
            raise ConfigError(f"[wrinkling] {key} is a key of the wrinkle model(s) "
                              f"{', '.join(map(repr, takers))}, and [wrinkling] type is "
                              f"{what}: set type to one of them or remove {key}")
    if spec is None:
        return WRINKLING_SCHEMA.validate(table, "wrinkling")
    common = WRINKLING_SCHEMA.validate(table, "wrinkling", ignore=own)
    return {**common, **spec.schema.validate({k: v for k, v in table.items() if k in own},
                                             "wrinkling")}


def _table(raw: Mapping, section: str) -> dict:
    """A copy of section ``section`` of the raw config (``{}`` when absent)."""
    table = raw.get(section, {})
    if not isinstance(table, Mapping):
        raise ConfigError(f"[{section}] must be a table (section.key = value lines under "
                          f"[{section}]), got {shown(table)}")
    return dict(table)


def validate(raw: Mapping) -> dict:
    """Validate a raw config mapping; return the resolved tables."""
    from .geometry import check_positions, validate_geometry_tables

    if not isinstance(raw, Mapping):
        raise ConfigError("a config must be a table of sections")
    for section in raw:
        if section not in SECTIONS:
            raise ConfigError(unknown_key_message(section, list(SECTIONS), ""))
    for section, table in raw.items():
        if not isinstance(table, Mapping):
            raise ConfigError(f"[{section}] must be a table (key = value lines under a "
                              f"[{section}] header), got {section} = {shown(table)}")
    for section in REQUIRED_SECTIONS:
        if section not in raw:
            raise ConfigError(f"the config has no [{section}] section; add one")
    tables: dict[str, Any] = {}
    tables["geometry"], tables["nodes"] = validate_geometry_tables(
        raw["geometry"], raw.get("nodes", {}))
    tables["approximant"] = _component_table(raw, "approximant", "approximant")
    tables["material"] = _material_table(raw)
    companions = approximant_companions(tables["approximant"])
    for key, value in companions.get("approximant", {}).items():
        if tables["approximant"].get(key, value) is None:
            tables["approximant"][key] = value
    tables["integration"] = _integration_table(raw, companions)
    boundary = BOUNDARY_SCHEMA.validate(raw.get("boundary", {}), "boundary")
    if boundary["method"] == "auto":
        boundary["method"] = companions["boundary"]["method"]
    boundary["fixed"] = _validate_list(boundary["fixed"], FIXED_SCHEMA, "boundary.fixed")
    boundary["displacement"] = _validate_list(boundary["displacement"], DISPLACEMENT_SCHEMA,
                                              "boundary.displacement")
    boundary["rotation"] = _validate_list(boundary["rotation"], ROTATION_SCHEMA,
                                          "boundary.rotation")
    tables["boundary"] = boundary
    load = LOAD_SCHEMA.validate(raw.get("load", {}), "load")
    load["point"] = _validate_list(load["point"], POINT_LOAD_SCHEMA, "load.point")
    load["traction"] = _validate_list(load["traction"], TRACTION_SCHEMA, "load.traction")
    load["pressure"] = _validate_list(load["pressure"], PRESSURE_SCHEMA, "load.pressure")
    for k, t in enumerate(load["traction"]):
        if (t["vector"] is None) == (t["normal"] is None):
            raise ConfigError(f"load.traction[{k}] needs exactly one of vector = [tx, ty] or "
                              f"normal = p")
    if tables["integration"]["type"] != "gauss":
        for k, t in enumerate(load["traction"]):
            if t["quadrature"] is not None:
                raise ConfigError(
                    f"load.traction[{k}].quadrature applies to [integration] type = \"gauss\"; "
                    f"{tables['integration']['type']} integration integrates tractions on the "
                    f"points that close its cells (remove the key)")
    tables["load"] = load
    output = OUTPUT_SCHEMA.validate(raw.get("output", {}), "output")
    output["probes"] = _validate_list(output["probes"], PROBE_SCHEMA, "output.probes")
    names = [p["name"] for p in output["probes"]]
    if len(set(names)) != len(names):
        raise ConfigError(f"output.probes: probe names must be distinct, got {names}")
    tables["output"] = output
    check_positions(tables["geometry"], point_positions(tables))
    tables["units"] = UNITS_SCHEMA.validate(raw.get("units", {}), "units")
    tables["analysis"] = ANALYSIS_SCHEMA.validate(raw.get("analysis", {}), "analysis")
    tables["prestress"] = PRESTRESS_SCHEMA.validate(raw.get("prestress", {}), "prestress")
    _check_dimension(raw, tables)
    tables["solver"] = SOLVER_SCHEMA.validate(raw.get("solver", {}), "solver")
    if tables["solver"]["load_factors"] is not None and "steps" in raw.get("solver", {}):
        raise ConfigError(f"give one of solver.steps (equal steps) and solver.load_factors "
                          f"(explicit factors), not both: steps = {raw['solver']['steps']!r} "
                          f"would be ignored; remove one")
    _check_linear_solver(tables["solver"]["linear_solver"])
    _check_control(raw, tables["solver"], boundary)
    tables["wrinkling"] = _wrinkling_table(raw)
    wrinkle_name = tables["wrinkling"]["type"]
    # whether the model relaxes is a trait of its record (WrinkleModelSpec.relaxes)
    relaxing = [entry.spec.name for entry in get_registry().entries("wrinkle_model")
                if entry.spec.relaxes]
    for key in ("residual_stiffness", "smoothing"):
        if wrinkle_name not in relaxing and tables["wrinkling"][key] not in (0.0, None):
            what = ("is not set" if wrinkle_name is None
                    else f"is \"{wrinkle_name}\" (the plain law: nothing is relaxed)")
            raise ConfigError(f"[wrinkling] {key} applies to a wrinkle model that relaxes, and "
                              f"[wrinkling] type {what}: set type to one of "
                              f"{', '.join(map(repr, relaxing))} or remove {key}")
    check_scales(tables)
    tables["record"] = RECORD_SCHEMA.validate(raw.get("record", {}), "record")
    # every parameter a derivative is asked by is a number of this config: refused before work
    derivative_parameters(tables, tables["record"]["derivatives"])
    # the material and wrinkle model built once, cheaply: the material's own validation (an
    # orthotropic stiffness that is not positive definite, ...) and what a wrinkle model cannot
    # honour for it are refused here, before any work
    build_constitutive_model(tables["material"], tables["wrinkling"],
                             tables["analysis"]["kinematics"], tables["solver"]["regularization"])
    if not boundary["fixed"] and not boundary["displacement"] and not boundary["rotation"]:
        raise ConfigError("[boundary] constrains nothing: add a [[boundary.fixed]] or "
                          "[[boundary.displacement]] region, or the problem has rigid-body modes")
    return tables


def _check_dimension(raw: Mapping, tables: dict) -> None:
    """Vectors and components against ``[analysis] dimension``; in 3-D the conditions without
    ``components`` hold all three, and a displacement's default value is zero in all three."""
    d = tables["analysis"]["dimension"]
    bc, load = tables["boundary"], tables["load"]
    if d == 3 and tables["analysis"]["kinematics"] != "finite":
        raise ConfigError("[analysis] dimension = 3 needs kinematics = \"finite\" (the "
                          "small-strain law is not frame indifferent)")
    if tables["prestress"]["force"] and tables["analysis"]["kinematics"] != "finite":
        raise ConfigError("[prestress] force needs kinematics = \"finite\" (a prestress is a "
                          "geometric stiffness)")
    if d == 2 and load["pressure"]:
        raise ConfigError("load.pressure needs a spatial membrane: set [analysis] dimension = 3")
    vectors = [(f"boundary.displacement[{k}].value", item["value"])
               for k, item in enumerate(bc["displacement"])]
    vectors += [(f"load.point[{k}].force", item["force"]) for k, item in enumerate(load["point"])]
    vectors += [(f"load.traction[{k}].vector", item["vector"])
                for k, item in enumerate(load["traction"])]
    vectors.append(("load.body", load["body"]))
    for group in ("fixed", "displacement"):
        given = raw.get("boundary", {}).get(group, [])
        for k, item in enumerate(bc[group]):
            if d == 3 and "components" not in given[k]:
                item["components"] = ["x", "y", "z"]
            if d == 2 and "z" in item["components"]:
                raise ConfigError(f"boundary.{group}[{k}].components names \"z\", a component "
                                  f"of a spatial membrane: set [analysis] dimension = 3")
            if group == "displacement" and d == 3 and "value" not in given[k]:
                item["value"] = [0.0, 0.0, 0.0]
            if item.get("gradient") is not None:
                vectors.append((f"boundary.{group}[{k}].gradient", item["gradient"]))
    for key, value in vectors:
        if value is not None and not callable(value) and len(value) != d:
            raise ConfigError(f"{key} has {len(value)} components and [analysis] dimension "
                              f"is {d}: give {d}")


def _check_linear_solver(name: str) -> None:
    """A linear solver asked for by name must be installed (``run`` would refuse it after the
    discretisation)."""
    import importlib.util

    from ..solution.linear_solvers import CHOLMOD_MISSING, cholmod_available

    if name == "cholesky" and not cholmod_available():
        raise ConfigError(f"solver.linear_solver = \"cholesky\" is not installed here: "
                          f"{CHOLMOD_MISSING} (or \"auto\")")
    if name == "amg" and importlib.util.find_spec("pyamg") is None:
        raise ConfigError("solver.linear_solver = \"amg\" needs pyamg, which is not installed "
                          "(pip install pyamg); or use \"auto\" or \"lu\"")


def point_positions(tables: Mapping) -> dict[str, Any]:
    """``{config key: [x, y]}`` of every point load and probe of resolved tables (for
    :func:`tensionfield.problem.geometry.check_positions`)."""
    positions = {f"load.point[{k}].at": p["at"] for k, p in enumerate(tables["load"]["point"])}
    positions.update({f"output.probes[{k}].at": p["at"]
                      for k, p in enumerate(tables["output"]["probes"])})
    return positions


def approximant_companions(approximant: Mapping) -> dict:
    """The integrator and boundary method an approximant declares for its resolved table (its
    spec's ``companions``): ``{"integration": {...}, "boundary": {"method": ...}}``."""
    spec = get_registry().get("approximant", approximant["type"])
    if spec.companions is None:
        return {"integration": {"type": "gauss"}, "boundary": {"method": "lagrange"}}
    return spec.companions(approximant)


def _integration_table(raw: Mapping, companions: Mapping) -> dict:
    """``[integration]``: as given, or the approximant's companion integrator where the type is
    absent or ``"auto"`` (the companion's keys are defaults, the user's win)."""
    table = _table(raw, "integration")
    if table.get("type", "auto") != "auto":
        return _component_table({"integration": table}, "integration", "integrator")
    table.pop("type", None)
    merged = {**companions["integration"], **table}
    try:
        return _component_table({"integration": merged}, "integration", "integrator")
    except ConfigError as exc:
        raise ConfigError(f"{exc} (the integrator defaults to {merged['type']!r} for this "
                          f"approximant; set [integration] type = \"gauss\" to use Gauss "
                          f"cells)") from None


def _validate_list(items, schema: Schema, where: str) -> list[dict]:
    if not isinstance(items, list):
        raise ConfigError(f"{where} must be an array of tables ([[{where}]])")
    return [schema.validate(item, f"{where}[{k}]") for k, item in enumerate(items)]


def plain_data(value: Any) -> Any:
    """The resolved config as JSON-able data (callables by their qualified name)."""
    if isinstance(value, Mapping):
        return {str(k): plain_data(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_data(v) for v in value]
    if callable(value):
        return f"<callable {getattr(value, '__qualname__', repr(value))}>"
    if isinstance(value, (datetime.date, datetime.time)):   # TOML dates and times
        return value.isoformat()
    return value
