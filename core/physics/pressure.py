"""Pressure on a spatial membrane: a follower load normal to the deformed surface.

Over a plane reference with the deformed position ``x = X + u`` (``X = (X, Y, 0)``), a
pressure ``p`` (force per unit deformed area, positive along the reference normal ``+z``) does
the virtual work

    δW = ∫ p (x,₁ × x,₂) · δu dA          (over the reference; ``x,_J = F e_J``)

since ``x,₁ × x,₂ dA`` is the deformed area element times its normal.  With
``δ(x,₁ × x,₂) = x,₁ × δx,₂ − x,₂ × δx,₁`` the load stiffness (the derivative of the load
vector by the coefficients) is

    K_p[(I,i), (K,k)] = ∫ p Ψ_I ([x,₁]ₓ ∂₂Ψ_K − [x,₂]ₓ ∂₁Ψ_K)_ik dA,

``[a]ₓ`` the matrix of ``a ×``.  It is not symmetric in general; where the edges are held
(``δu = 0`` on the boundary) it is, being the Hessian of the potential ``p V``,
``V = ⅓ ∫ (x − a) · (x,₁ × x,₂) dA`` the volume enclosed between the membrane and the cone
from the apex ``a`` over its boundary (:meth:`Pressure.volume`: its variation is the load's
virtual work when the boundary does not move; :func:`volume_apex` places ``a`` where it is
also for the motions the boundary conditions allow, so that no answer depends on where the
origin is; below ``x`` stands for ``x − a``).  Every point of the domain's integration rule
is a point of this rule: the gradients there give ``F``.  On a curved reference the same
holds in the coordinates ``ξ`` of the tangent frames (:mod:`tensionfield.problem.surfaces`):
``X`` is the point's position in space, ``x,_J = T_J + ∂u/∂ξ_J`` and the reference normal is
``T₁ × T₂``.

**The variational form.**  Integrating by parts, ``δV = ∫ δx · (x,₁ × x,₂) dA + ⅓ ∮ δx ·
(x,s × x) ds`` (``x,s = F t`` along the boundary, ``t`` its unit tangent with the membrane on
its left): the follower load's work plus a boundary term, which vanishes for the motions the
conditions allow where ``−pV`` is the load's potential (a boundary held, or moving in a
coordinate plane through the apex that holds its component normal to it).  A discrete rule
integrates by parts only approximately: a mesh-free rule's smoothed gradients, a P2 rule not
exact for the cubic integrand.  Then the follower load ``∫ p Ψ (x,₁ × x,₂)`` is not the
gradient of the discrete ``V_h``, the energy that the globalisation minimises disagrees with
the residual, and the line search stalls at that disagreement (measured: a relative residual
of 2e-3 on the mesh-free airbag, rescued only by the regularised rerun).  A pressure on the
whole of a plane reference therefore takes the load ``∂V_h/∂d − B_h``
(:meth:`Pressure.volume_gradient`; ``B_h``, :class:`VolumeBoundary`, the boundary term by the
domain's boundary rule) with the stiffness ``∂²V_h/∂d² − ∂B_h/∂d``: the gradient of ``V_h``
on the allowed motions (the volume-dependent load of Rumpel & Schweizerhof 2003, "Volume-
dependent pressure loading and its influence on the stability of structures", *IJNME* 56:211,
here with the boundary term kept so that the reactions carry the follower load).  It is the
follower load to round-off where the rule integrates by parts exactly (P1), and differs from
it by the rule's integration defect elsewhere, which vanishes under refinement.  A pressure on
a part of the membrane, or on a curved reference, keeps the follower form.
"""

from __future__ import annotations

import attrs
import numpy as np
import scipy.sparse as sp

from ..discretisation.integration import QuadratureRule
from ..errors import ConfigError
from .nitsche import block_diagonal, value_operator
from .spatial import PLANE


def cross_matrix(a: np.ndarray) -> np.ndarray:
    """``[a]ₓ`` ``(n, 3, 3)``: ``[a]ₓ b = a × b``."""
    out = np.zeros(a.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -a[..., 2], a[..., 1]
    out[..., 1, 0], out[..., 1, 2] = a[..., 2], -a[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -a[..., 1], a[..., 0]
    return out


def stacked_operator(values: sp.csr_array, gradient: sp.csr_array) -> sp.csr_array:
    """The operator ``(9n, 3 n_dofs)`` of ``(x, f₁, f₂)`` per point (their displacement parts)
    from the value operator (rows ``3q + i``) and the gradient operator (rows ``6q + 2i + J``)."""
    n = values.shape[0] // 3
    q = np.arange(n)[:, None]
    i = np.arange(3)[None, :]
    rows = np.concatenate([q * 3 + i, 3 * n + q * 6 + i * 2, 3 * n + q * 6 + i * 2 + 1],
                          axis=1).reshape(-1)
    return sp.vstack([values, gradient]).tocsr()[rows]


@attrs.frozen(eq=False)
class Pressure:
    """The pressures of a problem on the points of its integration rule.

    Attributes
    ----------
    intensity : (n,) the pressure at each point of the rule at load factor 1 (0 off the loaded
        region); the weights of the rule multiplied in
    points : (n, 3) the reference positions of the points relative to the volume's apex
        (:func:`volume_apex`)
    values : the operator ``(3n, 3 n_dofs)`` of the displacement at the points
    gradient : the operator ``(6n, 3 n_dofs)`` of ``H`` at the points (the assembler's)
    frames : (n, 3, 3) or None; on a curved reference the local bases ``[T₁, T₂, n]`` at the
        points (``F = T + H``, ``H = ∂u/∂ξ`` of global components; the pressure is positive
        along ``n = T₁ × T₂``); None on the plane (``T = I₃₂``)
    """

    intensity: np.ndarray
    points: np.ndarray
    values: sp.csr_array
    gradient: sp.csr_array
    frames: np.ndarray | None = None
    #: the discrete boundary term of the volume's variation (:class:`VolumeBoundary`); set,
    #: the load is the variational one (the module note), else the follower form
    boundary: "VolumeBoundary | None" = None
    #: the operator ``(9n, 3 n_dofs)`` of ``(x, f₁, f₂)`` per point, built once with
    #: :attr:`boundary` (:func:`stacked_operator`; built at each use where left out)
    stacked: sp.csr_array | None = None

    @classmethod
    def of(cls, rule: QuadratureRule, gradient_operator: sp.csr_array, tables: list,
           masks: list, positions: np.ndarray | None = None,
           apex: np.ndarray = np.zeros(3)) -> "Pressure":
        """From the ``[[load.pressure]]`` tables and, for each, the mask of the rule's points
        it loads; ``positions (n, 3)``: the points' reference positions on a curved reference
        (default: the plane's, ``z = 0``); ``apex``: the volume's (:func:`volume_apex`)."""
        intensity = np.zeros(len(rule.weights))
        for table, mask in zip(tables, masks):
            intensity += float(table["value"]) * np.asarray(mask, dtype=float)
        points = (np.column_stack([rule.points, np.zeros(len(rule.points))])
                  if positions is None else np.asarray(positions, dtype=float))
        values = value_operator(rule.shape.indices, rule.shape.values, rule.shape.n_dofs, 3)
        return cls(intensity * rule.weights, points - np.asarray(apex, float), values,
                   gradient_operator, rule.shape.frames)

    def _gradients(self, d: np.ndarray) -> np.ndarray:
        """``F = T + H`` ``(n, 3, 2)`` at the points (``T = I₃₂`` on the plane)."""
        reference = PLANE if self.frames is None else self.frames[:, :, :2]
        return reference + (self.gradient @ np.asarray(d, float).reshape(-1)).reshape(-1, 3, 2)

    def force(self, d: np.ndarray, s: float) -> np.ndarray:
        """The load vector, flat, length ``3 n_dofs``: ``∫ s p Ψ_I (x,₁ × x,₂) dA``, or its
        variational form ``s (∂V_h/∂d − B_h)`` where :attr:`boundary` is set."""
        if self.boundary is not None:
            return s * (self.volume_gradient(d) - self.boundary.force(d))
        return self.follower_force(d, s)

    def follower_force(self, d: np.ndarray, s: float) -> np.ndarray:
        """``∫ s p Ψ_I (x,₁ × x,₂) dA`` at the rule's points."""
        F = self._gradients(d)
        area = np.cross(F[:, :, 0], F[:, :, 1])
        return self.values.T @ (s * self.intensity[:, None] * area).reshape(-1)

    def _point_terms(self, d: np.ndarray):
        """``(x (n, 3), F (n, 3, 2))`` at the points."""
        d = np.asarray(d, float).reshape(-1)
        return self.points + (self.values @ d).reshape(-1, 3), self._gradients(d)

    def volume_gradient(self, d: np.ndarray) -> np.ndarray:
        """``∂V_h/∂d`` of the discrete volume :meth:`volume`: with ``V_h = ⅓ Σ c x·(f₁ × f₂)``
        (``f_J = x,_J``), ``⅓ Σ c [Ψ (f₁ × f₂) + ∂₁Ψ (f₂ × x) + ∂₂Ψ (x × f₁)]``."""
        x, F = self._point_terms(d)
        c = self.intensity[:, None] / 3.0
        g = np.empty_like(F)
        g[:, :, 0] = c * np.cross(F[:, :, 1], x)
        g[:, :, 1] = c * np.cross(x, F[:, :, 0])
        return (self.values.T @ (c * np.cross(F[:, :, 0], F[:, :, 1])).reshape(-1)
                + self.gradient.T @ g.reshape(-1))

    def volume_hessian(self, d: np.ndarray) -> sp.csr_array:
        """``∂²V_h/∂d²`` (symmetric): of ``x·(f₁ × f₂)`` the blocks ``(x, f₁) = −[f₂]ₓ``,
        ``(x, f₂) = [f₁]ₓ``, ``(f₁, f₂) = −[x]ₓ`` and their transposes, per point."""
        x, F = self._point_terms(d)
        n = len(x)
        c = (self.intensity / 3.0)[:, None, None]
        ex, e1, e2 = cross_matrix(x), cross_matrix(F[:, :, 0]), cross_matrix(F[:, :, 1])
        # rows and columns (x, f1, f2) of the point's 9 × 9 block; f_J is H's column J
        block = np.zeros((n, 3, 3, 3, 3))
        block[:, 0, :, 1], block[:, 0, :, 2] = -c * e2, c * e1
        block[:, 1, :, 0], block[:, 1, :, 2] = c * e2, -c * ex
        block[:, 2, :, 0], block[:, 2, :, 1] = -c * e1, c * ex
        L = self.stacked if self.stacked is not None else stacked_operator(self.values,
                                                                            self.gradient)
        return (L.T @ (block_diagonal(block.reshape(n, 9, 9)) @ L)).tocsr()

    def stiffness(self, d: np.ndarray, s: float) -> sp.csr_array:
        """The load vector's derivative by the coefficients (the load stiffness; the residual's
        Jacobian takes it with a minus sign)."""
        if self.boundary is not None:
            return (s * (self.volume_hessian(d) - self.boundary.stiffness(d))).tocsr()
        F = self._gradients(d)
        block = np.zeros((len(F), 3, 3, 2))        # (point, i, k, L)
        block[..., 1] = cross_matrix(F[:, :, 0])
        block[..., 0] = -cross_matrix(F[:, :, 1])
        block *= s * self.intensity[:, None, None, None]
        return (self.values.T @ (block_diagonal(block.reshape(-1, 3, 6)) @ self.gradient)).tocsr()

    def volume(self, d: np.ndarray) -> float:
        """``V = ⅓ ∫ (x − a) · (x,₁ × x,₂) dA`` weighted by the pressure (``Σ p_q w_q ...``): the
        pressure's potential is ``−s V`` where the boundary is held."""
        x, F = self._point_terms(d)
        area = np.cross(F[:, :, 0], F[:, :, 1])
        return float(self.intensity @ np.einsum("ni,ni->n", x, area)) / 3.0

    def volume_terms(self, d: np.ndarray) -> float:
        """``Σ |p_q w_q| |x_q| |x,₁ × x,₂|`` / 3: the size of the terms summed into
        :meth:`volume` (its round-off's scale)."""
        x, F = self._point_terms(d)
        area = np.linalg.norm(np.cross(F[:, :, 0], F[:, :, 1]), axis=1)
        return float(np.abs(self.intensity) @ (np.linalg.norm(x, axis=1) * area)) / 3.0


@attrs.frozen(eq=False)
class VolumeBoundary:
    """The boundary term of the volume's variation, ``B_h = ⅓ Σ_b c_b Ψ(b) (x,s × x)_b`` over
    the points ``b`` of the domain's boundary rule (``c_b = p w_b``, ``x,s = F t`` along the
    boundary, ``t`` its unit tangent with the domain on the left).

    Attributes
    ----------
    intensity : (m,) ``p w_b`` at the boundary points
    points : (m, 3) their reference positions relative to the volume's apex
    values : ``(3m, 3 n_dofs)``: the displacement at the points
    tangent_derivative : ``(3m, 3 n_dofs)``: ``u,s = H t`` at the points
    tangents : (m, 3) ``t`` (the reference ``x,s``)
    """

    intensity: np.ndarray
    points: np.ndarray
    values: sp.csr_array
    tangent_derivative: sp.csr_array
    tangents: np.ndarray

    @classmethod
    def of(cls, boundary_rule, approximant, value: float,
           apex: np.ndarray = np.zeros(3)) -> "VolumeBoundary":
        """At the points of a boundary rule (every boundary edge), for a uniform ``value``,
        about the volume's ``apex`` (:func:`volume_apex`)."""
        shape = approximant.evaluate(boundary_rule.points, derivatives=1)
        n = np.asarray(boundary_rule.normals, dtype=float)
        t = np.column_stack([-n[:, 1], n[:, 0]])
        along = np.einsum("bkJ,bJ->bk", shape.gradients, t)
        return cls(value * np.asarray(boundary_rule.weights, dtype=float),
                   np.column_stack([boundary_rule.points, np.zeros(len(t))]) - apex,
                   value_operator(shape.indices, shape.values, shape.n_dofs, 3),
                   value_operator(shape.indices, along, shape.n_dofs, 3),
                   np.column_stack([t, np.zeros(len(t))]))

    def _terms(self, d: np.ndarray):
        d = np.asarray(d, float).reshape(-1)
        return (self.points + (self.values @ d).reshape(-1, 3),
                self.tangents + (self.tangent_derivative @ d).reshape(-1, 3))

    def force(self, d: np.ndarray) -> np.ndarray:
        """``B_h``, flat, length ``3 n_dofs``."""
        x, xs = self._terms(d)
        return self.values.T @ ((self.intensity / 3.0)[:, None] * np.cross(xs, x)).reshape(-1)

    def stiffness(self, d: np.ndarray) -> sp.csr_array:
        """``∂B_h/∂d``: ``δ(x,s × x) = [x,s]ₓ δx − [x]ₓ δx,s``."""
        x, xs = self._terms(d)
        c = (self.intensity / 3.0)[:, None, None]
        left = self.values.T @ block_diagonal(c * cross_matrix(xs))
        right = self.values.T @ block_diagonal(c * cross_matrix(x))
        return (left @ self.values - right @ self.tangent_derivative).tocsr()


def volume_apex(starts: np.ndarray, ends: np.ndarray, free: np.ndarray) -> np.ndarray:
    """The apex ``a`` of the volume's cone, from the boundary conditions: the point that makes
    ``−pV`` the pressure's potential for the motions they allow.

    ``V = ⅓ ∫ (x − a) · (x,₁ × x,₂) dA`` varies by the load's work plus ``⅓ ∮ δx · (x,s ×
    (x − a)) ds`` (the module note), which vanishes where every boundary motion ``δx`` the
    conditions allow is normal to ``x,s × (x − a)``.  At rest, along a straight boundary edge
    of tangent ``t`` with the free components ``e_k``, that is ``(e_k × t) · a = (t × X) ·
    e_k`` at both of its ends (then all along it: the condition is affine in ``X``): ``a`` in
    the plane a held component confines the edge to (a symmetry plane, a seam held at
    ``z = 0``).  The rows of every edge, weighted by the square root of its length, are solved
    by least squares (``numpy.linalg.lstsq``, minimum norm) relative to the boundary's
    centroid: where the conditions fix no part of ``a`` (an edge held in every component has no
    rows) the centroid's part is kept.  So ``a`` moves with a translation of the problem and the
    answer does not depend on where the origin is.  Where no apex makes the boundary term
    vanish (an edge free in every component) the rows are inconsistent and ``a`` is their best
    fit: ``−pV`` is then no exact potential on the allowed motions about any point.  The
    conditions are read at rest (a prescribed displacement moves its plane; the apex stays).

    ``starts, ends`` ``(e, 3)``: the edges' end points at rest; ``free`` ``(e, 3)`` bool: the
    components not held along each edge.  Returns ``a`` ``(3,)``.
    """
    starts, ends = np.asarray(starts, float), np.asarray(ends, float)
    free = np.asarray(free, dtype=bool)
    length = np.linalg.norm(ends - starts, axis=1)
    centroid = (0.5 * (starts + ends) * length[:, None]).sum(axis=0) / max(length.sum(), 1e-300)
    t = (ends - starts) / np.where(length > 0, length, 1.0)[:, None]
    edge, k = np.nonzero(free & (length > 0)[:, None])
    if not len(edge):
        return centroid
    axes = np.eye(3)[k]
    rows = np.cross(axes, t[edge]) * np.sqrt(length[edge])[:, None]
    rhs = [np.einsum("ri,ri->r", np.cross(t[edge], end[edge] - centroid), axes)
           * np.sqrt(length[edge]) for end in (starts, ends)]
    shift = np.linalg.lstsq(np.vstack([rows, rows]), np.concatenate(rhs), rcond=None)[0]
    return centroid + shift


def pressure_masks(rule: QuadratureRule, tables: list, discretisation=None,
                   where: str = "load.pressure") -> list:
    """For each ``[[load.pressure]]`` table, the rule's points it loads: all (no ``on``), or
    those of its area selector (:func:`area_mask`)."""
    masks = []
    for k, table in enumerate(tables):
        on = table["on"]
        masks.append(np.ones(len(rule.weights), dtype=bool) if on is None
                     else area_mask(rule, on, discretisation, f"{where}[{k}].on"))
    return masks


#: the selectors of a part of the membrane's area, with their form
AREA_SELECTORS = {"box": "{box = [[x0, y0], [x1, y1]]}",
                  "polygon": "{polygon = [[x0, y0], [x1, y1], [x2, y2], ...]}",
                  "group": '{group = "name"} (a physical surface group of the mesh)'}


def area_mask(rule: QuadratureRule, on: dict, discretisation, where: str) -> np.ndarray:
    """The points of ``rule`` in the part of the membrane ``on`` selects (one of
    :data:`AREA_SELECTORS`), checked to hold at least one.

    A box holds its boundary; a polygon is tested by ``matplotlib.path.Path.contains_points``
    (its boundary, within round-off of the domain's size, included).  A mesh group loads the
    points of its triangle cells: a point whose background triangle is one of them, and a point
    of no single triangle (a nodal rule's node) that lies in one (``matplotlib.tri``'s
    trapezoid-map finder, the standard point location for an unstructured triangulation).
    """
    forms = "; ".join(AREA_SELECTORS.values())
    if not isinstance(on, dict) or len(on) != 1 or next(iter(on)) not in AREA_SELECTORS:
        raise ConfigError(f"{where} = {on}: a pressure loads the whole membrane (no on) or one "
                          f"part of it: {forms}")
    (kind, value), = on.items()
    p = np.asarray(rule.points, dtype=float)[:, :2]
    size = float(np.ptp(p, axis=0).max()) if len(p) else 1.0
    try:
        if kind == "box":
            (x0, y0), (x1, y1) = np.sort(np.asarray(value, dtype=float), axis=0)
            mask = (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
        elif kind == "polygon":
            vertices = np.asarray(value, dtype=float)
            if vertices.ndim != 2 or vertices.shape[1] != 2 or len(vertices) < 3:
                raise ValueError
            from matplotlib.path import Path

            mask = Path(vertices).contains_points(p, radius=1e-9 * size) | Path(
                vertices[::-1]).contains_points(p, radius=1e-9 * size)
        else:
            mask = _group_mask(rule, p, str(value), discretisation, where)
    except ConfigError:
        raise
    except (TypeError, ValueError):
        raise ConfigError(f"{where} = {on}: give {AREA_SELECTORS[kind]}") from None
    if not mask.any():
        raise ConfigError(f"{where} = {on} holds no integration point of the membrane; give a "
                          f"{kind} that overlaps it")
    return mask


def _group_mask(rule, p, name, discretisation, where) -> np.ndarray:
    """The points of ``rule`` in the triangles of the mesh's group ``name``."""
    groups = {} if discretisation is None else discretisation.cell_groups
    if name not in groups:
        known = ", ".join(sorted(groups)) or "none"
        raise ConfigError(f"{where}: the mesh has no surface group {name!r} (its groups of "
                          f"triangles: {known}); name one of them, or give a box or a polygon")
    cells = np.asarray(groups[name])
    mask = np.isin(rule.point_cells, cells) & (rule.point_cells >= 0)
    loose = np.flatnonzero(rule.point_cells < 0)
    if loose.size:
        import matplotlib.tri as mtri

        nodes = discretisation.nodes
        found = mtri.Triangulation(nodes[:, 0], nodes[:, 1],
                                   discretisation.triangles[cells]).get_trifinder()(
            p[loose, 0], p[loose, 1])
        mask[loose] = found >= 0
    return mask
