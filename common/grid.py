"""Regular grids over the object's cube and marching cubes of an occupancy grid.

A grid of resolution n has its points at k / (n - 1) * 0.8 - 0.4 on each axis (corners included),
flat in [ix, iy, iz] order.
"""
from __future__ import annotations

import numpy as np
import torch

from common.protocol import CUBE_HALF


def grid_points_np(n: int) -> np.ndarray:
    """(n^3, 3) float64 grid points over the cube (numpy)."""
    c = np.linspace(-CUBE_HALF, CUBE_HALF, n)
    return np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)


def occupancy_to_mesh(values: np.ndarray, level: float = 0.5):
    """Marching cubes of an (n, n, n) occupancy over the cube: a trimesh.Trimesh, None when there is no surface."""
    import trimesh  # trimesh is slow to import: loaded only when used
    from skimage import measure  # scikit-image is slow to import: loaded only when used
    n = values.shape[0]
    if values.max() <= level or values.min() >= level:
        return None
    padded = np.pad(values, 1, constant_values=0.0)  # closes surfaces at the cube faces
    verts, faces, _, _ = measure.marching_cubes(padded, level)
    verts = (verts - 1) / (n - 1) * 2 * CUBE_HALF - CUBE_HALF
    return trimesh.Trimesh(verts, faces[:, ::-1], process=True)


def grid_points(n: int) -> torch.Tensor:
    """(n^3, 3) float32 corners of the fast-path grid over the cube, flat in [ix, iy, iz] order."""
    c = torch.linspace(-CUBE_HALF, CUBE_HALF, n)
    return torch.stack(torch.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
