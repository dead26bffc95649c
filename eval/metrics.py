"""Reconstruction metrics: meshes from occupancy grids, Chamfer-L1, F-score."""
from __future__ import annotations

import trimesh

from common.protocol import CUBE_HALF

FSCORE_TAU = 0.01 * 2 * CUBE_HALF  # 1% of the cube size


def surface_distances(pred: trimesh.Trimesh | None, gt: trimesh.Trimesh, n: int = 20000,
                      seed: int = 0) -> dict[str, float]:
    """Chamfer-L1 (mean of the two mean nearest distances) and F-score at 1% of the cube size."""
    if pred is None or len(pred.faces) == 0:
        return {"chamfer_l1": float("nan"), "fscore": 0.0}
    from scipy.spatial import cKDTree  # SciPy is slow to import: loaded only when used
    a = trimesh.sample.sample_surface(pred, n, seed=seed)[0]
    b = trimesh.sample.sample_surface(gt, n, seed=seed + 1)[0]
    d_ab = cKDTree(b).query(a)[0]
    d_ba = cKDTree(a).query(b)[0]
    precision, recall = (d_ab < FSCORE_TAU).mean(), (d_ba < FSCORE_TAU).mean()
    f = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return {"chamfer_l1": float((d_ab.mean() + d_ba.mean()) / 2), "fscore": float(f)}
