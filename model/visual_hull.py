"""The classical baseline: the visual hull carved from exact masks."""
from __future__ import annotations

import numpy as np
import torch

from render.camera import project_points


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
