"""The Approximant interface and the sparse container of shape functions it returns.

An approximant is built once per discretisation (nodes, background mesh, parameters) and then
evaluates its shape functions at arrays of points, vectorised.  The coefficients it multiplies
live at its *degrees of freedom* (``dof_positions``): the nodes for the mesh-free bases, vertices
and edge midpoints for quadratic finite elements.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import attrs
import numpy as np
import scipy.sparse as sp


@attrs.frozen(eq=False)
class ShapeFunctions:
    """Shape functions at ``n`` points in padded-sparse form.

    ``indices[q, j]`` is the dof of the j-th non-zero at point q; padding entries have index 0 and
    zero values and derivatives, so sums over ``j`` need no mask.

    Attributes
    ----------
    indices : (n, k) int
    values : (n, k) float, ``Psi_I(x_q)``
    gradients : (n, k, 2) float or None, ``d Psi_I / d x``, ``d Psi_I / d y``
    hessians : (n, k, 3) float or None, ``xx``, ``xy``, ``yy`` second derivatives
    n_dofs : int, number of columns of the matrix form
    frames : (n, 3, 3) float or None; on a curved reference the local basis ``[T₁, T₂, n]``
        (columns) of the surface at each point, the gradients then being ``∂Ψ/∂ξ`` in the
        coordinates of ``(T₁, T₂)`` (:mod:`tensionfield.problem.surfaces`); None on a plane
    area_ratios : (n,) float or None; with ``frames``, the surface area per unit area of the
        plane chart the points were given in (what a chart's quadrature weight is multiplied by)
    """

    indices: np.ndarray
    values: np.ndarray
    gradients: np.ndarray | None = None
    hessians: np.ndarray | None = None
    n_dofs: int = 0
    frames: np.ndarray | None = None
    area_ratios: np.ndarray | None = None

    @property
    def n_points(self) -> int:
        return self.indices.shape[0]

    def matrix(self, which: str = "values") -> sp.csr_array:
        """The ``(n_points, n_dofs)`` CSR matrix of values, or of ``"dx"``/``"dy"`` derivatives."""
        data = {"values": self.values,
                "dx": None if self.gradients is None else self.gradients[..., 0],
                "dy": None if self.gradients is None else self.gradients[..., 1]}[which]
        if data is None:
            raise ValueError("these shape functions were evaluated without derivatives")
        n, k = self.indices.shape
        rows = np.repeat(np.arange(n), k)
        out = sp.csr_array((data.ravel(), (rows, self.indices.ravel())),
                           shape=(n, self.n_dofs))
        out.sum_duplicates()
        return out

    def interpolate(self, coefficients: np.ndarray) -> np.ndarray:
        """Field values at the points from dof coefficients ``(n_dofs, ...)``."""
        return np.einsum("qj,qj...->q...", self.values, coefficients[self.indices])

    def gradient(self, coefficients: np.ndarray) -> np.ndarray:
        """Field gradient at the points: ``(n, ..., 2)`` for coefficients ``(n_dofs, ...)``."""
        if self.gradients is None:
            raise ValueError("these shape functions were evaluated without derivatives")
        return np.einsum("qjd,qj...->q...d", self.gradients, coefficients[self.indices])


class Approximant(abc.ABC):
    """A basis of shape functions over a discretisation.

    Subclasses declare their traits as class attributes and implement :meth:`evaluate`.

    Attributes every approximant provides
    -------------------------------------
    name : str
        registered name
    interpolating : bool
        True if ``Psi_I(x_J) = delta_IJ`` at the dofs (Kronecker-delta property)
    max_derivative_order : int
        highest derivative order :meth:`evaluate` offers (1 or 2)
    reproduces_degree : int
        complete polynomial degree reproduced exactly (values and derivatives)
    dof_positions : (n_dofs, 2) array
    support_radius : float
        radius of the support of every shape function (for a mesh-based basis: the largest patch radius)
    a_min : float or None
        smallest radius with invertible moment matrices everywhere; None where the support is
        fixed by a mesh
    required_quadrature_degree : int
        lowest polynomial degree the integrator must integrate exactly (0: no requirement)
    """

    name: ClassVar[str] = ""
    interpolating: ClassVar[bool] = False
    max_derivative_order: ClassVar[int] = 1
    #: the shape functions exist on the background triangles only (a finite-element basis):
    #: integration points must lie in them, so curved boundaries stay chords
    mesh_bound: ClassVar[bool] = False
    #: lowest polynomial exactness of the cell quadrature that keeps the stiffness non-singular
    required_quadrature_degree: int = 0
    #: a basis that works on a curved reference (a 3-D triangle mesh) sets this: its
    #: :meth:`evaluate` then takes points in the discretisation's plane chart and returns
    #: ``frames``, ``area_ratios`` and gradients in the tangent frames
    curved_reference: ClassVar[bool] = False

    reproduces_degree: int
    dof_positions: np.ndarray
    support_radius: float
    a_min: float | None

    @property
    def n_dofs(self) -> int:
        return len(self.dof_positions)

    @property
    def reference_positions(self) -> np.ndarray:
        """The dofs' reference positions: ``dof_positions``, or on a curved reference their
        positions in space ``(n_dofs, 3)``."""
        return self.dof_positions

    @abc.abstractmethod
    def evaluate(self, points: np.ndarray, derivatives: int = 1,
                 cells: np.ndarray | None = None) -> ShapeFunctions:
        """Shape functions (and derivatives up to ``derivatives``) at ``points`` ``(n, 2)``.

        ``cells`` optionally gives the background triangle containing each point (integrators
        know it); mesh-based approximants use it to skip point location, others ignore it.

        Raises :class:`~tensionfield.errors.ApproximationError` for a point that lies outside
        every support or where the moment matrix is singular, naming the value to change.
        """

    def describe(self) -> dict:
        """Traits as plain data (written to result files)."""
        return {"name": self.name, "interpolating": bool(self.interpolating),
                "reproduces_degree": int(self.reproduces_degree),
                "support_radius": float(self.support_radius),
                "a_min": None if self.a_min is None else float(self.a_min),
                "n_dofs": int(self.n_dofs)}
