"""The deformed surface of a spatial membrane: the VTU on it, its rays, the 3-D view.

The rays on the deformed surface are material lines carried by each cell's stretch, so they lie
in the cell's deformed plane (normal to its face normal); a plane result's stay in the plane."""

from __future__ import annotations

import tomllib

import meshio
import numpy as np
import pytest

from tensionfield import example_path
from tensionfield.cli import main
from tensionfield.errors import ResultError
from tensionfield.output.export import cell_state, deformed_positions, deformed_rays, export_vtu
from tensionfield.output.results import to_dataset
from tensionfield.output.surface import plot_surface
from tensionfield.problem.config import load_config
from tensionfield.solution.solver import build_problem, solve


@pytest.fixture(scope="module")
def airbag():
    """The bundled airbag example, coarse."""
    with open(example_path("airbag.toml"), "rb") as f:
        config = tomllib.load(f)
    config["nodes"]["spacing"] = 60.0
    return to_dataset(solve(build_problem(load_config(config))))


def face_normals(ds) -> np.ndarray:
    x = deformed_positions(ds)[np.asarray(ds["cell_node"])]
    n = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_the_rays_lie_on_the_deformed_surface(airbag):
    ray = deformed_rays(airbag)
    wrinkled = cell_state(airbag, -1) == 1
    assert wrinkled.sum() > 10
    assert np.isfinite(ray[wrinkled]).all()
    np.testing.assert_allclose(np.linalg.norm(ray[wrinkled], axis=1), 1.0, rtol=1e-12)
    assert np.abs(np.einsum("mi,mi->m", ray, face_normals(airbag))[wrinkled]).max() < 1e-12
    # the inflated surface is far from plane: the rays leave the x-y plane
    assert np.abs(ray[wrinkled, 2]).max() > 0.3


def test_the_deformed_vtu_holds_the_inflated_surface(airbag, tmp_path):
    path = export_vtu(airbag, tmp_path / "bag.vtu", deformed=True)
    mesh = meshio.read(path)
    u = np.asarray(airbag["displacement"][-1])
    np.testing.assert_allclose(mesh.points, np.asarray(airbag["reference_position"]) + u)
    assert mesh.points[:, 2].max() > 150.0
    for name in ("state", "beta1", "beta2", "tension_ray"):
        assert name in mesh.cell_data, name
    np.testing.assert_allclose(mesh.cell_data["tension_ray"][0], deformed_rays(airbag))
    flat = meshio.read(export_vtu(airbag, tmp_path / "flat.vtu"))
    np.testing.assert_allclose(flat.points[:, 2], 0.0)


def test_a_plane_result_keeps_its_rays_in_the_plane(tmp_path):
    from tensionfield.output.export import cell_direction, cell_integration

    # a small sheared film
    config = {"geometry": {"kind": "rectangle", "size": [1.0, 1.0]},
              "nodes": {"spacing": 0.25, "layout": "grid"},
              "approximant": {"type": "fem", "order": 1},
              "material": {"type": "linear-elastic", "youngs_modulus": 1.0,
                           "poisson_ratio": 0.3, "thickness": 1.0},
              "wrinkling": {"type": "slack-extended"},
              "boundary": {"fixed": [{"on": {"edge": "bottom"}}],
                           "displacement": [{"on": {"edge": "top"}, "value": [0.1, 0.02]}]}}
    ds = to_dataset(solve(build_problem(load_config(config))))
    ray = deformed_rays(ds)
    has = np.isfinite(ray).all(axis=1)
    assert has.any() and np.all(ray[has, 2] == 0.0)
    cells, weights, n = cell_integration(ds)
    theta = cell_direction(np.asarray(ds["tension_ray_angle"][-1]), cells, weights, n)
    # small strain: the carried ray is the reference ray to first order in the strain
    cross = ray[has, 0] * np.sin(theta[has]) - ray[has, 1] * np.cos(theta[has])
    assert np.abs(cross).max() < 0.2


@pytest.mark.parametrize("field", ["state", "rays", "beta1", "displacement"])
def test_the_3d_view_draws_each_field(airbag, tmp_path, field):
    path = plot_surface(airbag, field, tmp_path / f"{field}.png",
                        component="z" if field == "displacement" else None)
    assert path.stat().st_size > 10_000


def test_the_3d_view_refuses_what_it_cannot_draw(airbag, tmp_path):
    with pytest.raises(ResultError, match="the 3-D view draws"):
        plot_surface(airbag, "stress", tmp_path / "s.png")
    with pytest.raises(ResultError, match="no component 'w'"):
        plot_surface(airbag, "displacement", tmp_path / "s.png", component="w")
    with pytest.raises(ResultError, match="cannot write a figure"):
        plot_surface(airbag, "state", tmp_path / "s.xyz")


def test_the_command_line_draws_and_exports_the_deformed_surface(airbag, tmp_path, capsys):
    airbag.to_netcdf(tmp_path / "bag.nc")
    assert main(["plot", str(tmp_path / "bag.nc"), "--field", "state", "--view", "3d",
                 "-o", str(tmp_path / "bag.png")]) == 0
    assert main(["export", str(tmp_path / "bag.nc"), "--deformed",
                 "-o", str(tmp_path / "bag.vtu")]) == 0
    assert meshio.read(tmp_path / "bag.vtu").points[:, 2].max() > 150.0
    assert "wrote" in capsys.readouterr().out


def test_on_a_curved_reference_a_rigid_rotation_carries_the_frames_unchanged():
    """Triangles of a cylinder along z, frame axis z: ``T₁ = e_z`` on every one, and the stretch
    of a rigid rotation ``x = Q X`` is ``F = Q T`` (orthonormal columns), so a ray turns with
    the membrane."""
    from scipy.spatial.transform import Rotation

    from tensionfield.output.export import cell_gradients, reference_frames

    phi, z = np.meshgrid(np.linspace(0.0, np.pi, 7), np.linspace(0.0, 2.0, 4))
    X = np.column_stack([np.cos(phi).ravel(), np.sin(phi).ravel(), z.ravel()])
    k = np.arange(7 * 4).reshape(4, 7)
    triangles = np.concatenate([np.column_stack([k[:-1, :-1].ravel(), k[1:, :-1].ravel(),
                                                 k[1:, 1:].ravel()]),
                                np.column_stack([k[:-1, :-1].ravel(), k[1:, 1:].ravel(),
                                                 k[:-1, 1:].ravel()])])
    T = reference_frames(X, triangles, axis=(0.0, 0.0, 1.0))
    np.testing.assert_allclose(T[:, :, 0], np.tile([0.0, 0.0, 1.0], (len(T), 1)), atol=1e-12)
    corner = X[triangles]
    normal = np.cross(corner[:, 1] - corner[:, 0], corner[:, 2] - corner[:, 0])
    np.testing.assert_allclose(np.einsum("mi,mi->m", T[:, :, 1], normal), 0.0, atol=1e-12)
    Q = Rotation.from_rotvec([0.3, -1.1, 0.7]).as_matrix()
    F = cell_gradients(X, X @ Q.T + [1.0, 2.0, 3.0], triangles, T)
    np.testing.assert_allclose(F, Q @ T, atol=1e-12)
