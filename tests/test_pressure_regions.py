"""A pressure on a part of the membrane (``[[load.pressure]] on``): at the flat state the load
vector of ``p`` on a region is ``p`` times the region's area along ``+z`` (Σ Ψ_I = 1), exactly
for a region whose boundary follows the element edges."""

import meshio
import numpy as np
import pytest

from tensionfield.errors import ConfigError
from tensionfield.problem.config import load_config
from tensionfield.solution.solver import build_problem


def square(on=None, geometry=None, value=2.0) -> dict:
    """A unit square of P1 triangles (a 4 × 4 grid), held everywhere, under ``value`` on ``on``."""
    pressure = {"value": value} if on is None else {"value": value, "on": on}
    return {
        "geometry": geometry or {"kind": "rectangle", "size": [1.0, 1.0]},
        "nodes": {"spacing": 0.25, "layout": "grid"},
        "approximant": {"type": "fem", "order": 1},
        "material": {"type": "linear-elastic", "youngs_modulus": 1.0, "poisson_ratio": 0.3,
                     "thickness": 1.0},
        "analysis": {"dimension": 3, "kinematics": "finite"},
        "boundary": {"fixed": [{"on": {"boundary": "all"}}]},
        "load": {"pressure": [pressure]},
    }


def total_force(config) -> np.ndarray:
    problem = build_problem(load_config(config))
    d = np.zeros(3 * problem.approximant.n_dofs)
    return problem.pressure.force(d, 1.0).reshape(-1, 3).sum(axis=0)


@pytest.mark.parametrize("on, area", [
    (None, 1.0),
    ({"box": [[0.5, 0.0], [1.0, 1.0]]}, 0.5),
    ({"box": [[1.0, 1.0], [0.5, 0.0]]}, 0.5),          # corners in any order
    ({"polygon": [[0.0, 0.0], [1.0, 0.0], [1.0, 0.5], [0.5, 0.5], [0.5, 1.0], [0.0, 1.0]]},
     0.75),                                             # an L along the grid lines
    ({"polygon": [[0.0, 1.0], [0.5, 1.0], [0.5, 0.5], [1.0, 0.5], [1.0, 0.0], [0.0, 0.0]]},
     0.75),                                             # the same, clockwise
])
def test_the_load_on_a_region_is_its_area_times_the_pressure(on, area):
    np.testing.assert_allclose(total_force(square(on)), [0.0, 0.0, 2.0 * area], atol=1e-12)


def test_a_mesh_surface_group_is_loaded_by_its_triangles(tmp_path):
    """Two surface groups of a gmsh mesh: the pressure on one loads exactly its area."""
    x, y = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    points = np.column_stack([x.ravel(), y.ravel()])
    cells = [[j * 5 + i, j * 5 + i + 1, (j + 1) * 5 + i + 1] for j in range(4) for i in range(4)]
    cells += [[j * 5 + i, (j + 1) * 5 + i + 1, (j + 1) * 5 + i] for j in range(4) for i in range(4)]
    cells = np.array(cells)
    left = points[cells].mean(axis=1)[:, 0] < 0.25     # the first column of squares
    tags = np.where(left, 1, 2)
    meshio.write(tmp_path / "sheet.msh", meshio.Mesh(
        points, [("triangle", cells)],
        cell_data={"gmsh:physical": [tags], "gmsh:geometrical": [tags]},
        field_data={"strip": np.array([1, 2]), "rest": np.array([2, 2])}),
        file_format="gmsh22", binary=False)
    geometry = {"kind": "mesh", "file": str(tmp_path / "sheet.msh")}
    config = square({"group": "strip"}, geometry)
    del config["nodes"]
    force = total_force(config)
    np.testing.assert_allclose(force, [0.0, 0.0, 2.0 * 0.25], atol=1e-12)
    with pytest.raises(ConfigError, match=r"no surface group 'stripe'.*rest, strip"):
        total_force({**config, "load": {"pressure": [{"value": 2.0,
                                                      "on": {"group": "stripe"}}]}})


@pytest.mark.parametrize("on, message", [
    ({"box": [[2.0, 2.0], [3.0, 3.0]]}, "holds no integration point"),
    ({"polygon": [[0.0, 0.0], [1.0, 0.0]]}, r"give \{polygon = "),
    ({"edge": "left"}, "one part of it: {box"),
    ({"box": [[0.0, 0.0], [1.0, 1.0]], "polygon": [[0, 0], [1, 0], [1, 1]]}, "one part of it"),
    ({"group": "strip"}, "no surface group 'strip'"),
])
def test_a_wrong_region_of_a_pressure_is_refused(on, message):
    with pytest.raises(ConfigError, match=message):
        total_force(square(on))
