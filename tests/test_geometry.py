"""Geometry: config validation, node layouts, background meshes, mesh files."""

from __future__ import annotations

import meshio
import numpy as np
import pytest
from scipy.spatial import cKDTree

from tensionfield.discretisation.nodes import check_distinct_nodes
from tensionfield.errors import ConfigError
from tensionfield.problem.geometry import (GEOMETRY_SCHEMAS, NODES_SCHEMA, PolygonDomain,
                                           build_discretisation, conforming_triangulation,
                                           polygon_vertices, validate_geometry_tables)

SEED_TRIANGLE = {"kind": "polygon", "vertices": [[0, 0], [1000, 0], [500, 1000]]}
L_SHAPE = {"kind": "polygon", "vertices": [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]}
ANNULUS = {"kind": "annulus", "inner_radius": 1.0, "outer_radius": 2.0}


def assert_valid(d):
    """The invariants every discretisation must satisfy."""
    check_distinct_nodes(d.nodes)
    used = np.zeros(d.n_nodes, bool)
    used[d.triangles.ravel()] = True
    assert used.all(), "every node belongs to a triangle"
    assert (d.cell_areas() > 0).all(), "triangles are counter-clockwise with positive area"
    if d.contains is not None:   # nodes and centroids lie in the exact domain
        assert d.contains(d.nodes).all() and d.contains(d.cell_vertices().mean(axis=1)).all()


def min_distance(points):
    return cKDTree(points).query(points, k=2)[0][:, 1].min()


# --- rectangle -----------------------------------------------------------------------------------

def test_rectangle_grid_counts_order_and_area():
    d = build_discretisation({"kind": "rectangle", "size": [500.0, 500.0]}, {"spacing": 25.0})
    assert_valid(d)
    assert d.grid_shape == (21, 21) and d.n_nodes == 441 and len(d.triangles) == 800
    np.testing.assert_allclose(d.nodes[1] - d.nodes[0], [25.0, 0.0])   # x fastest
    np.testing.assert_allclose(d.nodes[21] - d.nodes[0], [0.0, 25.0])
    np.testing.assert_allclose(d.bounds, [[0, 0], [500, 500]])
    assert d.cell_areas().sum() == pytest.approx(250000.0, rel=1e-13)
    assert d.description == {"kind": "rectangle", "size": [500.0, 500.0], "origin": [0.0, 0.0],
                             "layout": "grid", "spacing": 25.0}


def test_rectangle_origin_and_unequal_sides():
    d = build_discretisation({"kind": "rectangle", "size": [10, 5], "origin": [-3, 2]},
                             {"spacing": 1})
    assert d.grid_shape == (11, 6)
    np.testing.assert_allclose(d.bounds, [[-3, 2], [7, 7]])
    assert d.cell_areas().sum() == pytest.approx(50.0)


def test_rectangle_grid_from_count_respects_aspect_ratio():
    d = build_discretisation({"kind": "rectangle", "size": [200, 100]}, {"count": 400})
    nx, ny = d.grid_shape
    # loose for a real reason: nx and ny are whole numbers (28 x 14 = 392 here, aspect 27/13), and
    # rounding ny - 1 ~ 13 moves the aspect by up to 4 % and the count by up to 5 %
    assert abs(nx * ny - 400) <= 0.1 * 400
    assert (nx - 1) / (ny - 1) == pytest.approx(2.0, rel=0.1)


def test_rectangle_scattered_density_margin_and_boundary():
    s = 25.0
    d = build_discretisation({"kind": "rectangle", "size": [500, 300]},
                             {"spacing": s, "layout": "scattered"})
    assert_valid(d)
    assert d.grid_shape is None
    # the interior count is a grid's at the spacing (area/s² - perimeter/2s + 1 = 209, exactly:
    # geometry.scattered_interior), plus 2 (20 + 12) boundary nodes: a 21 x 13 grid's count
    assert d.n_nodes == 21 * 13
    assert d.cell_areas().sum() == pytest.approx(150000.0, rel=1e-12)
    on_boundary = PolygonDomain(np.array([[0, 0], [500, 0], [500, 300], [0, 300]])
                                ).boundary_distance(d.nodes) < 1e-9
    assert on_boundary.sum() == 2 * (20 + 12)                       # nodes at the spacing
    for corner in ([0, 0], [500, 0], [500, 300], [0, 300]):
        assert np.isclose(np.linalg.norm(d.nodes - corner, axis=1), 0).any()
    assert min_distance(d.nodes) >= 0.5 * s * (1 - 1e-9)


def test_scattered_layout_is_reproducible_and_seeded():
    geometry, nodes = {"kind": "rectangle", "size": [1, 1]}, {"spacing": 0.1, "layout": "scattered"}
    a = build_discretisation(geometry, nodes)
    b = build_discretisation(geometry, nodes)
    c = build_discretisation(geometry, {**nodes, "seed": 7})
    np.testing.assert_array_equal(a.nodes, b.nodes)
    np.testing.assert_array_equal(a.triangles, b.triangles)
    assert a.n_nodes == c.n_nodes            # the count is the spacing's, whatever the seed
    assert not np.allclose(a.nodes, c.nodes)
    assert c.description["seed"] == 7


# --- polygon -------------------------------------------------------------------------------------

@pytest.mark.parametrize("layout", ["grid", "scattered"])
def test_seed_paper_triangle(layout):
    d = build_discretisation(SEED_TRIANGLE, {"spacing": 50.0, "layout": layout})
    assert_valid(d)
    assert d.cell_areas().sum() == pytest.approx(500000.0, rel=1e-12)
    vertices = np.array(SEED_TRIANGLE["vertices"], float)
    distance = PolygonDomain(vertices).boundary_distance(d.nodes)
    for v in vertices:                                              # vertices are nodes
        assert np.isclose(np.linalg.norm(d.nodes - v, axis=1), 0).any()
    # boundary nodes along every edge at the spacing: 20 + 22 + 22 segments
    assert (distance < 1e-9).sum() == 20 + 22 + 22
    interior = distance > 1e-9
    assert distance[interior].min() >= 0.5 * 50 * (1 - 1e-9)
    if layout == "scattered":     # a grid's interior count, exactly, plus the boundary nodes
        assert d.n_nodes == round(500000 / 50**2 - 0.5 * 3236 / 50 + 1) + 20 + 22 + 22
    else:     # the grid clipped by two slanted edges keeps partial rows: 226, 3 % below
        assert d.n_nodes == pytest.approx(500000 / 50**2 + 0.5 * 3236 / 50 + 1, rel=0.05)


def test_polygon_contains_is_exact_even_odd():
    d = build_discretisation(SEED_TRIANGLE, {"spacing": 100.0})
    rng = np.random.default_rng(0)
    p = rng.uniform(-100, 1100, size=(5000, 2))
    x, y = p.T
    exact = (y >= 0) & (y <= 2 * x) & (y <= 2 * (1000 - x))
    margin = np.minimum.reduce([np.abs(y), np.abs(2 * x - y), np.abs(2000 - 2 * x - y)])
    clear = margin > 1e-6
    np.testing.assert_array_equal(d.contains(p)[clear], exact[clear])
    assert d.contains(np.array([[500.0, 0.0], [250.0, 500.0], [0.0, 0.0]])).all()   # boundary


@pytest.mark.parametrize("layout", ["grid", "scattered"])
def test_non_convex_polygon(layout):
    d = build_discretisation(L_SHAPE, {"spacing": 0.13, "layout": layout})
    assert_valid(d)
    assert d.cell_areas().sum() == pytest.approx(3.0, rel=1e-12)
    centroids = d.cell_vertices().mean(axis=1)
    assert not ((centroids[:, 0] > 1) & (centroids[:, 1] > 1)).any()  # nothing in the notch


def test_boundary_segments_are_split_until_the_mesh_follows_them():
    # (1.5, 0.9) lies in the diametral circle of the reflex segment (1, 1)-(2, 1): plain Delaunay
    # would cut the corner of the L's notch
    vertices = np.array(L_SHAPE["vertices"], float)
    domain = PolygonDomain(vertices, 1e-12)
    nodes, triangles = conforming_triangulation([vertices], np.array([[1.5, 0.9]]), domain)
    assert len(nodes) > 7
    v = nodes[triangles]
    e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    assert 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum() == pytest.approx(3.0)
    assert domain.boundary_distance(nodes[:-1]).max() < 1e-12         # splits lie on the boundary


@pytest.mark.parametrize("layout", ["grid", "scattered"])
def test_the_mesh_does_not_depend_on_the_origin_or_the_units(layout):
    """A lattice's squares have four cocircular corners, so their Delaunay diagonal is a tie
    that Qhull breaks by the coordinates' last bits: translated or given in metres, the same
    nodes must still get the same triangles (the answer would move otherwise)."""
    vertices = np.array([[0.0, 0.0], [600.0, 0.0], [0.0, 600.0]])
    meshes = []
    for shift, scale in ((0.0, 1.0), (1000.0, 1.0), (0.0, 1e-3), (-7.3, 1e-3)):
        geometry = {"kind": "polygon", "vertices": ((vertices + shift) * scale).tolist()}
        meshes.append(build_discretisation(geometry, {"spacing": 30.0 * scale,
                                                      "layout": layout}))
    first = meshes[0]
    for (shift, scale), mesh in zip(((1000.0, 1.0), (0.0, 1e-3), (-7.3, 1e-3)), meshes[1:]):
        np.testing.assert_allclose(mesh.nodes / scale - shift, first.nodes, atol=1e-9)
        assert np.array_equal(mesh.triangles, first.triangles), (shift, scale)


def test_clockwise_polygon_is_accepted_with_its_numbering():
    clockwise = {"kind": "polygon", "vertices": SEED_TRIANGLE["vertices"][::-1]}
    d = build_discretisation(clockwise, {"spacing": 100.0})
    assert_valid(d)
    assert d.description["orientation"] == "clockwise"
    assert d.description["vertices"] == [[500.0, 1000.0], [1000.0, 0.0], [0.0, 0.0]]
    assert d.cell_areas().sum() == pytest.approx(500000.0)


def test_closing_vertex_is_dropped():
    v, orientation = polygon_vertices([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]])
    assert len(v) == 4 and orientation == "counter-clockwise"


# --- annulus -------------------------------------------------------------------------------------

def _polygon_area(loop):
    x, y = loop.T
    return 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@pytest.mark.parametrize("layout", ["grid", "scattered"])
def test_annulus_area_converges_and_hole_is_excluded(layout):
    errors = []
    for spacing in (0.2, 0.1, 0.05):
        d = build_discretisation(ANNULUS, {"spacing": spacing, "layout": layout})
        assert_valid(d)
        r = np.linalg.norm(d.cell_vertices().mean(axis=1), axis=1)
        assert (r > 1.0).all() and (r < 2.0).all()
        r_nodes = np.linalg.norm(d.nodes, axis=1)
        inner = d.nodes[np.isclose(r_nodes, 1.0)]
        outer = d.nodes[np.isclose(r_nodes, 2.0)]
        order = lambda p: p[np.argsort(np.arctan2(p[:, 1], p[:, 0]))]  # noqa: E731
        hole, hull = _polygon_area(order(inner)), _polygon_area(order(outer))
        area = d.cell_areas().sum()
        assert area == pytest.approx(hull - hole, rel=1e-12)        # exactly the polygonal ring
        assert abs(area - 3 * np.pi) <= 2 * np.pi * spacing**2      # O(h^2) to the exact ring
        errors.append((4 * np.pi - hull, np.pi - hole))             # each circle's chord error
    errors = np.array(errors)
    assert (errors > 0).all()
    assert (errors[1:] < 0.4 * errors[:-1]).all()                   # ~4x smaller per halving


def test_annulus_grid_is_concentric_rings():
    d = build_discretisation(ANNULUS, {"spacing": 0.25})
    radii = np.unique(np.round(np.linalg.norm(d.nodes, axis=1), 9))
    np.testing.assert_allclose(radii, np.linspace(1.0, 2.0, 5))
    ring = np.isclose(np.linalg.norm(d.nodes, axis=1), 2.0)
    assert ring.sum() == round(2 * np.pi * 2.0 / 0.25)
    outer = d.boundary_edges[ring[d.boundary_edges].all(axis=1)]
    chords = np.linalg.norm(np.subtract(*d.nodes[outer.T]), axis=1)
    np.testing.assert_allclose(chords, chords[0])                   # evenly spaced around
    assert d.description == {"kind": "annulus", "inner_radius": 1.0, "outer_radius": 2.0,
                             "center": [0.0, 0.0], "layout": "grid", "spacing": 0.25}


def test_annulus_contains_is_exact():
    d = build_discretisation({**ANNULUS, "center": [5.0, -1.0]}, {"spacing": 0.5})
    p = np.array([[5.0, -1.0], [6.5, -1.0], [7.0, -1.0], [7.01, -1.0], [5.0, 0.0], [5.0, 0.01]])
    np.testing.assert_array_equal(d.contains(p), [False, True, True, False, True, True])


# --- config errors -------------------------------------------------------------------------------

GOOD_NODES = {"spacing": 0.1}


@pytest.mark.parametrize("geometry, nodes, words", [
    ({"size": [1, 1]}, GOOD_NODES, ["geometry.kind", "required"]),
    ({"kind": "rectangel", "size": [1, 1]}, GOOD_NODES, ["geometry.kind", "'rectangle'"]),
    ({"kind": "rectangle", "size": [-1, 1]}, GOOD_NODES, ["geometry.size", "positive"]),
    ({"kind": "rectangle", "size": [1]}, GOOD_NODES, ["geometry.size", "width, height"]),
    ({"kind": "rectangle", "sise": [1, 1]}, GOOD_NODES, ["sise", "did you mean 'size'"]),
    ({"kind": "rectangle", "size": [1, 1]}, {"spacing": -1.0}, ["nodes.spacing", "> 0"]),
    ({"kind": "rectangle", "size": [1, 1]}, {"spacing": 2.0}, ["nodes.spacing", "larger than"]),
    ({"kind": "rectangle", "size": [1, 1]}, {"spacing": 0.1, "count": 50},
     ["nodes.spacing", "nodes.count", "not both"]),
    ({"kind": "rectangle", "size": [1, 1]}, {}, ["nodes.spacing", "nodes.count"]),
    ({"kind": "rectangle", "size": [1, 1]}, None, ["[nodes]", "required"]),
    ({"kind": "rectangle", "size": [10, 1]}, {"count": 3}, ["nodes.count", "too few"]),
    ({"kind": "rectangle", "size": [1, 1]}, {"spacing": 1e-5}, ["nodes.spacing", "nodes"]),
    ({"kind": "rectangle", "size": [1, 1]}, {"spacing": 0.1, "layout": "random"},
     ["nodes.layout", "'scattered'"]),
    ({"kind": "polygon", "vertices": [[0, 0], [1, 0]]}, GOOD_NODES,
     ["geometry.vertices", "at least 3"]),
    ({"kind": "polygon", "vertices": [[0, 0], [1, 1], [1, 0], [0, 1]]}, GOOD_NODES,
     ["geometry.vertices", "edges 0 and 2", "cross"]),
    ({"kind": "polygon", "vertices": [[0, 0], [1, 0], [2, 0]]}, GOOD_NODES,
     ["geometry.vertices", "turns back"]),
    ({"kind": "polygon", "vertices": [[0, 0], [1, 0], [1, 0], [0, 1]]}, GOOD_NODES,
     ["geometry.vertices", "coincide"]),
    ({"kind": "polygon", "vertices": [[0, 0], [2, 0], [2, 2], [1, 0], [0, 2]]}, GOOD_NODES,
     ["geometry.vertices", "touch"]),
    ({"kind": "polygon", "vertices": [[0, 0], [1, "a"], [0, 1]]}, GOOD_NODES,
     ["geometry.vertices", "[x, y]"]),
    ({"kind": "annulus", "inner_radius": 2.0, "outer_radius": 2.0}, GOOD_NODES,
     ["geometry.inner_radius", "smaller than geometry.outer_radius"]),
    ({"kind": "annulus", "inner_radius": 0.0, "outer_radius": 2.0}, GOOD_NODES,
     ["geometry.inner_radius", "> 0"]),
    ({"kind": "annulus", "inner_radius": 1.0, "outer_radius": 1.5}, {"spacing": 0.6},
     ["nodes.spacing", "ring width"]),
    ({"kind": "mesh"}, {}, ["geometry.file", "required"]),
    ({"kind": "mesh", "file": "x.msh"}, {"spacing": 1.0}, ["[nodes]", "nodes.spacing"]),
])
def test_config_errors_name_the_key(geometry, nodes, words):
    with pytest.raises(ConfigError) as info:
        build_discretisation(geometry, nodes)
    for word in words:
        assert word in str(info.value)


@pytest.mark.parametrize("geometry, nodes", [
    ({"kind": "rectangle", "size": [2, 1]}, {"count": 50, "layout": "scattered"}),
    (SEED_TRIANGLE, {"spacing": 100.0}),
    ({"kind": "mesh", "file": "x.msh"}, {}),
])
def test_validated_tables_are_resolved_and_accepted_again(geometry, nodes):
    geo, table = validate_geometry_tables(geometry, nodes)
    if geometry["kind"] == "mesh":
        assert table == {}
        return
    assert set(table) == {"spacing", "count", "layout", "seed"}     # defaults filled in
    a = build_discretisation(geo, table)
    np.testing.assert_array_equal(a.nodes, build_discretisation(geometry, nodes).nodes)


def test_validation_checks_the_domain_without_building():
    with pytest.raises(ConfigError, match="geometry.vertices.*cross"):
        validate_geometry_tables({"kind": "polygon", "vertices": [[0, 0], [1, 1], [1, 0], [0, 1]]},
                                 {"spacing": 0.1})
    with pytest.raises(ConfigError, match="nodes.spacing.*larger than"):
        validate_geometry_tables({"kind": "rectangle", "size": [1, 1]}, {"spacing": 5.0})


def test_schemas_describe_every_kind():
    assert set(GEOMETRY_SCHEMAS) == {"rectangle", "polygon", "annulus", "disk", "mesh"}
    assert all("kind" in schema.names() for schema in GEOMETRY_SCHEMAS.values())
    assert NODES_SCHEMA.names() == ["spacing", "count", "layout", "seed"]


# --- mesh files ----------------------------------------------------------------------------------

def _square_mesh():
    """Unit square of four triangles around a centre point, one unused point, physical groups."""
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 0], [9, 9, 0]], float)
    triangles = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    lines = np.array([[3, 0], [1, 2]])
    return meshio.Mesh(points, [("line", lines), ("triangle", triangles)],
                       cell_data={"gmsh:physical": [np.array([1, 2]), np.array([3, 3, 3, 3])],
                                  "gmsh:geometrical": [np.array([1, 2]), np.array([1, 1, 1, 1])]},
                       field_data={"clamp": np.array([1, 1]), "pull": np.array([2, 1]),
                                   "sheet": np.array([3, 2])})


def test_mesh_round_trip_with_physical_groups(tmp_path):
    meshio.write(tmp_path / "square.msh", _square_mesh(), file_format="gmsh22", binary=False)
    d = build_discretisation({"kind": "mesh", "file": "square.msh"}, {}, base_dir=tmp_path)
    assert_valid(d)
    assert d.kind == "mesh" and d.n_nodes == 5                      # the unused point is dropped
    assert d.cell_areas().sum() == pytest.approx(1.0)
    assert sorted(d.node_groups) == ["clamp", "pull", "sheet"]
    np.testing.assert_allclose(d.nodes[d.node_groups["clamp"]], [[0, 0], [0, 1]])
    assert len(d.node_groups["sheet"]) == 5
    assert sorted(d.edge_groups) == ["clamp", "pull"]
    for name, x in (("clamp", 0.0), ("pull", 1.0)):
        edges = d.boundary_edges[d.edge_groups[name]]
        assert len(edges) == 1 and np.allclose(d.nodes[edges][..., 0], x)
    assert d.description["groups"] == ["clamp", "pull", "sheet"]


def test_mesh_triangle6_corners_and_cell_sets(tmp_path):
    points = np.array([[0, 0], [2, 0], [0, 2], [1, 0], [1, 1], [0, 1]], float)
    mesh = meshio.Mesh(points, [("triangle6", np.array([[0, 1, 2, 3, 4, 5]]))])
    meshio.write(tmp_path / "t6.vtu", mesh)
    d = build_discretisation({"kind": "mesh", "file": str(tmp_path / "t6.vtu")}, None)
    assert d.n_nodes == 3 and d.cell_areas().sum() == pytest.approx(2.0)


def test_mesh_errors(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        build_discretisation({"kind": "mesh", "file": "missing.msh"}, {}, base_dir=tmp_path)
    lines_only = meshio.Mesh(np.array([[0, 0], [1, 0]], float), [("line", np.array([[0, 1]]))])
    meshio.write(tmp_path / "lines.vtu", lines_only)
    with pytest.raises(ConfigError, match="no triangle cells.*line"):
        build_discretisation({"kind": "mesh", "file": "lines.vtu"}, base_dir=tmp_path)
    (tmp_path / "junk.msh").write_text("not a mesh")
    with pytest.raises(ConfigError, match="cannot read mesh"):
        build_discretisation({"kind": "mesh", "file": "junk.msh"}, base_dir=tmp_path)
