"""Derivatives of the recorded scalar outputs at a converged solution, by the adjoint method.

At the last converged step the unknowns ``x`` (the coefficients ``d`` and, with multipliers,
``λ``) satisfy ``R(x, p) = 0``: the residual ``f_int − s f_ext + Gᵀλ`` (plus Nitsche's terms,
or the penalty's) and, with multipliers, ``G d − g(s)``.  For an output ``J(x, p)`` and the
parameters ``p`` of ``[record] derivatives`` (:mod:`tensionfield.problem.parameters`)::

    (∂R/∂x)ᵀ μ = ∂J/∂x,        dJ/dp = ∂J/∂p − μᵀ ∂R/∂p

one adjoint solve per output, with the transpose of the converged Newton matrix
(:meth:`~tensionfield.solution.equilibrium.Equilibrium.system`, in the solver's dimensionless
unknowns; Nitsche's Jacobian under finite strain is not symmetric, so the transpose is
factorised, once).

* ``∂J/∂x`` is exact: the probes' shape functions, the reactions' multiplier rows (and their
  deformed lever arms) or Nitsche's traction operator, the internal force (the gradient of the
  stored energy); the largest β1 by the chain rule through ``∂β1/∂H`` of the model at the
  points it depends on (central differences of the model there, no solve).
* ``∂R/∂p`` and ``∂J/∂p``: no model offers a derivative by its constants, so both are central
  differences of the residual and the outputs *at the fixed converged state*, the problem
  rebuilt with the parameter moved (:func:`~tensionfield.solution.conditions.with_config`: the
  material's moduli, Nitsche's ``β`` and ``C₀``, the load vector, the prescribed values, the
  penalty factor), never of whole solves.  Complex steps are not possible: the kernels are
  compiled for real numbers.  The step is ``h = ε^{1/3} max(|p|, p_typ)`` (:data:`STEP`), the
  step that balances the central difference's truncation error ``O(h²)`` against its round-off
  ``O(ε/h)`` (Nocedal & Wright, *Numerical Optimization*, 2nd ed. 2006, §8.1, eq. (8.7) and
  the text after it; Gill, Murray & Wright, *Practical Optimization*, 1981, §8.6).  The loads
  and prescribed values enter linearly, for which the difference is exact up to round-off.
* Where the relaxed law switches state the tangent jumps: a point whose state changes when its
  displacement gradient moves by :data:`SWITCH_TOLERANCE` (relative to the largest) in any
  component flags every output
  ``near_state_switch`` (the derivative is one-sided there).  Area fractions are piecewise
  constant (zero derivative, flagged; NaN near a switch); the largest β1 reached at points of
  different strains is flagged ``argmax_tie`` (:data:`~tensionfield.solution.records.
  DERIVATIVE_FLAGS`).
"""

from __future__ import annotations

import attrs
import numpy as np
import scipy.sparse as sp

from ..physics.assembly import gradient_operator
from ..problem.parameters import derivative_parameters, with_value
from .conditions import model_of, with_config
from .equilibrium import Equilibrium
from .linear_solvers import factorise
from .records import AREA_STATES, DERIVATIVE_FLAGS, Derivatives, mean_ray_angle, ray_resultant

EPS = np.finfo(float).eps
#: the central difference's relative step, ε^{1/3} (see the module)
STEP = EPS ** (1.0 / 3.0)
#: a change of a point's displacement gradient, relative to the largest one, within which a
#: state switch flags the outputs: a relative change of the parameters of about this size
#: may change the state of a point (the displacement gradients move in proportion)
SWITCH_TOLERANCE = 1e-6
#: relative gap below which two points share the largest β1
TIE_TOLERANCE = 1e-9
#: the membrane states in the order of their flag values (taut 0, wrinkled 1, slack 2)
STATES = ("taut", "wrinkled", "slack")
FLAG = {name: k for k, name in enumerate(DERIVATIVE_FLAGS)}
#: an adjoint solve whose condition bound leaves less than this relative accuracy in μ marks
#: the tangent singular (the issue's derivatives are checked to 1e-6)
SINGULAR_ACCURACY = 1e-6


@attrs.frozen(eq=False)
class State:
    """The converged unknowns of a problem and their evaluation."""

    problem: object
    eq: Equilibrium
    ev: object
    d: np.ndarray
    lam: np.ndarray
    load_factor: float

    @property
    def unknowns(self) -> int:
        return self.eq.n + (self.eq.G.shape[0] if self.eq.saddle_point else 0)

    def equations(self) -> np.ndarray:
        """``R``: the residual and, with multipliers, the constraints' violation."""
        if self.eq.saddle_point:
            return np.concatenate([self.ev.residual, self.ev.violation])
        return self.ev.residual


def _penalty(problem) -> float:
    """The penalty factor the solver uses: ``[boundary] penalty`` times the mean diagonal of
    the tangent at rest (:meth:`Equilibrium.evaluate` takes it at its first state, at rest)."""
    rule = problem.rule
    rest = problem.model.evaluate(np.zeros((rule.n_points, 2, 2)), cells=rule.cells,
                                  weights=rule.weights)
    K = problem.assembler.tangent(rest.tangent, rest.cell_tangent)
    return problem.config["boundary"]["penalty"] * float(np.mean(np.abs(K.diagonal())))


def evaluate_state(problem, d: np.ndarray, multipliers: np.ndarray, load_factor: float
                   ) -> State:
    """The residual and response of ``problem`` at fixed unknowns."""
    eq = Equilibrium(problem, {})
    if eq.method == "penalty":
        eq.penalty = _penalty(problem)
        multipliers = np.zeros(eq.G.shape[0])
    ev = eq.evaluate(d, multipliers, load_factor)
    return State(problem, eq, ev, d, multipliers, load_factor)


def output_labels(problem, response) -> list[tuple[str, str]]:
    """``(label, quantity)`` of every recorded scalar output, labelled as a sweep's
    (:func:`tensionfield.sweeps.sensitivity.scalar_outputs`)."""
    out = [(f"probe_displacement.{name}.{c}", "length") for name in problem.probe_names
           for c in "xy"]
    names = problem.constraint_names
    out += [(f"reaction.{name}.{c}", "force") for name in names for c in "xy"]
    out += [(f"reaction_moment.{name}", "moment") for name in names]
    out.append(("strain_energy", "energy"))
    if "state" in response.fields:
        out += [(f"area_fraction.{state}", "dimensionless") for state in AREA_STATES]
    if "beta1" in response.fields:
        out.append(("beta1_max", "dimensionless"))
    if _has_rays(response):
        out.append(("mean_ray_angle", "angle"))
    return out


def _has_rays(response) -> bool:
    return "state" in response.fields and "tension_ray_angle" in response.fields


def _constraint_shapes(problem) -> list:
    """The shape functions at each constraint's samples (its deformed lever arms)."""
    return [problem.approximant.evaluate(c.samples, derivatives=0)
            for c in problem.constraints.constraints]


def _reactions(st: State, shapes: list) -> tuple[np.ndarray, np.ndarray]:
    """Reaction forces ``(m, 2)`` and moments ``(m,)`` of every condition (as
    :func:`tensionfield.solution.solver.constraint_reactions`)."""
    p = st.problem
    coefficients = st.d.reshape(-1, 2)
    deformed = [c.samples + shape.interpolate(coefficients)
                for c, shape in zip(p.constraints.constraints, shapes)]
    force, moment = p.constraints.reactions(
        st.eq.multipliers(st.d, st.lam, st.load_factor), deformed)
    if p.nitsche is not None:
        f, m = p.nitsche.reactions(st.d, st.load_factor, st.ev.response)
        force, moment = np.concatenate([force, f]), np.concatenate([moment, m])
    return force, moment


def _energy(st: State) -> float:
    p, response = st.problem, st.ev.response
    if response.energy is not None:
        return float(p.rule.weights @ response.energy)
    H = p.assembler.displacement_gradient(st.d)
    try:
        return float(p.rule.weights @ p.model.energy_density(H, cells=p.rule.cells,
                                                              weights=p.rule.weights))
    except NotImplementedError:
        return float("nan")


def output_values(st: State, shapes: list) -> np.ndarray:
    """Every recorded scalar output at ``st``, in the order of :func:`output_labels`."""
    p, fields = st.problem, st.ev.response.fields
    force, moment = _reactions(st, shapes)
    parts = [p.probe_shape.interpolate(st.d.reshape(-1, 2)).ravel(), force.ravel(), moment,
             [_energy(st)]]
    if "state" in fields:
        w, state = p.rule.weights, np.asarray(fields["state"].values)
        parts.append([float(w @ (state == STATES.index(s))) / float(w.sum())
                      for s in AREA_STATES])
    if "beta1" in fields:
        parts.append([float(np.max(fields["beta1"].values))])
    if _has_rays(st.ev.response):
        wrinkled = np.asarray(fields["state"].values) == STATES.index("wrinkled")
        parts.append([mean_ray_angle(p.rule.weights, wrinkled,
                                     fields["tension_ray_angle"].values)])
    return np.concatenate([np.asarray(part, dtype=float).ravel() for part in parts])


def _row_reaction_gradients(st: State, shapes: list) -> tuple[np.ndarray, np.ndarray]:
    """``∂/∂x`` of the constraint rows' reaction forces ``(m, 2, N)`` and moments ``(m, N)``:
    ``F_i = −Σ_r λ_r m_r [c_r = i]``, ``M = −Σ_r λ_r a_r`` with the lever arm ``a_r`` of the
    deformed samples (``x`` for a y-row, ``−y`` for an x-row)."""
    p, eq = st.problem, st.eq
    system, n = p.constraints, eq.n
    multipliers = eq.multipliers(st.d, st.lam, st.load_factor)
    m = len(system.constraints)
    by_multiplier = np.zeros((3 * m, system.n_rows))          # F_x, F_y, M of each
    by_dofs = np.zeros((3 * m, n))
    coefficients = st.d.reshape(-1, 2)
    for c, (constraint, shape) in enumerate(zip(system.constraints, shapes)):
        rows = np.flatnonzero(system.constraint_of_row == c)
        W, local = constraint.weights, system.local_row[rows]
        comp = system.component_of_row[rows]
        mass = np.asarray(W.sum(axis=1)).ravel()[local]
        first = (W @ (constraint.samples + shape.interpolate(coefficients)))[local]
        for i in range(2):
            by_multiplier[3 * c + i, rows] = -mass * (comp == i)
        by_multiplier[3 * c + 2, rows] = -np.where(comp == 1, first[:, 0], -first[:, 1])
        WN = (W @ shape.matrix("values")).tocsr()
        lam = multipliers[rows]
        size = W.shape[0]
        arm_x = np.bincount(local, weights=-lam * (comp == 1), minlength=size)
        arm_y = np.bincount(local, weights=lam * (comp == 0), minlength=size)
        by_dofs[3 * c + 2] = np.stack([WN.T @ arm_x, WN.T @ arm_y], axis=1).reshape(-1)
    if eq.method == "penalty":
        by_dofs += eq.penalty * (eq.G.T @ by_multiplier.T).T
        gradient = by_dofs
    else:
        gradient = np.concatenate([by_dofs, by_multiplier], axis=1)
    gradient = gradient.reshape(m, 3, st.unknowns)
    return gradient[:, :2], gradient[:, 2]


def _nitsche_reaction_gradients(st: State) -> tuple[np.ndarray, np.ndarray]:
    """``∂/∂d`` of Nitsche's reactions ``Σ_b w_b (t_b − β_b g_b)`` ``(m, 2, 2 n_dofs)`` and of
    their moments about the origin at the deformed points ``(m, 2 n_dofs)``."""
    p, nt, response = st.problem, st.problem.nitsche, st.ev.response
    D = nt.traction_operator(response, p.assembler)             # d t / d d (masked)
    weights = np.repeat(nt.weights, 2)
    local_operator = sp.diags_array(weights) @ (
        D - sp.diags_array(np.repeat(nt.beta, 2) * nt.mask.ravel()) @ nt.values)
    local_operator = sp.csr_array(local_operator)
    gap = nt.gap(st.d, st.load_factor)
    local = nt.weights[:, None] * (nt.tractions(response) - nt.beta[:, None] * gap)
    x = nt.points + (nt.values @ st.d).reshape(-1, 2)
    Lx, Ly = local_operator[0::2], local_operator[1::2]
    Vx, Vy = nt.values[0::2], nt.values[1::2]
    diag = sp.diags_array
    arm = (diag(local[:, 1]) @ Vx - diag(local[:, 0]) @ Vy + diag(x[:, 0]) @ Ly
           - diag(x[:, 1]) @ Lx)
    m, nb = len(nt.conditions), len(nt.weights)
    select = sp.csr_array((np.ones(nb), (nt.condition, np.arange(nb))), shape=(m, nb))
    force = np.stack([(select @ Lx).toarray(), (select @ Ly).toarray()], axis=1)
    return force, (select @ arm).toarray()


def _beta1_gradient(st: State) -> tuple[np.ndarray, bool]:
    """``∂β1/∂d`` at the point of the largest β1, and whether points of other strains (or,
    for a model relaxing cells, other cells' mean strains) reach the same value.

    β1 of the point depends on the displacement gradients of the points of its cell (only on
    its own for a pointwise model): ``∂β1/∂H`` by central differences of the model on copies
    of the cell (one cell per copy), then ``Bᵀ``."""
    p, response = st.problem, st.ev.response
    rule, beta1 = p.rule, np.asarray(response.fields["beta1"].values)
    k = int(np.argmax(beta1))
    H = p.assembler.displacement_gradient(st.d)
    member = np.flatnonzero(rule.cells == rule.cells[k]) if rule.cells[k] >= 0 \
        else np.array([k])
    m, at = len(member), int(np.flatnonzero(member == k)[0])
    h = STEP * max(float(np.abs(H[member]).max()), np.sqrt(EPS))
    unit = np.eye(4 * m).reshape(4 * m, m, 2, 2)
    batch = H[member][None, None] + np.array([h, -h])[:, None, None, None, None] * unit
    copies = 2 * 4 * m
    r = p.model.evaluate(batch.reshape(-1, 2, 2), cells=np.repeat(np.arange(copies), m),
                         weights=np.tile(rule.weights[member], copies))
    values = np.asarray(r.fields["beta1"].values).reshape(2, 4 * m, m)[:, :, at]
    by_gradient = (values[0] - values[1]) / (2 * h)
    B = gradient_operator(rule.shape.indices[member], rule.shape.gradients[member],
                          p.approximant.n_dofs)
    gap = TIE_TOLERANCE * max(abs(float(beta1[k])), np.sqrt(EPS))
    rivals = np.flatnonzero(beta1 >= beta1[k] - gap)
    strain = H if response.cell_tangent is None else _cell_means(H, rule)
    key = strain if response.cell_tangent is None else strain[rule.cells]
    reach = SWITCH_TOLERANCE * max(float(np.abs(H).max(initial=0.0)), np.sqrt(EPS))
    tie = bool(np.abs(key[rivals] - key[k]).max(initial=0.0) > reach)
    return B.T @ by_gradient, tie


def _ray_angle_gradient(st: State) -> np.ndarray:
    """``∂φ/∂d`` of the mean ray angle ``φ = ½ arg Z`` (:func:`~tensionfield.solution.records.
    ray_resultant`): ``dφ = Σ_k c_k dθ_k`` with ``c_k = w_k Re(e^{2iθ_k} / Z) / Σ w`` over the
    wrinkled points (their set is fixed: a switch flags the outputs).  ``∂θ/∂H`` by central
    differences of the model: in every cell at once the point of one rank is moved (cells
    relax independently; a point of no cell is its own), so a cell's change of ``Σ c θ`` is
    that point's; then ``Bᵀ``.  Zero where no point is wrinkled (the angle is NaN)."""
    p, fields = st.problem, st.ev.response.fields
    rule = p.rule
    theta = np.asarray(fields["tension_ray_angle"].values, dtype=float)
    wrinkled = np.asarray(fields["state"].values) == STATES.index("wrinkled")
    Z = ray_resultant(rule.weights, wrinkled, theta)
    if Z == 0:
        return np.zeros(2 * p.approximant.n_dofs)
    w = np.where(wrinkled, rule.weights, 0.0)
    c = w * np.real(np.exp(2j * theta) / Z) / w.sum()
    H = p.assembler.displacement_gradient(st.d)
    n, cells = len(theta), np.asarray(rule.cells)
    order = np.lexsort((np.arange(n), cells))
    starts = np.r_[0, np.flatnonzero(np.diff(cells[order])) + 1]
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n) - np.repeat(starts, np.diff(np.r_[starts, n]))
    rank[cells < 0] = 0
    own = np.where(cells >= 0, cells, cells.max(initial=-1) + 1 + np.arange(n))
    h = STEP * max(float(np.abs(H).max(initial=0.0)), np.sqrt(EPS))
    g = np.zeros((n, 2, 2))
    for r in range(int(rank.max(initial=-1)) + 1):
        moved = rank == r
        for component in np.eye(4).reshape(4, 2, 2):
            sides = [np.asarray(p.model.evaluate(H + sign * h * moved[:, None, None] * component,
                                                 cells=rule.cells, weights=rule.weights)
                                .fields["tension_ray_angle"].values, dtype=float)
                     for sign in (1.0, -1.0)]
            change = (sides[0] - sides[1] + 0.5 * np.pi) % np.pi - 0.5 * np.pi
            by_owner = np.bincount(own, weights=c * change / (2 * h), minlength=own.max() + 1)
            g[moved] += by_owner[own[moved]][:, None, None] * component
    B = gradient_operator(rule.shape.indices, rule.shape.gradients, p.approximant.n_dofs)
    return B.T @ g.reshape(-1)


def _cell_means(H: np.ndarray, rule) -> np.ndarray:
    """The weighted mean displacement gradient of each cell ``(cells, 2, 2)``."""
    cells = np.maximum(rule.cells, 0)
    size = cells.max(initial=0) + 1
    area = np.bincount(cells, weights=rule.weights, minlength=size)
    sums = np.stack([np.bincount(cells, weights=rule.weights * H[:, i, j], minlength=size)
                     for i in range(2) for j in range(2)], axis=-1)
    return (sums / np.where(area > 0, area, 1.0)[:, None]).reshape(-1, 2, 2)


def output_gradients(st: State, shapes: list) -> tuple[np.ndarray, bool]:
    """``∂J/∂x`` of every output ``(outputs, unknowns)`` and whether the largest β1 is tied."""
    p, response = st.problem, st.ev.response
    N = st.unknowns
    probe = sp.kron(p.probe_shape.matrix("values"), sp.identity(2)).toarray()
    force, moment = _row_reaction_gradients(st, shapes)
    if p.nitsche is not None:
        f, mo = _nitsche_reaction_gradients(st)
        force = np.concatenate([force, _padded(f, N)])
        moment = np.concatenate([moment, _padded(mo, N)])
    energy = p.assembler.internal_force(response.membrane_force)
    rows = [_padded(probe, N), force.reshape(-1, N), moment, _padded(energy[None], N)]
    tie = False
    if "state" in response.fields:
        rows.append(np.zeros((len(AREA_STATES), N)))
    if "beta1" in response.fields:
        beta, tie = _beta1_gradient(st)
        rows.append(_padded(beta[None], N))
    if _has_rays(response):
        rows.append(_padded(_ray_angle_gradient(st)[None], N))
    return np.concatenate(rows), tie


def _padded(rows: np.ndarray, width: int) -> np.ndarray:
    """``rows`` by the coefficients, with zero columns for the multipliers."""
    rows = np.asarray(rows, dtype=float)
    return np.concatenate([rows, np.zeros(rows.shape[:-1] + (width - rows.shape[-1],))],
                          axis=-1)


def near_switch(st: State) -> int:
    """Points whose membrane state changes when a component of their displacement gradient
    moves by ±:data:`SWITCH_TOLERANCE` times the largest (0 for a model without states): a
    switch within half that distance (in the Frobenius norm) is found, a state boundary's
    normal having a component of at least a half in one of the four directions."""
    p, fields = st.problem, st.ev.response.fields
    if "state" not in fields:
        return 0
    rule, state = p.rule, np.asarray(fields["state"].values)
    H = p.assembler.displacement_gradient(st.d)
    moved = np.zeros(len(state), dtype=bool)
    reach = SWITCH_TOLERANCE * max(float(np.abs(H).max(initial=0.0)), np.sqrt(EPS))
    for component in np.eye(4).reshape(4, 2, 2):
        for sign in (1.0, -1.0):
            r = p.model.evaluate(H + sign * reach * component, cells=rule.cells,
                                 weights=rule.weights)
            moved |= np.asarray(r.fields["state"].values) != state
    # a point of zero weight (one that only reports) enters the equations only where it
    # hosts a Nitsche boundary point
    counts = rule.weights > 0.0
    if p.nitsche is not None:
        counts[p.nitsche.host] = True
    return int(np.count_nonzero(moved & counts))


def parameter_step(problem, parameter) -> float:
    """``ε^{1/3} max(|p|, p_typ)``, ``p_typ`` the problem's scale of the parameter's kind
    (a length ``L``, a membrane force ``k``, a force ``k L``, a stress ``k / L``; else 1)."""
    L, k = problem.scales.length, problem.scales.stiffness
    typical = {"length": L, "membrane_force": k, "force": k * L, "stress": k / L,
               "energy": k * L * L}.get(parameter.quantity, 1.0)
    return STEP * max(abs(parameter.value), typical)


def _residual_stiffness(problem, step) -> float | None:
    """The residual stiffness the step was solved with where the solver chose it (else None:
    the configured model)."""
    if problem.config["wrinkling"].get("residual_stiffness") is None \
            and step.residual_stiffness:
        return step.residual_stiffness
    return None


def _parameter_differences(base: State, parameters, shapes, eps_residual):
    """``∂R/∂p`` ``(unknowns, parameters)`` and ``∂J/∂p`` ``(outputs, parameters)`` by central
    differences at the fixed state, and the steps."""
    p = base.problem
    config = p.config
    dR, dJ, steps = [], [], []
    for parameter in parameters:
        h = parameter_step(p, parameter)
        sides = []
        for value in (parameter.value + h, parameter.value - h):
            moved = attrs.evolve(config, tables=with_value(config.tables, parameter, value))
            st = evaluate_state(with_config(p, moved, eps_residual), base.d, base.lam,
                                base.load_factor)
            sides.append((st.equations(), output_values(st, shapes)))
        width = (parameter.value + h) - (parameter.value - h)        # the step taken, exactly
        dR.append((sides[0][0] - sides[1][0]) / width)
        dJ.append((sides[0][1] - sides[1][1]) / width)
        steps.append(h)
    count = len(parameters)
    return (np.array(dR).T.reshape(base.unknowns, count),
            np.array(dJ).T.reshape(-1, count), np.array(steps))


def derivatives(solution) -> Derivatives:
    """``dJ/dp`` of every recorded scalar output at the solution's last step, for the
    parameters of ``[record] derivatives`` (see the module)."""
    problem, step = solution.problem, solution.steps[-1]
    config = problem.config
    parameters = derivative_parameters(config.tables, config["record"]["derivatives"])
    eps_residual = _residual_stiffness(problem, step)
    if eps_residual is not None:
        problem = attrs.evolve(problem, model=model_of(config, eps_residual))
    d = np.asarray(step.coefficients, dtype=float).reshape(-1)
    base = evaluate_state(problem, d, np.asarray(step.multipliers, dtype=float),
                          step.load_factor)
    shapes = _constraint_shapes(problem)
    labels = output_labels(problem, base.ev.response)
    gradients, tie = output_gradients(base, shapes)
    dR, dJ, steps = _parameter_differences(base, parameters, shapes, eps_residual)
    near = near_switch(base)
    values, solves, singular = _adjoint(base, gradients, dR, dJ, labels)
    flags = np.full(len(labels), FLAG["near_state_switch" if near else "differentiable"],
                    dtype=np.int8)
    flags[singular] = FLAG["singular_tangent"]
    for k, (label, _) in enumerate(labels):
        if label.startswith("area_fraction."):
            flags[k] = FLAG["near_state_switch" if near else "piecewise_constant"]
            values[k] = np.nan if near else 0.0
        elif label == "beta1_max" and tie and not near:
            flags[k] = FLAG["argmax_tie"]
    return Derivatives(tuple(label for label, _ in labels), tuple(q for _, q in labels),
                       tuple(p.name for p in parameters),
                       tuple(p.quantity for p in parameters), values, flags, steps, near,
                       solves)


def _adjoint(base: State, gradients, dR, dJ, labels) -> tuple[np.ndarray, int, np.ndarray]:
    """``∂J/∂p − μᵀ ∂R/∂p`` with ``(∂R/∂x)ᵀ μ = ∂J/∂x``, one solve per output of a non-zero
    ``∂J/∂x``.  In the solver's dimensionless unknowns the matrix is ``A = S_r J S_x``
    (``S_x = diag(L, kL)``, ``S_r = diag(1/kL, 1/L)``, :mod:`tensionfield.solution.scales`), so
    ``μ = S_r A⁻ᵀ (S_x ∂J/∂x)``.  Also returns which outputs' solves met a tangent singular to
    working precision (their values NaN)."""
    eq, p = base.eq, base.problem
    A = eq.system(base.ev)
    length, force = p.scales.length, p.scales.force
    n, N = eq.n, base.unknowns
    to_scaled = np.concatenate([np.full(n, length), np.full(N - n, force)])
    from_scaled = np.concatenate([np.full(n, 1.0 / force), np.full(N - n, 1.0 / length)])
    kind = p.settings.linear_solver
    transposed = factorise(sp.csc_array(A.T), kind if kind in ("auto", "lu", "dense") else "lu",
                           definite=False if eq.saddle_point else None)
    values = dJ.copy()
    solves = 0
    singular = np.zeros(len(labels), dtype=bool)
    norm = float(abs(A).sum(axis=1).max(initial=0.0))          # ‖Aᵀ‖₁ = ‖A‖_∞
    for k in range(len(labels)):
        g = gradients[k]
        if not np.any(g) or dR.shape[1] == 0:
            continue
        rhs = to_scaled * g
        scaled = transposed.solve(rhs)
        mu = from_scaled * scaled
        values[k] -= mu @ dR
        solves += 1
        # ‖Aᵀ‖ ‖y‖ / ‖b‖ <= κ(A) (y = A⁻ᵀ b): a lower bound on the condition number from the
        # solve itself (Higham 2002, §15.1); where it leaves fewer than six correct digits in
        # μ the tangent is singular to working precision (displacements it does not determine,
        # e.g. nodes of a slack corner) and the derivative is not one
        bound = norm * np.abs(scaled).sum() / max(float(np.abs(rhs).sum()), np.finfo(float).tiny)
        singular[k] = not bound * np.finfo(float).eps <= SINGULAR_ACCURACY
    values[singular] = np.nan
    return values, solves, singular
