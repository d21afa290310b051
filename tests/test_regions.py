"""Boundary regions: selectors, their nodes and edges, normals, and the error messages."""

from __future__ import annotations

import attrs
import meshio
import numpy as np
import pytest

from tensionfield.errors import ConfigError
from tensionfield.problem.geometry import build_discretisation, segment_distance
from tensionfield.problem.regions import Region, edge_lengths, outward_normals, select_region
from tensionfield.testing.fixtures import rectangle_scattered

WHERE = "boundary.fixed[0].on"
TRIANGLE = {"kind": "polygon", "vertices": [[0, 0], [1000, 0], [500, 1000]]}
ANNULUS = {"kind": "annulus", "inner_radius": 1.0, "outer_radius": 2.0, "center": [1.0, 1.0]}


@pytest.fixture(scope="module")
def grid():
    """An 11 x 6 grid on [0, 10] x [0, 5]."""
    return build_discretisation({"kind": "rectangle", "size": [10, 5]}, {"spacing": 1})


@pytest.fixture(scope="module")
def triangle():
    return build_discretisation(TRIANGLE, {"spacing": 50.0, "layout": "scattered"})


@pytest.fixture(scope="module")
def annulus():
    return build_discretisation(ANNULUS, {"spacing": 0.2})


def select(d, spec):
    return select_region(d, spec, WHERE)


@pytest.mark.parametrize("side, count, x, normal", [
    ("left", 6, (0, None), (-1, 0)), ("right", 6, (10, None), (1, 0)),
    ("bottom", 11, (None, 0), (0, -1)), ("top", 11, (None, 5), (0, 1))])
def test_rectangle_sides(grid, side, count, x, normal):
    region = select(grid, {"edge": side})
    assert region.name == f'edge="{side}"' and region.spec == {"edge": side}
    assert len(region.nodes) == count and len(region.edges) == count - 1
    for axis, value in enumerate(x):
        if value is not None:
            np.testing.assert_allclose(grid.nodes[region.nodes, axis], value)
    np.testing.assert_allclose(outward_normals(grid, region.edges), np.tile(normal, (count - 1, 1)))
    assert edge_lengths(grid, region.edges).sum() == pytest.approx(count - 1)


def test_whole_boundary_and_normals_point_outward(grid, triangle, annulus):
    region = select(grid, {"boundary": "all"})
    assert len(region.nodes) == 2 * (11 + 6) - 4 and len(region.edges) == len(region.nodes)
    for d in (grid, triangle, annulus):
        edges = select(d, {"boundary": "all"}).edges
        pairs = d.boundary_edges[edges]
        mid = d.nodes[pairs].mean(axis=1)
        n = outward_normals(d, edges)
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
        # the triangle owning each edge lies on the inner side of its normal
        n_nodes = d.n_nodes
        directed = np.concatenate([d.triangles[:, [0, 1, 2]], d.triangles[:, [1, 2, 0]],
                                   d.triangles[:, [2, 0, 1]]])
        key = directed[:, 0] * n_nodes + directed[:, 1]
        order = np.argsort(key)
        owner = order[np.searchsorted(key[order], pairs[:, 0] * n_nodes + pairs[:, 1])]
        np.testing.assert_array_equal(directed[owner, :2], pairs)
        assert (((d.nodes[directed[owner, 2]] - mid) * n).sum(axis=1) < 0).all()
        if d.kind != "annulus":   # polygonal domains: the boundary is exact
            step = 1e-3 * d.mean_spacing()
            assert not d.contains(mid + step * n).any()
            assert d.contains(mid - step * n).all()
        tangent = d.nodes[pairs[:, 1]] - d.nodes[pairs[:, 0]]
        np.testing.assert_allclose((n * tangent).sum(axis=1), 0.0, atol=1e-9)


def test_polygon_edges(triangle):
    vertices = np.array(TRIANGLE["vertices"], float)
    total = 0
    for k in range(3):
        a, b = vertices[k], vertices[(k + 1) % 3]
        region = select(triangle, {"edge": k})
        assert (segment_distance(triangle.nodes[region.nodes], a, b) < 1e-6).all()
        assert len(region.edges) == len(region.nodes) - 1
        assert edge_lengths(triangle, region.edges).sum() == pytest.approx(np.linalg.norm(b - a))
        ends = triangle.nodes[region.nodes]
        assert np.isclose(np.linalg.norm(ends - a, axis=1), 0).any()
        assert np.isclose(np.linalg.norm(ends - b, axis=1), 0).any()
        total += len(region.edges)
    assert total == len(triangle.boundary_edges)
    base = select(triangle, {"edge": 0})
    assert len(base.nodes) == 21                                     # 1000 / 50 + 1
    np.testing.assert_allclose(outward_normals(triangle, base.edges), [[0, -1]] * 20, atol=1e-12)


def test_annulus_circles(annulus):
    center = np.array(ANNULUS["center"])
    inner, outer = select(annulus, {"boundary": "inner"}), select(annulus, {"boundary": "outer"})
    np.testing.assert_allclose(np.linalg.norm(annulus.nodes[inner.nodes] - center, axis=1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(annulus.nodes[outer.nodes] - center, axis=1), 2.0)
    assert len(inner.nodes) == len(inner.edges) == round(2 * np.pi / 0.2)
    assert len(outer.nodes) == len(outer.edges) == round(4 * np.pi / 0.2)
    assert len(inner.edges) + len(outer.edges) == len(annulus.boundary_edges)
    mid = annulus.nodes[annulus.boundary_edges[inner.edges]].mean(axis=1)
    towards_center = ((center - mid) * outward_normals(annulus, inner.edges)).sum(axis=1)
    assert (towards_center > 0).all()                 # out of the ring = into the hole


def test_point_selects_the_node_within_tolerance(grid):
    region = select(grid, {"point": [3, 5]})
    np.testing.assert_allclose(grid.nodes[region.nodes], [[3, 5]])
    assert len(region.edges) == 0
    assert len(select(grid, {"point": [3 + 1e-9, 5]}).nodes) == 1       # 1e-8 x 10 tolerance
    with pytest.raises(ConfigError) as info:
        select(grid, {"point": [3.4, 4.9]})
    message = str(info.value)
    assert WHERE in message and "point=[3.4, 4.9]" in message
    assert "nearest node" in message and "[3.0, 5.0]" in message


def test_box(grid):
    region = select(grid, {"box": [[-1, -1], [2, 1]]})
    assert len(region.nodes) == 3 * 2
    assert len(region.edges) == 2 + 1                               # two on the bottom, one left
    assert len(select(grid, {"box": [[2, 1], [-1, -1]]}).nodes) == 6  # corners in any order
    with pytest.raises(ConfigError) as info:
        select(grid, {"box": [[20, 20], [30, 30]]})
    assert "selects no node" in str(info.value) and "[10.0, 5.0]" in str(info.value)


def test_fixture_discretisations_work(grid):
    d = rectangle_scattered(2.0, 1.0, n=60, boundary_per_side=8)
    left = select(d, {"edge": "left"})
    np.testing.assert_allclose(d.nodes[left.nodes, 0], 0.0)
    assert len(left.nodes) == 9 and len(left.edges) == 8


def test_mesh_groups(tmp_path):
    points = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], float)
    triangles = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    mesh = meshio.Mesh(points, [("line", np.array([[3, 0]])), ("triangle", triangles)],
                       cell_data={"gmsh:physical": [np.array([1]), np.array([2, 2, 2, 2])],
                                  "gmsh:geometrical": [np.array([1]), np.array([1, 1, 1, 1])]},
                       field_data={"clamp": np.array([1, 1]), "sheet": np.array([2, 2])})
    meshio.write(tmp_path / "m.msh", mesh, file_format="gmsh22", binary=False)
    d = build_discretisation({"kind": "mesh", "file": str(tmp_path / "m.msh")})
    clamp = select(d, {"group": "clamp"})
    np.testing.assert_allclose(d.nodes[clamp.nodes, 0], 0.0)
    assert len(clamp.edges) == 1
    np.testing.assert_allclose(outward_normals(d, clamp.edges), [[-1, 0]])
    assert len(select(d, {"group": "sheet"}).nodes) == 5
    with pytest.raises(ConfigError, match=r"no physical group 'clamps' \(did you mean 'clamp'\?\)"):
        select(d, {"group": "clamps"})
    with pytest.raises(ConfigError, match="not a selector for a mesh"):
        select(d, {"edge": 0})


@pytest.mark.parametrize("spec, words", [
    ({"edge": "left", "point": [0, 0]}, ["exactly one selector"]),
    ({}, ["exactly one selector"]),
    ("left", ["exactly one selector"]),
    ({"egde": "left"}, ["'egde'", "did you mean 'edge'", "valid:"]),
    ({"edge": "leftt"}, [WHERE + ".edge", "'left'"]),
    ({"edge": 0}, [WHERE + ".edge", "for a rectangle"]),
    ({"boundary": "inner"}, [WHERE + ".boundary", "'all'"]),
    ({"point": [1, 2, 3]}, [WHERE + ".point", "[x, y]"]),
    ({"point": "origin"}, [WHERE + ".point", "[x, y]"]),
    ({"box": [[0, 0]]}, [WHERE + ".box", "two corners"]),
    ({"group": "clamp"}, ["not a selector for a rectangle", "edge = "]),
])
def test_selector_errors_on_a_rectangle(grid, spec, words):
    with pytest.raises(ConfigError) as info:
        select(grid, spec)
    for word in words:
        assert word in str(info.value)


def test_selector_errors_by_geometry(triangle, annulus):
    with pytest.raises(ConfigError, match=r"polygon edge number 0 to 2.*got 3"):
        select(triangle, {"edge": 3})
    with pytest.raises(ConfigError, match=r"polygon edge number"):
        select(triangle, {"edge": "left"})
    with pytest.raises(ConfigError) as info:
        select(annulus, {"edge": "left"})
    assert "not a selector for an annulus" in str(info.value)
    assert 'boundary = "inner" | "outer" | "all"' in str(info.value)
    with pytest.raises(ConfigError, match="'inner', 'outer', 'all'"):
        select(annulus, {"boundary": "hole"})


def test_region_is_frozen(grid):
    region = select(grid, {"edge": "left"})
    assert isinstance(region, Region)
    with pytest.raises(attrs.exceptions.FrozenInstanceError):
        region.name = "x"
    with pytest.raises(ValueError):
        region.nodes[0] = 1
    assert region.nodes.dtype == np.int64 and region.edges.dtype == np.int64
