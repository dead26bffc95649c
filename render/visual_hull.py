"""The visual hull carved from masks: the classical baseline, and the loader's estimate of where a
recorded object is."""
from __future__ import annotations

import numpy as np
import torch

from render.camera import project_points


def _seen_inside(masks: np.ndarray, c2w: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, N) bool twice: whether view k sees point n (in its image, in front of it), and whether the
    point falls in the view's mask. masks: (K, R, R) bool; c2w: (K, 4, 4); points: (N, 3)."""
    R = masks.shape[-1]
    uv, z = project_points(torch.as_tensor(points, dtype=torch.float64)[None].expand(len(c2w), -1, -1),
                           torch.as_tensor(c2w, dtype=torch.float64), R)
    uv, z = uv.numpy(), z.numpy()
    col, row = np.floor(uv[..., 0]).astype(int), np.floor(uv[..., 1]).astype(int)
    in_image = (z > 0) & (col >= 0) & (col < R) & (row >= 0) & (row < R)
    k_idx = np.arange(len(c2w))[:, None].repeat(points.shape[0], 1)
    return in_image, masks[k_idx, row.clip(0, R - 1), col.clip(0, R - 1)]


def visual_hull(masks: np.ndarray, c2w: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Carve points with K exact masks.

    Args:
        masks: (K, R, R) bool; c2w: (K, 4, 4); points: (N, 3).
    Returns:
        (N,) float32 in {0, 1}: 1 where every view that sees the point has it inside its mask
        (a point outside a view's image is not carved by that view: it says nothing there).
    """
    in_image, inside = _seen_inside(masks, c2w, points)
    return np.all(inside | ~in_image, axis=0).astype(np.float32)


def hull_agreement(masks: np.ndarray, c2w: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N,) float64: the share of the K views that see each point inside their mask (a view the point
    lies outside of counts against it: a filmed object is in most frames). Thresholded below 1, a
    hull that imperfect masks and frames cutting the object off carve no hole into. Arguments as
    :func:`visual_hull`."""
    in_image, inside = _seen_inside(masks, c2w, points)
    return (inside & in_image).mean(0)
