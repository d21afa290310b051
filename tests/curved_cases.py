"""Curved-reference meshes for the tests: half a circular cylinder written as a gmsh
file with meshio (the path a user's mesh takes), and its config."""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

RADIUS, LENGTH = 1.0, 1.0
MODULUS, THICKNESS, POISSON = 1000.0, 0.01, 0.3


def half_cylinder(n: int, order: int, jitter: float = 0.0, seed: int = 0):
    """Points ``(P, 3)`` and cells (``triangle`` or ``triangle6``) of the half cylinder
    ``X = (R cos θ, R sin θ, z)``, ``θ ∈ [0, π]``, ``z ∈ [0, L]``, on a ``2n × n`` grid of
    ``(θ, z)`` split into triangles counter-clockwise in ``(θ, z)`` (normal ``∂θX × ∂zX``:
    outward); interior grid nodes moved by up to ``jitter`` of a spacing (so that no two
    triangles share a plane; the nodes of the crown line ``θ = π/2`` along it only); mid-edge
    nodes of ``order = 2`` on the cylinder at the midpoints in ``(θ, z)``.  Also the boundary
    lines and the crown line by name."""
    rng = np.random.default_rng(seed)
    t, z = np.meshgrid(np.linspace(0.0, np.pi, 2 * n + 1), np.linspace(0.0, LENGTH, n + 1),
                       indexing="ij")
    inner = np.zeros_like(t, dtype=bool)
    inner[1:-1, 1:-1] = True
    off_crown = inner.copy()
    off_crown[n] = False
    t = t + off_crown * jitter * (np.pi / (2 * n)) * rng.uniform(-1, 1, t.shape)
    z = z + inner * jitter * (LENGTH / n) * rng.uniform(-1, 1, z.shape)
    param = np.column_stack([t.ravel(), z.ravel()])
    index = np.arange((2 * n + 1) * (n + 1)).reshape(2 * n + 1, n + 1)
    a, b, c, d = (index[:-1, :-1].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel(),
                  index[:-1, 1:].ravel())
    tri = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    lines = {"theta0": np.column_stack([index[0, :-1], index[0, 1:]]),
             "theta180": np.column_stack([index[-1, :-1], index[-1, 1:]]),
             "crown": np.column_stack([index[n, :-1], index[n, 1:]]),
             "z0": np.column_stack([index[:-1, 0], index[1:, 0]]),
             "zL": np.column_stack([index[:-1, -1], index[1:, -1]])}
    if order == 2:
        pairs = np.sort(tri[:, [[0, 1], [1, 2], [2, 0]]], axis=2).reshape(-1, 2)
        edges, inverse = np.unique(pairs, axis=0, return_inverse=True)
        mid = len(param) + inverse.reshape(-1, 3)
        tri = np.concatenate([tri, mid], axis=1)
        param = np.concatenate([param, param[edges].mean(axis=1)])
        key = {tuple(e): len(param) - len(edges) + k for k, e in enumerate(edges.tolist())}
        lines = {k: np.column_stack([v, [key[tuple(sorted(p))] for p in v.tolist()]])
                 for k, v in lines.items()}
    points = np.column_stack([RADIUS * np.cos(param[:, 0]), RADIUS * np.sin(param[:, 0]),
                              param[:, 1]])
    return points, tri, lines


def write_msh(path: Path, points, tri, lines) -> Path:
    """A gmsh 2.2 file with the triangles as physical surface "shell" and the lines as named
    physical curves."""
    line_type = "line" if tri.shape[1] == 3 else "line3"
    cells, physical, field = [], [], {"shell": np.array([1, 2])}
    for tag, (name, cell) in enumerate(lines.items(), start=2):
        cells.append((line_type, cell))
        physical.append(np.full(len(cell), tag))
        field[name] = np.array([tag, 1])
    cells.append(("triangle" if tri.shape[1] == 3 else "triangle6", tri))
    physical.append(np.ones(len(tri), dtype=int))
    mesh = meshio.Mesh(points, cells, cell_data={"gmsh:physical": physical,
                                                 "gmsh:geometrical": physical},
                       field_data=field)
    meshio.write(path, mesh, file_format="gmsh22", binary=False)
    return path


def cylinder_config(mesh: Path, order: int, pressure: float, **extra) -> dict:
    """The half cylinder under internal pressure: the symmetry plane ``y = 0`` (``u_y = 0`` on
    θ = 0 and θ = π), the crown on the symmetry plane ``x = 0`` (``u_x = 0``) and both ends
    held axially (``u_z = 0``)."""
    config = {
        "geometry": {"kind": "mesh", "file": str(mesh), "frame_axis": [0.0, 0.0, 1.0]},
        "approximant": {"type": "fem", "order": order},
        "integration": {"type": "gauss", "points": 3 if order == 1 else 6},
        "material": {"type": "linear-elastic", "youngs_modulus": MODULUS,
                     "poisson_ratio": POISSON, "thickness": THICKNESS},
        "analysis": {"dimension": 3},
        "boundary": {"fixed": [{"on": {"group": "theta0"}, "components": ["y"]},
                               {"on": {"group": "theta180"}, "components": ["y"]},
                               {"on": {"group": "crown"}, "components": ["x"]},
                               {"on": {"group": "z0"}, "components": ["z"]},
                               {"on": {"group": "zL"}, "components": ["z"]}]},
        "load": {"pressure": [{"value": pressure}]},
    }
    config.update(extra)
    return config
