"""Reconstruction metrics: meshes from occupancy grids, Chamfer-L1, F-score."""
from __future__ import annotations

import numpy as np
import trimesh

from render.camera import CUBE_HALF

FSCORE_TAU = 0.01 * 2 * CUBE_HALF  # 1% of the cube size


def grid_points(n: int) -> np.ndarray:
    c = np.linspace(-CUBE_HALF, CUBE_HALF, n)
    return np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)


def occupancy_to_mesh(values: np.ndarray, level: float = 0.5) -> trimesh.Trimesh | None:
    """Marching cubes of an (n, n, n) occupancy over the cube; None when there is no surface."""
    from skimage import measure
    n = values.shape[0]
    if values.max() <= level or values.min() >= level:
        return None
    padded = np.pad(values, 1, constant_values=0.0)  # closes surfaces at the cube faces
    verts, faces, _, _ = measure.marching_cubes(padded, level)
    verts = (verts - 1) / (n - 1) * 2 * CUBE_HALF - CUBE_HALF
    return trimesh.Trimesh(verts, faces[:, ::-1], process=True)


def surface_distances(pred: trimesh.Trimesh | None, gt: trimesh.Trimesh, n: int = 20000,
                      seed: int = 0) -> dict[str, float]:
    """Chamfer-L1 (mean of the two mean nearest distances) and F-score at 1% of the cube size."""
    if pred is None or len(pred.faces) == 0:
        return {"chamfer_l1": float("nan"), "fscore": 0.0}
    from scipy.spatial import cKDTree
    a = trimesh.sample.sample_surface(pred, n, seed=seed)[0]
    b = trimesh.sample.sample_surface(gt, n, seed=seed + 1)[0]
    d_ab = cKDTree(b).query(a)[0]
    d_ba = cKDTree(a).query(b)[0]
    precision, recall = (d_ab < FSCORE_TAU).mean(), (d_ba < FSCORE_TAU).mean()
    f = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return {"chamfer_l1": float((d_ab.mean() + d_ba.mean()) / 2), "fscore": float(f)}
