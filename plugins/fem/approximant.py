"""The finite-element approximant: P1 and P2 Lagrange triangles on the background mesh.

The dofs are the mesh vertices (P1), followed by one dof per unique edge at its midpoint (P2,
straight-sided cells).  Shape functions are evaluated cell-wise from barycentric coordinates; the
cell of each point is given by the caller (integrators know it) or found by :meth:`locate`.

On a curved reference (a 3-D triangle mesh, :mod:`tensionfield.problem.surfaces`) the points are
given in the discretisation's plane chart, whose triangles are the elements' parameter domains
``r``; each element maps them into space by ``X(r) = Σ_a X_a Ψ_a(r)``: P1 through the corners
(flat facets), P2 through the corners and the mesh's mid-edge nodes (isoparametric, curved
6-node triangles; the chords' midpoints for a 3-node mesh).  With ``J = ∂X/∂r`` (3 × 2) and the
tangent frame ``T`` at the point the gradients returned are ``∂Ψ/∂ξ = (TᵀJ)⁻ᵀ ∂Ψ/∂r`` in the
frame's coordinates, with the frames ``[T₁, T₂, n]`` and the area ratios ``det(TᵀJ)``.
"""

from __future__ import annotations

import numpy as np

from tensionfield.discretisation.approximant import Approximant, ShapeFunctions
from tensionfield.discretisation.nodes import Discretisation
from tensionfield.errors import ApproximationError

from .lagrange import DOFS_PER_CELL, SHAPE_FUNCTIONS, cell_geometry, edges_of
from .location import CellLocator

#: relative tolerance of the containment check applied to caller-supplied cells
CELL_HINT_TOLERANCE = 1e-8


class FemApproximant(Approximant):
    """Continuous Lagrange finite elements of order 1 or 2 on the discretisation's triangles.

    Parameters
    ----------
    discretisation : Discretisation
        Nodes and counter-clockwise background triangles.
    order : int
        1: linear (P1), 2: quadratic (P2) triangles.

    Attributes
    ----------
    order : int
    cell_dofs : (M, 3) or (M, 6) int
        Global dofs of each cell in local order: vertices, then edge midpoints of the local edges
        ``(0, 1), (1, 2), (2, 0)`` (P2).
    edges : (E, 2) int or None
        The unique mesh edges (P2; their midpoints are dofs ``N + e``).
    dof_positions : (n_dofs, 2) array
    support_radius : float
        The largest distance from a dof to any point of the cells touching it.
    locator : CellLocator
    """

    name = "fem"
    interpolating = True
    mesh_bound = True
    max_derivative_order = 2

    def __init__(self, discretisation: Discretisation, order: int = 1):
        if order not in DOFS_PER_CELL:
            raise ApproximationError(f"fem: order must be 1 or 2, got {order!r}")
        triangles = np.asarray(discretisation.triangles, dtype=np.int64)
        if triangles.ndim != 2 or triangles.shape[1] != 3 or len(triangles) == 0:
            raise ApproximationError(
                f"fem: the discretisation has no background triangles (shape "
                f"{triangles.shape}); finite elements need a triangulated domain")
        self.discretisation = discretisation
        self.order = int(order)
        self.reproduces_degree = self.order
        # the stiffness integrand ∇Ψ·∇Ψ is a polynomial of degree 2(order - 1) on each cell:
        # a rule of lower exactness leaves spurious zero-energy modes
        self.required_quadrature_degree = 2 * (self.order - 1)
        self.a_min = None
        nodes = discretisation.nodes
        vertices = nodes[triangles]
        self.centroids, self.areas, self.barycentric_gradients = cell_geometry(vertices)
        self._check_areas(vertices)
        if self.order == 1:
            self.edges = None
            self.cell_dofs = triangles.copy()
            self.dof_positions = nodes
        else:
            self.edges, cell_edges = edges_of(triangles)
            self.cell_dofs = np.concatenate([triangles, len(nodes) + cell_edges], axis=1)
            midpoints = nodes[self.edges].mean(axis=1)
            self.dof_positions = np.concatenate([nodes, midpoints])
        self.cell_dofs.setflags(write=False)
        self.support_radius = self._patch_radius(vertices)
        boundary = np.asarray(discretisation.boundary_edges, dtype=np.int64).reshape(-1, 2)
        self.locator = CellLocator(vertices, self.centroids, self.barycentric_gradients,
                                   nodes[boundary])
        self._shape = SHAPE_FUNCTIONS[self.order]
        self.geometry = None if discretisation.surface is None else self._surface_geometry()

    @property
    def curved_reference(self) -> bool:
        """True on a curved reference: the discretisation is a 3-D triangle mesh."""
        return self.geometry is not None

    def _surface_geometry(self) -> np.ndarray:
        """``(M, 3 or 6, 3)``: the positions in space of each cell's geometry nodes (its dofs'
        local order), and the dofs' own (:attr:`reference_positions`)."""
        disc = self.discretisation
        corners = disc.surface[disc.triangles]
        if self.order == 1:
            self._reference_positions = disc.surface
            return corners
        midside = (disc.midside if disc.midside is not None
                   else 0.5 * (corners + np.roll(corners, -1, axis=1)))
        edges = np.empty((len(self.edges), 3))
        edges[self.cell_dofs[:, 3:] - disc.n_nodes] = midside
        self._reference_positions = np.concatenate([disc.surface, edges])
        return np.concatenate([corners, midside], axis=1)

    @property
    def reference_positions(self) -> np.ndarray:
        return self.dof_positions if self.geometry is None else self._reference_positions

    @property
    def n_cells(self) -> int:
        return len(self.cell_dofs)

    @property
    def dofs_per_cell(self) -> int:
        return self.cell_dofs.shape[1]

    def _check_areas(self, vertices: np.ndarray) -> None:
        scale = float(np.ptp(vertices.reshape(-1, 2), axis=0).max()) ** 2
        bad = np.flatnonzero(~(self.areas > 1e-14 * scale))
        if bad.size:
            t = int(bad[0])
            raise ApproximationError(
                f"fem: background triangle {t} (vertices {vertices[t].tolist()}) has area "
                f"{self.areas[t]:.3g} ({bad.size} such cell(s)); finite elements need "
                f"non-degenerate, counter-clockwise triangles: remove slivers from the mesh")

    def _patch_radius(self, vertices: np.ndarray) -> float:
        # a triangle is convex, so its farthest point from any dof is one of its vertices
        local = self.dof_positions[self.cell_dofs]
        return float(np.linalg.norm(local[:, :, None, :] - vertices[:, None, :, :],
                                    axis=-1).max())

    def locate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The background cell holding each point and its barycentric coordinates there.

        Parameters
        ----------
        points : (n, 2) array

        Returns
        -------
        cells : (n,) int
        barycentric : (n, 3) array

        Raises
        ------
        ApproximationError
            For a point outside the mesh (named, with its distance to the mesh).
        """
        return self.locator.locate(points)

    def evaluate(self, points: np.ndarray, derivatives: int = 1,
                 cells: np.ndarray | None = None) -> ShapeFunctions:
        """Shape functions and derivatives up to ``derivatives`` (0, 1, 2) at ``points (n, 2)``.

        ``cells (n,)`` gives the triangle holding each point and skips point location; it is
        checked to contain its point.  Entries ``-1`` (a point of no known cell, as in
        :class:`~tensionfield.discretisation.integration.QuadratureRule`) are located.  Each point
        has ``3`` (P1) or ``6`` (P2) non-zeros.
        """
        if not 0 <= derivatives <= self.max_derivative_order:
            raise ApproximationError(f"fem offers derivatives of order 0 to "
                                     f"{self.max_derivative_order}, {derivatives} requested")
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if cells is None:
            cells, lam = self.locate(points)
        else:
            cells = self._checked_cells(cells, len(points))
            unknown = np.flatnonzero(cells == -1)
            if unknown.size:
                cells[unknown] = self.locate(points[unknown])[0]
            lam = self.locator.barycentric(points, cells)
            self._check_containment(points, cells, lam)
        values, gradients, hessians = self._shape(lam, self.barycentric_gradients[cells],
                                                  derivatives)
        if self.geometry is not None and derivatives >= 1:
            return self._on_surface(cells, values, gradients, derivatives)
        return ShapeFunctions(indices=self.cell_dofs[cells], values=values, gradients=gradients,
                              hessians=hessians, n_dofs=self.n_dofs)

    def _on_surface(self, cells, values, gradients, derivatives) -> ShapeFunctions:
        """Shape functions on a curved reference: gradients in the tangent frames (module
        note)."""
        from tensionfield.problem.surfaces import tangent_frames

        if derivatives > 1:
            raise ApproximationError("fem: second derivatives are not offered on a curved "
                                     "reference (3-D mesh); ask for derivatives <= 1")
        jacobian = np.einsum("nai,naJ->niJ", self.geometry[cells], gradients)
        frames, area = tangent_frames(jacobian, self.discretisation.description.get(
            "frame_axis", (1.0, 0.0, 0.0)))
        metric = np.einsum("nia,niJ->naJ", frames[:, :, :2], jacobian)     # TᵀJ = ∂ξ/∂r
        inverse = np.linalg.inv(metric)
        in_frame = np.einsum("nba,nkb->nka", inverse, gradients)          # (TᵀJ)⁻ᵀ ∂Ψ/∂r
        return ShapeFunctions(indices=self.cell_dofs[cells], values=values, gradients=in_frame,
                              n_dofs=self.n_dofs, frames=frames, area_ratios=area)

    def _checked_cells(self, cells, n_points: int) -> np.ndarray:
        cells = np.asarray(cells)
        if cells.shape != (n_points,) or not (cells.dtype.kind in "iu" or cells.size == 0):
            raise ApproximationError(
                f"fem: cells must be one integer cell index per point, shape ({n_points},), "
                f"got dtype {cells.dtype} and shape {cells.shape}")
        cells = cells.astype(np.int64)  # a copy: unknown (-1) entries are filled in
        bad = np.flatnonzero((cells < -1) | (cells >= self.n_cells))
        if bad.size:
            raise ApproximationError(
                f"fem: cells[{int(bad[0])}] = {int(cells[bad[0]])} is not a background triangle "
                f"(there are {self.n_cells}; -1 asks for the point to be located)")
        return cells

    def _check_containment(self, points, cells, lam) -> None:
        bad = np.flatnonzero(~(lam.min(axis=1) >= -CELL_HINT_TOLERANCE))
        if bad.size:
            q = int(bad[0])
            raise ApproximationError(
                f"fem: point {points[q].tolist()} (index {q}) is not in its given cell "
                f"{int(cells[q])} (barycentric coordinates {lam[q].tolist()}; {bad.size} such "
                f"point(s)); pass the containing cells, or cells=None to locate the points")

    def describe(self) -> dict:
        return {**super().describe(), "order": self.order}
