"""Reconstruction metrics: IoU labels from the exact mesh, visual hull, meshes, Chamfer-L1, F-score."""
from __future__ import annotations

import numpy as np
import torch
import trimesh

from render.camera import CUBE_HALF, project_points, stable_seed

FSCORE_TAU = 0.01 * 2 * CUBE_HALF  # 1% of the cube size


def uniform_points(object_id: str, n: int) -> np.ndarray:
    """(n, 3) uniform points in the cube, seeded per object (the same for every method)."""
    rng = np.random.default_rng(stable_seed(object_id, "iou-points"))
    return rng.uniform(-CUBE_HALF, CUBE_HALF, size=(n, 3))


def visual_hull(masks: np.ndarray, c2w: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Carve points with K exact masks.

    Args:
        masks: (K, R, R) bool; c2w: (K, 4, 4); points: (N, 3).
    Returns:
        (N,) float32 in {0, 1}: 1 where every view that sees the point has it inside its mask
        (a point outside a view's image is not carved by that view: it says nothing there).
    """
    R = masks.shape[-1]
    uv, z = project_points(torch.as_tensor(points, dtype=torch.float64)[None].expand(len(c2w), -1, -1),
                           torch.as_tensor(c2w, dtype=torch.float64), R)
    uv, z = uv.numpy(), z.numpy()
    col, row = np.floor(uv[..., 0]).astype(int), np.floor(uv[..., 1]).astype(int)
    in_image = (z > 0) & (col >= 0) & (col < R) & (row >= 0) & (row < R)
    k_idx = np.arange(len(c2w))[:, None].repeat(points.shape[0], 1)
    inside = masks[k_idx, row.clip(0, R - 1), col.clip(0, R - 1)]
    return np.all(inside | ~in_image, axis=0).astype(np.float32)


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
