"""GT occupancy against analytic volumes and trimesh's inside test."""
import numpy as np
import pytest
import trimesh
from manifold3d import Manifold

from render.capture import Capturer
from render.occupancy import (
    GRID,
    grid_coords,
    load_occupancy,
    occupancy_grid,
    save_occupancy,
)

CELL = (grid_coords()[1] - grid_coords()[0])


def grid_volume(mesh: trimesh.Trimesh, tmp_path) -> tuple[float, np.ndarray]:
    path = tmp_path / "m.ply"
    mesh.export(path)
    occ = occupancy_grid(Capturer(str(path)).scene)
    return occ.sum() * CELL ** 3, occ


def to_trimesh(m: Manifold) -> trimesh.Trimesh:
    g = m.to_mesh()
    return trimesh.Trimesh(np.asarray(g.vert_properties)[:, :3], np.asarray(g.tri_verts))


@pytest.mark.parametrize("name", ["sphere", "box", "box_with_hole"])
def test_analytic_volumes_within_one_percent(name, tmp_path):
    if name == "sphere":
        r = 0.33
        mesh = trimesh.creation.icosphere(subdivisions=6, radius=r)
        exact = 4 / 3 * np.pi * r ** 3 * (mesh.volume / (4 / 3 * np.pi * r ** 3))  # the mesh's own volume
        analytic = 4 / 3 * np.pi * r ** 3
        assert abs(exact - analytic) / analytic < 0.002  # the tessellation is close to the sphere
    elif name == "box":
        mesh = trimesh.creation.box([0.61, 0.43, 0.29])
        analytic = 0.61 * 0.43 * 0.29
    else:
        m = Manifold.cube([0.61, 0.43, 0.29], True) - Manifold.cylinder(1.0, 0.11, 0.11, 256, True)
        mesh = to_trimesh(m)
        analytic = 0.61 * 0.43 * 0.29 - np.pi * 0.11 ** 2 * 0.29
    # a generic orientation, so the grid is not aligned with the faces (for an aligned box the
    # point count jumps by a whole layer of cells at once)
    mesh.apply_transform(trimesh.transformations.euler_matrix(0.3, 0.5, 0.7))
    vol, _ = grid_volume(mesh, tmp_path)
    assert abs(vol - analytic) / analytic < 0.01, (vol, analytic)


def test_matches_trimesh_contains_on_a_part(tmp_path):
    from render.meshes import normalise
    from render.shapes import make_part
    mesh = normalise(make_part(11)[0])
    _, occ = grid_volume(mesh, tmp_path)
    c = grid_coords()
    pts = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
    ref = mesh.contains(pts).reshape(occ.shape)
    assert (ref != occ).mean() < 1e-4
    assert occ.any() and not occ.all()


def test_save_load_roundtrip(tmp_path):
    occ = np.random.default_rng(0).random((GRID, GRID, GRID)) > 0.7
    save_occupancy(tmp_path / "o.npz", occ)
    assert (load_occupancy(tmp_path / "o.npz") == occ).all()


def test_axis_aligned_box_is_exact_per_cell(tmp_path):
    half = np.array([0.305, 0.2151, 0.1452])
    _, occ = grid_volume(trimesh.creation.box(2 * half), tmp_path)
    c = grid_coords()
    inside = [(np.abs(c) < h) for h in half]
    expected = inside[0][:, None, None] & inside[1][None, :, None] & inside[2][None, None, :]
    assert (occ == expected).all()
